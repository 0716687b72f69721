"""Designed experiments in sweeps (sweep.design) and the sensitivity endpoint,
end to end through REST (docs/rest.md "Designed experiments").

- lhs: every continuous parameter has exactly one point in each of the N strata
  of its range (on the log scale for a log parameter); discrete values come
  from the list; the same seed gives the same design, another seed another.
- sobol: the points equal the published sequence (Joe and Kuo's direction
  numbers), here taken from an independent implementation: SciPy's unscrambled
  scipy.stats.qmc.Sobol, its first point (all zeros) skipped.
- random: inside the ranges, deterministic for a seed.
- bad designs: each refused with the path of the offending member.
- sensitivity: a KPI driven by one parameter and blind to another gives first
  order effects near 1 and near 0; bad requests name the problem.
"""
import math
import time

import harness
from harness import check

import warnings

warnings.filterwarnings("ignore", message="The balance properties")
try:
    from scipy.stats import qmc
except ImportError:  # python3-scipy is installed by tests/install-deps.sh
    qmc = None

BASE = {"vehicle": {"preset": "toyota_new_ev"}, "duration": 0.3, "output": {"rate": 20},
        "driver": {"initial_speed": 15, "drive_torque": 5}}


def submit(srv, design, base=None):
    return srv.json("POST", "/api/v1/batches",
                    {"sweep": {"base": base or BASE, "design": design}})


def wait_done(srv, bid, timeout=240.0):
    deadline = time.time() + timeout
    st = None
    while time.time() < deadline:
        _, _, st = srv.json("GET", "/api/v1/batches/" + bid)
        if st and st["state"] in ("done", "cancelled"):
            return st
        time.sleep(0.1)
    return st


def params_of(srv, design, base=None):
    status, _, doc = submit(srv, design, base)
    check(status == 202, "design %s: status %s, %s" % (design.get("type"), status, doc))
    if status != 202:
        return None, None
    st = wait_done(srv, doc["id"])
    check(st and st["state"] == "done" and st["failed"] == 0,
          "design batch did not finish cleanly: %s" % st)
    _, _, res = srv.json("GET", "/api/v1/batches/%s/results" % doc["id"])
    return doc["id"], [r["params"] for r in res["results"]]


def error_at(srv, design, want_status, path, words, sweep_extra=None):
    sweep = {"base": BASE, "design": design}
    sweep.update(sweep_extra or {})
    status, _, doc = srv.json("POST", "/api/v1/batches", {"sweep": sweep})
    e = (doc or {}).get("error") or {}
    check(status == want_status and e.get("path") == path and words in e.get("message", ""),
          "bad design: got %s %s %r, want %s at %s with %r" %
          (status, e.get("path"), e.get("message"), want_status, path, words))


LHS = {"type": "lhs", "samples": 12, "seed": 7, "parameters": [
    {"path": "/driver/initial_speed", "min": 5, "max": 25},
    {"path": "/vehicle/mass", "min": 600, "max": 2400, "scale": "log"},
    {"path": "/driveline/mechanism", "values": ["open", "locked"]}]}


async def main(a):
    srv = harness.Server(a.tvsim, a.source)
    srv.start()
    try:
        # --- lhs ---------------------------------------------------------
        _, runs = params_of(srv, LHS)
        if runs:
            n = LHS["samples"]
            check(len(runs) == n, "lhs: %d runs, want %d" % (len(runs), n))
            for p, lo, hi, log in (("/driver/initial_speed", 5, 25, False),
                                   ("/vehicle/mass", 600, 2400, True)):
                xs = [r[p] for r in runs]
                check(all(lo <= x <= hi for x in xs), "lhs %s outside its range" % p)
                f = (lambda x: (math.log(x) - math.log(lo)) / (math.log(hi) - math.log(lo))) \
                    if log else (lambda x: (x - lo) / (hi - lo))
                strata = sorted(min(int(f(x) * n), n - 1) for x in xs)
                check(strata == list(range(n)), "lhs %s: strata %s, want one in each" %
                      (p, strata))
            check(set(r["/driveline/mechanism"] for r in runs) <= {"open", "locked"},
                  "lhs: a discrete value not from the list")
            _, again = params_of(srv, LHS)
            check(again == runs, "lhs: the same seed gave another design")
            other = dict(LHS, seed=8)
            _, moved = params_of(srv, other)
            check(moved != runs, "lhs: another seed gave the same design")

        # --- sobol against SciPy's unscrambled sequence --------------------
        sob = {"type": "sobol", "samples": 16, "parameters": [
            {"path": "/driver/initial_speed", "min": 10, "max": 20},
            {"path": "/vehicle/mass", "min": 500, "max": 1500},
            {"path": "/vehicle/cg_height", "min": 0.3, "max": 0.7}]}
        _, runs = params_of(srv, sob)
        check(qmc is not None, "python3-scipy is missing (tests/install-deps.sh installs it)")
        if runs and qmc is not None:
            ref = qmc.Sobol(3, scramble=False).random(17)[1:]
            ranges = [(10, 20), (500, 1500), (0.3, 0.7)]
            keys = [q["path"] for q in sob["parameters"]]
            worst = max(abs(runs[i][keys[j]] - (lo + ref[i][j] * (hi - lo))) / (hi - lo)
                        for i in range(16) for j, (lo, hi) in enumerate(ranges))
            check(worst < 1e-12, "sobol differs from the published sequence by %g" % worst)
        # twenty-one dimensions: the last direction numbers too
        d = 21
        big = {"type": "sobol", "samples": 8, "parameters": [
            {"path": "/driver/steer", "values": [0.0]}] + [
            {"path": "/vehicle/tire/%s" % k, "min": lo, "max": hi} for k, lo, hi in [
                ("cornering_stiffness", 10, 20), ("longitudinal_stiffness", 10, 30),
                ("mu", 0.8, 1.2), ("shape_lat", 1.2, 1.5), ("curvature_lat", -1, 0),
                ("shape_long", 1.4, 1.8), ("curvature_long", -1, 0),
                ("relaxation_lat", 0, 0.5), ("radius", 0.28, 0.34),
                ("rolling_resistance", 0.005, 0.015)]] + [
            {"path": "/vehicle/%s" % k, "min": lo, "max": hi} for k, lo, hi in [
                ("yaw_inertia", 700, 1000), ("wheelbase", 2.4, 2.8),
                ("front_weight_fraction", 0.4, 0.6), ("cg_height", 0.3, 0.5),
                ("track_front", 1.3, 1.5), ("track_rear", 1.3, 1.5),
                ("drag_area", 0.3, 0.5), ("air_density", 1.1, 1.3),
                ("wheel_inertia", 0.5, 0.7), ("roll_stiffness_front", 0.4, 0.6)]]}
        check(len(big["parameters"]) == d, "test set-up: %d parameters" % len(big["parameters"]))
        _, runs = params_of(srv, big)
        if runs and qmc is not None:
            ref = qmc.Sobol(d, scramble=False).random(9)[1:]
            worst = 0.0
            for j, q in enumerate(big["parameters"]):
                if "values" in q:
                    continue
                lo, hi = q["min"], q["max"]
                worst = max(worst, max(abs(runs[i][q["path"]] - (lo + ref[i][j] * (hi - lo))) /
                                       (hi - lo) for i in range(8)))
            check(worst < 1e-12, "sobol in 21 dimensions differs by %g" % worst)

        # --- random ---------------------------------------------------------
        rnd = {"type": "random", "samples": 10, "seed": 3, "parameters": [
            {"path": "/driver/initial_speed", "min": 5, "max": 6}]}
        _, r1 = params_of(srv, rnd)
        _, r2 = params_of(srv, rnd)
        if r1:
            check(all(5 <= r["/driver/initial_speed"] < 6 for r in r1), "random outside range")
            check(r1 == r2, "random: the same seed gave another design")
            check(len(set(r["/driver/initial_speed"] for r in r1)) == 10, "random repeats")

        # --- bad designs ----------------------------------------------------
        p0 = [{"path": "/driver/initial_speed", "min": 5, "max": 25}]
        error_at(srv, {"samples": 4, "parameters": p0}, 400, "/sweep/design/type", "required")
        error_at(srv, {"type": "halton", "samples": 4, "parameters": p0}, 400,
                 "/sweep/design/type", "'lhs'")
        error_at(srv, {"type": "lhs", "sampels": 4, "parameters": p0}, 400,
                 "/sweep/design/sampels", "did you mean 'samples'")
        error_at(srv, {"type": "lhs", "samples": 0, "parameters": p0}, 400,
                 "/sweep/design/samples", ">= 1")
        error_at(srv, {"type": "lhs", "samples": 2.5, "parameters": p0}, 400,
                 "/sweep/design/samples", "whole")
        error_at(srv, {"type": "lhs", "samples": 10 ** 9, "parameters": p0}, 413,
                 "/sweep/design/samples", "batch limit")
        error_at(srv, {"type": "lhs", "samples": 4, "parameters": []}, 400,
                 "/sweep/design/parameters", "1 to 64")
        error_at(srv, {"type": "lhs", "samples": 4, "parameters": [
            {"path": "/driver/initial_speed", "min": 5, "max": 5}]}, 400,
            "/sweep/design/parameters/0/max", "must be > min")
        error_at(srv, {"type": "lhs", "samples": 4, "parameters": [
            {"path": "/vehicle/mass", "min": 0, "max": 5, "scale": "log"}]}, 400,
            "/sweep/design/parameters/0/min", "log scale")
        error_at(srv, {"type": "lhs", "samples": 4, "parameters": [
            {"path": "driver/initial_speed", "min": 1, "max": 5}]}, 400,
            "/sweep/design/parameters/0/path", "JSON pointer")
        error_at(srv, {"type": "lhs", "samples": 4, "parameters": p0 + p0}, 400,
                 "/sweep/design/parameters/1/path", "already parameter 0")
        error_at(srv, {"type": "lhs", "samples": 4, "parameters": [
            {"path": "/driver/initial_speed", "values": []}]}, 400,
            "/sweep/design/parameters/0/values", "1 to 10000")
        error_at(srv, {"type": "lhs", "samples": 4, "parameters": [
            {"path": "/driver/initial_speed", "values": [1], "min": 0}]}, 400,
            "/sweep/design/parameters/0/min", "not used with \"values\"")
        error_at(srv, {"type": "sobol", "samples": 4, "seed": 1, "parameters": p0}, 400,
                 "/sweep/design/seed", "not used by a sobol")
        error_at(srv, {"type": "sobol", "samples": 4,
                       "parameters": [{"path": "/p%d" % i, "min": 0, "max": 1}
                                      for i in range(22)]}, 400,
                 "/sweep/design/parameters", "1 to 21")
        error_at(srv, {"type": "lhs", "samples": 4, "parameters": [
            {"path": "/driver/initial_speed", "min": 500, "max": 600}]}, 400,
            "/sweep/design/runs/0/~1driver~1initial_speed", "")
        error_at(srv, {"type": "lhs", "samples": 4, "parameters": p0}, 400, "/sweep",
                 "exactly one of", {"grid": {"/duration": [1]}})

        # --- sensitivity ----------------------------------------------------
        sens = {"type": "sobol", "samples": 64, "parameters": [
            {"path": "/driver/initial_speed", "min": 10, "max": 30},
            {"path": "/vehicle/max_brake_torque", "min": 1000, "max": 5000}]}
        bid, runs = params_of(srv, sens)
        if bid:
            status, _, doc = srv.json("GET", "/api/v1/batches/%s/sensitivity?kpi=final_speed" %
                                      bid)
            check(status == 200, "sensitivity: status %s %s" % (status, doc))
            if status == 200:
                s = {p["path"]: p["first_order"] for p in doc["parameters"]}
                check(doc["runs"] == 64 and "Plischke" in doc["reference"],
                      "sensitivity: runs or reference missing: %s" % doc)
                check(s["/driver/initial_speed"] > 0.9,
                      "initial speed drives final_speed, S = %s" % s)
                # max_brake_torque is documentation only (docs/scenario.md): no effect;
                # the estimator's bias for no effect is about classes / runs = 8/64.
                check(s["/vehicle/max_brake_torque"] < 0.25,
                      "max_brake_torque has no effect, S = %s" % s)
            status, _, doc = srv.json("GET", "/api/v1/batches/%s/sensitivity?kpi=final_sped" %
                                      bid)
            e = (doc or {}).get("error") or {}
            check(status == 400 and "did you mean 'final_speed'" in e.get("message", ""),
                  "unknown kpi: %s %s" % (status, e))
            status, _, doc = srv.json("GET", "/api/v1/batches/%s/sensitivity" % bid)
            check(status == 400 and ((doc or {}).get("error") or {}).get("path") == "kpi",
                  "missing kpi: %s %s" % (status, doc))
            status, _, _ = srv.json("POST", "/api/v1/batches/%s/sensitivity?kpi=x" % bid, {})
            check(status == 405, "POST sensitivity: %s" % status)
        status, _, _ = srv.json("GET", "/api/v1/batches/b_0123456789abcdef0123456789abcdef"
                                "/sensitivity?kpi=final_speed")
        check(status == 404, "sensitivity of no batch: %s" % status)
    finally:
        srv.stop()
        srv.cleanup()


harness.run(main, "test_designs")
