"""Test harness for `tvsim serve` integration tests.

Starts the real server on a free loopback port (--port 0, the port is read from the
startup line), gives it a private data directory, and offers small HTTP and
WebSocket helpers. Every server is stopped with SIGTERM at the end and must exit 0
with no sanitizer report in its stderr, so a build with -DTVSIM_SANITIZE=ON turns
every test into an ASan/UBSan check of the server.

Run with Debian's /usr/bin/python3 (needs python3-websockets).
"""
import argparse
import asyncio
import http.client
import json
import os
import re
import shutil
import signal
import subprocess
import struct
import sys
import tempfile
import time

import websockets

import contracts

PROTOCOL = "tvsim.v1"
SANITIZER_MARKS = ("ERROR: AddressSanitizer", "ERROR: LeakSanitizer", "runtime error:",
                   "WARNING: ThreadSanitizer", "SUMMARY: UndefinedBehaviorSanitizer")

# Every wait bound is multiplied by TVSIM_TEST_TIME_SCALE (default 1): the
# ThreadSanitizer stage of tests/run-all.sh sets it, since TSan runs the server
# 5-15 times slower. Bounds only, never a sleep: a passing test takes as long.
TIME_SCALE = float(os.environ.get("TVSIM_TEST_TIME_SCALE") or 1)

FAILURES = []

# The source tree whose docs/api documents every exchange is checked against
# (contracts.py); run() sets it from --source unless a test turned CHECK_CONTRACTS
# off (test_concurrency: a load test, whose 200 sessions the checks would slow).
CONTRACTS_SOURCE = None
CHECK_CONTRACTS = True


def check(cond, what):
    """Records a failed expectation (the test goes on, and fails at the end)."""
    if not cond:
        FAILURES.append(what)
        print("FAIL:", what, flush=True)
    return cond


# The job store every Server uses unless told otherwise: "sqlite" (DATA_DIR/tvsim.db)
# or "postgresql" (a private cluster, pgcluster.py, one database per data directory).
STORE = "sqlite"
PG = None


def args():
    p = argparse.ArgumentParser()
    p.add_argument("--tvsim", required=True, help="path to the tvsim binary")
    p.add_argument("--source", required=True, help="the source tree (for scenarios/)")
    p.add_argument("--store", choices=("sqlite", "postgresql"), default="sqlite",
                   help="the job store backend the servers use")
    return p.parse_args()


def pg_cluster():
    """The test's PostgreSQL cluster, started on first use."""
    global PG
    if PG is None:
        import pgcluster
        PG = pgcluster.Cluster().init()
    return PG


def vehicle_scenario(duration=120.0, speed=16.7, **extra):
    """A plain vehicle scenario (the issue's example), long enough to stream from."""
    doc = {"mode": "vehicle", "vehicle": "toyota_new_ev", "duration": duration,
           "driver": {"initial_speed": speed}}
    doc.update(extra)
    return doc


class Server:
    def __init__(self, tvsim, source, *extra, data_dir=None, web_dir=None, env=None, store=None):
        self.tvsim = tvsim
        self.source = source
        self.tmp = tempfile.mkdtemp(prefix="tvsim-serve-test-")
        self.data_dir = data_dir or os.path.join(self.tmp, "data")
        self.web_dir = web_dir or os.path.join(self.tmp, "web")
        os.makedirs(self.web_dir, exist_ok=True)
        self.extra = list(extra)
        self.store = store or STORE
        self.store_uri = None
        if self.store == "postgresql":
            pg = pg_cluster()
            self.store_db = pg.database(self.data_dir)
            self.store_uri = pg.uri(self.store_db)
        self.env = dict(os.environ)
        # A small quarantine keeps ASan's RSS close to the real one (memory-bound tests).
        self.env.setdefault("ASAN_OPTIONS", "detect_leaks=1:abort_on_error=0:"
                            "quarantine_size_mb=16:thread_local_quarantine_size_kb=256")
        self.env.setdefault("UBSAN_OPTIONS", "print_stacktrace=1")
        if env:
            self.env.update(env)
        self.proc = None
        self.port = None
        # An ssl.SSLContext for a server started with --tls-cert/--tls-key: http() and
        # connect() then speak https:// and wss:// (test_tls.py).
        self.ssl_context = None
        self.stderr_path = os.path.join(self.tmp, "stderr.txt")

    def start(self, timeout=60.0):
        # TVSIM_TEST_WRAPPER="valgrind --error-exitcode=99 --leak-check=full" runs the
        # server under a tool; the exit status check then covers the tool's verdict.
        wrapper = os.environ.get("TVSIM_TEST_WRAPPER", "").split()
        cmd = wrapper + [self.tvsim, "serve", "--port", "0", "--data-dir", self.data_dir,
               "--web-dir", self.web_dir,
               "--scenarios-dir", os.path.join(self.source, "scenarios")] + self.extra
        if self.store_uri:
            cmd += ["--store", self.store_uri]
        self.stderr_file = open(self.stderr_path, "ab")
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=self.stderr_file,
                                     env=self.env)
        deadline = time.time() + timeout * TIME_SCALE
        line = b""
        while time.time() < deadline:
            line = self.proc.stdout.readline()
            if not line:
                break
            m = re.search(rb"https?://[^:/]+:(\d+)/", line)
            if m:
                self.port = int(m.group(1))
                break
        if not self.port:
            self.proc.kill()
            raise RuntimeError("server did not start: %r %s" % (line, self.stderr()))
        return self

    def stderr(self):
        try:
            with open(self.stderr_path, "r", errors="replace") as f:
                return f.read()
        except OSError:
            return ""

    def url(self, path="/"):
        scheme = "wss" if getattr(self, "ssl_context", None) else "ws"
        return "%s://127.0.0.1:%d%s" % (scheme, self.port, path)

    def terminate(self):
        """Sends SIGTERM once (stop() then only waits)."""
        self.terminated = True
        self.proc.send_signal(signal.SIGTERM)

    def rss_kib(self):
        with open("/proc/%d/status" % self.proc.pid) as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
        return 0

    def stop(self, timeout=60.0, expect_code=0):
        """SIGTERM, wait, and check the exit status and stderr for sanitizer reports."""
        if not self.proc:
            return None
        if self.proc.poll() is None and not getattr(self, "terminated", False):
            self.proc.send_signal(signal.SIGTERM)
        self.terminated = False
        try:
            code = self.proc.wait(timeout=timeout * TIME_SCALE)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            code = self.proc.wait()
            check(False, "server did not stop within %.0f s of SIGTERM" % timeout)
        self.stderr_file.close()
        err = self.stderr()
        check(code == expect_code, "server exit status %s, want %s; stderr:\n%s"
              % (code, expect_code, err[-3000:]))
        for mark in SANITIZER_MARKS:
            check(mark not in err, "sanitizer report in server stderr:\n%s" % err[-6000:])
        self.proc = None
        return code

    def cleanup(self):
        if self.proc and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        shutil.rmtree(self.tmp, ignore_errors=True)

    def count_runs(self, batch_id, state):
        """Runs of a batch in a state, read from the store itself (either backend)."""
        if self.store == "postgresql":
            out = PG.psql(self.store_db, "SELECT count(*) FROM runs WHERE batch_id='%s' AND "
                          "state='%s'" % (batch_id, state))
            return int(out.strip())
        import sqlite3
        db = sqlite3.connect(os.path.join(self.data_dir, "tvsim.db"))
        try:
            return db.execute("SELECT count(*) FROM runs WHERE batch_id=? AND state=?",
                              (batch_id, state)).fetchone()[0]
        finally:
            db.close()

    def store_bytes(self):
        """Bytes the server keeps on disk: its data directory, plus its PostgreSQL
        database when that is the job store."""
        import glob
        n = sum(os.path.getsize(f) for f in glob.glob(os.path.join(self.data_dir, "*")))
        if self.store == "postgresql":
            n += int(PG.psql(self.store_db, "SELECT pg_database_size(current_database())"))
        return n

    # --- HTTP -----------------------------------------------------------------

    def http(self, method, path, body=None, headers=None, raw_body=None, timeout=60):
        if getattr(self, "ssl_context", None):
            conn = http.client.HTTPSConnection("127.0.0.1", self.port, timeout=timeout * TIME_SCALE,
                                               context=self.ssl_context)
        else:
            conn = http.client.HTTPConnection("127.0.0.1", self.port,
                                              timeout=timeout * TIME_SCALE)
        data = raw_body if raw_body is not None else (
            json.dumps(body).encode() if body is not None else None)
        h = {"Content-Type": "application/json"} if data is not None else {}
        if headers:
            h.update(headers)
        conn.request(method, path, body=data, headers=h)
        r = conn.getresponse()
        payload = r.read()
        hdrs = {k.lower(): v for k, v in r.getheaders()}
        conn.close()
        # Every response is checked against docs/api/openapi.json (contracts.py).
        if CHECK_CONTRACTS:
            for problem in contracts.get(self.source).check_http(method, path, r.status, hdrs,
                                                                 payload, data):
                check(False, "contract: " + problem)
        return r.status, hdrs, payload

    def json(self, method, path, body=None, **kw):
        status, hdrs, payload = self.http(method, path, body, **kw)
        try:
            doc = json.loads(payload) if payload else None
        except ValueError:
            doc = None
        return status, hdrs, doc

    def metrics(self):
        status, _, payload = self.http("GET", "/metrics")
        out = {}
        for line in payload.decode().splitlines():
            if line.startswith("#") or not line.strip():
                continue
            name, _, value = line.rpartition(" ")
            try:
                out[name] = float(value)
            except ValueError:
                pass
        return out


async def connect(server, **kw):
    kw.setdefault("max_size", 64 * 1024 * 1024)
    kw.setdefault("open_timeout", 20 * TIME_SCALE)
    if getattr(server, "ssl_context", None):
        kw.setdefault("ssl", server.ssl_context)
    return await websockets.connect(server.url("/ws"), subprotocols=[PROTOCOL], **kw)


def decode_binary_frame(raw):
    """A binary frame (docs/protocol.md, binary frames) as the JSON frame's dict, plus
    "encoding" ("f32" or "f64"). Checks the layout; a bad one is a test failure."""
    (magic, version, vsize, head, seq, k0, dt, t0, dropped, epoch, n, m,
     idlen) = struct.unpack_from("<4sBBHQqddQIIHB", raw, 0)
    check(magic == b"TVSF" and version == 1 and vsize in (4, 8),
          "binary frame: magic %r version %d value size %d" % (magic, version, vsize))
    check(head % 8 == 0 and head >= 59 + idlen and len(raw) == head + n * m * vsize,
          "binary frame: header %d bytes, %d x %d values, %d bytes in all"
          % (head, n, m, len(raw)))
    vals = struct.unpack_from("<%d%s" % (n * m, "f" if vsize == 4 else "d"), raw, head)
    return {"type": "frame", "session": raw[59:59 + idlen].decode(), "seq": seq,
            "epoch": epoch, "k0": k0, "dt": dt, "t0": t0, "dropped": dropped,
            "encoding": "f32" if vsize == 4 else "f64",
            "samples": [list(vals[i * m:(i + 1) * m]) for i in range(n)]}


class Client:
    """A protocol client: requests with ids, replies matched by id, frames per session."""

    def __init__(self, ws):
        self.ws = ws
        self.next_id = 1
        self.replies = {}
        self.frames = {}
        self.events = []
        self.closed = []
        self.errors = []
        self.waiters = {}
        self.refusal_due = set()  # ids of sent requests asyncapi.json refuses
        self.reader = asyncio.ensure_future(self._read())

    @classmethod
    async def open(cls, server, **kw):
        return cls(await connect(server, **kw))

    async def _read(self):
        try:
            async for raw in self.ws:
                if isinstance(raw, bytes):  # a binary frame (subscribe "encoding")
                    msg = decode_binary_frame(raw)
                    self.frames.setdefault(msg["session"], []).append(msg)
                    continue
                msg = json.loads(raw)
                try:
                    self._check_contract(msg)
                except Exception as e:  # a broken check must not stop the reader
                    check(False, "contract: checking %s raised %r" % (raw[:200], e))
                t = msg.get("type")
                if t == "frame":
                    self.frames.setdefault(msg["session"], []).append(msg)
                    continue
                if t == "event":
                    self.events.append(msg)
                elif t == "closed":
                    self.closed.append(msg)
                elif t == "error" and "id" not in msg:
                    self.errors.append(msg)
                if "id" in msg:
                    self.replies.setdefault(msg["id"], []).append(msg)
                    w = self.waiters.pop(msg["id"], None)
                    if w and not w.done():
                        w.set_result(msg)
        except websockets.ConnectionClosed:
            pass

    def _check_contract(self, msg):
        """Every received message against docs/api/asyncapi.json (contracts.py)."""
        if CONTRACTS_SOURCE is None:
            return
        problems = contracts.get(CONTRACTS_SOURCE).ws_errors(contracts.frame_sample(msg),
                                                             "server")
        for p in problems + contracts.frame_rows(msg):
            check(False, "contract: server message %s: %s" % (json.dumps(msg)[:200], p))
        rid = msg.get("id") if isinstance(msg, dict) else None
        if rid in self.refusal_due:
            self.refusal_due.discard(rid)
            check(msg.get("type") == "error",
                  "contract: request %r, which asyncapi.json refuses, was answered %s"
                  % (rid, json.dumps(msg)[:200]))

    async def request(self, msg, timeout=20.0):
        rid = self.next_id
        self.next_id += 1
        msg = dict(msg)
        msg["id"] = rid
        # A request the contract refuses must be refused by the server too.
        if CONTRACTS_SOURCE is not None and contracts.get(CONTRACTS_SOURCE).ws_errors(msg,
                                                                                      "client"):
            self.refusal_due.add(rid)
        fut = asyncio.get_event_loop().create_future()
        self.waiters[rid] = fut
        await self.ws.send(json.dumps(msg))
        return await asyncio.wait_for(fut, timeout * TIME_SCALE)

    async def create(self, scenario=None, subscribe=None, **kw):
        msg = {"type": "create"}
        if scenario is not None:
            msg["scenario"] = scenario
        if subscribe is not None:
            msg["subscribe"] = subscribe
        msg.update(kw)
        reply = await self.request(msg)
        if reply.get("type") != "created":
            raise RuntimeError("create failed: %r" % reply)
        return reply

    def samples(self, session, channel_index):
        out = []
        for f in self.frames.get(session, []):
            out.extend(row[channel_index] for row in f["samples"])
        return out

    async def close(self):
        await self.ws.close()
        try:
            await asyncio.wait_for(self.reader, 10)
        except asyncio.TimeoutError:
            self.reader.cancel()


async def wait_until(cond, timeout=60.0, poll=0.02):
    """Waits until cond() is true (an event, not a fixed sleep), at most timeout
    seconds (scaled by TIME_SCALE). Returns whether it became true."""
    deadline = time.monotonic() + timeout * TIME_SCALE
    while not cond():
        if time.monotonic() > deadline:
            return False
        await asyncio.sleep(poll)
    return True


def gaps(frames, dt, tol=1e-6):
    """Checks frames of one session: sample times advance by exactly dt, k0 continues.
    Returns a list of problems (empty when continuous)."""
    problems = []
    last_t = None
    last_k = None
    epoch = None
    for f in frames:
        if epoch is not None and f["epoch"] != epoch:
            last_t = last_k = None
        epoch = f["epoch"]
        if f.get("dropped"):
            problems.append("frame %d reports %d dropped" % (f["seq"], f["dropped"]))
        if last_k is not None and f["k0"] != last_k + 1:
            problems.append("k0 %d after %d" % (f["k0"], last_k))
        for i, row in enumerate(f["samples"]):
            t = row[0]
            if last_t is not None and abs(t - last_t - dt) > tol:
                problems.append("t %.6f after %.6f" % (t, last_t))
            last_t = t
        last_k = f["k0"] + len(f["samples"]) - 1
    return problems


def finish(name):
    if FAILURES:
        print("%s: %d failure(s)" % (name, len(FAILURES)))
        sys.exit(1)
    print("%s: ok" % name)
    sys.exit(0)


def skip_without_pg(a, name):
    """Skips (ctest code 77) when this build has no PostgreSQL store."""
    import pgcluster
    if not pgcluster.tvsim_has_pg(a.tvsim):
        print("%s: SKIP: this build has no PostgreSQL job store (libpq was not found when it "
              "was configured)" % name)
        sys.exit(pgcluster.SKIP)


def run(main, name, timeout=280):
    global STORE, CONTRACTS_SOURCE
    a = args()
    STORE = a.store
    CONTRACTS_SOURCE = a.source if CHECK_CONTRACTS else None
    if STORE == "postgresql":
        skip_without_pg(a, name)
    try:
        asyncio.get_event_loop().run_until_complete(
            asyncio.wait_for(main(a), timeout * TIME_SCALE))
    except Exception as e:  # a crash is a failure with its reason
        import traceback
        traceback.print_exc()
        FAILURES.append("exception: %r" % (e,))
    finally:
        if PG is not None:
            PG.cleanup()
    finish(name)
