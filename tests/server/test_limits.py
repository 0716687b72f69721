"""Limits per client (issue 11, finding 6): connections and live sessions per remote
address, so one client cannot take every slot; near the server's session limit,
orphaned sessions go after a tenth of the grace period."""
import asyncio
import json

import websockets

import harness
from harness import Client, Server, check, run, vehicle_scenario, wait_until


async def open_from(srv, addr):
    """A protocol client whose socket comes from a given loopback address."""
    ws = await websockets.connect(srv.url("/ws"), subprotocols=[harness.PROTOCOL],
                                  open_timeout=20 * harness.TIME_SCALE, local_addr=(addr, 0))
    return Client(ws)


def sessions(srv):
    return srv.json("GET", "/api/v1/health")[2]["sessions"]


async def main(a):
    paused = dict(scenario=vehicle_scenario(duration=60.0), paused=True)
    srv = Server(a.tvsim, a.source, "--max-sessions-per-addr", "3", "--max-conns-per-addr",
                 "2", "--max-sessions", "100").start()
    try:
        # Sessions per address: the fourth from one address is refused, naming the option,
        # even over a second connection; another address still gets its own.
        c1 = await open_from(srv, "127.0.0.1")
        c2 = await open_from(srv, "127.0.0.1")
        for _ in range(2):
            await c1.create(**paused)
        await c2.create(**paused)
        r = await c2.request(dict(type="create", **paused))
        check(r.get("type") == "error" and r.get("code") == "too_many_sessions" and
              "--max-sessions-per-addr" in r.get("message", ""),
              "the 4th session from one address: %r" % r)
        other = await open_from(srv, "127.0.0.2")
        r = await other.request(dict(type="create", **paused))
        check(r.get("type") == "created", "another address still gets a session: %r" % r)
        # Connections per address: a third from 127.0.0.1 gets an error and 1008.
        ws = await websockets.connect(srv.url("/ws"), subprotocols=[harness.PROTOCOL],
                                      local_addr=("127.0.0.1", 0))
        try:
            msg = json.loads(await asyncio.wait_for(ws.recv(), 20 * harness.TIME_SCALE))
        except websockets.ConnectionClosed:
            msg = {}
        try:
            await asyncio.wait_for(ws.wait_closed(), 20 * harness.TIME_SCALE)
        except asyncio.TimeoutError:
            pass
        check(msg.get("code") == "too_many_connections" and "--max-conns-per-addr" in
              msg.get("message", "") and ws.close_code == 1008,
              "a third connection from one address: %r %s" % (msg, ws.close_code))
        for c in (c1, c2, other):
            await c.close()
    finally:
        srv.stop()
        srv.cleanup()

    # Near the limit (9 of 10 sessions, over 80 %), orphans go after grace/10 = 6 s,
    # not the 60 s grace; well below it they stay.
    srv = Server(a.tvsim, a.source, "--max-sessions", "10", "--grace", "60",
                 "--max-conn-sessions", "20").start()
    try:
        c = await Client.open(srv)
        for _ in range(9):
            await c.create(**paused)
        await c.close()
        check(await wait_until(lambda: sessions(srv) == 0, timeout=40.0, poll=0.5),
              "orphans near the session limit go within a tenth of the grace period: %d left"
              % sessions(srv))
        c = await Client.open(srv)
        for _ in range(2):
            await c.create(**paused)
        await c.close()
        # 8 s of wall time whatever TVSIM_TEST_TIME_SCALE: between grace/10 and grace.
        gone = await wait_until(lambda: sessions(srv) == 0, timeout=8.0 / harness.TIME_SCALE,
                                poll=0.5)
        check(not gone and sessions(srv) == 2,
              "below 80 %% the orphans keep the full grace period: %d left" % sessions(srv))
    finally:
        srv.stop()
        srv.cleanup()


if __name__ == "__main__":
    run(main, "test_limits")
