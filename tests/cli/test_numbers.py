#!/usr/bin/env python3
"""Every number the CLI writes for a machine reads back as the double computed
(docs/outputs.md "Numbers"): `tvsim tire` (CSV and JSON) and `tvsim run --kpi`, each
checked against values known exactly here.

- tyre curves: the kappa and alpha columns are A + k * STEP, computed in Python
  with the same doubles (0.1 + 2 * 0.1 is 0.30000000000000004, which 15 or
  fewer digits write as 0.3); every value is written in the fewest digits that
  read back (as Python's repr), and the forces need more than %.10g gives;
- KPIs: the extremes and end values of channels (max_yaw_rate, max_sideslip,
  max_lateral_acceleration, initial_speed, final_speed, duration) equal, as
  doubles, the same figures taken from the run's CSV, itself round-trip.

    test_numbers.py TVSIM ROOT
"""
import csv
import io
import json
import os
import subprocess
import sys

problems = []


def check(cond, what):
    if not cond:
        problems.append(what)


def run(tvsim, *args):
    p = subprocess.run([tvsim, *args], capture_output=True, text=True, timeout=600)
    if p.returncode != 0:
        raise SystemExit(f"tvsim {' '.join(args)}: exit {p.returncode}: {p.stderr[:300]}")
    return p.stdout


def digits(text):
    """Significant digits of a decimal number's text."""
    mant = text.lower().lstrip("-").split("e")[0].replace(".", "").lstrip("0").rstrip("0")
    return len(mant) or 1


def shortest(text, what):
    """The text reads back, and no shorter decimal reads back as the same double."""
    check(digits(text) == digits(repr(float(text))), f"{what}: {text!r} is not the shortest "
          f"round-trip form ({repr(float(text))!r})")


def grid(a, step, b):
    # as server/cmd_tire.c's range_value: A + k * STEP, 0 within 1e-9 * STEP
    n = int((b - a) / step + 1e-9) + 1
    vals = [a + k * step for k in range(n)]
    return [0.0 if abs(v) < 1e-9 * step else v for v in vals]


def tyre(tvsim, root):
    tir = os.path.join(root, "scenarios", "tyres", "passenger_205_55r16.tir")
    args = ["tire", tir, "--fz", "4000.1", "--kappa", "-0.1:0.1:0.7", "--alpha", "0.1:0.1:0.3"]
    kappa, alpha = grid(-0.1, 0.1, 0.7), grid(0.1, 0.1, 0.3)
    check(0.30000000000000004 in kappa + alpha, "the grid has a value that %.15g cannot write")
    want = [(4000.1, k, a) for k in kappa for a in alpha]
    text = run(tvsim, *args)
    lines = text.splitlines()
    check(lines[0] == "fz,kappa,alpha,fx,fy", f"tyre CSV header {lines[0]!r}")
    cells = [line.split(",") for line in lines[1:]]
    check(len(cells) == len(want), f"tyre CSV: {len(cells)} rows, want {len(want)}")
    for row, w in zip(cells, want):
        got = tuple(float(c) for c in row[:3])
        check(got == w, f"tyre CSV: fz, kappa, alpha {row[:3]} read back as {got}, want {w}")
        for c in row:
            shortest(c, "tyre CSV")
    long_forces = sum(digits(c) > 10 for row in cells for c in row[3:])
    check(long_forces > len(cells), f"only {long_forces} forces have more than 10 digits: "
          "they are rounded, not the doubles computed")
    doc = json.loads(run(tvsim, *args, "--format", "json"))
    data = doc["data"]
    check([tuple(r[:3]) for r in data] == want, "tyre JSON: fz, kappa, alpha are not A + k * STEP")
    check([r for r in data] == [[float(c) for c in row] for row in cells],
          "tyre JSON and CSV give different doubles")
    # the file's own numbers: FNOMIN as written in the .tir, read by strtod
    fnomin = None
    with open(tir) as f:
        for line in f:
            if line.split("$")[0].split("=")[0].strip().upper() == "FNOMIN":
                fnomin = float(line.split("$")[0].split("=")[1])
    check(doc["tyre"]["fnomin"] == fnomin, f"tyre JSON fnomin {doc['tyre']['fnomin']!r}, .tir {fnomin!r}")


def kpis(tvsim, root):
    for name in ("iso7401_step_steer", "hirano_r60_40kmh_yaw", "toyota_steady_circle"):
        path = os.path.join(root, "scenarios", name + ".json")
        kpi = json.loads(run(tvsim, "run", path, "--kpi"))
        rows = list(csv.DictReader(io.StringIO(run(tvsim, "run", path,
                                                   "--channels", "t,yaw_rate,beta,ay,vx"))))
        col = {c: [float(r[c]) for r in rows] for c in ("t", "yaw_rate", "beta", "ay", "vx")}
        want = {
            "duration": col["t"][-1] - col["t"][0],
            "max_yaw_rate": max(abs(v) for v in col["yaw_rate"]),
            "max_sideslip": max(abs(v) for v in col["beta"]),
            "max_lateral_acceleration": max(abs(v) for v in col["ay"]),
            "initial_speed": col["vx"][0],
            "final_speed": col["vx"][-1],
        }
        for k, w in want.items():
            got = kpi[k]["value"] if isinstance(kpi.get(k), dict) else kpi.get(k)
            check(got == w, f"{name} {k}: KPI {got!r}, from the CSV {w!r}")
        texts = []
        json.loads(run(tvsim, "run", path, "--kpi"), parse_float=lambda t: texts.append(t) or 0.0)
        check(len(texts) > 10, f"{name}: only {len(texts)} fractional KPIs")
        for t in texts:
            shortest(t, f"{name} KPI JSON")


def main():
    tvsim, root = sys.argv[1], sys.argv[2]
    tyre(tvsim, root)
    kpis(tvsim, root)
    if problems:
        print("\n".join("FAIL: " + p for p in problems[:40]))
        print(f"{len(problems)} problems")
        return 1
    print("ok: tyre curves and KPIs read back as the doubles computed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
