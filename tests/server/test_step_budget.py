"""A pathological live scenario (issue 11, finding 4): road mu 0 under the AYC rear
axle. Two such sessions must not freeze a normal session beside them: each either
streams or ends with an error event naming --max-tick-steps (the cap on solver steps
per output interval of a live session)."""
import asyncio
import json
import os
import time

from harness import Client, Server, check, run, vehicle_scenario


async def main(a):
    with open(os.path.join(a.source, "scenarios/ankinovich_awd_ayc.json")) as f:
        bad = json.load(f)
    bad.setdefault("road", {})["mu"] = 0
    srv = Server(a.tvsim, a.source, "--workers", "2").start()
    try:
        c = await Client.open(srv)
        good = await c.create(vehicle_scenario(duration=3600.0),
                              subscribe={"channels": ["t"], "rate": 20})
        sid = good["session"]
        deadline = time.monotonic() + 60
        while not c.frames.get(sid) and time.monotonic() < deadline:
            await asyncio.sleep(0.05)
        check(c.frames.get(sid), "the normal session streams")
        arrivals = []

        async def watch():
            seen = 0
            while True:
                n = len(c.frames.get(sid, []))
                if n != seen:
                    arrivals.append(time.monotonic())
                    seen = n
                await asyncio.sleep(0.01)

        watcher = asyncio.ensure_future(watch())
        t0 = time.monotonic()
        bads = []
        for _ in range(2):
            reply = await c.request({"type": "create", "scenario": bad, "subscribe": True})
            check(reply.get("type") == "created", "the mu 0 session is created: %r" % reply)
            bads.append(reply.get("session"))

        def ended(s):
            return any(e.get("session") == s and e.get("kind") == "error" for e in c.events)

        def progressed(s):
            fr = c.frames.get(s, [])
            return fr and fr[-1]["samples"] and fr[-1]["samples"][-1][0] >= 2.0

        deadline = time.monotonic() + 120
        while (not all(ended(s) or progressed(s) for s in bads) and
               time.monotonic() < deadline):
            await asyncio.sleep(0.05)
        t1 = time.monotonic()
        for s in bads:
            msgs = [e.get("text", "") for e in c.events
                    if e.get("session") == s and e.get("kind") == "error"]
            check(progressed(s) or (msgs and "--max-tick-steps" in json.dumps(msgs)),
                  "session %s streams 2 s or ends naming --max-tick-steps: %r" % (s, msgs))
        # Keep watching a little past the end: frames must still be flowing.
        n_end = len(c.frames.get(sid, []))
        deadline = time.monotonic() + 30
        while len(c.frames.get(sid, [])) <= n_end + 5 and time.monotonic() < deadline:
            await asyncio.sleep(0.05)
        watcher.cancel()
        marks = [t0] + [t for t in arrivals if t0 <= t <= t1] + [t1]
        worst = max(b - x for x, b in zip(marks, marks[1:]))
        print("mu 0 sessions done after %.2f s; longest frame gap of the normal one %.2f s"
              % (t1 - t0, worst))
        check(worst < 4.0, "the normal session kept streaming (longest gap %.2f s)" % worst)
        check(len(c.frames.get(sid, [])) > n_end + 5, "the normal session streams afterwards")
        await c.close()
        srv.stop()
    finally:
        srv.cleanup()


if __name__ == "__main__":
    run(main, "test_step_budget")
