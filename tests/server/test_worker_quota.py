"""The per-key CPU quota counts batch runs done by separate `tvsim worker` processes
(issue 11): the server has no batch workers of its own, a `tvsim worker` on the same
store runs a key's batch and stores each run's CPU seconds with its result; once
they pass --key-cpu-per-hour the key's next POST /runs and POST /batches get 429
quota_exceeded naming the quota, while another key is unaffected. Runs against both
store backends (server.pg.test_worker_quota)."""
import os
import subprocess
import time

import harness
from harness import Server, check, vehicle_scenario
from test_auth import add_key, bearer

QUOTA_S = 1.0


def store_uri(srv):
    return srv.store_uri or "sqlite:" + os.path.join(srv.data_dir, "tvsim.db")


def stored_cpu(srv, bid):
    """CPU seconds stored with the batch's runs, read from the store itself."""
    if srv.store == "postgresql":
        return float(harness.PG.psql(srv.store_db, "SELECT COALESCE(sum(cpu_s), 0) FROM runs "
                                                   "WHERE batch_id='%s'" % bid).strip())
    import sqlite3
    db = sqlite3.connect(os.path.join(srv.data_dir, "tvsim.db"))
    try:
        return db.execute("SELECT COALESCE(sum(cpu_s), 0) FROM runs WHERE batch_id=?",
                          (bid,)).fetchone()[0]
    finally:
        db.close()


async def main(a):
    srv = Server(a.tvsim, a.source, "--batch-workers", "0", "--key-cpu-per-hour", str(QUOTA_S))
    srv.start()
    worker = None
    try:
        ci = add_key(srv, "ci", "runner")
        lab = add_key(srv, "lab", "runner")
        # Batches of 6 runs of an hour of simulated time, done elsewhere, until their
        # stored CPU seconds pass the quota: as many as it takes on a fast core, at
        # most 40 (each batch is several tens of ms of CPU at least).
        body = {"sweep": {"base": vehicle_scenario(duration=3600.0),
                          "grid": {"/driver/initial_speed": [10 + i for i in range(6)]}}}
        worker = subprocess.Popen([a.tvsim, "worker", "--store", store_uri(srv), "--workers", "2",
                                   "--id", "w-quota"], stdout=subprocess.DEVNULL,
                                  stderr=subprocess.PIPE)
        cpu, batches = 0.0, 0
        while cpu <= QUOTA_S and batches < 40:
            st, _, doc = srv.json("POST", "/api/v1/batches", body, headers=bearer(ci))
            check(st == 202, "batch %d is accepted: %s %r" % (batches, st, doc))
            if st != 202:
                break
            bid = doc["id"]
            batches += 1

            def status():
                s, _, d = srv.json("GET", "/api/v1/batches/" + bid, headers=bearer(ci))
                return d if s == 200 else {}
            check(await harness.wait_until(lambda: status().get("state") == "done", 240, poll=0.2),
                  "the worker finished batch %d: %r" % (batches, status()))
            got = stored_cpu(srv, bid)
            check(got > 0, "each batch's runs have CPU seconds stored: %r" % got)
            if got <= 0:
                break
            cpu += got
        t_done = time.monotonic()
        print("%d batches; their runs' CPU seconds in the store: %.2f" % (batches, cpu))
        check(cpu > QUOTA_S, "the stored CPU seconds pass the quota (%.2f s in all)" % cpu)

        st, _, doc = srv.json("POST", "/api/v1/runs", {"scenario": vehicle_scenario(duration=0.2)},
                              headers=bearer(ci))
        check(st == 429 and doc["error"]["code"] == "quota_exceeded"
              and "key-cpu-per-hour" in doc["error"]["message"] and '"ci"' in doc["error"]["message"],
              "a run of the key after the worker's runs: %s %r" % (st, doc))
        st, _, doc = srv.json("POST", "/api/v1/batches", body, headers=bearer(ci))
        check(st == 429 and doc["error"]["code"] == "quota_exceeded",
              "a batch of the key: %s %r" % (st, doc))
        st, _, doc = srv.json("POST", "/api/v1/runs", {"scenario": vehicle_scenario(duration=0.2)},
                              headers=bearer(lab))
        check(st == 200, "another key still runs: %s %r" % (st, doc))

        # Health's runs_per_s is over the last minute: a heartbeat 2 s after the
        # batch ended still shows the worker's rate (not the idle last interval's 0).
        seen = {}

        def late_beat():
            s, _, h = srv.json("GET", "/api/v1/health")
            for w in (h or {}).get("worker_processes", []):
                if w["id"] == "w-quota" and w["last_heartbeat_s"] is not None and \
                        time.monotonic() - w["last_heartbeat_s"] > t_done + 2.0:
                    seen.update(w)
                    return True
            return False
        check(await harness.wait_until(late_beat, 60, poll=0.25), "a later heartbeat of the worker")
        check(seen.get("runs_done", 0) >= 6 and (seen.get("runs_per_s") or 0) > 0,
              "the worker's runs/s right after its batch is not 0: %r" % seen)
    finally:
        if worker:
            worker.terminate()
            try:
                err = worker.communicate(timeout=120)[1].decode(errors="replace")
            except subprocess.TimeoutExpired:
                worker.kill()
                err = worker.communicate()[1].decode(errors="replace")
            check(worker.returncode == 0, "the worker exits 0 on SIGTERM: %s %s"
                  % (worker.returncode, err[-2000:]))
            for mark in harness.SANITIZER_MARKS:
                check(mark not in err, "sanitizer report in the worker's stderr:\n%s" % err[-4000:])
        srv.stop()
        srv.cleanup()


if __name__ == "__main__":
    harness.run(main, "test_worker_quota")
