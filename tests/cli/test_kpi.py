#!/usr/bin/env python3
"""Tracking and control-effort KPIs (docs/kpi.md) end to end: on a bundled
scenario with a yaw controller, each figure recomputed here from the run's own
CSV (same samples, round-trip numbers) with the closed-form integrals of a
signal linear between samples; KPIs that cannot be computed are null with a
reason, never 0 or false (no controller; FMVSS 126 cut short).

    test_kpi.py TVSIM ROOT
"""
import csv
import io
import json
import math
import os
import subprocess
import sys
import tempfile

problems = []


def check(cond, what):
    if not cond:
        problems.append(what)


def run(tvsim, *args):
    p = subprocess.run([tvsim, *args], capture_output=True, text=True, timeout=600)
    if p.returncode != 0:
        raise SystemExit(f"tvsim {' '.join(args)}: exit {p.returncode}: {p.stderr[:300]}")
    return p.stdout


def series(rows, name):
    return [float(r[name]) for r in rows]


def integrals(t, x):
    """(rms, iae, peak) of x linear between samples."""
    sq = ab = 0.0
    for i in range(1, len(t)):
        h, a, b = t[i] - t[i - 1], x[i - 1], x[i]
        if h <= 0:
            continue
        sq += h * (a * a + a * b + b * b) / 3
        ab += h * (abs(a) + abs(b)) / 2 if a * b >= 0 else h * (a * a + b * b) / (2 * (abs(a) + abs(b)))
    return math.sqrt(sq / (t[-1] - t[0])), ab, max(abs(v) for v in x)


def flag_time(t, f):
    """Time a 0/1 flag is set, switching midway between samples that differ."""
    total = 0.0
    for i in range(1, len(t)):
        total += (t[i] - t[i - 1]) * (f[i - 1] + f[i]) / 2
    return total


def close(got, want, what, rel=1e-9, abs_=1e-12):
    ok = isinstance(got, (int, float)) and abs(got - want) <= abs_ + rel * abs(want)
    check(ok, f"{what}: KPI {got!r}, recomputed {want!r}")


def null_with_reason(kpi, name, needle):
    v = kpi.get(name)
    check(isinstance(v, dict) and v.get("value") is None and needle in (v.get("not_evaluated") or ""),
          f"{name}: wanted null with a reason containing {needle!r}, got {v!r}")


def main():
    tvsim, root = sys.argv[1], sys.argv[2]
    path = os.path.join(root, "scenarios", "hirano_r60_40kmh_yaw.json")
    kpi = json.loads(run(tvsim, "run", path, "--kpi"))
    rows = list(csv.DictReader(io.StringIO(run(tvsim, "run", path))))
    t = series(rows, "t")
    err = [a - b for a, b in zip(series(rows, "yaw_rate_ref"), series(rows, "yaw_rate"))]
    rms, iae, peak = integrals(t, err)
    close(kpi["yaw_rate_error_rms"]["value"], rms, "yaw_rate_error_rms")
    close(kpi["yaw_rate_error_iae"]["value"], iae, "yaw_rate_error_iae")
    close(kpi["yaw_rate_error_peak"]["value"], peak, "yaw_rate_error_peak")
    check(kpi["yaw_rate_error_iae"]["unit"] == "rad", "IAE of a yaw rate is in rad")
    rms, iae, _ = integrals(t, series(rows, "beta"))
    close(kpi["sideslip_rms"]["value"], rms, "sideslip_rms")
    close(kpi["sideslip_iae"]["value"], iae, "sideslip_iae")
    rms, _, peak = integrals(t, series(rows, "yaw_moment"))
    close(kpi["yaw_moment_rms"]["value"], rms, "yaw_moment_rms")
    close(kpi["yaw_moment_peak"]["value"], peak, "yaw_moment_peak")
    close(kpi["saturation_time"]["value"], flag_time(t, series(rows, "tvd_saturated")), "saturation_time")
    check(kpi["saturation_time"]["value"] > 0, "the Hirano controller saturates at the start")
    # The superposition TVD's control motor: its torque, and its power T * omega (ratio 1).
    tq = series(rows, "motor_control")
    rms, _, peak = integrals(t, tq)
    close(kpi["actuator_torque_rms"]["value"], rms, "actuator_torque_rms")
    close(kpi["actuator_torque_peak"]["value"], peak, "actuator_torque_peak")
    p = [a * b for a, b in zip(tq, series(rows, "link.control_motor.omega"))]
    energy = sum((t[i] - t[i - 1]) * (p[i - 1] + p[i]) / 2 for i in range(1, len(t)))
    close(kpi["control_motor_energy"]["value"], energy, "control_motor_energy", rel=1e-8, abs_=1e-9)
    close(kpi["tv_energy"]["value"], energy, "tv_energy", rel=1e-8, abs_=1e-9)
    null_with_reason(kpi, "tv_slip_energy", "no torque-vectoring clutch or brake")

    # No controller: no reference, so no tracking error; no actuator, no effort.
    swd = os.path.join(root, "scenarios", "fmvss126_sine_with_dwell.json")
    full = json.loads(run(tvsim, "run", swd, "--kpi"))
    for name in ("yaw_rate_error_rms", "yaw_rate_error_iae", "yaw_rate_error_peak", "saturation_time"):
        null_with_reason(full, name, "no yaw controller")
    for name in ("actuator_torque_rms", "actuator_torque_peak", "tv_energy"):
        null_with_reason(full, name, "no torque-vectoring actuator")
    check(isinstance(full["sideslip_rms"]["value"], float), "sideslip figures need no controller")
    check(full["swd_pass"] in (True, False), "a full FMVSS 126 run gives a verdict")
    # FMVSS 126 cut at 3 s (before COS + 1 s): ratios and verdicts not evaluated,
    # the lateral displacement (BOS + 1.07 s) still is.
    with open(swd) as f:
        doc = json.load(f)
    doc["duration"] = 3.0
    with tempfile.TemporaryDirectory(prefix="tvsim-kpi-") as tmp:
        short_path = os.path.join(tmp, "swd_3s.json")
        with open(short_path, "w") as f:
            json.dump(doc, f)
        short = json.loads(run(tvsim, "run", short_path, "--kpi"))
    for name in ("swd_yaw_rate_ratio_1s", "swd_stability_pass", "swd_pass"):
        null_with_reason(short, name, "before COS + 1.0 s")
    null_with_reason(short, "swd_yaw_rate_ratio_1_75s", "before COS + 1.75 s")
    check(short["swd_responsiveness_pass"] in (True, False), "responsiveness is judged at 1.07 s")
    check(isinstance(short["swd_lateral_displacement"]["value"], float), "lateral displacement reached")
    for name, v in short.items():
        if isinstance(v, dict) and v.get("value") is None:
            check(v.get("not_evaluated") and v.get("unit"), f"{name}: null without a reason or unit")
    if problems:
        print("\n".join("FAIL: " + p for p in problems))
        return 1
    print("ok: tracking KPIs match their recomputation; not-evaluated KPIs are null with reasons")
    return 0


if __name__ == "__main__":
    sys.exit(main())
