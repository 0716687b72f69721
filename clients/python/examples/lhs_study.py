#!/usr/bin/env python3
"""A Latin hypercube study: how mass, speed and the TVD's yaw gain shape the
step response.

One batch with sweep.design (docs/rest.md "Designed experiments"): an LHS of
the Toyota New EV with a rear superposition TVD and its yaw-rate controller,
over the vehicle mass (kg, log scale), the test speed (m/s) and the
controller's yaw gain K (the reference is K times the single-track steady
state). Each run is an ISO 7401 step steer; the KPIs are the steady yaw rate
(rad/s) and the sideslip peak (rad). The script prints the first-order
sensitivity of each KPI to each parameter (GET /sensitivity) and plots the
steady yaw rate against each parameter with matplotlib when it is installed
(--out FILE.png), else prints the runs as a table.

    python3 lhs_study.py --url http://127.0.0.1:8080 --out lhs.png
"""
from _common import parser, table

import tvsim

BASE = {"mode": "vehicle", "vehicle": {"preset": "toyota_new_ev"}, "duration": 2,
        "output": {"rate": 50},
        "driveline": {"mechanism": "superposition", "axle": "rear"},
        "driver": {"manoeuvre": {"type": "step_steer", "speed": 16.667, "steer": 0.04,
                                 "start": 0.3}},
        "controller": {"mode": "yaw_rate"}}

PARAMETERS = [
    {"path": "/vehicle/mass", "min": 600, "max": 1200, "scale": "log"},
    {"path": "/driver/manoeuvre/speed", "min": 10, "max": 25},
    {"path": "/controller/yaw_gain", "min": 0.8, "max": 1.2},
]
KPIS = [("yaw_rate_steady", "rad/s"), ("max_sideslip", "rad")]


def plot(rows, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, len(PARAMETERS), figsize=(4 * len(PARAMETERS), 3.5),
                             sharey=True)
    for ax, p in zip(axes, PARAMETERS):
        ax.scatter([r[p["path"]] for r in rows], [r["yaw_rate_steady"] for r in rows], s=12)
        ax.set_xlabel(p["path"])
        if p.get("scale") == "log":
            ax.set_xscale("log")
    axes[0].set_ylabel("steady yaw rate [rad/s]")
    fig.suptitle("LHS of %d runs: step steer, superposition TVD" % len(rows))
    fig.tight_layout()
    fig.savefig(path)
    print("plot written to", path)


def main():
    p = parser(__doc__)
    p.add_argument("--samples", type=int, default=None, help="runs (default 64; 16 with --quick)")
    p.add_argument("--seed", type=int, default=7)
    p.add_argument("--out", default="lhs_study.png", help="the plot (with matplotlib)")
    a = p.parse_args()
    samples = a.samples or (16 if a.quick else 64)
    c = tvsim.Client(a.url, key=a.key)
    design = {"type": "lhs", "samples": samples, "seed": a.seed, "parameters": PARAMETERS}
    batch = c.sweep(dict(BASE, duration=1.2) if a.quick else BASE, design=design,
                    name="lhs study")
    rows = [r for r in batch.results() if r["status"] == "done"]
    print("LHS study, %d of %d runs done (batch %s, seed %d)" % (len(rows), samples, batch.id,
                                                                 a.seed))
    for kpi, unit in KPIS:
        s = batch.sensitivity(kpi)
        print("first-order sensitivity of %s (mean %.4g %s, %d runs):" % (kpi, s["mean"], unit,
                                                                         s["runs"]))
        for q in s["parameters"]:
            fo = q["first_order"]
            print("  %-26s %s" % (q["path"], "constant" if fo is None else "%.3f" % fo))
    print("(estimator: %s)" % s["reference"])
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        print("(matplotlib is not installed: the runs as a table instead of a plot)")
        table(rows, [("index", "run")] + [(q["path"], q["path"]) for q in PARAMETERS] +
              [(k, "%s [%s]" % (k, u)) for k, u in KPIS],
              ["%d", "%.1f", "%.2f", "%.3f", "%.4f", "%.5f"])
    else:
        plot(rows, a.out)
    return 0 if len(rows) == samples else 1


if __name__ == "__main__":
    raise SystemExit(main())
