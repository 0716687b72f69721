#!/usr/bin/env python3
"""A yaw-rate controller written in Python, driving a live session.

The Toyota New EV with a rear superposition TVD takes a step steer; the core's
own controller is off, and this script closes the loop over the WebSocket as a
50 Hz ECU: it advances the paused session 20 ms at a time (step), reads the
yaw rate and the single-track reference yaw_rate_ref (rad/s), and sends the
control motor torque of a PI controller (control message, input
control_motor, N*m), held until the next period. Positive control motor
torque sends torque to the left wheel (T_L - T_R = G*T_cm, docs/scenario.md),
which turns the car right, hence the minus sign.

For comparison the same manoeuvre is run first without the controller (REST
POST /runs). The script prints the RMS yaw-rate tracking error of both.

    python3 live_controller.py --url http://127.0.0.1:8080
"""
import asyncio
import math

from _common import parser

import tvsim

KP = 400.0     # N*m of control motor torque per rad/s of yaw-rate error
KI = 4000.0    # N*m per rad of integrated error
T_MAX = 40.0   # N*m, the control motor's torque limit (Hirano et al. 2015)
PERIOD = 0.02  # s, the controller's sample period (a 50 Hz ECU)


def scenario(duration):
    return {"mode": "vehicle", "vehicle": {"preset": "toyota_new_ev"}, "duration": duration,
            "output": {"rate": 100},
            "driveline": {"mechanism": "superposition", "axle": "rear"},
            "driver": {"manoeuvre": {"type": "step_steer", "speed": 16.667,
                                     "lateral_acceleration": 5, "start": 0.5}}}


def rms(errors):
    return math.sqrt(sum(e * e for e in errors) / len(errors)) if errors else float("nan")


async def live(url, key, doc, period):
    """The Python PI in the loop, as a sampled ECU: the session starts paused and
    advances one controller period at a time (``step``); after each step the
    controller reads the new samples and sends its command, which holds until the
    next one. Lockstep makes the loop independent of network and machine speed.
    Returns the (t, error) samples and the commands sent."""
    errors, commands = [], []
    integral = 0.0
    async with await tvsim.Session.create(url, doc, key=key, paused=True, numpy=False,
                                          channels=["t", "yaw_rate", "yaw_rate_ref"],
                                          rate=1000) as s:
        frames = s.frames(until_finished=False)
        t = 0.0
        while t < doc["duration"] - 1e-9:
            await s.step(period)
            target = t + period
            async for frame in frames:          # the step's samples, up to target
                for row in frame.samples:
                    errors.append((row[0], row[2] - row[1]))
                if frame.t[-1] >= target - 1e-9:
                    break
            t, yaw, ref = frame.samples[-1]
            e = ref - yaw
            unclipped = -(KP * e + KI * (integral + e * period))
            if abs(unclipped) < T_MAX:          # anti-windup: hold the integral at the limit
                integral += e * period
            torque = max(-T_MAX, min(T_MAX, -(KP * e + KI * integral))) + 0.0  # no -0.0
            ack = await s.control(control_motor=torque)
            commands.append((ack["t"], torque))
    return errors, commands


def main():
    a = parser(__doc__).parse_args()
    duration, period = (1.5, 0.05) if a.quick else (4.0, PERIOD)
    doc = scenario(duration)
    c = tvsim.Client(a.url, key=a.key)
    base = c.run(doc, channels=["t", "yaw_rate", "yaw_rate_ref"], numpy=False)
    open_loop = [(t, r - y) for t, y, r in zip(base.traces["t"], base.traces["yaw_rate"],
                                               base.traces["yaw_rate_ref"])]
    errors, commands = asyncio.run(live(a.url, a.key, doc, period))
    after = doc["driver"]["manoeuvre"]["start"] + 0.5  # the settled response
    print("step steer at 60 km/h, %g s, %g Hz controller; yaw-rate tracking error once "
          "settled (t > %g s):" % (duration, 1 / period, after))
    print("  without control:        RMS %.5f rad/s" % rms([e for t, e in open_loop if t > after]))
    print("  Python PI over the WS:  RMS %.5f rad/s  (%d control messages, last %.2f N*m at"
          " t = %.2f s)" % (rms([e for t, e in errors if t > after]), len(commands),
                            commands[-1][1] if commands else 0, commands[-1][0] if commands
                            else 0))
    print("%8s %12s" % ("t [s]", "T_cm [N*m]"))
    for t, torque in commands[:: max(1, len(commands) // 8)]:
        print("%8.2f %12.3f" % (t, torque))
    return 0 if commands and errors else 1


if __name__ == "__main__":
    raise SystemExit(main())
