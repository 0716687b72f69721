#!/usr/bin/env python3
"""The shape of bench/run's JSON: runs tvsim_bench for a very short duration and
checks every driveline and output rate is there with its figures and CVODE's
statistics. Asserts no time. usage: check_json.py TVSIM_BENCH OUT_DIR"""
import json
import os
import subprocess
import sys

bench, out_dir = sys.argv[1], sys.argv[2]
os.makedirs(out_dir, exist_ok=True)
path = os.path.join(out_dir, "bench_shape.json")
if os.path.exists(path):
    os.remove(path)
subprocess.run([bench, "--runs", "1", "--duration", "0.2", "--label", "shape\"test",
                "--json", path], check=True, timeout=120)
with open(path) as f:
    doc = json.load(f)

problems = []


def check(cond, what):
    if not cond:
        problems.append(what)


check(doc.get("label") == "shape_test", f"label: got {doc.get('label')!r}")
check(doc.get("duration_s") == 0.2, f"duration_s: got {doc.get('duration_s')!r}")
check(doc.get("runs") == 1, f"runs: got {doc.get('runs')!r}")
cases = doc.get("cases", [])
keys = sorted((c.get("driveline"), c.get("rate_hz")) for c in cases)
want = sorted((d, r) for d in ("in_wheel", "ntu") for r in (100, 1000))
check(keys == want, f"cases: got {keys}, want {want}")
cvode_keys = {"steps", "rhs_evals", "jac_evals", "lin_setups", "nonlin_iters", "error_fails",
              "root_evals", "reinits", "mode_switches", "output_evals", "exact_steps"}
for c in cases:
    name = f"{c.get('driveline')} {c.get('rate_hz')} Hz"
    for k in ("rt_factor", "rt_factor_cpu", "ms_per_run", "us_per_sample"):
        check(isinstance(c.get(k), (int, float)) and c[k] > 0, f"{name}: {k} = {c.get(k)!r}")
    check(isinstance(c.get("channels"), int) and c["channels"] > 10,
          f"{name}: channels = {c.get('channels')!r}")
    # 0.2 s at the rate, t = 0 and the end included (one sample either way is fine).
    n = round(0.2 * c.get("rate_hz", 0))
    check(isinstance(c.get("samples"), int) and n <= c["samples"] <= n + 2,
          f"{name}: samples = {c.get('samples')!r}, want about {n + 1}")
    cv = c.get("cvode", {})
    check(set(cv) == cvode_keys, f"{name}: cvode keys {sorted(cv)}")
    check(all(isinstance(v, int) and v >= 0 for v in cv.values()), f"{name}: cvode {cv}")
    check(cv.get("steps", 0) > 0 and cv.get("rhs_evals", 0) >= cv.get("steps", 0),
          f"{name}: steps {cv.get('steps')}, rhs_evals {cv.get('rhs_evals')}")

# --case and --rate keep one case (to profile it).
one = os.path.join(out_dir, "bench_shape_one.json")
subprocess.run([bench, "--runs", "1", "--duration", "0.2", "--case", "ntu", "--rate", "1000",
                "--json", one], check=True, timeout=120, stdout=subprocess.DEVNULL)
with open(one) as f:
    kept = sorted((c.get("driveline"), c.get("rate_hz")) for c in json.load(f).get("cases", []))
check(kept == [("ntu", 1000)], f"--case ntu --rate 1000: got {kept}")

# --free-rolling starts the cases untrimmed: the start-up transient costs steps.
def steps(*extra):
    path = os.path.join(out_dir, "bench_shape_start.json")
    subprocess.run([bench, "--runs", "1", "--duration", "0.2", "--case", "in_wheel", "--rate",
                    "100", "--json", path, *extra], check=True, timeout=120,
                   stdout=subprocess.DEVNULL)
    with open(path) as f:
        return json.load(f)["cases"][0]["cvode"]["steps"]


trimmed, free_rolling = steps(), steps("--free-rolling")
check(free_rolling > trimmed, f"--free-rolling: {free_rolling} steps, trimmed {trimmed}")

for p in problems:
    print("FAIL:", p)
print(f"{len(cases)} cases, {len(problems)} problem(s)")
sys.exit(1 if problems else 0)
