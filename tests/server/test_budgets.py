"""Budgets on a run's work (issue 11, finding 3): samples per run, trace bytes per
request, wall and CPU seconds per run, each an option whose name the error gives; a
POST /runs whose client goes away is cancelled; SIGTERM stops a long run."""
import asyncio
import json
import socket
import time

from harness import Server, check, run, vehicle_scenario

# The request: traces at 1e5 Hz for 36,000 s (3.6e9 samples).
HUGE = {"scenario": vehicle_scenario(duration=36000.0), "traces": True, "sample_rate": 100000}
# A long KPI-only run: hours of work at the default rate, nothing to keep. A
# coasting car takes huge solver steps and output is cheap, so 1 ms steps keep it
# long (3.6e7 steps) however fast the core gets.
LONG = {"scenario": vehicle_scenario(duration=36000.0, solver={"max_step": 0.001})}


def wait_for(cond, what, timeout=60.0):
    """Polls cond() until it holds (a generous bound, not a timing assertion)."""
    deadline = time.time() + timeout
    while time.time() < deadline:
        if cond():
            return True
        time.sleep(0.05)
    check(False, "timed out waiting for " + what)
    return False


def metric(srv, name):
    return srv.metrics().get(name, 0.0)


def raw_post(srv, path, doc):
    """Sends a POST and returns the socket without reading the reply."""
    body = json.dumps(doc).encode()
    s = socket.create_connection(("127.0.0.1", srv.port), timeout=30)
    s.sendall(b"POST %s HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
              b"Content-Length: %d\r\n\r\n" % (path.encode(), len(body)) + body)
    return s


def budget_error(srv, body, option):
    status, _, doc = srv.json("POST", "/api/v1/runs", body, timeout=120)
    err = (doc or {}).get("error", {})
    check(status == 422 and err.get("code") == "budget_exceeded",
          "%s: want 422 budget_exceeded, got %s %r" % (option, status, doc))
    check(option in err.get("message", ""),
          "the error names %s: %r" % (option, err.get("message")))


async def main(a):
    srv = Server(a.tvsim, a.source).start()
    try:
        # Samples per run: refused before any work, naming the option.
        budget_error(srv, HUGE, "--max-run-samples")
        # Trace bytes: every channel at 1 kHz for an hour is gigabytes of doubles.
        budget_error(srv, {"scenario": vehicle_scenario(duration=3600.0), "traces": True,
                           "sample_rate": 1000}, "--max-trace-bytes")
        # The server is still fine and runs a small request.
        status, _, doc = srv.json("POST", "/api/v1/runs",
                                  {"scenario": vehicle_scenario(duration=0.5)})
        check(status == 200 and "kpis" in (doc or {}), "a small run after the refusals: %s" % status)

        # A client that hangs up: its run is cancelled, the worker is free again.
        s = raw_post(srv, "/api/v1/runs", LONG)
        wait_for(lambda: metric(srv, "tvsim_workers_busy") >= 1, "the long run to start")
        s.close()
        wait_for(lambda: metric(srv, 'tvsim_runs_total{outcome="cancelled"}') >= 1,
                 "the abandoned run to be cancelled")
        wait_for(lambda: metric(srv, "tvsim_workers_busy") == 0, "the worker to be free")

        # SIGTERM with a long run in flight: the server stops, it does not wait hours.
        s = raw_post(srv, "/api/v1/runs", LONG)
        wait_for(lambda: metric(srv, "tvsim_workers_busy") >= 1, "the second long run to start")
        srv.stop(timeout=60)
        s.close()
    finally:
        srv.cleanup()

    # Wall and CPU seconds per run, each its own option.
    for option in ("--max-run-wall", "--max-run-cpu"):
        srv = Server(a.tvsim, a.source, option, "1").start()
        try:
            budget_error(srv, LONG, option)
            srv.stop()
        finally:
            srv.cleanup()


if __name__ == "__main__":
    run(main, "test_budgets")
