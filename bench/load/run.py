#!/usr/bin/python3
"""Load benchmark of `tvsim serve`. Prints figures; asserts nothing.

1. Live sessions: for N = 100, 200, 400, ... real-time sessions at 50 frames/s
   (loadgen.c, a C libwebsockets client), a fresh server per step; reports the
   99th-percentile frame lateness, the server's CPU and RSS (total and per session),
   and the largest N whose p99 lateness stays under 50 ms.
2. Batch throughput: ten-second step-steer runs (scenarios/toyota_step_steer.json),
   KPIs only, submitted as one REST sweep; reports runs per second from 202 to done.

usage: bench/load/run.py --tvsim BUILD/server/tvsim [--loadgen BIN] [--max-n 3000]
                         [--seconds 6] [--runs 5000] [--workers N] [--start-n 100]
                         [--encodings json,f32]
Live sessions run once per frame encoding (subscribe "encoding": json text, or
binary f32/f64 rows); a server without binary frames gets json only.
The loadgen is compiled on the fly with cc when --loadgen is not given
(needs libwebsockets-dev). Run it on an otherwise idle machine: the load generator
shares the cores with the server, so the figures are a lower bound.
"""
import argparse
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import urllib.request

HERE = os.path.dirname(os.path.abspath(__file__))
SOURCE = os.path.dirname(os.path.dirname(HERE))


def start_server(tvsim, tmp, extra=()):
    data = tempfile.mkdtemp(dir=tmp)
    limits = ["--max-sessions", "100000", "--max-conn-sessions", "1000"]
    if has_option(tvsim, "--max-sessions-per-addr"):  # the per-address limits (issue 11)
        limits += ["--max-sessions-per-addr", "100000", "--max-conns-per-addr", "10000"]
    proc = subprocess.Popen([tvsim, "serve", "--port", "0", "--data-dir", data, "--quiet"] +
                            limits + ["--scenarios-dir", os.path.join(SOURCE, "scenarios")] +
                            list(extra),
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
    port = None
    for _ in range(20):
        line = proc.stdout.readline().decode()
        m = re.search(r"http://[^:/]+:(\d+)/", line)
        if m:
            port = int(m.group(1))
            break
    if not port:
        proc.kill()
        raise SystemExit("the server did not start")
    return proc, port


def has_option(tvsim, option):
    out = subprocess.run([tvsim, "serve", "--help"], capture_output=True, text=True)
    return option in out.stdout + out.stderr


def has_binary_frames(tvsim):
    """Whether this server sends binary frames (docs/protocol.md, frame_binary): its
    binary holds their magic."""
    with open(tvsim, "rb") as f:
        return b"TVSF" in f.read()


def stop_server(proc):
    proc.send_signal(signal.SIGTERM)
    try:
        proc.wait(timeout=60)
    except subprocess.TimeoutExpired:
        proc.kill()


def build_loadgen(tmp):
    out = os.path.join(tmp, "loadgen")
    subprocess.check_call(["cc", "-O2", "-o", out, os.path.join(HERE, "loadgen.c"),
                           "-lwebsockets", "-lm"])
    return out


def parse_kv(line):
    return {k: v for k, v in (kv.split("=", 1) for kv in line.split() if "=" in kv)}


def live(args, tmp, loadgen, encoding):
    print("== live sessions: real time, %d frames/s, channels t, yaw_rate, vx, %s frames"
          % (args.rate, encoding))
    print("%6s %9s %9s %9s %10s %9s %11s %12s %6s" % ("N", "p50 ms", "p99 ms", "max ms",
                                                      "samples/s", "CPU %", "RSS MiB",
                                                      "KiB/session", "load"))
    best = 0
    n = args.start_n
    while n <= args.max_n:
        proc, port = start_server(args.tvsim, tmp, ["--workers", str(args.workers)]
                                  if args.workers else [])
        try:
            out = subprocess.run([loadgen, "--port", str(port), "--sessions", str(n),
                                  "--rate", str(args.rate), "--seconds", str(args.seconds),
                                  "--warmup", "5", "--server-pid", str(proc.pid)] +
                                 (["--encoding", encoding] if encoding != "json" else []),
                                 capture_output=True, text=True, timeout=300).stdout
        finally:
            stop_server(proc)
        r = parse_kv(out.strip().splitlines()[-1] if out.strip() else "")
        if not r:
            print("%6d  loadgen failed" % n)
            break
        p99 = float(r["p99_ms"])
        rss = int(r["server_rss_kib"])
        ok = p99 < 50.0 and int(r["created"]) == n and float(r["samples_per_session_s"]) > 90
        print("%6d %9s %9s %9s %10s %9s %11.0f %12.0f %6.1f%s" % (
            n, r["p50_ms"], r["p99_ms"], r["max_ms"], r["samples_per_session_s"],
            r["server_cpu_pct"], rss / 1024.0, rss / n, os.getloadavg()[0],
            "" if ok else "  <- over"))
        sys.stdout.flush()
        if not ok:
            break
        best = n
        n = n * 2 if n < 400 else n + args.step
    print("largest N with p99 frame lateness < 50 ms (%s frames): %d sessions" % (encoding, best))
    return best


def http(port, method, path, body=None):
    req = urllib.request.Request("http://127.0.0.1:%d%s" % (port, path), method=method,
                                 data=json.dumps(body).encode() if body is not None else None,
                                 headers={"Content-Type": "application/json"})
    with urllib.request.urlopen(req, timeout=600) as r:
        return r.status, json.loads(r.read())


def batch(args, tmp):
    with open(os.path.join(SOURCE, "scenarios", "toyota_step_steer.json")) as f:
        base = json.load(f)
    print("== batch throughput: %d ten-second step-steer runs, KPIs only, one REST sweep"
          % args.runs)
    proc, port = start_server(args.tvsim, tmp, ["--workers", str(args.workers)]
                              if args.workers else [])
    try:
        speeds = [16.667 + i * 1e-4 for i in range(args.runs)]
        t0 = time.time()
        st, doc = http(port, "POST", "/api/v1/batches",
                       {"sweep": {"base": base, "grid": {"/driver/initial_speed": speeds}}})
        t1 = time.time()
        bid = doc["id"]
        while True:
            _, s = http(port, "GET", "/api/v1/batches/" + bid)
            if s["state"] == "done":
                break
            time.sleep(0.05)
        t2 = time.time()
        _, res = http(port, "GET", "/api/v1/batches/%s/results" % bid)
        t3 = time.time()
        failed = sum(1 for r in res["results"] if r["status"] != "done")
        print("submit+validate %.2f s, run %.2f s -> %.0f runs/s (%d failed); results %.2f s"
              % (t1 - t0, t2 - t1, args.runs / (t2 - t1), failed, t3 - t2))
        print("end to end (POST to results): %.0f runs/s" % (args.runs / (t3 - t0)))
    finally:
        stop_server(proc)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--tvsim", required=True)
    p.add_argument("--loadgen")
    p.add_argument("--max-n", type=int, default=3000)
    p.add_argument("--start-n", type=int, default=100)
    p.add_argument("--step", type=int, default=200, help="N grows by this from 400 on")
    p.add_argument("--encodings", default="json,f32",
                   help="frame encodings to measure, comma-separated (json, f32, f64)")
    p.add_argument("--seconds", type=int, default=6)
    p.add_argument("--rate", type=int, default=50)
    p.add_argument("--runs", type=int, default=5000)
    p.add_argument("--workers", type=int, default=0)
    p.add_argument("--skip-live", action="store_true")
    p.add_argument("--skip-batch", action="store_true")
    args = p.parse_args()
    tmp = tempfile.mkdtemp(prefix="tvsim-load-")
    try:
        print("machine: %d cores, load average %.1f before the run; loadgen and server "
              "share the cores (samples/s: per session, 100 = every sample arrived)"
              % (os.cpu_count(), os.getloadavg()[0]))
        if not args.skip_live:
            loadgen = args.loadgen or build_loadgen(tmp)
            binary = has_binary_frames(args.tvsim)
            for enc in args.encodings.split(","):
                if enc != "json" and not binary:
                    print("== live sessions, %s frames: this server has no binary frames" % enc)
                    continue
                live(args, tmp, loadgen, enc)
        if not args.skip_batch:
            batch(args, tmp)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
