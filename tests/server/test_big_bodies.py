"""Large POST /validate and POST /runs bodies are parsed off the service thread
(issue 11, "never block the service thread"): while several bodies near the 16 MiB
limit are parsed and checked, a live session keeps getting its frames (the longest
gap between two frames stays under a generous bound, far below what one parse
takes) and /api/v1/health is answered while a parse is still under way. The
requests are answered as before (200, 400 naming the field), and a queue of them
beyond --max-pending-runs gets 429."""
import asyncio
import json
import threading
import time

import harness
from harness import Server, check, vehicle_scenario

# 700,000 table points: a 15 MB body (the limit is 16 MiB), which the scenario
# parser refuses only after reading all of it (at most 100,000 points a table).
POINTS = 700000
GAP_BOUND_S = 1.0  # frames come every 20 ms; one parse of such a body takes longer


def big_scenario():
    steer = [[round(i * 0.01, 2), 0.001 * ((i % 50) - 25)] for i in range(POINTS)]
    return vehicle_scenario(duration=5.0, driver={"initial_speed": 16.7, "steer": steer})


def post(srv, path, body, out, key):
    t0 = time.monotonic()
    try:
        st, _, doc = srv.json("POST", path, raw_body=body, timeout=300)
    except OSError as e:  # the server shut down under it (the queue case below)
        st, doc = None, repr(e)
    out[key] = (st, doc, t0, time.monotonic())


async def main(a):
    srv = Server(a.tvsim, a.source, "--workers", "2").start()
    try:
        c = await harness.Client.open(srv)
        arrivals = []
        created = await c.create(vehicle_scenario(duration=3600),
                                 subscribe={"channels": ["t"], "rate": 50})
        sid = created["session"]

        def watch_frames():
            n = len(c.frames.get(sid, []))
            if n > watch_frames.n:
                arrivals.append(time.monotonic())
                watch_frames.n = n
            return False
        watch_frames.n = 0
        watcher = asyncio.ensure_future(harness.wait_until(watch_frames, 600, poll=0.005))
        check(await harness.wait_until(lambda: len(arrivals) > 20, 30), "frames flow")

        doc = big_scenario()
        validate_body = json.dumps(doc).encode()
        run_body = json.dumps({"scenario": doc}).encode()
        print("body: %.1f MB" % (len(validate_body) / 1e6))
        check(len(run_body) < 16 * 1024 * 1024, "the bodies are under the body limit")
        results = {}
        threads = [threading.Thread(target=post, args=(srv, path, body, results, i))
                   for i, (path, body) in enumerate(
                       [("/api/v1/validate", validate_body), ("/api/v1/runs", run_body)] * 3)]
        t_start = time.monotonic()
        for t in threads:
            t.start()
        # Health while the big bodies are in flight: each answered, and some answered
        # while a parse was still under way (after a body was sent, before its reply).
        health = []
        while any(t.is_alive() for t in threads):
            t0 = time.monotonic()
            st, _, h = await asyncio.get_event_loop().run_in_executor(
                None, lambda: srv.json("GET", "/api/v1/health", timeout=120))
            health.append((st, t0, time.monotonic()))
        for t in threads:
            t.join()
        t_end = time.monotonic()
        watcher.cancel()

        for i in range(len(threads)):
            st, d, _, _ = results[i]
            check(st == 400 and d["error"]["code"] == "bad_scenario"
                  and d["error"]["path"].endswith("/driver/steer")
                  and "100000" in d["error"]["message"],
                  "request %d: the table's size is refused after the parse: %s %r"
                  % (i, st, d and d.get("error")))
        check(all(h[0] == 200 for h in health) and health, "health answered: %r"
              % [h[0] for h in health][:10])
        during = [h for h in health for r in results.values() if r[2] < h[1] and h[2] < r[3]]
        check(during, "a health request was answered while a big body was being handled")
        slowest = max(h[2] - h[1] for h in health)
        window = [t for t in arrivals if t_start <= t <= t_end]
        gaps = [b - a_ for a_, b in zip(window, window[1:])]
        worst = max(gaps) if gaps else float("inf")
        print("big bodies: %.1f s for %d requests; worst frame gap %.3f s, slowest health "
              "%.3f s" % (t_end - t_start, len(threads), worst, slowest))
        check(len(window) > 10, "frames came while the bodies were handled: %d" % len(window))
        check(worst < GAP_BOUND_S * harness.TIME_SCALE,
              "the live session's worst frame gap while big bodies were parsed: %.3f s"
              % worst)

        # A small body is still answered normally.
        st, _, d = srv.json("POST", "/api/v1/validate", vehicle_scenario(duration=1))
        check(st == 200 and d.get("valid") is True, "a small validate: %s %r" % (st, d))
        st, _, d = srv.json("POST", "/api/v1/runs", {"scenario": vehicle_scenario(duration=0.2),
                                                     "colour": 1})
        check(st == 400 and d["error"]["code"] == "unknown_field"
              and d["error"]["path"] == "/colour", "a run body's unknown field: %s %r" % (st, d))
        await c.close()
        srv.stop()
    finally:
        srv.cleanup()

    # The queue of bodies waiting for a worker is bounded by --max-pending-runs.
    srv = Server(a.tvsim, a.source, "--workers", "1", "--max-pending-runs", "1").start()
    try:
        # Long enough to hold the worker through the checks on a loaded machine
        # (about 6 s on a quiet one; a straight hour took 0.08 s): ten hours at
        # 500 Hz with the steer creeping, under --max-run-samples.
        long_run = json.dumps({"scenario": vehicle_scenario(
            duration=36000, output={"rate": 500},
            driver={"initial_speed": 16.7, "steer": [[0, 0], [36000, 0.01]]})}).encode()
        results = {}
        busy = threading.Thread(target=post, args=(srv, "/api/v1/runs", long_run, results, 0))
        busy.start()
        # The one worker runs the long run; one body may wait; the next is refused.
        check(await harness.wait_until(
            lambda: srv.metrics().get("tvsim_workers_busy", 0) >= 1, 60),
            "the worker is busy with the long run")
        queued = threading.Thread(target=post, args=(srv, "/api/v1/validate", validate_body,
                                                     results, 1))
        queued.start()
        check(await harness.wait_until(
            lambda: srv.metrics().get("tvsim_rest_runs_waiting", 0) >= 1, 60),
            "a body waits for the worker")
        st, _, d = srv.json("POST", "/api/v1/validate", vehicle_scenario(duration=1))
        check(st == 429 and d["error"]["code"] == "queue_full",
              "beyond --max-pending-runs: 429 queue_full, got %s %r" % (st, d))
        srv.terminate()  # the long run stops at its next slice; the queued body is answered
        busy.join()
        queued.join()
        srv.stop()
    finally:
        srv.cleanup()


if __name__ == "__main__":
    harness.run(main, "test_big_bodies")
