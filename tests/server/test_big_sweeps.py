"""Big sweeps (issue 11, findings 1 and 2): a 100,000-run sweep is expanded and
validated off the service thread, so a live session keeps streaming while it is
submitted; a sweep whose base has an 8,000-point table, times 500 runs, is stored
as its base once plus each run's parameters (the store and RSS stay small)."""
import asyncio
import json
import time

from harness import Client, Server, check, run, vehicle_scenario


async def post_in_thread(srv, body):
    loop = asyncio.get_event_loop()
    return await loop.run_in_executor(
        None, lambda: srv.json("POST", "/api/v1/batches", body, timeout=240))


async def main(a):
    srv = Server(a.tvsim, a.source, "--workers", "2").start()
    try:
        c = await Client.open(srv)
        created = await c.create(vehicle_scenario(duration=3600.0),
                                 subscribe={"channels": ["t"], "rate": 20})
        sid = created["session"]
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
        deadline = time.monotonic() + 60
        while not arrivals and time.monotonic() < deadline:
            await asyncio.sleep(0.05)
        check(arrivals, "the live session streams before the sweep")

        # Finding 1: 100,000 runs in one sweep (a list, the case).
        base = {"mode": "vehicle", "vehicle": "toyota_new_ev", "duration": 0.1}
        runs = [{"/driver/initial_speed": 5.0 + i * 1e-4} for i in range(100000)]
        t0 = time.monotonic()
        st, _, doc = await post_in_thread(srv, {"sweep": {"base": base, "list": runs}})
        t1 = time.monotonic()
        check(st == 202, "100,000-run sweep accepted: %s %r" % (st, doc))
        bid = (doc or {}).get("id")
        if bid:
            srv.json("DELETE", "/api/v1/batches/" + bid)
        during = [t for t in arrivals if t0 <= t <= t1]
        marks = [t0] + during + [t1]
        worst = max(b - a for a, b in zip(marks, marks[1:]))
        print("100,000-run sweep: 202 after %.1f s, longest frame gap meanwhile %.2f s"
              % (t1 - t0, worst))
        # A generous bound: before the change the gap was the whole submission.
        check(worst < 15.0 or (t1 - t0) < 15.0,
              "frames kept coming during the submission (longest gap %.1f s of %.1f s)"
              % (worst, t1 - t0))
        watcher.cancel()
        await c.close()

        # Finding 2: an 8,000-point table in the base. The issue had 2,000 runs; each
        # costs a full parse at submission, so 500 keep the suite within its bounds
        # on a busy machine (the store holds the table once at any count).
        steer = [[i * 0.01, 0.001 * ((i % 50) - 25)] for i in range(8000)]
        base = {"mode": "vehicle", "vehicle": "toyota_new_ev", "duration": 0.1,
                "driver": {"initial_speed": 10.0, "steer": steer}}
        runs = [{"/driver/initial_speed": 5.0 + i * 1e-3} for i in range(500)]
        body = {"sweep": {"base": base, "list": runs}}
        print("table sweep body: %.2f MB" % (len(json.dumps(body)) / 1e6))
        rss0, disk0 = srv.rss_kib(), srv.store_bytes()
        st, _, doc = await post_in_thread(srv, body)
        check(st == 202, "table sweep accepted: %s %r" % (st, doc))
        bid = (doc or {}).get("id")
        if bid:
            srv.json("DELETE", "/api/v1/batches/" + bid)
        rss1, disk1 = srv.rss_kib(), srv.store_bytes()
        print("table sweep: RSS +%.1f MB, store +%.1f MB"
              % ((rss1 - rss0) / 1024.0, (disk1 - disk0) / 1e6))
        check(disk1 - disk0 < 20e6, "the store grew by %.1f MB (the base is stored once)"
              % ((disk1 - disk0) / 1e6))
        check(rss1 - rss0 < 100 * 1024, "RSS grew by %.1f MB" % ((rss1 - rss0) / 1024.0))
        srv.stop()
    finally:
        srv.cleanup()


if __name__ == "__main__":
    run(main, "test_big_sweeps")
