"""POST /api/v1/tyres/curves evaluates a scenario's own tyres, each axle's, with
the core code the body uses (docs/rest.md, docs/tyres.md "Curves").

- .tir tyres (MF 6.1 bundled scenario by name, MF 6.2 by document): the pure
  sweeps equal `tvsim tire` on the same file, in ISO-W axes, and with the sign
  of the slip angle flipped in vehicle axes (the default);
- the simple tyres against their closed forms: the Magic Formula with D = mu
  road_mu F_z and B from the normalised stiffness, the linear tyre, per axle;
- defaults (loads around the static wheel load m g f / 2, the slip sweeps);
- every bad request: its status, code, path and a message naming the rule.
"""
import asyncio
import json
import math
import os
import subprocess

import harness
from harness import check

URL = "/api/v1/tyres/curves"
G = 9.80665


def close(a, b, rel=1e-8, abs_=1e-6):
    return abs(a - b) <= abs_ + rel * max(abs(a), abs(b))


def sweep(a, step, b):
    n = int(math.floor((b - a) / step + 1e-9)) + 1
    return [0.0 if abs(a + k * step) < 1e-9 * step else a + k * step for k in range(n)]


def tvsim_tire(a, tir, fz, kappa, alpha):
    """`tvsim tire` rows keyed by (fz, kappa, alpha): (fx, fy)."""
    out = subprocess.run([a.tvsim, "tire", tir, "--fz", ",".join("%g" % f for f in fz),
                          "--kappa", kappa, "--alpha", alpha, "--format", "json"],
                         check=True, capture_output=True, text=True).stdout
    return {(round(r[0], 6), round(r[1], 9), round(r[2], 9)): (r[3], r[4])
            for r in json.loads(out)["data"]}


def compare_with_cli(a, srv, name, body, tir, version):
    fz = [2000.0, 4000.0, 6000.0]
    req = dict(body, fz=fz, kappa={"min": -0.3, "max": 0.3, "step": 0.01},
               alpha={"min": -0.2, "max": 0.2, "step": 0.01}, axes="iso_w")
    status, _, iso = srv.json("POST", URL, req)
    if not check(status == 200, "%s: status %d %r" % (name, status, iso)):
        return
    req["axes"] = "vehicle"
    status, _, veh = srv.json("POST", URL, req)
    check(status == 200, "%s vehicle axes: status %d" % (name, status))
    check(iso["axes"] == "iso_w" and veh["axes"] == "vehicle", "%s: axes echoed" % name)
    lon = tvsim_tire(a, tir, fz, "-0.3:0.01:0.3", "0")
    lat = tvsim_tire(a, tir, fz, "0", "-0.2:0.01:0.2")
    bad = 0
    for ax in range(2):
        A, V = iso["axles"][ax], veh["axles"][ax]
        check(A["model"] == "mf_tir" and A["tir"]["version"] == version,
              "%s axle %d: model %r %r" % (name, ax, A["model"], A.get("tir")))
        check(A["fz"] == fz, "%s axle %d: loads %r" % (name, ax, A["fz"]))
        for i, f in enumerate(fz):
            for k, kp in enumerate(iso["kappa"]):
                want = lon[(round(f, 6), round(kp, 9), 0.0)][0]
                bad += not close(A["longitudinal"][i]["fx"][k], want)
                bad += not close(V["longitudinal"][i]["fx"][k], want)
            na = len(iso["alpha"])
            for k, al in enumerate(iso["alpha"]):
                want = lat[(round(f, 6), 0.0, round(al, 9))][1]
                bad += not close(A["lateral"][i]["fy"][k], want)
                # Vehicle axes: alpha_vehicle = -alpha_ISO-W, forces unchanged.
                check(close(veh["alpha"][na - 1 - k], -al), "%s: alpha grid symmetric" % name)
                bad += not close(V["lateral"][i]["fy"][na - 1 - k], want)
    check(bad == 0, "%s: %d values differ from `tvsim tire`" % (name, bad))
    # The usual PKY1 < 0: a positive ISO-W slip angle gives a negative F_y, and a
    # positive vehicle-axis slip angle a positive one (docs/tyres.md).
    # (the grid's values are min + k * step as computed: 0.1 is 0.10000000000000003)
    k = min(range(len(iso["alpha"])), key=lambda i: abs(iso["alpha"][i] - 0.1))
    check(iso["axles"][0]["lateral"][1]["fy"][k] < -1000, "%s: ISO-W sign" % name)
    check(veh["axles"][0]["lateral"][1]["fy"][k] > 1000, "%s: vehicle sign" % name)


def mf_closed(x, stiff, shape, curv, mu, fz):
    d = mu * fz
    b = stiff * fz / (shape * d)
    bx = b * x
    return d * math.sin(shape * math.atan(bx - curv * (bx - math.atan(bx))))


def check_simple(srv):
    front = {"model": "magic_formula", "mu": 1.1, "cornering_stiffness": 14.0,
             "longitudinal_stiffness": 18.0, "shape_lat": 1.4, "curvature_lat": -0.8,
             "shape_long": 1.6, "curvature_long": 0.3}
    rear = {"model": "linear", "cornering_stiffness": 12.0, "longitudinal_stiffness": 15.0}
    sc = {"mode": "vehicle", "duration": 1,
          "vehicle": {"preset": "generic_sedan", "mass": 1500, "front_weight_fraction": 0.6,
                      "tire_front": front, "tire_rear": rear}}
    for mu in (1.0, 0.5):
        status, _, d = srv.json("POST", URL, {"scenario": sc, "road_mu": mu,
                                               "kappa": {"min": -0.5, "max": 0.5, "step": 0.02},
                                               "alpha": {"min": -0.4, "max": 0.4, "step": 0.02}})
        if not check(status == 200, "simple tyres: status %d %r" % (status, d)):
            return
        check(d["road_mu"] == mu, "road_mu echoed")
        f, r = d["axles"]
        check(f["model"] == "magic_formula" and r["model"] == "linear",
              "models %r %r" % (f["model"], r["model"]))
        check(close(f["params"]["mu"], 1.1) and close(r["params"]["cornering_stiffness"], 12.0),
              "params reported: %r %r" % (f["params"], r["params"]))
        # Defaults: the static wheel load and half as much either side.
        sf, sr = 1500 * G * 0.6 / 2, 1500 * G * 0.4 / 2
        check(close(f["static_load"], sf) and close(r["static_load"], sr),
              "static loads %r %r, want %g %g" % (f["static_load"], r["static_load"], sf, sr))
        check(all(close(x, y) for x, y in zip(f["fz"], [0.5 * sf, sf, 1.5 * sf])) and
              len(f["fz"]) == 3, "default front loads %r" % f["fz"])
        check(all(close(x, y) for x, y in zip(r["fz"], [0.5 * sr, sr, 1.5 * sr])),
              "default rear loads %r" % r["fz"])
        bad = 0
        for i, fz in enumerate(f["fz"]):
            for k, kp in enumerate(d["kappa"]):
                want = mf_closed(kp, 18.0, 1.6, 0.3, 1.1 * mu, fz)
                bad += not close(f["longitudinal"][i]["fx"][k], want, 1e-7)
                bad += not close(f["longitudinal"][i]["fy"][k], 0.0)
            for k, al in enumerate(d["alpha"]):
                want = mf_closed(math.tan(al), 14.0, 1.4, -0.8, 1.1 * mu, fz)
                bad += not close(f["lateral"][i]["fy"][k], want, 1e-7)
        for i, fz in enumerate(r["fz"]):
            for k, kp in enumerate(d["kappa"]):
                bad += not close(r["longitudinal"][i]["fx"][k], 15.0 * fz * kp, 1e-7)
            for k, al in enumerate(d["alpha"]):
                bad += not close(r["lateral"][i]["fy"][k], 12.0 * fz * math.tan(al), 1e-7)
        check(bad == 0, "road_mu %g: %d values differ from the closed forms" % (mu, bad))
        # The peak of the MF tyre is mu road_mu F_z (physics.md §1b).
        peak = max(abs(v) for v in f["lateral"][1]["fy"])
        check(peak <= 1.1 * mu * f["fz"][1] * (1 + 1e-9), "peak %g over mu Fz" % peak)
    # Default sweeps.
    status, _, d = srv.json("POST", URL, {"scenario": sc})
    want = sweep(-0.3, 0.005, 0.3)
    check(status == 200 and len(d["kappa"]) == len(want) and
          all(close(x, y) for x, y in zip(d["kappa"], want)) and
          len(d["alpha"]) == 121 and d["axes"] == "vehicle" and d["road_mu"] == 1,
          "default sweeps: %d %r" % (status, d and (len(d["kappa"]), d["axes"])))


def big(n):
    return [1000.0 + i for i in range(n)]


ERRORS = [
    # (body, status, code, path, words in the message)
    ({}, 400, "missing_field", "/scenario", "exactly one of"),
    ({"preset": "toyota_step_steer", "scenario": {}}, 400, "missing_field", "/scenario",
     "exactly one of"),
    ({"preset": 3}, 400, "bad_type", "/preset", "must be a string"),
    ({"preset": "no_such_thing"}, 400, "bad_value", "/preset", "no_such_thing"),
    ({"preset": "chen_ntu_tb0"}, 400, "bad_scenario", "/preset", "rig scenario has no tyres"),
    ({"scenario": {"mode": "vehicle", "duration": -1}}, 400, "bad_scenario",
     "/scenario/duration", "must be > 0"),
    ({"scenario": 5}, 400, "bad_type", "/scenario", "scenario object"),
    ({"preset": "toyota_step_steer", "overrides": 1}, 400, "bad_type", "/overrides", "object"),
    ({"preset": "toyota_step_steer", "fzz": []}, 400, "unknown_field", "/fzz", "did you mean 'fz'"),
    ({"preset": "toyota_step_steer", "fz": 4000}, 400, "bad_type", "/fz", "array"),
    ({"preset": "toyota_step_steer", "fz": []}, 400, "bad_value", "/fz", "1 to 16 loads, got 0"),
    ({"preset": "toyota_step_steer", "fz": big(17)}, 400, "bad_value", "/fz", "got 17"),
    ({"preset": "toyota_step_steer", "fz": [4000, -1]}, 400, "bad_value", "/fz/1",
     "must be in (0, 1e+06] N, got -1"),
    ({"preset": "toyota_step_steer", "fz": [4000, "x"]}, 400, "bad_type", "/fz/1", "number"),
    ({"preset": "toyota_step_steer", "kappa": [0, 1]}, 400, "bad_type", "/kappa", "object"),
    ({"preset": "toyota_step_steer", "kappa": {"mni": 0}}, 400, "unknown_field", "/kappa/mni",
     "did you mean 'min'"),
    ({"preset": "toyota_step_steer", "kappa": {"step": 0}}, 400, "bad_value", "/kappa/step",
     "must be > 0, got 0"),
    ({"preset": "toyota_step_steer", "kappa": {"min": "a"}}, 400, "bad_type", "/kappa/min",
     "number"),
    ({"preset": "toyota_step_steer", "kappa": {"max": 11}}, 400, "bad_value", "/kappa/max",
     "within +-10, got 11"),
    ({"preset": "toyota_step_steer", "alpha": {"min": -1.6}}, 400, "bad_value", "/alpha/min",
     "within +-1.5, got -1.6"),
    ({"preset": "toyota_step_steer", "alpha": {"min": 0.2, "max": 0.1}}, 400, "bad_value",
     "/alpha/max", "must be >= /alpha/min"),
    ({"preset": "toyota_step_steer", "alpha": {"min": -1, "max": 1, "step": 0.0001}}, 400,
     "bad_value", "/alpha/step", "more than 2001"),
    ({"preset": "toyota_step_steer", "fz": big(16), "kappa": {"min": -1, "max": 1, "step": 0.001},
      "alpha": {"min": -1, "max": 1, "step": 0.001}}, 400, "bad_value", "/fz",
     "tyre evaluations, more than 100000"),
    ({"preset": "toyota_step_steer", "road_mu": 0}, 400, "bad_value", "/road_mu",
     "must be in (0, 3], got 0"),
    ({"preset": "toyota_step_steer", "road_mu": "1"}, 400, "bad_type", "/road_mu", "number"),
    ({"preset": "toyota_step_steer", "axes": "sae"}, 400, "bad_value", "/axes",
     "\"vehicle\" or \"iso_w\", got sae"),
    ({"preset": "toyota_step_steer",
      "overrides": {"vehicle": {"tire": {"model": "mf_tir", "tir": "[MODEL]\nFITTYP = 61\n"}}}},
     400, "bad_scenario", "/overrides/vehicle/tire/tir", "required keyword missing"),
]


async def main(a):
    srv = harness.Server(a.tvsim, a.source)
    srv.start()
    try:
        tyres = os.path.join(a.source, "scenarios", "tyres")
        compare_with_cli(a, srv, "MF 6.1 by name", {"preset": "mf_passenger_step_steer"},
                         os.path.join(tyres, "passenger_205_55r16.tir"), "MF 6.1")
        with open(os.path.join(a.source, "scenarios", "mf_ev_steady_circle.json")) as f:
            ev = json.load(f)
        compare_with_cli(a, srv, "MF 6.2 by document", {"scenario": ev},
                         os.path.join(tyres, "ev_235_45r19.tir"), "MF 6.2")
        check_simple(srv)
        for body, status, code, path, words in ERRORS:
            st, _, d = srv.json("POST", URL, body)
            err = (d or {}).get("error", {})
            check(st == status and err.get("code") == code and err.get("path") == path and
                  words in err.get("message", "") and err["message"].startswith(path),
                  "%s: got %d %r, want %d %s %s ~%r" % (json.dumps(body)[:120], st, err, status,
                                                        code, path, words))
        st, _, _ = srv.json("GET", URL)
        check(st == 405, "GET: status %d, want 405" % st)
        st, _, d = srv.json("POST", URL, raw_body=b"{\"preset\":")
        check(st == 400 and d["error"]["code"] == "bad_json", "bad JSON: %d %r" % (st, d))
        # The server carries on after all of it.
        st, _, d = srv.json("GET", "/api/v1/health")
        check(st == 200 and d["status"] == "ok", "health after the tyre requests: %d" % st)
        await asyncio.sleep(0)
    finally:
        srv.stop()
        srv.cleanup()


harness.run(main, "test_tyre_curves")
