"""REST: health, presets, validate, runs; a sweep end to end (JSON and CSV); list
sweeps and scenario lists; cancel; documented errors (400 with the path, 404, 405,
413, 429); and a SIGTERM in the middle of a batch: after a restart the batch
completes and every result is there exactly once."""
import asyncio
import csv
import io
import subprocess
import time

import harness
from harness import check


def base(duration=2.0):
    return {"mode": "vehicle", "vehicle": "toyota_new_ev", "duration": duration,
            "driver": {"initial_speed": 16.7, "steer": [[0, 0], [0.5, 0], [0.6, 0.02]]}}


def wait_done(srv, bid, timeout=120.0):
    deadline = time.time() + timeout * harness.TIME_SCALE
    st = None
    while time.time() < deadline:
        _, _, st = srv.json("GET", "/api/v1/batches/" + bid)
        if st and st["state"] in ("done", "cancelled"):
            return st
        time.sleep(0.05)
    return st


def error_ok(status, doc, want_status, code, path=None):
    e = (doc or {}).get("error") or {}
    ok = status == want_status and e.get("code") == code and isinstance(e.get("message"), str)
    if path is not None:
        ok = ok and e.get("path") == path
    return ok


async def main(a):
    srv = harness.Server(a.tvsim, a.source, "--max-batch-runs", "500",
                         "--max-body-bytes", "200000", "--max-queued-runs", "1000").start()
    try:
        st, h, doc = srv.json("GET", "/api/v1/health")
        check(st == 200 and doc["status"] == "ok", "health: %r %r" % (st, doc))
        check(h.get("content-type", "").startswith("application/json"), "health is JSON")
        # One version everywhere: health, /metrics and `tvsim --version` (tvsim_version()).
        cli = subprocess.run([a.tvsim, "--version"], capture_output=True, text=True).stdout.split()
        check(cli[:1] == ["tvsim"] and len(cli) == 2 and doc.get("version") == cli[1],
              "health version %r is tvsim --version %r" % (doc.get("version"), cli))
        check(srv.metrics().get('tvsim_build_info{version="%s"}' % doc.get("version")) == 1,
              "/metrics tvsim_build_info carries the version")
        st, _, doc = srv.json("GET", "/api/v1/presets")
        check(st == 200 and isinstance(doc, dict), "presets: %r" % st)
        st, _, doc = srv.json("POST", "/api/v1/validate", base())
        check(st == 200 and doc.get("valid") is True, "validate ok: %r %r" % (st, doc))
        bad = base()
        bad["duration"] = -1
        st, _, doc = srv.json("POST", "/api/v1/validate", bad)
        check(error_ok(st, doc, 400, "bad_scenario", "/duration"), "validate bad: %r" % doc)

        # The bundled scenarios (the presets of `create`).
        st, _, doc = srv.json("GET", "/api/v1/scenarios")
        names = {d["name"]: d for d in (doc or {}).get("scenarios", [])}
        check(st == 200 and names.get("toyota_step_steer", {}).get("mode") == "vehicle"
              and names["toyota_step_steer"].get("duration") == 10,
              "scenario list: %r" % (sorted(names)[:5],))
        st, _, doc = srv.json("GET", "/api/v1/scenarios/toyota_step_steer")
        check(st == 200 and doc.get("name") == "toyota_step_steer", "one scenario: %r" % st)
        st, _, doc = srv.json("GET", "/api/v1/scenarios/no_such_thing")
        check(error_ok(st, doc, 404, "not_found"), "unknown scenario: %r" % st)
        st, _, doc = srv.json("GET", "/api/v1/scenarios/..%2f..%2fetc%2fpasswd")
        check(st == 404, "scenario name traversal: %r" % st)

        # One run: KPIs, and traces of named channels.
        st, _, doc = srv.json("POST", "/api/v1/runs", {"scenario": base()})
        check(st == 200 and isinstance(doc.get("kpis"), dict) and doc["kpis"],
              "run returns KPIs: %r" % (doc,))
        st, _, doc = srv.json("POST", "/api/v1/runs",
                              {"scenario": base(), "channels": ["t", "yaw_rate"]})
        tr = (doc or {}).get("traces", {})
        check(st == 200 and len(tr.get("t", [])) >= 100 and len(tr["t"]) == len(tr["yaw_rate"]),
              "run returns traces: %r" % (list(tr),))
        st, _, doc = srv.json("POST", "/api/v1/runs", {"scenario": bad})
        check(error_ok(st, doc, 400, "bad_scenario", "/scenario/duration"),
              "run with a bad scenario: %r %r" % (st, doc))
        st, _, doc = srv.json("POST", "/api/v1/runs", {"scenario": base(), "channels": ["zz"]})
        check(error_ok(st, doc, 400, "bad_scenario", "/channels/0"),
              "run with an unknown channel: %r %r" % (st, doc))
        st, _, doc = srv.json("POST", "/api/v1/runs",
                              {"scenario": base(), "channels": ["t", "yaw_rat"]})
        msg = ((doc or {}).get("error") or {}).get("message", "")
        check(error_ok(st, doc, 400, "bad_scenario", "/channels/1") and '"yaw_rat"' in msg
              and 'did you mean "yaw_rate"' in msg,
              "an unknown channel gets a suggestion: %r %r" % (st, doc))
        st, _, doc = srv.json("POST", "/api/v1/runs", {"scenario": base(), "speed": 3})
        check(error_ok(st, doc, 400, "unknown_field", "/speed"), "run unknown field: %r" % doc)

        failing = base(2)
        failing["solver"] = {"max_steps": 10, "rtol": 1e-10, "atol": 1e-12}
        st, _, doc = srv.json("POST", "/api/v1/runs", {"scenario": failing})
        check(error_ok(st, doc, 422, "simulation_failed") and "CV_" in doc["error"]["message"],
              "a failing run is 422 with the solver's message: %r %r" % (st, doc))
        st, _, doc = srv.json("POST", "/api/v1/batches", {"scenarios": [base(1), failing]})
        final = wait_done(srv, doc["id"])
        check(final["state"] == "done" and final["failed"] == 1 and final["errors"]
              and final["errors"][0]["index"] == 1 and "CV_" in final["errors"][0]["message"],
              "a failed batch run is counted and explained: %r" % final)

        # A full-factorial sweep, end to end.
        grid = {"/driver/initial_speed": [10, 15, 20], "/duration": [1, 2]}
        st, h, doc = srv.json("POST", "/api/v1/batches",
                              {"sweep": {"base": base(), "grid": grid}, "name": "grid"})
        check(st == 202 and doc["total"] == 6, "sweep accepted: %r %r" % (st, doc))
        bid = doc["id"]
        check(h.get("location") == "/api/v1/batches/" + bid, "Location header: %r"
              % h.get("location"))
        final = wait_done(srv, bid)
        check(final and final["state"] == "done" and final["done"] == 6 and final["failed"] == 0,
              "sweep done: %r" % final)
        st, _, res = srv.json("GET", "/api/v1/batches/%s/results" % bid)
        runs = res["results"]
        check([r["index"] for r in runs] == list(range(6)), "six results in order")
        combos = sorted((r["params"]["/driver/initial_speed"], r["params"]["/duration"])
                        for r in runs)
        check(combos == sorted((v, d) for v in (10, 15, 20) for d in (1, 2)),
              "the grid's combinations: %r" % combos)
        check(all(r["status"] == "done" and r["kpis"] for r in runs), "every run has KPIs")
        st, h, payload = srv.http("GET", "/api/v1/batches/%s/results?format=csv" % bid)
        rows = list(csv.reader(io.StringIO(payload.decode())))
        check(st == 200 and h.get("content-type", "").startswith("text/csv") and len(rows) == 7,
              "CSV results: %r rows" % len(rows))
        check(rows and rows[0][:2] == ["index", "status"] and "/driver/initial_speed" in rows[0],
              "CSV header: %r" % (rows[0] if rows else None))

        # A list sweep with traces, and a list of scenarios.
        st, _, doc = srv.json("POST", "/api/v1/batches", {
            "sweep": {"base": base(1), "list": [{"/driver/initial_speed": 12},
                                                {"/driver/initial_speed": 18}]},
            "channels": ["t", "vx"]})
        check(st == 202 and doc["total"] == 2, "list sweep accepted: %r" % doc)
        final = wait_done(srv, doc["id"])
        _, _, res = srv.json("GET", "/api/v1/batches/%s/results" % doc["id"])
        check(final["state"] == "done" and all("vx" in r.get("traces", {}) for r in res["results"]),
              "list sweep with traces: %r" % final)
        st, _, doc = srv.json("POST", "/api/v1/batches", {"scenarios": [base(1), base(2)]})
        check(st == 202 and doc["total"] == 2, "scenario list accepted: %r" % doc)
        check(wait_done(srv, doc["id"])["state"] == "done", "scenario list done")

        # Documented errors.
        st, _, doc = srv.json("POST", "/api/v1/batches", {"scenarios": [base(), bad]})
        check(error_ok(st, doc, 400, "bad_scenario", "/scenarios/1/duration"),
              "bad scenario in a list: %r %r" % (st, doc))
        st, _, doc = srv.json("POST", "/api/v1/batches",
                              {"sweep": {"base": base(), "grid": {"/duration": [1, -1]}}})
        check(error_ok(st, doc, 400, "bad_scenario", "/sweep/grid/~1duration/1"),
              "bad grid value: %r %r" % (st, doc))
        st, _, doc = srv.json("POST", "/api/v1/batches",
                              {"sweep": {"base": base(), "grid": {"duration": [1]}}})
        check(error_ok(st, doc, 400, "bad_value", "/sweep/grid/duration"),
              "grid key not a pointer: %r %r" % (st, doc))
        st, _, doc = srv.json("POST", "/api/v1/batches", {"scenarios": [base()], "priority": 1})
        check(error_ok(st, doc, 400, "unknown_field", "/priority"), "unknown field: %r" % doc)
        st, _, doc = srv.json("POST", "/api/v1/batches", {"scenarios": []})
        check(error_ok(st, doc, 400, "bad_value", "/scenarios"), "empty batch: %r" % doc)
        st, _, doc = srv.json("POST", "/api/v1/batches", raw_body=b"{oops")
        check(error_ok(st, doc, 400, "bad_json"), "malformed JSON body: %r %r" % (st, doc))
        st, _, doc = srv.json("POST", "/api/v1/batches", raw_body=b'{"scenarios":["\xff"]}')
        check(error_ok(st, doc, 400, "bad_utf8"), "invalid UTF-8 body: %r %r" % (st, doc))
        big_grid = {"/driver/initial_speed": list(range(30)), "/duration": list(range(1, 31))}
        st, _, doc = srv.json("POST", "/api/v1/batches",
                              {"sweep": {"base": base(), "grid": big_grid}})
        check(error_ok(st, doc, 413, "batch_too_large", "/sweep/grid"),
              "900-run grid over the 500 limit: %r %r" % (st, doc))
        st, _, doc = srv.json("POST", "/api/v1/batches",
                              {"scenarios": [base()] * 10, "pad": "x" * 300000})
        check(error_ok(st, doc, 413, "body_too_large"), "oversized body: %r %r" % (st, doc))
        st, _, doc = srv.json("GET", "/api/v1/batches/b_" + "0" * 32)
        check(error_ok(st, doc, 404, "not_found"), "unknown batch: %r %r" % (st, doc))
        st, _, doc = srv.json("GET", "/api/v1/nothing")
        check(error_ok(st, doc, 404, "not_found"), "unknown endpoint: %r %r" % (st, doc))
        st, h, doc = srv.json("DELETE", "/api/v1/health")
        check(error_ok(st, doc, 405, "method_not_allowed") and h.get("allow") == "GET",
              "wrong method: %r %r %r" % (st, h.get("allow"), doc))
        st, h, _ = srv.http("GET", "/api/v1/health", headers={"Origin": "http://evil.example"})
        check("access-control-allow-origin" not in h, "CORS is off by default")

        # Cancel, and a full queue (1000 runs max; 10 s runs, so the first batch waits).
        long_grid = {"/driver/initial_speed": [10 + i * 0.01 for i in range(500)]}
        st, _, first = srv.json("POST", "/api/v1/batches",
                                {"sweep": {"base": base(30), "grid": long_grid}})
        st2, _, second = srv.json("POST", "/api/v1/batches",
                                  {"sweep": {"base": base(30), "grid": long_grid}})
        st3, _, third = srv.json("POST", "/api/v1/batches",
                                 {"sweep": {"base": base(30), "grid": long_grid}})
        check(st == 202 and st2 == 202 and error_ok(st3, third, 429, "queue_full"),
              "the third 500-run batch finds the queue full: %r %r %r" % (st, st2, third))
        for b in (first, second):
            st, _, doc = srv.json("DELETE", "/api/v1/batches/" + b["id"])
            check(st == 200 and doc["state"] in ("cancelled", "cancelling", "done"),
                  "cancel: %r %r" % (st, doc))
        doc = wait_done(srv, first["id"])  # the runs in flight finish first
        check(doc["state"] in ("cancelled", "done") and doc["done"] + doc["cancelled"] == 500,
              "cancelled batch accounts for every run: %r" % doc)
        m = srv.metrics()
        check(m.get("tvsim_batch_queue_runs", -1) == 0, "queue empty after cancel: %r"
              % m.get("tvsim_batch_queue_runs"))
        check(m.get('tvsim_runs_total{outcome="ok"}', 0) >= 10, "metrics count runs")
        srv.stop()
    finally:
        srv.cleanup()

    # SIGTERM in the middle of a batch, then a restart on the same data directory.
    srv = harness.Server(a.tvsim, a.source, "--workers", "2").start()
    data_dir = srv.data_dir
    total = 1500
    try:
        grid = {"/driver/initial_speed": [10 + i * 0.005 for i in range(total)]}
        st, _, doc = srv.json("POST", "/api/v1/batches", {"sweep": {"base": base(10), "grid": grid}})
        check(st == 202, "big batch accepted: %r %r" % (st, doc))
        bid = doc["id"]
        done = 0
        for _ in range(3000):
            _, _, s = srv.json("GET", "/api/v1/batches/" + bid)
            done = s["done"]
            if done >= 20:
                break
            time.sleep(0.01)
        srv.terminate()
        srv.stop(timeout=120)
        n_done = srv.count_runs(bid, "done")
        n_left = srv.count_runs(bid, "queued")
        n_running = srv.count_runs(bid, "running")
        check(n_running == 0, "no run left 'running' after a clean shutdown: %d" % n_running)
        check(0 < n_done < total and n_left > 0,
              "stopped in the middle: %d done, %d queued" % (n_done, n_left))
        srv2 = harness.Server(a.tvsim, a.source, data_dir=data_dir).start()
        try:
            final = wait_done(srv2, bid, timeout=200)
            check(final and final["state"] == "done" and final["done"] == total,
                  "the batch completes after the restart: %r" % final)
            _, _, res = srv2.json("GET", "/api/v1/batches/%s/results" % bid)
            idx = [r["index"] for r in res["results"]]
            check(idx == list(range(total)), "every result exactly once (%d rows, %d unique)"
                  % (len(idx), len(set(idx))))
            check(all(r["status"] == "done" and r.get("kpis") for r in res["results"]),
                  "every run has its KPIs")
            srv2.stop()
        finally:
            srv2.cleanup()
    finally:
        srv.cleanup()


harness.run(main, "test_batches")
