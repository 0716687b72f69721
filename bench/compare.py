#!/usr/bin/env python3
"""Compare two bench/run results files: bench/compare.py OLD.json NEW.json

Prints, for each driveline and output rate, the real-time factor and the cost
per sample of both and their ratio, and the CVODE counts that changed. The
real-time factor is the CPU-time one when both files have it (a loaded machine's
wall time says little), else the wall-time one."""
import json
import sys


def load(path):
    with open(path) as f:
        doc = json.load(f)
    return doc, {(c["driveline"], c["rate_hz"]): c for c in doc["cases"]}


def main():
    if len(sys.argv) != 3:
        print(__doc__.strip().splitlines()[0], file=sys.stderr)
        return 2
    (old_doc, old), (new_doc, new) = load(sys.argv[1]), load(sys.argv[2])
    print(f"{old_doc['label']} -> {new_doc['label']}")
    print(f"{'driveline':10} {'Hz':>6} {'RT old':>9} {'RT new':>9} {'x':>6} "
          f"{'us/sample old':>14} {'new':>9}  CVODE changes")
    common = sorted(set(old) & set(new))
    rt = "rt_factor_cpu" if all("rt_factor_cpu" in d[k] for d in (old, new) for k in common) \
        else "rt_factor"
    print(f"real-time factor: {'CPU time' if rt == 'rt_factor_cpu' else 'wall time'}")
    for key in common:
        a, b = dict(old[key]), dict(new[key])
        a["rt_factor"], b["rt_factor"] = a[rt], b[rt]
        ratio = b["rt_factor"] / a["rt_factor"] if a["rt_factor"] else float("nan")
        changes = ", ".join(f"{k} {a['cvode'][k]}->{b['cvode'][k]}" for k in a["cvode"]
                            if a["cvode"][k] != b["cvode"].get(k))
        print(f"{key[0]:10} {key[1]:6.0f} {a['rt_factor']:9.0f} {b['rt_factor']:9.0f} "
              f"{ratio:6.2f} {a['us_per_sample']:14.3f} {b['us_per_sample']:9.3f}  {changes}")
    for key in sorted(set(old) ^ set(new)):
        print(f"{key[0]} {key[1]:.0f} Hz: only in {'old' if key in old else 'new'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
