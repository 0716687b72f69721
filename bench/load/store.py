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


def run_case(tvsim, backend, nworkers, runs, base, cluster, tmp):
    if backend == "postgresql":
        uri = cluster.uri(cluster.database("%s-%d-%d" % (backend, nworkers, runs)))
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


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--tvsim", required=True)
    ap.add_argument("--runs", type=int, default=1500)
    ap.add_argument("--short-runs", type=int, default=4000)
    a = ap.parse_args()
    with open(os.path.join(SOURCE, "scenarios", "toyota_step_steer.json")) as f:
        step = json.load(f)
    short = {"mode": "vehicle", "vehicle": "toyota_new_ev", "duration": 0.2,
             "driver": {"initial_speed": 16.7}}
    print("load average before: %s" % open("/proc/loadavg").read().split()[:3])
    print("cores: %d" % os.cpu_count())
    cluster = pgcluster.Cluster().init()
    tmp = tempfile.mkdtemp(prefix="tvsim-store-bench-")
    rows = []
    try:
        for backend in ("sqlite", "postgresql"):
            for n in (1, 2):
                rows.append(run_case(a.tvsim, backend, n, a.runs, step, cluster, tmp))
        rows.append(dict(run_case(a.tvsim, "postgresql", 2, a.short_runs, short, cluster, tmp),
                         note="0.2 s runs"))
        rows.append(dict(run_case(a.tvsim, "sqlite", 2, a.short_runs, short, cluster, tmp),
                         note="0.2 s runs"))
    finally:
        cluster.cleanup()
        subprocess.run(["rm", "-rf", tmp])
    print("%-10s %7s %6s %8s %10s %12s %9s %9s %9s %11s %12s" % (
        "store", "workers", "runs", "wall s", "runs/s", "store ms/run", "worker s", "server s",
        "store s", "store share", "store CPU ms/run"))
    for r in rows:
        print("%-10s %7d %6d %8.2f %10.1f %12.3f %9.2f %9.2f %9.2f %10.1f%% %12.3f %s" % (
            r["backend"], r["workers"], r["runs"], r["wall_s"], r["runs_per_s"],
            r["store_ms_per_run"], r["worker_cpu_s"], r["server_cpu_s"], r["store_cpu_s"],
            100 * r["store_share"], r["store_cpu_ms_per_run"], r.get("note", "ten-second step steer")))
    print("load average after: %s" % open("/proc/loadavg").read().split()[:3])


if __name__ == "__main__":
    main()
