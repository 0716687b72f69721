"""Access control (issue 11): API keys made by `tvsim keys` and kept as hashes in the
job store; once a key exists every REST request needs `Authorization: Bearer KEY`
(401 with WWW-Authenticate, 403 for a role that may not) and a WebSocket sends the
header or starts with hello; the dashboard's files and /api/v1/health stay public;
batches and sessions belong to their key (404 for another, admin excepted); quotas
per key; audit lines; a non-loopback --host without a key refuses to start. Runs
against both store backends (server.pg.test_auth)."""
import asyncio
import json
import os
import sqlite3
import subprocess

import websockets

import harness
from harness import Server, check, connect, run, vehicle_scenario

SMALL_RUN = {"scenario": vehicle_scenario(duration=0.2)}


def small_batch(n=2):
    return {"sweep": {"base": vehicle_scenario(duration=0.2),
                      "grid": {"/driver/initial_speed": [10 + i for i in range(n)]}}}


def keys(srv, *argv, expect=0):
    """Runs `tvsim keys ...` against the server's store; returns (stdout, stderr)."""
    cmd = [srv.tvsim, "keys"] + list(argv)
    if srv.store_uri:
        cmd += ["--store", srv.store_uri]
    else:
        cmd += ["--data-dir", srv.data_dir]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=60 * harness.TIME_SCALE)
    check(p.returncode == expect, "%s: exit %d, want %d: %s" % (" ".join(argv), p.returncode,
                                                                expect, p.stderr))
    return p.stdout, p.stderr


def add_key(srv, name, role):
    out, _ = keys(srv, "add", name, "--role", role)
    key = out.strip()
    check(key.startswith("tvsk_") and len(key) == 48, "a new key: tvsk_ + 43 characters: %r" % key)
    return key


def bearer(key):
    return {"Authorization": "Bearer " + key}


def stored_hashes(srv):
    if srv.store == "postgresql":
        return harness.PG.psql(srv.store_db, "SELECT hash FROM api_keys").split()
    db = sqlite3.connect(os.path.join(srv.data_dir, "tvsim.db"))
    try:
        return [r[0] for r in db.execute("SELECT hash FROM api_keys")]
    finally:
        db.close()


async def ws_first_reply(srv, first=None, headers=None):
    """Opens a WebSocket (optionally with headers), sends first, returns (reply, close code)."""
    kw = {"additional_headers": headers} if headers else {}
    try:
        ws = await connect(srv, **kw)
    except TypeError:  # websockets < 13 names it extra_headers
        ws = await connect(srv, extra_headers=headers)
    reply = None
    try:
        if first is not None:
            await ws.send(json.dumps(first))
        reply = json.loads(await asyncio.wait_for(ws.recv(), 20 * harness.TIME_SCALE))
        await asyncio.wait_for(ws.wait_closed(), 20 * harness.TIME_SCALE)
    except websockets.ConnectionClosed:
        pass
    except asyncio.TimeoutError:
        pass
    code = ws.close_code
    await ws.close()
    return reply, code


async def ws_open(srv, headers=None):
    kw = {"additional_headers": headers} if headers else {}
    try:
        ws = await connect(srv, **kw)
    except TypeError:
        ws = await connect(srv, extra_headers=headers)
    return harness.Client(ws)


def audit_lines(path):
    if not os.path.exists(path):
        return []
    with open(path) as f:
        return [json.loads(line) for line in f if line.strip()]


async def main(a):
    srv = Server(a.tvsim, a.source)
    audit = os.path.join(srv.tmp, "audit.jsonl")
    srv.extra += ["--audit-log", audit]
    srv.start()
    try:
        # No key yet: --auth auto answers without one, and health says so.
        status, _, doc = srv.json("GET", "/api/v1/health")
        check(status == 200 and doc["auth"] == {"mode": "auto", "required": False},
              "health before any key: %s %r" % (status, doc and doc.get("auth")))
        status, _, _ = srv.json("POST", "/api/v1/runs", SMALL_RUN)
        check(status == 200, "no key: runs are open, got %s" % status)

        out, _ = keys(srv, "list")
        check("no keys" in out, "keys list on an empty store: %r" % out)
        admin = add_key(srv, "boss", "admin")
        runner = add_key(srv, "ci", "runner")
        viewer = add_key(srv, "wall", "viewer")
        other = add_key(srv, "lab", "runner")
        # Only hashes are stored, never a key.
        hashes = stored_hashes(srv)
        check(len(hashes) == 4 and all(len(h) == 64 for h in hashes),
              "four SHA-256 hashes stored: %r" % hashes)
        check(not any(k in " ".join(hashes) for k in (admin, runner, viewer, other)),
              "no key is stored in clear")
        out, _ = keys(srv, "list")
        check(all(n in out for n in ("boss", "ci", "wall", "lab")) and "runner" in out and
              "tvsk_" not in out, "keys list shows names and roles, never keys: %r" % out)
        _, err = keys(srv, "add", "ci", expect=2)
        check("already has an active key" in err, "a second active key of a name: %r" % err)
        _, err = keys(srv, "add", "bad name", expect=2)
        check("NAME must be" in err, "a bad key name is refused: %r" % err)
        _, err = keys(srv, "add", "x", "--role", "root", expect=2)
        check("--role must be viewer, runner or admin" in err, "a bad role: %r" % err)

        # Now every REST request needs a key; health and the dashboard stay public.
        status, _, doc = srv.json("GET", "/api/v1/health")
        check(status == 200 and doc["auth"]["required"] is True, "health says auth is on: %r"
              % (doc and doc.get("auth")))
        with open(os.path.join(srv.web_dir, "index.html"), "w") as f:
            f.write("<html></html>")
        status, _, _ = srv.http("GET", "/index.html")
        check(status == 200, "static files stay public: %s" % status)
        for method, path, body in (("GET", "/api/v1/presets", None),
                                   ("POST", "/api/v1/runs", SMALL_RUN),
                                   ("POST", "/api/v1/batches", small_batch()),
                                   ("GET", "/metrics", None)):
            status, hdrs, doc = srv.json(method, path, body)
            check(status == 401 and (doc or {}).get("error", {}).get("code") == "unauthorized",
                  "%s %s without a key: want 401, got %s %r" % (method, path, status, doc))
            check(hdrs.get("www-authenticate", "").startswith("Bearer"),
                  "%s %s: 401 has WWW-Authenticate: Bearer: %r" % (method, path, hdrs))
        status, _, doc = srv.json("GET", "/api/v1/presets", headers=bearer("tvsk_" + "A" * 43))
        check(status == 401 and "not valid" in doc["error"]["message"],
              "an unknown key: 401: %s %r" % (status, doc))
        status, _, _ = srv.json("GET", "/api/v1/presets", headers={"Authorization": "Basic eDp5"})
        check(status == 401, "another scheme than Bearer: 401, got %s" % status)

        # Roles: viewer reads, runner runs, admin does everything.
        status, _, _ = srv.json("GET", "/api/v1/presets", headers=bearer(viewer))
        check(status == 200, "viewer may GET: %s" % status)
        status, _, doc = srv.json("POST", "/api/v1/runs", SMALL_RUN, headers=bearer(viewer))
        check(status == 403 and doc["error"]["code"] == "forbidden" and
              "viewer" in doc["error"]["message"], "viewer may not run: %s %r" % (status, doc))
        status, _, doc = srv.json("POST", "/api/v1/runs", SMALL_RUN, headers=bearer(runner))
        check(status == 200 and "kpis" in (doc or {}), "runner runs: %s" % status)
        status, _, doc = srv.json("POST", "/api/v1/batches", small_batch(),
                                  headers=bearer(runner))
        check(status == 202, "runner makes a batch: %s %r" % (status, doc))
        bid = doc["id"]

        # A batch belongs to its key: another key (not admin) gets 404, as for no batch.
        status, _, _ = srv.json("GET", "/api/v1/batches/" + bid, headers=bearer(runner))
        check(status == 200, "the owner sees its batch: %s" % status)
        for path in ("", "/results", "/sensitivity?kpi=x"):
            status, _, doc = srv.json("GET", "/api/v1/batches/" + bid + path,
                                      headers=bearer(other))
            check(status == 404, "another key: GET batch%s is 404, got %s" % (path, status))
        status, _, _ = srv.json("GET", "/api/v1/batches/" + bid, headers=bearer(viewer))
        check(status == 404, "a viewer key does not see another key's batch: %s" % status)
        status, _, _ = srv.json("DELETE", "/api/v1/batches/" + bid, headers=bearer(other))
        check(status == 404, "another key may not cancel it: %s" % status)
        status, _, _ = srv.json("GET", "/api/v1/batches/" + bid + "/results",
                                headers=bearer(admin))
        check(status == 200, "admin sees every batch: %s" % status)
        status, _, doc = srv.json("DELETE", "/api/v1/batches/" + bid, headers=bearer(admin))
        check(status in (200, 409), "admin may cancel another key's batch: %s %r" % (status, doc))

        # WebSocket: the handshake's header, or hello first; else an error and a close.
        reply, code = await ws_first_reply(srv, {"type": "ping", "id": 1})
        check(reply and reply.get("type") == "error" and reply.get("code") == "unauthorized",
              "no key, no hello: an error first: %r" % reply)
        check(code == 1008, "then the connection closes with 1008, got %s" % code)
        reply, code = await ws_first_reply(srv, {"type": "hello", "key": "tvsk_wrong"})
        check(reply and reply.get("code") == "unauthorized" and code == 1008,
              "hello with a wrong key: error and close: %r %s" % (reply, code))
        reply, code = await ws_first_reply(srv, headers=bearer("tvsk_wrong"))
        check(reply and reply.get("code") == "unauthorized" and code == 1008,
              "a wrong key in the handshake: error and close: %r %s" % (reply, code))

        c = await ws_open(srv)
        r = await c.request({"type": "hello", "key": runner})
        check(r.get("type") == "welcome" and r.get("key") == "ci" and r.get("role") == "runner",
              "hello with a key: welcome: %r" % r)
        created = await c.create(vehicle_scenario(duration=30.0), paused=True)
        sid, token = created["session"], created["token"]
        # Another key does not see the session at all, even with its token.
        v = await ws_open(srv, headers=bearer(viewer))
        r = await v.request({"type": "ping"})
        check(r.get("type") == "pong", "a viewer key in the handshake: ping answers: %r" % r)
        r = await v.request({"type": "create", "preset": "toyota_new_ev"})
        check(r.get("type") == "error" and r.get("code") == "forbidden",
              "a viewer may not create sessions: %r" % r)
        o = await ws_open(srv, headers=bearer(other))
        r = await o.request({"type": "attach", "session": sid, "token": token})
        check(r.get("type") == "error" and r.get("code") == "not_found",
              "another key's session is not found even with its token: %r" % r)
        b = await ws_open(srv, headers=bearer(admin))
        r = await b.request({"type": "subscribe", "session": sid, "token": token})
        check(r.get("type") == "subscribed", "admin may watch any session: %r" % r)
        r = await c.request({"type": "close", "session": sid})
        check(r.get("type") == "closed", "the owner closes it: %r" % r)
        for cl in (c, v, o, b):
            await cl.close()

        # A revoked key is refused at once, on REST and on hello.
        keys(srv, "revoke", "lab")
        status, _, _ = srv.json("GET", "/api/v1/presets", headers=bearer(other))
        check(status == 401, "a revoked key: 401, got %s" % status)
        reply, code = await ws_first_reply(srv, {"type": "hello", "key": other})
        check(reply and reply.get("code") == "unauthorized" and code == 1008,
              "hello with a revoked key: %r %s" % (reply, code))
        _, err = keys(srv, "revoke", "lab", expect=2)
        check("no active key" in err, "revoking twice: %r" % err)
        out, _ = keys(srv, "list")
        lab = [l for l in out.splitlines() if l.startswith("lab")]
        check(lab and lab[0].split()[-1] != "-", "the revoked key is listed with its time: %r"
              % lab)
        # The name can get a new key (rotation), which owns the name's batches.
        other2 = add_key(srv, "lab", "runner")
        status, _, _ = srv.json("GET", "/api/v1/presets", headers=bearer(other2))
        check(status == 200, "a rotated key works: %s" % status)

        # Audit lines: who, what, when, from where, with what result.
        lines = audit_lines(audit)
        acts = [(l["action"], l["key"], l["result"]) for l in lines]
        check(("run", "ci", "ok") in acts, "audit: ci's run: %r" % acts)
        check(("run", "wall", "error:403") in acts, "audit: the viewer's refused run: %r" % acts)
        check(("run", None, "error:401") in acts, "audit: a run without a key: %r" % acts)
        check(any(x[0] == "batch.create" and x[1] == "ci" and x[2] == "ok" for x in acts),
              "audit: the batch: %r" % acts)
        check(("batch.cancel", "lab", "error:404") in acts and
              any(x[:2] == ("batch.cancel", "boss") and x[2] in ("ok", "error:409")
                  for x in acts), "audit: the cancels: %r" % acts)
        check(any(l["action"] == "session.create" and l["key"] == "ci" and
                  l["object"] == sid for l in lines), "audit: the session: %r" % acts)
        check(all(set(l) == {"time", "key", "remote", "action", "object", "result"} and
                  l["time"].endswith("Z") for l in lines), "audit lines have every field")
        check(all(l["remote"] == "127.0.0.1" for l in lines if l["action"] != "session.close"),
              "audit lines name the remote address")
    finally:
        srv.stop()
        srv.cleanup()

    # --auth required with no key at all: everything but health needs a key.
    srv2 = Server(a.tvsim, a.source, "--auth", "required").start()
    try:
        status, _, _ = srv2.json("GET", "/api/v1/presets")
        check(status == 401, "--auth required without keys: 401, got %s" % status)
        status, _, doc = srv2.json("GET", "/api/v1/health")
        check(status == 200 and doc["auth"]["required"] is True, "health: %r" % doc.get("auth"))
    finally:
        srv2.stop()
        srv2.cleanup()

    # --auth none: keys are ignored.
    srv3 = Server(a.tvsim, a.source, "--auth", "none").start()
    try:
        add_key(srv3, "x", "viewer")
        status, _, _ = srv3.json("POST", "/api/v1/runs", SMALL_RUN)
        check(status == 200, "--auth none: no key needed even when keys exist: %s" % status)
    finally:
        srv3.stop()
        srv3.cleanup()

    # A non-loopback --host with no key and no --auth none refuses to start, saying why.
    srv4 = Server(a.tvsim, a.source, "--host", "0.0.0.0")
    try:
        cmd = [a.tvsim, "serve", "--port", "0", "--host", "0.0.0.0", "--data-dir",
               srv4.data_dir] + (["--store", srv4.store_uri] if srv4.store_uri else [])
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=60 * harness.TIME_SCALE)
        check(p.returncode == 2 and "refusing to listen on 0.0.0.0" in p.stderr and
              "--auth none" in p.stderr and "tvsim keys add" in p.stderr,
              "non-loopback without keys: exit 2 and why: %d %r" % (p.returncode, p.stderr))
        # With --auth none the check passes: the start then fails only at the bind of an
        # address this machine does not have (TEST-NET-1), nothing is sent anywhere.
        cmd2 = [a.tvsim, "serve", "--port", "0", "--host", "192.0.2.1", "--auth", "none",
                "--data-dir", srv4.data_dir] + (["--store", srv4.store_uri]
                                                if srv4.store_uri else [])
        p = subprocess.run(cmd2, capture_output=True, text=True, timeout=60 * harness.TIME_SCALE)
        check("refusing" not in p.stderr and "cannot listen on 192.0.2.1" in p.stderr,
              "--auth none passes the check: %d %r" % (p.returncode, p.stderr))
    finally:
        srv4.cleanup()


if __name__ == "__main__":
    run(main, "test_auth")
