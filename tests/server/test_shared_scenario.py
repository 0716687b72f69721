"""Live sessions of one scenario document share its parsed scenario (the server's
scenario cache; one core copy for all, docs/design.md "Memory per live session"):
they differ only in state, the scenario outlives the session that brought it and
its cache entry, the create's sample_rate is part of what is reused, and the
cache is bounded."""
import asyncio

import harness
from harness import check


def doc(duration=2.0, **extra):
    return harness.vehicle_scenario(duration=duration, **extra)


SUB = {"channels": ["t", "yaw_rate", "vx"], "rate": 50}


async def run_to_end(c, scenario, steer=None, **kw):
    """A session of scenario at max pacing, paused until its inputs are set; every
    sample [t, yaw_rate, vx] to its end."""
    created = await c.create(scenario, subscribe=SUB, paused=True, pacing="max", **kw)
    sid = created["session"]
    if steer is not None:
        ack = await c.request({"type": "control", "session": sid, "set": {"steer": steer}})
        check(ack.get("type") == "ack", "control acked: %r" % ack)
    await c.request({"type": "resume", "session": sid})
    n = int(round(scenario["duration"] * created["sample_rate"])) + 1
    ok = await harness.wait_until(lambda: len(c.samples(sid, 0)) >= n)
    check(ok, "session ran to its end: %d of %d samples" % (len(c.samples(sid, 0)), n))
    rows = [list(r) for f in c.frames.get(sid, []) for r in f["samples"]]
    return created, rows


async def main(a):
    srv = harness.Server(a.tvsim, a.source).start()
    try:
        c = await harness.Client.open(srv)
        hits0 = srv.metrics().get("tvsim_scenario_cache_hits_total", 0)

        # Three sessions of one document: the first with its own steer input.
        a_created, a_rows = await run_to_end(c, doc(), steer=0.03)
        b_created, b_rows = await run_to_end(c, doc())
        check(srv.metrics().get("tvsim_scenario_cache_hits_total", 0) == hits0 + 1,
              "the second create of the document reused its parsed scenario")
        check(b_created["channels"] == a_created["channels"]
              and b_created["input_info"] == a_created["input_info"],
              "the same channels and inputs for both")
        check(a_rows != b_rows, "the session with its own input ran its own way")
        # The first session goes; a third of the document runs as the second did.
        await c.request({"type": "close", "session": a_created["session"]})
        await c.request({"type": "close", "session": b_created["session"]})
        c_created, c_rows = await run_to_end(c, doc())
        check(c_rows == b_rows, "a later session of the document = its sibling (%d rows)"
              % len(c_rows))
        yaw_a = max(abs(r[1]) for r in a_rows)
        yaw_b = max(abs(r[1]) for r in b_rows)
        check(yaw_a > 0.01 and yaw_b < 1e-6, "steered %.4f, straight %.2e rad/s" % (yaw_a, yaw_b))

        # The create's sample_rate is part of what is reused.
        r50 = await c.create(doc(), sample_rate=50)
        r0 = await c.create(doc())
        r50b = await c.create(doc(), sample_rate=50)
        check(r50["sample_rate"] == 50 and r50b["sample_rate"] == 50,
              "sample_rate 50 twice: %r, %r" % (r50["sample_rate"], r50b["sample_rate"]))
        check(r0["sample_rate"] == c_created["sample_rate"] == 100,
              "without sample_rate, the scenario's: %r" % r0["sample_rate"])
        for r in (r50, r0, r50b):
            await c.request({"type": "close", "session": r["session"]})

        # Bounded: more documents than entries push the oldest out; a session of an
        # evicted document goes on, and the document parses again.
        keep = await c.create(doc(duration=30.0, name="kept"))
        for i in range(20):
            other = await c.create(doc(duration=10.0 + i))
            await c.request({"type": "close", "session": other["session"]})
        m = srv.metrics()
        check(m.get("tvsim_scenarios_cached") == 16, "16 documents kept: %r"
              % m.get("tvsim_scenarios_cached"))
        sid = keep["session"]
        sub = await c.request(dict(SUB, type="subscribe", session=sid))
        check(sub.get("type") == "subscribed", "subscribed to the evicted one: %r" % sub)
        ok = await harness.wait_until(lambda: len(c.samples(sid, 0)) >= 10)
        check(ok, "a session of an evicted document streams: %d samples"
              % len(c.samples(sid, 0)))
        again = await c.create(doc(duration=30.0, name="kept"))
        check(again["sample_rate"] == keep["sample_rate"], "its document again")
        await c.close()
    finally:
        srv.stop()


if __name__ == "__main__":
    harness.run(main, "test_shared_scenario")
