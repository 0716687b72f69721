#!/usr/bin/env python3
"""A TVD controller gain study: sweep the yaw-rate controller's P gain.

The Toyota New EV with a rear superposition TVD (control motor, G = 10) takes an
ISO 7401 step steer at 60 km/h (4 m/s^2 steady state); the built-in yaw-rate
controller (docs/scenario.md "Controller"), proportional only (ki = 0), runs
with kp from 0 (the TVD does nothing) up to 32000 N*m/(rad/s). One batch, one
run per gain, the response KPIs of docs/kpi.md in a table.

    python3 tvd_gain_study.py --url http://127.0.0.1:8080
"""
from _common import parser, table

import tvsim

BASE = {"mode": "vehicle", "vehicle": {"preset": "toyota_new_ev"}, "duration": 3,
        "output": {"rate": 50},
        "driveline": {"mechanism": "superposition", "axle": "rear"},
        "driver": {"manoeuvre": {"type": "step_steer", "speed": 16.667,
                                 "lateral_acceleration": 4, "start": 0.5}},
        "controller": {"mode": "yaw_rate", "ki": 0}}


def main():
    a = parser(__doc__).parse_args()
    gains = [0, 4000, 16000] if a.quick else [0, 1000, 2000, 4000, 8000, 16000, 32000]
    c = tvsim.Client(a.url, key=a.key)
    base = dict(BASE, duration=2) if a.quick else BASE
    batch = c.sweep(base, grid={"/controller/kp": gains}, name="tvd gain study")
    rows = batch.results()
    failed = [r for r in rows if r["status"] != "done"]
    for r in failed:
        print("run %d (kp %s) failed: %s" % (r["index"], r["/controller/kp"], r["error"]))
    print("yaw-rate P gain study, superposition TVD, step steer at 60 km/h (batch %s)"
          % batch.id)
    table([r for r in rows if r["status"] == "done"],
          [("/controller/kp", "kp [N*m/(rad/s)]"), ("yaw_rate_steady", "yaw rate [rad/s]"),
           ("yaw_rate_overshoot", "overshoot [%]"),
           ("yaw_rate_response_time", "response [s]"), ("max_sideslip", "max beta [rad]"),
           ("battery_energy", "battery [J]")],
          ["%g", "%.4f", "%.2f", "%.3f", "%.5f", "%.0f"])
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
