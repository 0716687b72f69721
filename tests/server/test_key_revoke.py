"""A key revoked while its WebSockets are open (issue 11): `tvsim keys revoke NAME`,
run as another process against the store, closes every connection authenticated
with that key within the --key-recheck bound (1008, "key revoked", after an error
`unauthorized`), and its REST requests are refused at once. Its sessions become
orphans: a rotated key of the same name may attach them with their token within the
grace period; another key may not. Other keys' connections are untouched. Runs
against both store backends (server.pg.test_key_revoke)."""
import asyncio
import json
import socket

import harness
from harness import Server, check, vehicle_scenario
from test_auth import add_key, bearer, keys, ws_open

RECHECK_S = 0.2


def raw_status(srv, path):
    """The status line of a GET sent byte for byte (no client-side normalisation)."""
    s = socket.create_connection(("127.0.0.1", srv.port), timeout=30 * harness.TIME_SCALE)
    try:
        s.sendall(("GET %s HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n"
                   % path).encode())
        buf = b""
        while b"\r\n" not in buf:
            chunk = s.recv(4096)
            if not chunk:
                break
            buf += chunk
        return buf.split(b"\r\n", 1)[0].decode(errors="replace")
    finally:
        s.close()


async def hello(client, key):
    r = await client.request({"type": "hello", "key": key})
    check(r.get("type") == "welcome", "hello: %r" % r)


async def main(a):
    srv = Server(a.tvsim, a.source, "--key-recheck", str(RECHECK_S)).start()
    try:
        ci = add_key(srv, "ci", "runner")
        lab = add_key(srv, "lab", "runner")
        sub = {"channels": ["t"], "rate": 20}

        by_header = await ws_open(srv, headers=bearer(ci))
        by_hello = await ws_open(srv)
        await hello(by_hello, ci)
        bystander = await ws_open(srv)
        await hello(bystander, lab)
        mine = await by_header.create(vehicle_scenario(), subscribe=sub)
        await by_hello.create(vehicle_scenario(), subscribe=sub)
        theirs = await bystander.create(vehicle_scenario(), subscribe=sub)
        st, _, _ = srv.json("GET", "/api/v1/scenarios", headers=bearer(ci))
        check(st == 200, "REST with the key before the revoke: %s" % st)
        # Encoded slashes and dot segments are normalised before routing and access
        # control alike (docs/security.md): no way around the key.
        for path, want in (("/api/v1/batches/..%2F..%2Fmetrics", " 401 "),
                           ("/api/v1/batches/%2E%2E%2Fscenarios", " 401 "),
                           ("/api/v1/batches/..%2Fhealth", " 200 ")):
            line = raw_status(srv, path)
            check(want in line + " ", "%s without a key: %r" % (path, line))
        check(await harness.wait_until(lambda: len(by_header.frames.get(mine["session"], [])) > 2,
                                       30), "frames before the revoke")

        keys(srv, "revoke", "ci")  # another process writes the store
        st, _, doc = srv.json("GET", "/api/v1/scenarios", headers=bearer(ci))
        check(st == 401 and doc["error"]["code"] == "unauthorized",
              "REST with the revoked key: %s %r" % (st, doc))

        # Both connections of the key are closed within the recheck bound (generous
        # here: the wait is on the close, the bound only keeps a broken server from
        # hanging the test).
        for name, c in (("header", by_header), ("hello", by_hello)):
            closed = await harness.wait_until(lambda: c.reader.done(), 30)
            check(closed, "%s: the connection of the revoked key was closed" % name)
            check(c.ws.close_code == 1008 and c.ws.close_reason == "key revoked",
                  "%s: closed with 1008 \"key revoked\": %r %r"
                  % (name, c.ws.close_code, c.ws.close_reason))
            err = [e for e in c.errors if e.get("code") == "unauthorized"]
            check(err and "revoked" in err[0]["message"] and '"ci"' in err[0]["message"],
                  "%s: an unauthorized error names the key first: %r" % (name, c.errors))

        # The other key's connection is untouched and keeps streaming.
        n = len(bystander.frames.get(theirs["session"], []))
        check(await harness.wait_until(
            lambda: len(bystander.frames.get(theirs["session"], [])) > n + 5, 30),
            "the other key's session keeps streaming")
        r = await bystander.request({"type": "ping"})
        check(r.get("type") == "pong", "the other key's connection still answers: %r" % r)

        # The revoked key's session is an orphan: another key may not take it, a
        # rotated key of the same name may, with the token.
        r = await bystander.request({"type": "attach", "session": mine["session"],
                                     "token": mine["token"]})
        check(r.get("type") == "error" and r.get("code") == "not_found",
              "another key cannot attach the orphan: %r" % r)
        ci2 = add_key(srv, "ci", "runner")
        again = await ws_open(srv, headers=bearer(ci2))
        r = await again.request({"type": "attach", "session": mine["session"],
                                 "token": mine["token"]})
        check(r.get("type") == "attached", "the rotated key attaches the orphan: %r" % r)
        # A connection of the new key is not closed by the next rechecks.
        await again.request({"type": "subscribe", "session": mine["session"], **sub})
        check(await harness.wait_until(lambda: len(again.frames.get(mine["session"], [])) > 10,
                                       30), "the rotated key's connection streams")
        check(again.ws.open, "the rotated key's connection stays open")
        st, _, _ = srv.json("GET", "/api/v1/scenarios", headers=bearer(ci2))
        check(st == 200, "REST with the rotated key: %s" % st)

        for c in (again, bystander):
            await c.close()
        srv.stop()
        check("its key \"ci\" was revoked" in srv.stderr(), "the close is logged")
    finally:
        srv.cleanup()


harness.run(main, "test_key_revoke")
