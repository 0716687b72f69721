"""Faults of a shared PostgreSQL job store (issue 10 section 4), against a private
cluster on loopback:

- two `tvsim worker`s and one server (which runs no batch work itself); a 2,000-run
  batch; one worker SIGKILLed mid-batch: every run's result is there exactly once and
  the KPIs equal a single-machine (SQLite) run of the same batch;
- a cancel reaches the runs the workers have claimed: at most the run in progress on
  each worker thread finishes after it (the time it takes is printed);
- the server SIGKILLed mid-batch and started again: the batch completes;
- the store stopped mid-batch and started again: clients get 503 store_unavailable
  (never a 404) while it is away, and the batch completes.

Every wait polls the REST API (or the store) until a condition holds, with a deadline
of minutes; nothing waits a fixed time."""
import asyncio
import os
import signal
import subprocess
import time

import harness
from harness import check

LEASE = "3"  # seconds: short, so the dead worker's runs come back soon


def base(duration):
    return {"mode": "vehicle", "vehicle": "toyota_new_ev", "duration": duration,
            "driver": {"initial_speed": 16.7, "steer": [[0, 0], [0.1, 0], [0.2, 0.02]]}}


def sweep(n, duration=0.5):
    return {"sweep": {"base": base(duration),
                      "grid": {"/driver/initial_speed": [10 + i * 0.005 for i in range(n)]}}}


def wait_until(what, fn, timeout=240.0, every=0.05):
    deadline = time.time() + timeout
    last = None
    while time.time() < deadline:
        last = fn()
        if last:
            return last
        time.sleep(every)
    check(False, "timed out after %.0f s waiting for %s (last: %r)" % (timeout, what, last))
    return None


def status(srv, bid):
    st, _, doc = srv.json("GET", "/api/v1/batches/" + bid)
    return doc if st == 200 else None


def wait_done(srv, bid, timeout=300.0):
    return wait_until("batch %s to finish" % bid,
                      lambda: (lambda d: d if d and d["state"] in ("done", "cancelled") else None)(
                          status(srv, bid)), timeout)


def kpis_by_index(srv, bid):
    st, _, res = srv.json("GET", "/api/v1/batches/%s/results" % bid)
    check(st == 200, "results: %r" % st)
    rows = (res or {}).get("results", [])
    return [r["index"] for r in rows], {r["index"]: r.get("kpis") for r in rows}, rows


class Worker:
    def __init__(self, tvsim, uri, wid, threads=1):
        self.id = wid
        self.proc = subprocess.Popen(
            [tvsim, "worker", "--store", uri, "--workers", str(threads), "--lease", LEASE,
             "--id", wid], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        line = self.proc.stdout.readline().decode()
        if "tvsim worker:" not in line:
            raise RuntimeError("worker did not start: %r %s" % (line, self.proc.stderr.read()))

    def kill(self):
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(60)

    def stop(self):
        """SIGTERM: finishes the runs in progress and exits 0."""
        if self.proc.poll() is not None:
            return self.proc.returncode
        self.proc.send_signal(signal.SIGTERM)
        try:
            code = self.proc.wait(120)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            code = self.proc.wait()
        err = self.proc.stderr.read().decode(errors="replace")
        check(code == 0, "worker %s exit status %r after SIGTERM: %s" % (self.id, code, err[-2000:]))
        for mark in harness.SANITIZER_MARKS:
            check(mark not in err, "sanitizer report in worker stderr:\n%s" % err[-4000:])
        return code


def workers_seen(srv):
    st, _, h = srv.json("GET", "/api/v1/health")
    return {w["id"]: w for w in (h or {}).get("worker_processes", [])} if st == 200 else {}


async def worker_kill(a, ref_kpis):
    pg = harness.pg_cluster()
    srv = harness.Server(a.tvsim, a.source, "--batch-workers", "0", "--lease", LEASE).start()
    w1 = w2 = None
    try:
        w1 = Worker(a.tvsim, srv.store_uri, "w1")
        w2 = Worker(a.tvsim, srv.store_uri, "w2")
        seen = wait_until("both workers in /api/v1/health",
                          lambda: (lambda s: s if "w1" in s and "w2" in s else None)(
                              workers_seen(srv)), 60)
        if seen:
            w = seen["w1"]
            check(w["kind"] == "worker" and w["host"] and "runs_per_s" in w
                  and w["last_heartbeat_s"] < 30, "health lists the worker: %r" % w)
        st, _, h = srv.json("GET", "/api/v1/health")
        check(h["store"]["backend"] == "postgresql" and h["store"]["reachable"] is True
              and "queue_depth" in h["store"], "health reports the store: %r" % h.get("store"))
        st, _, doc = srv.json("POST", "/api/v1/batches", sweep(2000))
        check(st == 202, "2000-run batch accepted: %r %r" % (st, doc))
        bid = doc["id"]
        wait_until("200 runs done", lambda: (status(srv, bid) or {}).get("done", 0) >= 200)
        m = srv.metrics()
        check(any(k.startswith("tvsim_worker_runs_per_second{id=\"w1\"") for k in m),
              "metrics list the workers' runs/s")
        w1.kill()
        done_at_kill = status(srv, bid)["done"]
        final = wait_done(srv, bid)
        check(final and final["state"] == "done" and final["done"] == 2000 and final["failed"] == 0,
              "the batch completes after a worker is killed: %r" % final)
        idx, kpis, rows = kpis_by_index(srv, bid)
        check(idx == list(range(2000)), "every result exactly once (%d rows, %d unique)"
              % (len(idx), len(set(idx))))
        same = sum(1 for i in idx if kpis[i] == ref_kpis.get(i))
        check(same == 2000, "KPIs equal to the single-machine run: %d of 2000" % same)
        stored = int(pg.psql(srv.store_db, "SELECT count(*) FROM runs WHERE batch_id='%s' AND "
                             "result IS NOT NULL" % bid))
        released = int(pg.psql(srv.store_db, "SELECT count(*) FROM runs WHERE batch_id='%s' AND "
                               "attempts > 1" % bid))
        check(stored == 2000, "2000 stored results: %d" % stored)
        print("worker kill: killed w1 at %d/2000 done; %d runs were leased again after its "
              "lease expired; all 2000 stored once, KPIs identical" % (done_at_kill, released))
        check(released >= 1, "the killed worker's leased runs were claimed again: %d" % released)

        # Cancel: claimed runs check their batch before they start.
        w3 = Worker(a.tvsim, srv.store_uri, "w3")
        try:
            st, _, doc = srv.json("POST", "/api/v1/batches", sweep(400, duration=10))
            bid = doc["id"]
            wait_until("10 long runs done", lambda: (status(srv, bid) or {}).get("done", 0) >= 10)
            t0 = time.time()
            st, _, at_cancel = srv.json("DELETE", "/api/v1/batches/" + bid)
            check(st == 200, "cancel: %r %r" % (st, at_cancel))
            final = wait_until("the cancel to reach the workers",
                               lambda: (lambda d: d if d and d["state"] == "cancelled" else None)(
                                   status(srv, bid)), 120, every=0.005)
            dt = time.time() - t0
            if final:
                # Results are stored per claimed chunk, so runs computed before the cancel
                # may be stored after it; but no queued run may start after it.
                check(final["done"] - at_cancel["done"] <= at_cancel["running"],
                      "no queued run started after the cancel: %d done then %d, %d claimed"
                      % (at_cancel["done"], final["done"], at_cancel["running"]))
                check(final["done"] + final["cancelled"] == 400, "every run accounted: %r" % final)
                print("cancel: reached all running work in %.3f s (%d runs were claimed; "
                      "%d of them were cancelled before they started, %d stored after)"
                      % (dt, at_cancel["running"], final["cancelled"] - at_cancel["cancelled"],
                         final["done"] - at_cancel["done"]))
        finally:
            w3.stop()
        w2.stop()
        srv.stop()
    finally:
        for w in (w1, w2):
            if w and w.proc.poll() is None:
                w.proc.kill()
        srv.cleanup()


async def server_restart(a):
    srv = harness.Server(a.tvsim, a.source, "--workers", "2", "--lease", LEASE).start()
    data_dir = srv.data_dir
    try:
        st, _, doc = srv.json("POST", "/api/v1/batches", sweep(1000))
        bid = doc["id"]
        wait_until("100 runs done", lambda: (status(srv, bid) or {}).get("done", 0) >= 100)
        srv.proc.send_signal(signal.SIGKILL)
        srv.proc.wait(60)
        srv.proc = None
        srv2 = harness.Server(a.tvsim, a.source, "--workers", "2", "--lease", LEASE,
                              data_dir=data_dir).start()
        try:
            final = wait_done(srv2, bid)
            check(final and final["state"] == "done" and final["done"] == 1000,
                  "the batch completes after the server was killed: %r" % final)
            idx, _, rows = kpis_by_index(srv2, bid)
            check(idx == list(range(1000)) and all(r.get("kpis") for r in rows),
                  "every result once after a server kill: %d rows" % len(idx))
            srv2.stop()
        finally:
            srv2.cleanup()
    finally:
        srv.cleanup()


async def store_restart(a):
    pg = harness.pg_cluster()
    srv = harness.Server(a.tvsim, a.source, "--workers", "2", "--lease", LEASE).start()
    w = None
    try:
        w = Worker(a.tvsim, srv.store_uri, "w-store")
        st, _, doc = srv.json("POST", "/api/v1/batches", sweep(1000))
        bid = doc["id"]
        wait_until("100 runs done", lambda: (status(srv, bid) or {}).get("done", 0) >= 100)
        pg.stop("immediate")
        seen = []

        def away():
            st, _, doc = srv.json("GET", "/api/v1/batches/" + bid)
            seen.append((st, ((doc or {}).get("error") or {}).get("code")))
            _, _, h = srv.json("GET", "/api/v1/health")
            n503 = sum(1 for s in seen if s[0] == 503)
            return n503 >= 3 and h.get("status") == "degraded" and \
                h["store"]["reachable"] is False
        wait_until("503s and a degraded health while the store is away", away, 120)
        st, _, doc = srv.json("POST", "/api/v1/batches", sweep(2))
        check(st == 503 and doc["error"]["code"] == "store_unavailable",
              "a new batch while the store is away is 503: %r %r" % (st, doc))
        check(all(s in ((200, None), (503, "store_unavailable")) for s in seen),
              "only 200 or 503 store_unavailable while the store is away: %r"
              % sorted(set(seen)))
        pg.start()

        last = {}

        def back():
            st, _, doc = srv.json("GET", "/api/v1/batches/" + bid)
            seen.append((st, ((doc or {}).get("error") or {}).get("code")))
            last["doc"] = doc
            return doc if st == 200 and doc["state"] == "done" else None
        final = wait_until("the batch to finish after the store came back", back, 300)
        if not final:
            print("last status: %r; runs: %s" % (last.get("doc"), pg.psql(
                srv.store_db, "SELECT state, worker_id, lease_until - extract(epoch from now()), "
                "count(*) FROM runs GROUP BY 1, 2, 3 ORDER BY 4 DESC LIMIT 10")))
        check(not any(s[0] == 404 for s in seen), "never a 404: %r" % sorted(set(seen)))
        check(final and final["done"] == 1000 and final["failed"] == 0,
              "the batch completes after a store restart: %r" % final)
        idx, _, rows = kpis_by_index(srv, bid)
        check(idx == list(range(1000)) and all(r.get("kpis") for r in rows),
              "every result once after a store restart: %d rows" % len(idx))
        print("store restart: %d requests answered 503 store_unavailable while it was away, "
              "none 404; batch complete" % sum(1 for s in seen if s[0] == 503))
        w.stop()
        srv.stop()
    finally:
        if w and w.proc.poll() is None:
            w.proc.kill()
        srv.cleanup()


async def main(a):
    # The reference: the same batch on one machine with the embedded store.
    ref = harness.Server(a.tvsim, a.source, store="sqlite").start()
    try:
        st, _, doc = ref.json("POST", "/api/v1/batches", sweep(2000))
        wait_done(ref, doc["id"])
        _, ref_kpis, _ = kpis_by_index(ref, doc["id"])
        ref.stop()
    finally:
        ref.cleanup()
    await worker_kill(a, ref_kpis)
    await server_restart(a)
    await store_restart(a)


harness.run(main, "test_pg_faults", timeout=560)
