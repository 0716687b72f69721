#!/usr/bin/python3
"""Job store benchmark: batch runs/s with 1 and 2 `tvsim worker` processes against
PostgreSQL and against SQLite, the claim/commit overhead per run, and the store's
share of the CPU. Prints figures; asserts nothing.

Each case: a fresh store, a server that runs no batch work itself (--batch-workers
0) and N worker processes of one thread each; one REST sweep of ten-second
`toyota_step_steer` runs, KPIs only; runs/s from the 202 to the batch's `done`.
- store calls per run: the wall time the workers spent in claim, check and commit
  calls, over the runs they stored (their exit line);
- CPU: user + system time of the workers, the server and (PostgreSQL) every
  process of the cluster, over the batch; the store's share is the cluster's (or,
  for SQLite, the time inside store calls, which run in the workers) over the total.
A last case runs 0.2 s runs with 2 workers, so that the store does as many claims
per second as it can be made to on this machine: PostgreSQL CPU per run there gives
the claims per second one database core can serve.

PostgreSQL runs as a private cluster (tests/server/pgcluster.py: initdb in a
temporary directory, loopback only, fsync off like the tests).

usage: bench/load/store.py --tvsim BUILD/server/tvsim [--runs 1500] [--short-runs 4000]
"""
import argparse
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
import urllib.request

HERE = os.path.dirname(os.path.abspath(__file__))
SOURCE = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, os.path.join(SOURCE, "tests", "server"))
import pgcluster  # noqa: E402

TICK = os.sysconf("SC_CLK_TCK")


def cpu_s(pid):
    try:
        with open("/proc/%d/stat" % pid) as f:
            fields = f.read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / TICK
    except OSError:
        return 0.0


def cluster_pids(data_dir):
    """The postmaster and its children (backends, walwriter, ...)."""
    with open(os.path.join(data_dir, "postmaster.pid")) as f:
        root = int(f.readline())
    pids = [root]
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open("/proc/%s/stat" % d) as f:
                    ppid = int(f.read().rsplit(")", 1)[1].split()[1])
                if ppid == root:
                    pids.append(int(d))
            except OSError:
                pass
    return pids


def http(port, method, path, body=None):
    data = json.dumps(body).encode() if body is not None else None
    req = urllib.request.Request("http://127.0.0.1:%d%s" % (port, path), data=data,
                                 method=method, headers={"Content-Type": "application/json"})
    with urllib.request.urlopen(req, timeout=120) as r:
        return json.loads(r.read())


def start_store(tvsim, backend, nworkers, cluster, tmp, key):
    """A fresh store, a server with no batch workers of its own, N worker processes."""
    if backend == "postgresql":
        uri = cluster.uri(cluster.database(key))
    else:
        uri = "sqlite:" + os.path.join(tempfile.mkdtemp(dir=tmp), "tvsim.db")
    srv = subprocess.Popen([tvsim, "serve", "--port", "0", "--store", uri, "--batch-workers", "0",
                            "--workers", "1", "--quiet", "--data-dir", os.path.join(tmp, "d"),
                            "--scenarios-dir", os.path.join(SOURCE, "scenarios")],
                           stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
    port = None
    for _ in range(20):
        m = re.search(r"http://[^:/]+:(\d+)/", srv.stdout.readline().decode())
        if m:
            port = int(m.group(1))
            break
    workers = []
    for k in range(nworkers):
        w = subprocess.Popen([tvsim, "worker", "--store", uri, "--workers", "1", "--id",
                              "bench-w%d" % k], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        w.stdout.readline()
        workers.append(w)
    return srv, port, workers


def stop_all(srv, workers):
    for w in workers:
        w.send_signal(signal.SIGTERM)
        w.communicate(timeout=120)
    srv.send_signal(signal.SIGTERM)
    srv.wait(60)


def kill_all(srv, workers):
    """Ends what is left of a case (after an error or Ctrl-C: nothing is left behind)."""
    for p in workers + [srv]:
        if p.poll() is None:
            p.kill()
            p.wait()


def run_case(tvsim, backend, nworkers, runs, base, cluster, tmp, rep=0):
    srv, port, workers = start_store(tvsim, backend, nworkers, cluster, tmp,
                                     "%s-%d-%d-%d" % (backend, nworkers, runs, rep))
    try:
        return measure_case(backend, nworkers, runs, base, cluster, srv, port, workers)
    finally:
        kill_all(srv, workers)


def measure_case(backend, nworkers, runs, base, cluster, srv, port, workers):
    pg_pids = cluster_pids(cluster.data) if backend == "postgresql" else []
    procs = [srv.pid] + [w.pid for w in workers]
    cpu0 = {p: cpu_s(p) for p in procs + pg_pids}
    grid = {"/driver/initial_speed": [10 + i * 0.001 for i in range(runs)]}
    t0 = time.time()
    doc = http(port, "POST", "/api/v1/batches", {"sweep": {"base": base, "grid": grid}})
    while True:
        st = http(port, "GET", "/api/v1/batches/" + doc["id"])
        if st["state"] == "done":
            break
        time.sleep(0.05)
    wall = time.time() - t0
    if backend == "postgresql":
        pg_pids = sorted(set(pg_pids) | set(cluster_pids(cluster.data)))
    cpu = {p: cpu_s(p) - cpu0.get(p, 0.0) for p in procs + pg_pids}
    per_run = []
    for w in workers:
        w.send_signal(signal.SIGTERM)
        err = w.communicate(timeout=120)[1].decode()
        m = re.search(r"stopped after (\d+) batch runs, ([\d.]+) ms of store calls", err)
        if m and int(m.group(1)):
            per_run.append((int(m.group(1)), float(m.group(2))))
    srv.send_signal(signal.SIGTERM)
    srv.wait(60)
    n = sum(k for k, _ in per_run)
    store_ms = sum(k * ms for k, ms in per_run) / n if n else 0.0
    w_cpu = sum(cpu[w.pid] for w in workers)
    s_cpu = cpu[srv.pid]
    p_cpu = sum(cpu[p] for p in pg_pids)
    total = w_cpu + s_cpu + p_cpu
    store_cpu = p_cpu if backend == "postgresql" else store_ms * 1e-3 * runs
    return {"backend": backend, "workers": nworkers, "runs": runs, "wall_s": wall,
            "runs_per_s": runs / wall, "store_ms_per_run": store_ms,
            "worker_cpu_s": w_cpu, "server_cpu_s": s_cpu, "store_cpu_s": p_cpu,
            "store_share": store_cpu / total if total else 0.0,
            "store_cpu_ms_per_run": 1e3 * store_cpu / runs}


FIGURES = ("wall_s", "runs_per_s", "store_ms_per_run", "worker_cpu_s", "server_cpu_s",
           "store_cpu_s", "store_share", "store_cpu_ms_per_run", "load")


def loadavg():
    return float(open("/proc/loadavg").read().split()[0])


def cancel_case(tvsim, nworkers, runs, base, cluster, tmp, key):
    """A cancel of a batch the workers are running: seconds from sending the DELETE
    until the batch reads `cancelled` (no run of it running on any worker)."""
    srv, port, workers = start_store(tvsim, "postgresql", nworkers, cluster, tmp, key)
    try:
        grid = {"/driver/initial_speed": [10 + i * 0.001 for i in range(runs)]}
        doc = http(port, "POST", "/api/v1/batches", {"sweep": {"base": base, "grid": grid}})
        while http(port, "GET", "/api/v1/batches/" + doc["id"])["done"] < 2 * nworkers:
            time.sleep(0.005)
        t0 = time.time()
        at = http(port, "DELETE", "/api/v1/batches/" + doc["id"])
        while True:
            st = http(port, "GET", "/api/v1/batches/" + doc["id"])
            if st["state"] == "cancelled":
                break
            time.sleep(0.002)
        return {"cancel_s": time.time() - t0, "claimed_at_cancel": at["running"],
                "stored_after": st["done"] - at["done"], "load": loadavg()}
    finally:
        stop_all(srv, workers)
        kill_all(srv, workers)


def run_wall_s(tvsim, base, tmp):
    """Wall seconds of one run of `base` by `tvsim run` (KPIs only), for scale."""
    path = os.path.join(tmp, "one.json")
    with open(path, "w") as f:
        json.dump(base, f)
    t0 = time.time()
    subprocess.run([tvsim, "run", path, "--kpi"], capture_output=True, timeout=600)
    return time.time() - t0


def median(xs):
    xs = sorted(xs)
    n = len(xs)
    return xs[n // 2] if n % 2 else 0.5 * (xs[n // 2 - 1] + xs[n // 2])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--tvsim", required=True)
    ap.add_argument("--runs", type=int, default=1500)
    ap.add_argument("--short-runs", type=int, default=4000)
    ap.add_argument("--repeat", type=int, default=5,
                    help="repetitions of each case; the table gives medians (min-max of runs/s)")
    ap.add_argument("--cancel-repeat", type=int, default=7,
                    help="repetitions of each cancel case (0: none)")
    ap.add_argument("--json", help="write every repetition's figures to this file")
    a = ap.parse_args()
    with open(os.path.join(SOURCE, "scenarios", "toyota_step_steer.json")) as f:
        step = json.load(f)
    short = {"mode": "vehicle", "vehicle": "toyota_new_ev", "duration": 0.2,
             "driver": {"initial_speed": 16.7}}
    # A long run for the cancel: a run in progress is not cut short, so the cancel
    # takes up to one run's time; 300 simulated seconds make that visible.
    long_run = dict(step, duration=300.0)
    print("load average before: %s" % open("/proc/loadavg").read().split()[:3])
    print("cores: %d" % os.cpu_count())
    cluster = pgcluster.Cluster().init()
    tmp = tempfile.mkdtemp(prefix="tvsim-store-bench-")
    cases = [("sqlite", 1, a.runs, step, "ten-second step steer"),
             ("sqlite", 2, a.runs, step, "ten-second step steer"),
             ("postgresql", 1, a.runs, step, "ten-second step steer"),
             ("postgresql", 2, a.runs, step, "ten-second step steer"),
             ("postgresql", 2, a.short_runs, short, "0.2 s runs"),
             ("sqlite", 2, a.short_runs, short, "0.2 s runs")]
    reps = {i: [] for i in range(len(cases))}
    cancels = {"ten-second step steer": [], "300 s step steer": []}
    try:
        # Interleaved repetitions, so a change of the machine's load spreads over every case.
        for k in range(a.repeat):
            for i, (backend, n, runs, base, note) in enumerate(cases):
                r = run_case(a.tvsim, backend, n, runs, base, cluster, tmp, k)
                r["load"] = loadavg()
                reps[i].append(r)
                print("  rep %d %-10s %d %5d runs %8.1f runs/s, worker CPU %.2f ms/run, store "
                      "calls %.3f ms/run, store CPU %.3f ms/run (%.1f%%), load %.1f %s"
                      % (k + 1, backend, n, runs, r["runs_per_s"], 1e3 * r["worker_cpu_s"] / runs,
                         r["store_ms_per_run"], r["store_cpu_ms_per_run"],
                         100 * r["store_share"], r["load"], note), flush=True)
        for k in range(a.cancel_repeat):
            for note, base, runs in (("ten-second step steer", step, a.runs),
                                     ("300 s step steer", long_run, 200)):
                c = cancel_case(a.tvsim, 2, runs, base, cluster, tmp, "cancel-%d-%d" % (k, runs))
                cancels[note].append(c)
                print("  cancel %d %-22s %.3f s load %.1f" % (k + 1, note, c["cancel_s"], c["load"]),
                      flush=True)
        long_wall = run_wall_s(a.tvsim, long_run, tmp) if a.cancel_repeat else 0.0
    finally:
        cluster.cleanup()
        subprocess.run(["rm", "-rf", tmp])
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"cases": [[c[0], c[1], c[2], c[4]] for c in cases],
                       "repetitions": [reps[i] for i in range(len(cases))],
                       "cancel": cancels}, f, indent=1)
    print("medians of %d repetitions:" % a.repeat)
    print("%-10s %7s %6s %8s %10s %13s %12s %9s %9s %9s %11s %12s %5s" % (
        "store", "workers", "runs", "wall s", "runs/s", "(min-max)", "store ms/run", "worker s",
        "server s", "store s", "store share", "store CPU ms/run", "load"))
    for i, (backend, n, runs, base, note) in enumerate(cases):
        rs = reps[i]
        m = {key: median([float(r[key]) for r in rs]) for key in FIGURES}
        lo, hi = min(r["runs_per_s"] for r in rs), max(r["runs_per_s"] for r in rs)
        print("%-10s %7d %6d %8.2f %10.1f %13s %12.3f %9.2f %9.2f %9.2f %10.1f%% %12.3f %5.1f %s" % (
            backend, n, runs, m["wall_s"], m["runs_per_s"], "%.0f-%.0f" % (lo, hi),
            m["store_ms_per_run"], m["worker_cpu_s"], m["server_cpu_s"], m["store_cpu_s"],
            100 * m["store_share"], m["store_cpu_ms_per_run"], m["load"], note))
    for note, cs in cancels.items():
        if cs:
            ts = [c["cancel_s"] for c in cs]
            print("cancel, 2 PostgreSQL workers, %s: DELETE to `cancelled` median %.3f s "
                  "(min %.3f, max %.3f, %d times, load median %.1f)"
                  % (note, median(ts), min(ts), max(ts), len(ts), median([c["load"] for c in cs])))
    if a.cancel_repeat:
        print("one 300 s step-steer run alone (tvsim run): %.2f s of wall time" % long_wall)
    print("load average after: %s" % open("/proc/loadavg").read().split()[:3])


if __name__ == "__main__":
    main()
