"""200 concurrent sessions stream for several seconds with no gaps in their sample
times (8 connections x 25 sessions, 20 frames/s each). Every REST answer and
WebSocket message is checked against docs/api/*.json, as in every server test
(harness.py, contracts.py: frames get their field rules each, the full schema the
first of each session and every 1000th).

What it asserts is the server's: no sample lost between the session and the
socket. A client that falls behind loses frames by design (policy "drop", 16
ring frames, 0.8 s at 20 ticks/s); this one, parsing and checking 4000 frames a
second beside a loaded machine, may stall for longer, so the server keeps 100
ring frames (5 s) here and the wait for SECONDS of samples is bounded by 120 s
(x TVSIM_TEST_TIME_SCALE), not by the wall clock of a quiet machine."""
import asyncio
import time

import harness
from harness import check

RING_FRAMES = 100

N_CONN = 8
# Under ThreadSanitizer (TVSIM_TEST_TIME_SCALE > 1) the server runs several
# times slower: fewer sessions per connection still share the pool and the
# connections, and must still keep real time.
PER_CONN = max(2, int(25 / harness.TIME_SCALE))
SECONDS = 4.0


async def main(a):
    srv = harness.Server(a.tvsim, a.source, "--ring-frames", str(RING_FRAMES)).start()
    try:
        clients = [await harness.Client.open(srv) for _ in range(N_CONN)]
        sub = {"channels": ["t", "yaw_rate", "vx"], "rate": 20}
        sessions = []

        async def make(c):
            out = []
            for _ in range(PER_CONN):
                out.append((c, await c.create(harness.vehicle_scenario(), subscribe=sub)))
            return out

        for group in await asyncio.gather(*(make(c) for c in clients)):
            sessions.extend(group)
        check(len(sessions) == N_CONN * PER_CONN, "created %d sessions" % len(sessions))
        m = srv.metrics()
        check(m.get('tvsim_sessions{state="running"}') == N_CONN * PER_CONN,
              "metrics: %s running" % m.get('tvsim_sessions{state="running"}'))
        # Wait until every session has streamed SECONDS of simulated time. On an
        # idle machine that takes about SECONDS (real time, bench/load measures
        # how well it is kept); beside a CPU-heavy process it may take longer,
        # so the bound is generous and the wait is on the samples, not a sleep.
        def span(c, created):
            ts = c.samples(created["session"], 0)
            return ts[-1] - ts[0] if ts else 0.0

        deadline = time.monotonic() + 120.0 * harness.TIME_SCALE
        while time.monotonic() < deadline and \
                min(span(c, cr) for c, cr in sessions) < SECONDS:
            await asyncio.sleep(0.1)
        short = 0
        gappy = 0
        for c, created in sessions:
            sid = created["session"]
            frames = c.frames.get(sid, [])
            dt = 1.0 / created["sample_rate"]
            if span(c, created) < SECONDS:
                short += 1
            problems = harness.gaps(frames, dt)
            if problems:
                gappy += 1
                if gappy <= 3:
                    print("session %s: %r" % (sid, problems[:3]))
        check(short == 0, "%d sessions streamed less than %.0f s in %.0f s" %
              (short, SECONDS, 120.0 * harness.TIME_SCALE))
        check(gappy == 0, "%d sessions had gaps" % gappy)
        for c in clients:
            await c.close()
        srv.stop()
    finally:
        srv.cleanup()


harness.run(main, "test_concurrency")
