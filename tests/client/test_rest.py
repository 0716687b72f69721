"""The Python client's REST side (clients/python, tvsim.Client) against a real
`tvsim serve`: every Client method, its errors as TvsimError (code, path,
status), traces as arrays or lists, the progress callback and bar, and the API
key header."""
import http.server
import io
import json
import sys
import threading

import clienttest
from clienttest import base, harness
from harness import check

import tvsim
from tvsim import TvsimError

try:
    import numpy
except ImportError:
    numpy = None


def expect_error(fn, code, path=None, status=None, words=None, what=""):
    """Calls fn and checks that it raises TvsimError with these fields."""
    try:
        fn()
    except TvsimError as e:
        ok = e.code == code and (path is None or e.path == path) and \
            (status is None or e.status == status) and (words is None or words in e.message)
        check(ok, "%s: got %r, want code %s path %r status %s words %r"
              % (what, e, code, path, status, words))
        return e
    check(False, "%s: no TvsimError raised (want %s)" % (what, code))
    return None


class FakeTty(io.StringIO):
    def isatty(self):
        return True


def check_documents(c):
    h = c.health()
    check(h.get("status") == "ok" and h.get("protocol") == "tvsim.v1", "health: %s" % h)
    p = c.presets()
    check("toyota_new_ev" in p.get("vehicles", {}) and "mechanisms" in p, "presets: %s" % list(p))
    s = c.schema()
    check("2020-12" in s.get("$schema", "") and "properties" in s, "schema: %s" % list(s))
    names = [x["name"] for x in c.scenarios()]
    check("toyota_step_steer" in names, "scenarios: %s" % names)
    doc = c.scenario("toyota_step_steer")
    check(doc.get("name") == "toyota_step_steer", "scenario: %s" % doc)
    expect_error(lambda: c.scenario("no_such_scenario"), "not_found", status=404,
                 what="unknown scenario")


def check_validate(c):
    v = c.validate(base())
    check(v.get("valid") is True and v.get("duration") == 0.5, "validate: %s" % v)
    e = expect_error(lambda: c.validate(base(duration=-1)), "bad_scenario", path="/duration",
                     status=400, words="must be > 0", what="validate bad duration")
    check(e is not None and e.message.startswith("/duration") and e.request ==
          "POST /api/v1/validate" and isinstance(e.body, dict), "error fields: %r" % e)
    expect_error(lambda: c.validate(base(sample_rte=5)), "bad_scenario", path="/sample_rte",
                 status=400, words="unknown field 'sample_rte'", what="validate unknown field")


def check_run(c):
    r = c.run(base(), channels=["t", "vx"], sample_rate=10)
    check(set(r.traces) == {"t", "vx"}, "run traces: %s" % list(r.traces))
    check(len(r.traces["t"]) == 6, "run: 0.5 s at 10 Hz gives 6 samples, got %d"
          % len(r.traces["t"]))
    check(r.units.get("vx") == "m/s" and r.kpi_units.get("final_speed") == "m/s",
          "run units: %s %s" % (r.units, r.kpi_units))
    check(isinstance(r.kpis.get("final_speed"), float) and 10 < r.kpis["final_speed"] < 20,
          "run kpis: %s" % r.kpis)
    check(r.solver.get("steps", 0) > 0, "run solver: %s" % r.solver)
    if numpy is not None:
        check(isinstance(r.traces["vx"], numpy.ndarray) and r.traces["vx"].dtype == float,
              "run: numpy present, want arrays, got %s" % type(r.traces["vx"]))
    lists = c.run(base(), channels=["t"], rate=10, numpy=False)
    check(isinstance(lists.traces["t"], list) and len(lists.traces["t"]) == 6,
          "run numpy=False: %s" % type(lists.traces["t"]))
    plain = tvsim.Client(c.url, numpy=False).run(base(), traces=True)
    check(isinstance(plain.traces.get("yaw_rate"), list) and "omega_fl" in plain.traces,
          "run traces=True (client numpy=False): %s" % sorted(plain.traces)[:5])
    none = c.run(base())
    check(none.traces == {} and "final_speed" in none.kpis, "run KPIs only: %s" % none)
    pre = c.run(preset="toyota_step_steer", overrides={"duration": 0.3}, channels=["t"],
                sample_rate=10)
    check(len(pre.traces["t"]) == 4 and pre.kpis.get("duration") == 0.3,
          "run preset+overrides: %s %s" % (pre.kpis.get("duration"), len(pre.traces["t"])))
    try:
        c.run(base(), channels=["t", "warp"])
        check(False, "run with an unknown channel did not raise")
    except TvsimError as e:
        check(e.status == 400 and e.path == "/channels/1" and "warp" in e.message,
              "run unknown channel: %r" % e)
    expect_error(lambda: c.run(base(driver={"initial_speed": -5})), "bad_scenario",
                 path="/scenario/driver/initial_speed", status=400, what="run bad scenario")
    expect_error(lambda: c.run(base(), sample_rate=-1), "bad_value", path="/sample_rate",
                 status=400, what="run bad sample_rate")


def check_batches(c):
    # A list of scenarios, waited for with a progress callback.
    seen = []
    b = c.batch([base(), base(duration=0.3)], progress=seen.append, name="two")
    check(b.state == "done" and b.status["done"] == 2 and b.status["failed"] == 0,
          "batch of two: %s" % b.status)
    check(seen and seen[-1]["state"] == "done" and seen[-1]["done"] == 2,
          "progress callback: last call %s" % (seen[-1] if seen else None))
    dones = [s["done"] for s in seen]
    check(dones == sorted(dones) and len(set((s["done"], s["state"]) for s in seen)) == len(seen),
          "progress callback: done must only grow, once per change: %s" % dones)
    rows = b.results()
    check([r["index"] for r in rows] == [0, 1] and rows[1]["duration"] == 0.3 and
          rows[0]["status"] == "done" and rows[0]["error"] is None, "batch rows: %s" % rows)

    # A grid sweep with traces: rows carry the varied pointers and traces.
    b = c.sweep(base(), grid={"/driver/initial_speed": [10, 20, 30]}, channels=["t", "vx"],
                progress=False)
    rows = c.results(b.id)
    check([r.get("/driver/initial_speed") for r in rows] == [10, 20, 30],
          "grid rows params: %s" % rows)
    check(all(r["final_speed"] < r["/driver/initial_speed"] + 1 for r in rows),
          "grid rows kpis: %s" % [(r.get("/driver/initial_speed"), r.get("final_speed"))
                                  for r in rows])
    check(all(len(r["traces"]["vx"]) == 11 for r in rows), "grid rows traces: %s"
          % [len(r.get("traces", {}).get("vx", [])) for r in rows])
    csv = c.results(b.id, format="csv")
    head = csv.splitlines()[0].split(",")
    check(head[:3] == ["index", "status", "/driver/initial_speed"] and "final_speed [m/s]" in head
          and len(csv.splitlines()) == 4, "csv: %s" % csv[:300])
    long = c.results(b.id, format="csv", traces=True)
    check(long.splitlines()[0] == "run,t,vx" and len(long.splitlines()) == 1 + 3 * 11,
          "csv traces: %s" % long[:200])
    doc = c.results(b, format="json")
    check(doc["id"] == b.id and len(doc["results"]) == 3 and
          doc["results"][0]["kpis"]["final_speed"]["unit"] == "m/s", "json results: %s"
          % str(doc)[:300])
    mat = c.results(b.id, format="mat")
    check(isinstance(mat, bytes) and mat[:10] == b"MATLAB 5.0", "mat results: %r" % mat[:20])
    try:
        c.results(b.id, format="xlsx")
        check(False, "results format xlsx did not raise")
    except ValueError as e:
        check("format" in str(e), "bad format: %s" % e)

    # A list sweep, submitted without waiting, then waited for with the text bar.
    b = c.sweep(base(), list=[{"/driver/initial_speed": 12}, {"/driver/initial_speed": 14}],
                wait=False)
    check(b.id.startswith("b_") and b.state in ("queued", "running", "done"),
          "wait=False: %s" % b.status)
    tty = FakeTty()
    real = sys.stderr
    sys.stderr = tty
    try:
        st = b.wait()
    finally:
        sys.stderr = real
    out = tty.getvalue()
    check(st["state"] == "done" and "2/2 runs 100%" in out and "[" + "#" * 30 + "]" in out
          and out.endswith("\n"), "text progress bar on a terminal: %r" % out)
    check(b.refresh()["state"] == "done", "refresh: %s" % b.status)
    check([r["/driver/initial_speed"] for r in b.results()] == [12, 14], "list rows")

    # Bad batches: the path of the first bad value.
    expect_error(lambda: c.sweep(base(), grid={"/duration": [1, -1]}), "bad_scenario",
                 path="/sweep/grid/~1duration/1", status=400, what="bad grid value")
    expect_error(lambda: c.batch([base(), base(duration=0)]), "bad_scenario",
                 path="/scenarios/1/duration", status=400, what="bad scenario in a list")
    for bad in (lambda: c.sweep(base()), lambda: c.sweep(base(), grid={}, list=[]),
                lambda: c.batch(base()), lambda: c.batch([base()], sweep={"grid": {}})):
        try:
            bad()
            check(False, "a malformed sweep call did not raise")
        except ValueError:
            pass
    expect_error(lambda: c.status("b_00000000000000000000000000000000"), "not_found",
                 status=404, what="unknown batch")
    try:
        c.status("../health")
        check(False, "a batch id with a slash was sent")
    except ValueError as e:
        check("batch_id" in str(e), "bad batch id: %s" % e)


def check_cancel(c):
    # Enough runs that the workers are still busy when the cancel arrives.
    big = c.sweep(base(duration=5), grid={"/driver/initial_speed": [10 + i * 0.01
                                                                   for i in range(400)]},
                  wait=False)
    st = c.cancel(big.id)
    check(st["state"] in ("cancelling", "cancelled"), "cancel: %s" % st)
    st = big.wait(progress=False, timeout=120 * harness.TIME_SCALE)
    check(st["state"] == "cancelled" and st["cancelled"] > 0 and st["done"] < st["total"],
          "cancelled batch: %s" % st)
    rows = big.results()
    check(any(r["status"] == "cancelled" for r in rows), "cancelled rows")
    done = c.batch([base(duration=0.1)], progress=False)
    expect_error(done.cancel, "already_done", status=409, what="cancel of a finished batch")

    slow = c.sweep(base(duration=5), grid={"/driver/initial_speed": [10 + i * 0.01
                                                                    for i in range(300)]},
                   wait=False)
    expect_error(lambda: slow.wait(progress=False, timeout=0), "timeout",
                 what="wait with timeout 0")
    slow.cancel()


def check_sensitivity(c):
    design = {"type": "random", "samples": 24, "seed": 3, "parameters": [
        {"path": "/driver/initial_speed", "min": 10, "max": 30},
        {"path": "/vehicle/mass", "min": 700, "max": 800}]}
    b = c.sweep(base(), design=design, progress=False)
    rows = b.results()
    check(len(rows) == 24 and all(10 <= r["/driver/initial_speed"] <= 30 for r in rows),
          "design rows: %s" % rows[:2])
    s = b.sensitivity("final_speed")
    paths = [p["path"] for p in s.get("parameters", [])]
    check(s.get("kpi") == "final_speed" and s.get("runs") == 24 and
          paths == ["/driver/initial_speed", "/vehicle/mass"], "sensitivity: %s" % s)
    speed = s["parameters"][0]["first_order"]
    check(speed is not None and speed > 0.8, "final_speed is driven by the initial speed: %s"
          % s["parameters"])
    expect_error(lambda: c.sensitivity(b.id, "final_sped"), "bad_value", path="kpi",
                 status=400, words="did you mean", what="sensitivity unknown kpi")


class HeaderServer(http.server.BaseHTTPRequestHandler):
    seen = []

    def do_GET(self):
        HeaderServer.seen.append(self.headers.get("Authorization"))
        body = json.dumps({"status": "ok"}).encode()
        self.send_response(200)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        self.wfile.write(body)

    def log_message(self, *a):
        pass


def check_key_and_transport():
    # The key goes out as a bearer token, and only when given.
    httpd = http.server.HTTPServer(("127.0.0.1", 0), HeaderServer)
    t = threading.Thread(target=httpd.serve_forever, daemon=True)
    t.start()
    try:
        url = "http://127.0.0.1:%d" % httpd.server_port
        tvsim.Client(url, key="k3y").health()
        tvsim.Client(url + "/api/v1/").health()
        check(HeaderServer.seen == ["Bearer k3y", None], "Authorization headers: %s"
              % HeaderServer.seen)
    finally:
        httpd.shutdown()
        httpd.server_close()
    # Nothing listens there any more.
    e = expect_error(lambda: tvsim.Client(url, timeout=10).health(), "unreachable",
                     what="unreachable server")
    check(e is not None and e.status is None, "unreachable: no HTTP status")
    c = tvsim.Client("ws://h.example:81/ws")
    check(c.url == "http://h.example:81" and c.ws_url == "ws://h.example:81/ws", "urls: %s %s"
          % (c.url, c.ws_url))


def check_retry(a):
    # No worker takes batch runs and the queue holds 4: a second batch is 429
    # until the first is cancelled, which the retry hook does on the first retry.
    srv = harness.Server(a.tvsim, a.source, "--batch-workers", "0", "--max-queued-runs", "4")
    srv.start()
    try:
        c = tvsim.Client(clienttest.http_url(srv), timeout=60 * harness.TIME_SCALE)
        first = c.batch([base(), base(), base()], wait=False)
        expect_error(lambda: c.batch([base(), base()], wait=False), "queue_full", status=429,
                     what="a batch past the queue without retry")
        tries = []

        def cancel_first(err, attempt):
            tries.append((err.code, attempt))
            if attempt == 1:
                c.cancel(first.id)
        r = tvsim.Client(c.url, retry=120 * harness.TIME_SCALE, on_retry=cancel_first)
        second = r.batch([base(), base()], wait=False)
        check(second.id.startswith("b_") and tries and tries[0] == ("queue_full", 1),
              "retried past queue_full: %s %s" % (second.status, tries))
        r.cancel(second.id)
        # Other errors are never retried.
        before = len(tries)
        expect_error(lambda: r.validate(base(duration=-1)), "bad_scenario", status=400,
                     what="no retry of a 400")
        check(len(tries) == before, "a 400 was retried: %s" % tries)
    finally:
        srv.stop()
        srv.cleanup()


async def main(a):
    check_key_and_transport()
    srv = harness.Server(a.tvsim, a.source)
    srv.start()
    try:
        c = tvsim.Client(clienttest.http_url(srv), timeout=120 * harness.TIME_SCALE)
        check_documents(c)
        check_validate(c)
        check_run(c)
        check_batches(c)
        check_cancel(c)
        check_sensitivity(c)
    finally:
        srv.stop()
        srv.cleanup()
    check_retry(a)


if __name__ == "__main__":
    harness.run(main, "client.rest", timeout=280 * harness.TIME_SCALE)
