"""200 concurrent sessions stream for several seconds with no gaps in their sample
times (8 connections x 25 sessions, 20 frames/s each)."""
import asyncio

import harness
from harness import check

N_CONN = 8
# Under ThreadSanitizer (TVSIM_TEST_TIME_SCALE > 1) the server runs several
# times slower: fewer sessions per connection still share the pool and the
# connections, and must still keep real time.
PER_CONN = max(2, int(25 / harness.TIME_SCALE))
SECONDS = 4.0


async def main(a):
    srv = harness.Server(a.tvsim, a.source).start()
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
        await asyncio.sleep(SECONDS)
        short = 0
        gappy = 0
        for c, created in sessions:
            sid = created["session"]
            frames = c.frames.get(sid, [])
            dt = 1.0 / created["sample_rate"]
            ts = c.samples(sid, 0)
            # Real time: at least 3 of the 4 seconds must have arrived.
            if not ts or ts[-1] - ts[0] < SECONDS - 1.0:
                short += 1
            problems = harness.gaps(frames, dt)
            if problems:
                gappy += 1
                if gappy <= 3:
                    print("session %s: %r" % (sid, problems[:3]))
        check(short == 0, "%d sessions streamed less than %.0f s" % (short, SECONDS - 1.0))
        check(gappy == 0, "%d sessions had gaps" % gappy)
        for c in clients:
            await c.close()
        srv.stop()
    finally:
        srv.cleanup()


harness.run(main, "test_concurrency")
