#!/usr/bin/env python3
"""Golden results of the bundled scenarios (scenarios/golden/<name>.json).

    golden.py TVSIM ROOT            check every scenario against its golden file
    golden.py TVSIM ROOT --update   regenerate the golden files, printing the
                                    differences from the stored ones for review
    golden.py TVSIM ROOT --only NAME[,NAME]   restrict to some scenarios
    golden.py TVSIM ROOT --selftest the check itself: a value moved by 1.5 times
                                    its tolerance fails, by 0.5 times passes

A golden file holds the scenario's KPIs (`tvsim run --kpi`) and a few channels
(yaw rate, wheel speeds, torques, ...) linearly interpolated from the output at
fixed times, each with a relative and an absolute tolerance. The check passes
when |got - expected| <= abs + rel*|expected| for every value. The tolerances are
multiples of the scenario's solver tolerances (docs/golden.md):

    rel = REL_FACTOR * rtol,   abs = ABS_FACTOR * atol * scale(unit)

The check also re-runs each scenario with the solver tolerances tightened ten
times and requires that run to pass as well: the stored tolerances must cover
any change within the solver's tolerance, not only a bit-for-bit rerun.
Exit 0 when every check passes, 1 otherwise.
"""
import csv
import io
import json
import math
import os
import subprocess
import sys
import tempfile

# docs/golden.md: why these factors.
REL_FACTOR = 1000.0
ABS_FACTOR = 1000.0
# The absolute tolerance's scale per unit: atol is on speeds (rad/s, m/s);
# torques and forces follow from speeds through the stiffnesses and are about
# 100 times larger in magnitude (docs/scenario.md, Solver; docs/golden.md).
UNIT_SCALE = {"rad/s": 1.0, "m/s": 1.0, "rad": 1.0, "m/s^2": 10.0, "m/s²": 10.0,
              "N*m": 100.0, "N·m": 100.0, "Nm": 100.0, "N": 1000.0, "J": 1000.0,
              "W": 1000.0, "s": 1.0, "1": 1.0, "m": 100.0, "rad/s^2": 10.0}
DEFAULT_RTOL, DEFAULT_ATOL = 1e-5, 1e-6
CHANNELS = ["vx", "yaw_rate", "beta", "yaw_moment",
            "omega_left", "omega_right", "torque_left", "torque_right",
            "omega_fl", "omega_fr", "omega_rl", "omega_rr",
            "torque_fl", "torque_fr", "torque_rl", "torque_rr"]
FRACTIONS = [0.2, 0.4, 0.6, 0.8, 1.0]
# KPIs that count things or depend on the output grid, not the solution.
SKIP_KPI = {"samples"}
# Times a flag or a limit holds: they jump with the instant a marginal condition
# (demand = limit) flips, which the solver's tolerance moves far more than the
# state (docs/golden.md); their tolerance is a share of the run's duration.
TIME_AT_LIMIT_KPI = {"saturation_time", "actuator_limit_time"}
TIME_AT_LIMIT_SHARE = 0.05


def run(tvsim, path, *args):
    p = subprocess.run([tvsim, "run", path, *args], capture_output=True, text=True, timeout=600)
    if p.returncode != 0:
        raise RuntimeError(f"tvsim run {path} {' '.join(args)}: exit {p.returncode}: {p.stderr.strip()}")
    return p.stdout


def simulate(tvsim, path):
    """KPIs, the chosen channels' units and the sampled values of one run."""
    kpi = json.loads(run(tvsim, path, "--kpi"))
    text = run(tvsim, path, "--units-row")
    rows = list(csv.reader(io.StringIO(text)))
    names, units, data = rows[0], rows[1], [[float(x) for x in r] for r in rows[2:] if r]
    col = {n: i for i, n in enumerate(names)}
    t = [r[col["t"]] for r in data]
    t_end = t[-1]
    times = [round(f * t_end, 9) for f in FRACTIONS]
    samples = {}
    for name in CHANNELS:
        if name not in col:
            continue
        c = col[name]
        samples[name] = {"unit": units[c], "values": [interp(t, [r[c] for r in data], x) for x in times]}
    return kpi, times, samples


def interp(t, y, x):
    if x <= t[0]:
        return y[0]
    lo, hi = 0, len(t) - 1
    if x >= t[hi]:
        return y[hi]
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if t[mid] <= x:
            lo = mid
        else:
            hi = mid
    if t[hi] == t[lo]:
        return y[hi]
    w = (x - t[lo]) / (t[hi] - t[lo])
    return y[lo] + w * (y[hi] - y[lo])


def solver_tolerances(doc):
    s = doc.get("solver", {})
    return s.get("rtol", DEFAULT_RTOL), s.get("atol", DEFAULT_ATOL)


def tolerance(rtol, atol, unit):
    return {"rel": REL_FACTOR * rtol, "abs": ABS_FACTOR * atol * UNIT_SCALE.get(unit, 1.0)}


def make_golden(name, doc, kpi, times, samples):
    rtol, atol = solver_tolerances(doc)
    g = {"scenario": f"{name}.json",
         "solver": {"rtol": rtol, "atol": atol},
         "tolerance_rule": f"|got - expected| <= abs + rel*|expected|; rel = {REL_FACTOR:g}*rtol, "
                           f"abs = {ABS_FACTOR:g}*atol*scale(unit) (docs/golden.md)",
         "kpi": {}, "times": times, "samples": {}}
    for k, v in kpi.items():
        if k in SKIP_KPI:
            continue
        if isinstance(v, dict) and isinstance(v.get("value"), (int, float)) and not isinstance(v.get("value"), bool):
            g["kpi"][k] = {"value": v["value"], "unit": v.get("unit", "1"), **tolerance(rtol, atol, v.get("unit", "1"))}
            if k in TIME_AT_LIMIT_KPI:
                g["kpi"][k].update(rel=0.0, abs=TIME_AT_LIMIT_SHARE * kpi["duration"]["value"])
        else:
            g["kpi"][k] = {"value": v.get("value") if isinstance(v, dict) else v, "exact": True}
    for ch, s in samples.items():
        g["samples"][ch] = {"unit": s["unit"], **tolerance(rtol, atol, s["unit"]), "values": s["values"]}
    return g


def compare(golden, kpi, times, samples):
    """The differences beyond tolerance, as lines."""
    bad = []

    def close(exp, got, tol):
        if exp is None or got is None:
            return exp is got
        bound = tol["abs"] + tol["rel"] * abs(exp)
        compare.worst = max(compare.worst, abs(got - exp) / bound)
        return abs(got - exp) <= bound

    for k, e in golden["kpi"].items():
        got = kpi.get(k)
        gv = got.get("value") if isinstance(got, dict) else got
        if got is None:
            bad.append(f"kpi {k}: missing")
        elif e.get("exact"):
            if gv != e["value"]:
                bad.append(f"kpi {k}: expected {e['value']!r}, got {gv!r}")
        elif not isinstance(gv, (int, float)) or not close(e["value"], gv, e):
            bad.append(f"kpi {k}: expected {e['value']:.9g}, got {gv!r} "
                       f"(tolerance {e['abs']:.3g} + {e['rel']:.3g}*|x|)")
    for k in kpi:
        if k not in golden["kpi"] and k not in SKIP_KPI:
            bad.append(f"kpi {k}: new, not in the golden file")
    if [round(x, 9) for x in times] != [round(x, 9) for x in golden["times"]]:
        bad.append(f"times: expected {golden['times']}, got {times}")
    for ch, e in golden["samples"].items():
        if ch not in samples:
            bad.append(f"channel {ch}: missing")
            continue
        for t, ev, gv in zip(golden["times"], e["values"], samples[ch]["values"]):
            if not close(ev, gv, e):
                bad.append(f"{ch}({t:g} s): expected {ev:.9g}, got {gv:.9g} "
                           f"(tolerance {e['abs']:.3g} + {e['rel']:.3g}*|x|)")
    return bad


def tightened_copy(doc, tmpdir, name):
    d = json.loads(json.dumps(doc))
    rtol, atol = solver_tolerances(doc)
    d.setdefault("solver", {})
    d["solver"]["rtol"] = max(rtol / 10, 1e-13)
    d["solver"]["atol"] = max(atol / 10, 1e-14)
    p = os.path.join(tmpdir, f"{name}.tight.json")
    with open(p, "w") as f:
        json.dump(d, f)
    return p


compare.worst = 0.0


def selftest(tvsim, root):
    name = "chen_ntu_tb20"
    with open(os.path.join(root, "scenarios", "golden", name + ".json")) as f:
        golden = json.load(f)
    kpi, times, samples = simulate(tvsim, os.path.join(root, "scenarios", name + ".json"))
    problems = []
    if compare(golden, kpi, times, samples):
        problems.append("the stored golden file does not match")
    for what, factor, should_fail in (("sample", 1.5, True), ("sample", 0.5, False),
                                      ("kpi", 1.5, True), ("kpi", 0.5, False)):
        g = json.loads(json.dumps(golden))
        if what == "sample":
            e = g["samples"]["omega_left"]
            v = e["values"][2]
            e["values"][2] = v + factor * (e["abs"] + e["rel"] * abs(v)) * 1.0000001
        else:
            e = g["kpi"]["drive_energy"]
            e["value"] += factor * (e["abs"] + e["rel"] * abs(e["value"]))
        failed = bool(compare(g, kpi, times, samples))
        if failed != should_fail:
            problems.append(f"{what} moved by {factor} tolerances: "
                            f"{'flagged' if failed else 'not flagged'}")
    g = json.loads(json.dumps(golden))
    g["kpi"]["duration"] = {"value": 0.25, "exact": True}
    if not compare(g, kpi, times, samples):
        problems.append("an exact KPI that differs is not flagged")
    for p in problems:
        print(f"FAIL selftest: {p}")
    print("selftest " + ("failed" if problems else "ok"))
    return 1 if problems else 0


def main(argv):
    if len(argv) < 3:
        print(__doc__, file=sys.stderr)
        return 2
    tvsim, root = argv[1], argv[2]
    update = "--update" in argv
    only = None
    if "--only" in argv:
        only = set(argv[argv.index("--only") + 1].split(","))
    if "--selftest" in argv:
        return selftest(tvsim, root)
    sdir = os.path.join(root, "scenarios")
    gdir = os.path.join(sdir, "golden")
    os.makedirs(gdir, exist_ok=True)
    names = sorted(f[:-5] for f in os.listdir(sdir) if f.endswith(".json"))
    if only:
        names = [n for n in names if n in only]
    failures = 0
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            path = os.path.join(sdir, name + ".json")
            gpath = os.path.join(gdir, name + ".json")
            with open(path) as f:
                doc = json.load(f)
            try:
                kpi, times, samples = simulate(tvsim, path)
            except Exception as e:  # a failed run is a failed check
                print(f"FAIL {name}: {e}")
                failures += 1
                continue
            old = None
            if os.path.exists(gpath):
                with open(gpath) as f:
                    old = json.load(f)
            if update:
                new = make_golden(name, doc, kpi, times, samples)
                diffs = compare(old, kpi, times, samples) if old else ["new golden file"]
                with open(gpath, "w") as f:
                    json.dump(new, f, indent=1)
                    f.write("\n")
                print(f"{'CHANGED' if diffs else 'same   '} {name}")
                for d in diffs:
                    print(f"    {d}")
                continue
            if old is None:
                print(f"FAIL {name}: no golden file {os.path.relpath(gpath, root)} "
                      f"(run tests/golden/golden.py TVSIM . --update)")
                failures += 1
                continue
            compare.worst = 0.0
            diffs = compare(old, kpi, times, samples)
            w0, compare.worst = compare.worst, 0.0
            try:
                tk, tt, ts = simulate(tvsim, tightened_copy(doc, tmp, name))
                diffs += [f"(solver tolerances / 10) {d}" for d in compare(old, tk, tt, ts)]
            except Exception as e:
                diffs.append(f"(solver tolerances / 10) {e}")
            print(f"{'FAIL' if diffs else 'ok  '} {name} (largest difference: {w0:.2g} of its "
                  f"tolerance; with the solver tolerances / 10: {compare.worst:.2g})")
            for d in diffs:
                print(f"    {d}")
            failures += bool(diffs)
    # Every golden file belongs to a scenario.
    if not only:
        for f in sorted(os.listdir(gdir)):
            if f.endswith(".json") and f[:-5] not in names:
                print(f"FAIL {f}: golden file without a scenario")
                failures += 1
    print(f"{len(names) - failures if not update else len(names)} of {len(names)} scenarios "
          f"{'written' if update else 'match their golden results'}")
    return 1 if failures and not update else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
