#!/usr/bin/env python3
"""`tvsim run` outputs: CSV with --units-row and --channels, and MAT-files read
back with independent readers (scipy.io.loadmat for MAT 5, h5py for 7.3) and
compared with the CSV values exactly.

usage: test_outputs.py TVSIM SOURCE_DIR WITH_MATIO(ON|OFF)
Exits 77 (skipped) after the CSV checks when the build has no libmatio."""
import csv
import json
import os
import subprocess
import sys
import tempfile

tvsim, src, with_mat = sys.argv[1], sys.argv[2], sys.argv[3].upper() in ("ON", "1", "TRUE")
failures = []
passed = 0


def check(cond, what):
    global passed
    if cond:
        passed += 1
    else:
        failures.append(what)
        print("FAIL:", what, file=sys.stderr)


def run(*args):
    return subprocess.run([tvsim, *args], capture_output=True, text=True, timeout=300)


def read_csv(path, units_row=False):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    names = rows[0]
    units = rows[1] if units_row else None
    data = rows[2:] if units_row else rows[1:]
    cols = {n: [float(r[i]) for r in data] for i, n in enumerate(names)}
    return names, units, cols


tmp = tempfile.mkdtemp()
scenarios = ["toyota_step_steer", "chen_ntu_tb20", "split_mu_acceleration"]

# --- CSV: the units row, channel selection, round-trip numbers --------------
sc = os.path.join(src, "scenarios", "toyota_step_steer.json")
out = os.path.join(tmp, "sel.csv")
r = run("run", sc, "--rate", "50", "--channels", "t,yaw_rate,omega_fl,torque_rl", "--units-row",
        "--out", out)
check(r.returncode == 0, f"--channels --units-row exits 0: {r.stderr}")
names, units, cols = read_csv(out, units_row=True)
check(names == ["t", "yaw_rate", "omega_fl", "torque_rl"], f"selected header {names}")
check(units == ["s", "rad/s", "rad/s", "N*m"], f"units row {units}")
check(len(cols["t"]) == 501 and cols["t"][-1] == 10.0, "50 Hz over 10 s gives 501 rows")
full = os.path.join(tmp, "full.csv")
r = run("run", sc, "--rate", "50", "--out", full)
fnames, _, fcols = read_csv(full)
check(all(cols[n] == fcols[n] for n in names), "a selection holds the same values as the full CSV")
check(fnames[0] == "t" and "units" not in fnames, "no units row without --units-row")
r = run("run", sc, "--channels", "t,no_such_channel")
check(r.returncode == 2 and 'no channel "no_such_channel"' in r.stderr,
      f"unknown channel exits 2 naming it: {r.returncode} {r.stderr}")
r = run("run", sc, "--channels", "t,yaw_rat")
check(r.returncode == 2 and 'no channel "yaw_rat"' in r.stderr
      and 'did you mean "yaw_rate"' in r.stderr, f"a near miss gets a suggestion: {r.stderr}")
r = run("run", sc, "--channels", "t,zzzzzzzz")
check(r.returncode == 2 and "did you mean" not in r.stderr, f"no suggestion far off: {r.stderr}")
# JSON rows carry the same round-trip numbers as the CSV, bit for bit.
r = run("run", sc, "--rate", "50", "--format", "json")
check(r.returncode == 0, f"--format json exits 0: {r.stderr[:200]}")
if r.returncode == 0:
    doc = json.loads(r.stdout)
    jcols = {n: [row[i] for row in doc["data"]] for i, n in enumerate(doc["channels"])}
    check(doc["channels"] == fnames and all(jcols[n] == fcols[n] for n in fnames),
          "JSON rows hold the CSV's values exactly")
r = run("run", sc, "--format", "json", "--units-row")
check(r.returncode == 2 and "--units-row" in r.stderr, "--units-row only with CSV")
# Round-trip precision: a value printed with %.10g would not survive.
with open(full) as f:
    f.readline()
    sample = f.readline().split(",") + f.readline().split(",")
check(any(len(v.strip().lstrip("-").replace(".", "").replace("e", "")) > 11 for v in sample),
      "CSV numbers carry round-trip precision")

r = run("run", sc, "--format", "mat")
check(r.returncode == 2 and "--out" in r.stderr, "--format mat without --out exits 2")

if not with_mat:
    r = run("run", sc, "--format", "mat", "--out", os.path.join(tmp, "x.mat"))
    check(r.returncode == 2 and "no MAT-file support" in r.stderr,
          f"a build without libmatio says so: {r.stderr}")
    print(f"{passed} passed, {len(failures)} failed; MAT-file checks skipped: "
          "this build has no libmatio (MAT output)")
    sys.exit(1 if failures else 77)

import numpy as np  # noqa: E402
import scipy.io  # noqa: E402


def mat_name(n):
    s = "".join(c if (c.isascii() and (c.isalnum() or c == "_")) else "_" for c in n)
    return s if s[:1].isalpha() else "x" + s


for name in scenarios:
    sc = os.path.join(src, "scenarios", name + ".json")
    csv_path = os.path.join(tmp, name + ".csv")
    mat_path = os.path.join(tmp, name + ".mat")
    r1 = run("run", sc, "--rate", "100", "--units-row", "--out", csv_path)
    r2 = run("run", sc, "--rate", "100", "--format", "mat", "--out", mat_path)
    check(r1.returncode == 0 and r2.returncode == 0, f"{name}: csv and mat runs: {r2.stderr}")
    names, units, cols = read_csv(csv_path, units_row=True)
    m = scipy.io.loadmat(mat_path)
    for n, u in zip(names, units):
        v = m.get(mat_name(n))
        check(v is not None and v.dtype == np.float64 and v.shape == (len(cols[n]), 1),
              f"{name}: {n} is a column vector of doubles")
        if v is None:
            continue
        check(v[:, 0].tolist() == cols[n], f"{name}: {n} equals the CSV exactly")
        check(str(m["units"][mat_name(n)][0, 0][0]) == u, f"{name}: unit of {n}")
    with open(sc, encoding="utf-8") as f:
        check(str(m["scenario"][0]) == f.read(), f"{name}: scenario is the JSON text")

# Channel names MATLAB does not allow become '_' (a selection keeps its order).
sc = os.path.join(src, "scenarios", "toyota_step_steer.json")
mat_path = os.path.join(tmp, "sel.mat")
r = run("run", sc, "--rate", "10", "--channels", "t,vx", "--format", "mat", "--out", mat_path)
m = scipy.io.loadmat(mat_path)
check(sorted(k for k in m if not k.startswith("__")) == ["scenario", "t", "units", "vx"],
      "a MAT-file holds the selected channels, units and scenario only")

# MAT 7.3 (HDF5): read back with h5py.
mat73 = os.path.join(tmp, "run73.mat")
r = run("run", sc, "--rate", "100", "--format", "mat", "--mat-version", "7.3", "--out", mat73)
if r.returncode == 2 and "cannot write MAT 7.3" in r.stderr:
    print("MAT 7.3 checks skipped: this libmatio has no HDF5")
else:
    import h5py  # noqa: E402

    check(r.returncode == 0, f"MAT 7.3 run: {r.stderr}")
    names, units, cols = read_csv(os.path.join(tmp, "toyota_step_steer.csv"), units_row=True)
    with h5py.File(mat73, "r") as f:
        for n in ("t", "yaw_rate", "omega_fl", "omega_rr", "torque_fl"):
            d = f[mat_name(n)]
            check(d.attrs["MATLAB_class"] == b"double" and d.shape == (1, len(cols[n])),
                  f"7.3: {n} is a column vector of doubles")
            check(d[0, :].tolist() == cols[n], f"7.3: {n} equals the CSV exactly")
        u = f["units"]["yaw_rate"][()].ravel()
        check(bytes(u.astype("uint8")).decode() == "rad/s", "7.3: units.yaw_rate")
r = run("run", sc, "--format", "mat", "--mat-version", "6", "--out", mat73)
check(r.returncode == 2 and "--mat-version" in r.stderr, "bad --mat-version exits 2")
r = run("run", sc, "--format", "mat", "--out", os.path.join(tmp, "no", "such", "dir.mat"))
check(r.returncode != 0 and "cannot create" in r.stderr, f"unwritable path: {r.stderr}")

print(f"{passed} passed, {len(failures)} failed")
sys.exit(1 if failures else 0)
