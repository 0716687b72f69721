"""Quotas per API key (issue 11): queued batch runs, live sessions, CPU seconds per
hour and WebSocket connections, each refused with a message naming the quota while
another key is unaffected. Runs against both store backends (server.pg.test_quotas)."""
import asyncio
import json

import websockets

import harness
from harness import Client, Server, check, connect, run, vehicle_scenario
from test_auth import add_key, bearer


def batch(n):
    return {"sweep": {"base": vehicle_scenario(duration=0.2),
                      "grid": {"/driver/initial_speed": [10 + i for i in range(n)]}}}


async def ws_with(srv, key):
    try:
        ws = await connect(srv, additional_headers=bearer(key))
    except TypeError:  # websockets < 13
        ws = await connect(srv, extra_headers=bearer(key))
    return ws


async def main(a):
    # No batch workers: accepted runs stay queued, so the queue quota is exact.
    srv = Server(a.tvsim, a.source, "--batch-workers", "0", "--key-max-queued-runs", "5",
                 "--key-max-sessions", "2", "--key-cpu-per-hour", "1", "--key-max-conns", "2")
    srv.start()
    try:
        k1 = add_key(srv, "one", "runner")
        k2 = add_key(srv, "two", "runner")
        # Queued runs per key.
        st, _, doc = srv.json("POST", "/api/v1/batches", batch(4), headers=bearer(k1))
        check(st == 202, "4 of 5 queued runs: %s %r" % (st, doc))
        st, _, doc = srv.json("POST", "/api/v1/batches", batch(2), headers=bearer(k1))
        err = (doc or {}).get("error", {})
        check(st == 429 and err.get("code") == "quota_exceeded" and
              "key-max-queued-runs" in err.get("message", ""),
              "over the key's queue quota: %s %r" % (st, doc))
        st, _, doc = srv.json("POST", "/api/v1/batches", batch(4), headers=bearer(k2))
        check(st == 202, "another key's own quota: %s %r" % (st, doc))

        # Live sessions per key.
        c1 = Client(await ws_with(srv, k1))
        paused = dict(scenario=vehicle_scenario(duration=60.0), paused=True)
        for _ in range(2):
            await c1.create(**paused)
        r = await c1.request(dict(type="create", **paused))
        check(r.get("type") == "error" and r.get("code") == "quota_exceeded" and
              "key-max-sessions" in r.get("message", ""), "the key's third session: %r" % r)
        c2 = Client(await ws_with(srv, k2))
        r = await c2.request(dict(type="create", **paused))
        check(r.get("type") == "created", "another key creates a session: %r" % r)

        # Connections per key: c1 is one; a second is fine, a third is refused.
        extra = await ws_with(srv, k1)
        third = await ws_with(srv, k1)
        try:
            msg = json.loads(await asyncio.wait_for(third.recv(), 20 * harness.TIME_SCALE))
            await asyncio.wait_for(third.wait_closed(), 20 * harness.TIME_SCALE)
        except (websockets.ConnectionClosed, asyncio.TimeoutError):
            msg = {}
        check(msg.get("code") == "too_many_connections" and "--key-max-conns" in
              msg.get("message", "") and third.close_code == 1008,
              "the key's third connection: %r %s" % (msg, third.close_code))
        await extra.close()
        await c1.close()
        await c2.close()

        # CPU seconds per hour: runs are charged to their key until the quota refuses.
        # As many hour-long runs as it takes (a faster core needs more of them), up
        # to a bound no machine comes near: 500 runs of at least 10 ms of CPU each.
        refused = None
        for i in range(500):
            st, _, doc = srv.json("POST", "/api/v1/runs",
                                  {"scenario": vehicle_scenario(duration=3600.0)},
                                  headers=bearer(k1), timeout=120)
            if st != 200:
                refused = (st, doc)
                break
        check(refused and refused[0] == 429 and
              refused[1]["error"]["code"] == "quota_exceeded" and
              "key-cpu-per-hour" in refused[1]["error"]["message"],
              "runs stop at the key's CPU quota: %r" % (refused,))
        st, _, doc = srv.json("POST", "/api/v1/batches", batch(1), headers=bearer(k1))
        check(st == 429 and "key-cpu-per-hour" in doc["error"]["message"],
              "batches too: %s %r" % (st, doc))
        st, _, _ = srv.json("POST", "/api/v1/runs", {"scenario": vehicle_scenario(duration=0.2)},
                            headers=bearer(k2))
        check(st == 200, "another key still runs: %s" % st)
    finally:
        srv.stop()
        srv.cleanup()


if __name__ == "__main__":
    run(main, "test_quotas")
