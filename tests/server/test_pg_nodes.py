"""Two server nodes behind HAProxy (deploy/haproxy.cfg with loopback addresses),
sharing one PostgreSQL job store: a client creates a live session through HAProxy,
disconnects, reconnects through HAProxy to the URL `created` named, attaches with its
token, and its frames continue without a gap; this for several sessions, so both
nodes hold some. Any node answers REST for any batch."""
import asyncio
import os
import re
import time

import websockets

import harness
import pgcluster
from harness import check


def proxy_config(source, port, nodes):
    with open(os.path.join(source, "deploy", "haproxy.cfg")) as f:
        text = f.read()
    text = re.sub(r"(?m)^(\s*bind\s+)\S+", r"\g<1>127.0.0.1:%d" % port, text)
    for name, node_port in nodes.items():
        text = re.sub(r"(?m)^(\s*server\s+%s\s+)\S+" % name,
                      r"\g<1>127.0.0.1:%d" % node_port, text)
    text = text.replace("log stdout format raw local0 notice", "")
    text = re.sub(r"(?m)^\s*maxconn\s+\d+", "    maxconn 256", text)
    return text


async def wait_frames(client, sid, n, timeout=60.0):
    deadline = time.time() + timeout
    while time.time() < deadline:
        if len(client.frames.get(sid, [])) >= n:
            return True
        await asyncio.sleep(0.02)
    return False


async def one_session(url, scenario):
    ws = await websockets.connect(url, subprotocols=[harness.PROTOCOL], open_timeout=20)
    c = harness.Client(ws)
    created = await c.create(scenario, subscribe={"channels": ["t"], "rate": 50})
    sid, token = created["session"], created["token"]
    dt = 1.0 / created["sample_rate"]
    check(await wait_frames(c, sid, 10), "frames through the proxy")
    before = c.frames.get(sid, [])
    await c.close()
    ws2 = await websockets.connect(created["reconnect"], subprotocols=[harness.PROTOCOL],
                                   open_timeout=20)
    c2 = harness.Client(ws2)
    r = await c2.request({"type": "attach", "session": sid, "token": token})
    check(r["type"] == "attached" and r["session"] == sid,
          "attach through the proxy finds the session on its node: %r" % r)
    r = await c2.request({"type": "subscribe", "session": sid, "channels": ["t"], "rate": 50})
    check(r["type"] == "subscribed", "resubscribed: %r" % r)
    check(await wait_frames(c2, sid, 10), "frames after the reconnect")
    after = c2.frames.get(sid, [])
    problems = harness.gaps(after, dt)
    check(not problems, "no gaps after the reconnect: %r" % problems[:5])
    t_last = before[-1]["samples"][-1][0] if before else None
    t_next = after[0]["samples"][0][0] if after else None
    check(t_last is not None and t_next is not None and t_next <= t_last + dt + 1e-6,
          "frames continue where they stopped: last %r before, first %r after (dt %g)"
          % (t_last, t_next, dt))
    await c2.close()
    return created


async def main(a):
    hport = pgcluster.free_port()
    public = "ws://127.0.0.1:%d/ws" % hport
    n1 = harness.Server(a.tvsim, a.source, "--node-id", "n1", "--public-url", public).start()
    n2 = harness.Server(a.tvsim, a.source, "--node-id", "n2", "--public-url", public,
                        data_dir=n1.data_dir).start()
    proxy = None
    try:
        check(n1.store_uri == n2.store_uri, "both nodes share one store")
        proxy = pgcluster.HAProxy(proxy_config(a.source, hport, {"n1": n1.port, "n2": n2.port}))
        proxy.start(hport)
        nodes = []
        for i in range(4):
            created = await one_session(public, harness.vehicle_scenario(speed=15 + i))
            check(created["reconnect"] == public + "?node=" + created["node"],
                  "created names the reconnect URL: %r" % created["reconnect"])
            check(created["session"].startswith("s_%s_" % created["node"]),
                  "the session id carries the node: %r" % created["session"])
            nodes.append(created["node"])
        check(set(nodes) == {"n1", "n2"}, "new connections are balanced over both nodes: %r"
              % nodes)

        # REST: any node answers for any batch.
        via_proxy = object.__new__(harness.Server)  # only its HTTP helpers, on HAProxy
        via_proxy.port = hport
        via_proxy.source = a.source  # the contract checks read the API documents from it
        via_proxy.ssl_context = None
        st, _, doc = via_proxy.json("POST", "/api/v1/batches", {
            "sweep": {"base": harness.vehicle_scenario(duration=0.5),
                      "grid": {"/driver/initial_speed": [10, 12, 14, 16]}}})
        check(st == 202, "batch through the proxy: %r %r" % (st, doc))
        bid = doc["id"]
        deadline = time.time() + 120
        states = None
        while time.time() < deadline:
            states = [srv.json("GET", "/api/v1/batches/" + bid) for srv in (n1, n2)]
            if all(s[0] == 200 and s[2]["state"] == "done" for s in states):
                break
            time.sleep(0.05)
        check(all(s[0] == 200 and s[2]["state"] == "done" and s[2]["done"] == 4 for s in states),
              "both nodes answer for the batch: %r" % [(s[0], (s[2] or {}).get("state"))
                                                      for s in states])
        n1.stop()
        n2.stop()
    finally:
        if proxy:
            proxy.stop()
        n1.cleanup()
        n2.cleanup()


harness.run(main, "test_pg_nodes")
