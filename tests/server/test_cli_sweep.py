"""`tvsim sweep` (docs/cli.md) against REST: the same sweep run locally on
threads and as a batch (POST /api/v1/batches) gives identical results rows -
index, status, params, KPIs (with their names, units and not-evaluated
reasons) and solver figures - and an identical results CSV, for a grid with a
list axis and for a Latin-hypercube design. Bad sweeps are refused naming the
value, exit 2.
"""
import csv
import io
import json
import os
import subprocess
import tempfile
import time

import harness
from harness import check

BASE = {"vehicle": {"preset": "toyota_new_ev"}, "duration": 0.4, "output": {"rate": 20},
        "driver": {"initial_speed": 15, "drive_torque": 5, "steer": 0.02}}
TIME_SCALE = harness.TIME_SCALE


def wait_done(srv, bid, timeout=240.0):
    deadline = time.time() + timeout * TIME_SCALE
    st = None
    while time.time() < deadline:
        _, _, st = srv.json("GET", "/api/v1/batches/" + bid)
        if st and st["state"] in ("done", "cancelled", "failed"):
            return st
        time.sleep(0.1)
    return st


def rest_results(srv, sweep):
    status, _, doc = srv.json("POST", "/api/v1/batches", {"sweep": dict(sweep, base=BASE)})
    check(status == 202, "REST batch: %s %s" % (status, doc))
    if status != 202:
        return None, None
    st = wait_done(srv, doc["id"])
    check(st and st["state"] == "done", "REST batch finished: %s" % st)
    _, _, res = srv.json("GET", "/api/v1/batches/%s/results" % doc["id"])
    st2, _, text = srv.http("GET", "/api/v1/batches/%s/results?format=csv" % doc["id"])
    return res["results"], text.decode() if isinstance(text, bytes) else text


def cli(tvsim, base_path, *args):
    return subprocess.run([tvsim, "sweep", base_path, *args], capture_output=True, text=True,
                          timeout=600 * TIME_SCALE)


async def main(a):
    with tempfile.TemporaryDirectory(prefix="tvsim-cli-sweep-") as tmp:
        base_path = os.path.join(tmp, "base.json")
        with open(base_path, "w") as f:
            json.dump(BASE, f)
        srv = harness.Server(a.tvsim, a.source).start()
        try:
            cases = [
                ("grid and list",
                 ["--grid", "/driver/initial_speed=10:5:20", "--list=/vehicle/preset=toyota_new_ev,generic_sedan",
                  "--workers", "3"],
                 {"grid": {"/driver/initial_speed": [10, 15, 20],
                           "/vehicle/preset": ["toyota_new_ev", "generic_sedan"]}}),
                ("lhs design",
                 ["--design", "lhs", "--samples", "6", "--seed", "7",
                  "--param", "/driver/initial_speed=10:30", "--param=/vehicle/mass=600:1200:log",
                  "-j", "2"],
                 {"design": {"type": "lhs", "samples": 6, "seed": 7, "parameters": [
                     {"path": "/driver/initial_speed", "min": 10, "max": 30},
                     {"path": "/vehicle/mass", "min": 600, "max": 1200, "scale": "log"}]}}),
            ]
            for name, args, sweep in cases:
                p = cli(a.tvsim, base_path, *args, "--format", "json")
                check(p.returncode == 0, "%s: tvsim sweep exit %s: %s" % (name, p.returncode, p.stderr[:300]))
                if p.returncode != 0:
                    continue
                local = json.loads(p.stdout)
                rows, rest_csv = rest_results(srv, sweep)
                if rows is None:
                    continue
                check(local["total"] == len(rows) and local["failed"] == 0,
                      "%s: %s runs locally, %s by REST" % (name, local["total"], len(rows)))
                check(local["results"] == rows,
                      "%s: the rows differ:\n local %s\n REST  %s" % (
                          name, json.dumps(local["results"])[:400], json.dumps(rows)[:400]))
                out = os.path.join(tmp, "out_" + name.replace(" ", "_"))
                p = cli(a.tvsim, base_path, *args, "--out", out + "/")
                check(p.returncode == 0 and os.path.exists(os.path.join(out, "results.csv")),
                      "%s: --out DIR/ writes DIR/results.csv: %s" % (name, p.stderr[:300]))
                if p.returncode == 0:
                    with open(os.path.join(out, "results.csv")) as f:
                        local_csv = f.read()
                    check(local_csv == rest_csv, "%s: the CSV differs:\n%s\n%s" % (
                        name, local_csv[:300], rest_csv[:300]))
                    header = next(csv.reader(io.StringIO(local_csv)))
                    check(header[:2] == ["index", "status"] and "max_yaw_rate [rad/s]" in header,
                          "%s: CSV columns %s" % (name, header[:6]))
            # Bad sweeps: refused with the value's path, nothing run.
            for args, part in (
                    (["--grid", "/driver/initial_speed=10:-5:20"], "STEP"),
                    (["--grid", "driver/initial_speed=1:1:2"], "/JSON/POINTER"),
                    (["--grid", "/driver/initial_speed=-5:5:5"], "/sweep/grid/~1driver~1initial_speed/0"),
                    (["--design", "lhs", "--samples", "4", "--param", "/vehicle/mass=5:1:log"], "/sweep/design"),
                    ([], "give axes"),
                    (["--grid", "/duration=1:1:2", "--design", "lhs"], "not both"),
                    (["--grid", "/duration=1:1:2", "--bogus"], "unknown option \"--bogus\"")):
                p = cli(a.tvsim, base_path, *args)
                check(p.returncode == 2 and part in p.stderr,
                      "tvsim sweep %s: exit %s, wanted 2 and %r in %r" % (args, p.returncode, part, p.stderr[:300]))
            p = cli(a.tvsim, base_path, "--help")
            check(p.returncode == 0 and "usage: tvsim sweep" in p.stdout, "tvsim sweep --help")
        finally:
            srv.stop()
            srv.cleanup()
    harness.finish("test_cli_sweep")


harness.run(main, "test_cli_sweep", timeout=900)
