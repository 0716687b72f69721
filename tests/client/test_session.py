"""The Python client's live side (tvsim.Session) against a real `tvsim serve`:
create and subscribe, frames, control, pause/resume/reset/step, speed, share,
ping, close; WebSocket errors as TvsimError; a transparent reconnect with the
token after the socket is cut under it (no sample lost or repeated, a control
in flight still applied); frames() ending at the scenario's duration; attach
from a second client; the API key on the handshake."""
import asyncio
import functools
import json

import clienttest
from clienttest import base, harness
from harness import check

import websockets

import tvsim
from tvsim import TvsimError

T = harness.TIME_SCALE
LONG = base(duration=600, output={"rate": 50})
# The client's own bounds, scaled like the harness's (TSan runs the server slower).
OPTS = {"request_timeout": 30 * T, "open_timeout": 20 * T, "reconnect_timeout": 30 * T,
        "finish_grace": 10 * T}
create = functools.partial(tvsim.Session.create, **OPTS)
attach = functools.partial(tvsim.Session.attach, **OPTS)


async def expect_error(coro, code, path=None, what=""):
    try:
        await coro
    except TvsimError as e:
        check(e.code == code and (path is None or e.path == path) and e.status is None and
              e.message.startswith(e.path), "%s: got %r, want %s at %r" % (what, e, code, path))
        return e
    check(False, "%s: no TvsimError (want %s)" % (what, code))


async def take(session, n, until_finished=False, timeout=60):
    """The next n frames (bounded wait)."""
    out = []

    async def go():
        async for f in session.frames(until_finished=until_finished):
            out.append(f)
            if len(out) >= n:
                return
    await asyncio.wait_for(go(), timeout * T)
    return out


def ks(frames, step=1):
    return [f.k0 + step * i for f in frames for i in range(len(f))]


async def wait_for_frame(session, cond, timeout=60):
    async def go():
        async for f in session.frames(until_finished=False):
            if cond(f):
                return f
    return await asyncio.wait_for(go(), timeout * T)


async def check_basics(url):
    s = await create(url, LONG, channels=["t", "yaw_rate", "steer"], rate=20,
                                   speed=4)
    try:
        check(s.id.startswith("s_") and len(s.token) >= 32, "created: %s %s" % (s.id, s.token))
        check(s.info["sample_rate"] == 50 and s.info["duration"] == 600 and
              "steer" in s.info["inputs"], "info: %s" % {k: s.info.get(k) for k in
                                                         ("sample_rate", "duration", "inputs")})
        check(s.subscription["channels"] == ["t", "yaw_rate", "steer"] and
              s.subscription["units"] == ["s", "rad/s", "rad"], "subscribed: %s" % s.subscription)
        frames = await take(s, 3)
        k = ks(frames)
        check(k == list(range(k[0], k[0] + len(k))), "frames are consecutive: %s" % k[:20])
        f = frames[-1]
        check(len(f["t"]) == len(f) and abs(f.t[-1] - f.k0 / 50 - (len(f) - 1) * 0.02) < 1e-9
              and f.dt == 0.02, "frame columns and times: %r %s" % (f, f.t))
        check(set(f.columns()) == {"t", "yaw_rate", "steer"}, "columns")
        ack = await s.control(steer=0.02)
        check(ack["type"] == "ack" and ack["request"] == "control" and ack["t"] > 0,
              "control ack: %s" % ack)
        f = await wait_for_frame(s, lambda f: f["t"][0] > ack["t"] + 0.05)
        check(all(abs(v - 0.02) < 1e-12 for v in f["steer"]), "steer applied: %s" % f["steer"])
        ack = await s.control({"steer": 0.0, "throttle": 0.1})
        check(ack["request"] == "control", "control with a dict")
        await expect_error(s.control(warp_drive=1), "unknown_input", "/set/warp_drive",
                           "control of an unknown input")
        await expect_error(s.control(steer=50), "bad_value", "/set/steer", "steer out of range")
        await expect_error(s.step(0.1), "bad_state", None, "step while running")
        try:
            await s.control()
            check(False, "control() with no inputs did not raise")
        except ValueError:
            pass

        ack = await s.pause()
        check(ack["state"] == "paused" and s.state == "paused", "pause: %s" % ack)
        t_paused = ack["t"]
        ack = await s.step(0.1)
        check(ack["request"] == "step", "step ack: %s" % ack)
        f = await wait_for_frame(s, lambda f: f["t"][-1] >= t_paused + 0.1 - 1e-9)
        check(abs(f["t"][-1] - (t_paused + 0.1)) < 1e-6, "step advanced 0.1 s: %s after %s"
              % (f["t"][-1], t_paused))
        ack = await s.resume()
        check(ack["state"] == "running", "resume: %s" % ack)
        ack = await s.speed(factor=2)
        check(ack["speed"] == 2, "speed: %s" % ack)
        ack = await s.speed(pacing="realtime")
        check(ack["pacing"] == "realtime", "pacing: %s" % ack)
        ack = await s.reset()
        check(ack["request"] == "reset", "reset: %s" % ack)
        f = await wait_for_frame(s, lambda f: f.epoch == 1)
        check(f.k0 < 250 and f["t"][0] < 5.0, "after reset, the new epoch starts near 0: %r" % f)
        pong = await s.ping()
        check(pong["type"] == "pong" and pong["sessions"] >= 1, "ping: %s" % pong)
        shared = await s.share(True)
        check(shared["type"] == "shared" and shared["watchable"] is True, "share: %s" % shared)
        sub = await s.subscribe(channels=["t", "vx"], rate=10, decimate=5)
        check(sub["channels"] == ["t", "vx"] and sub["decimate"] == 5, "resubscribe: %s" % sub)
        f = await wait_for_frame(s, lambda f: f.channels == ["t", "vx"])
        check(len(f) == 0 or abs(f.dt - 0.1) < 1e-12, "decimated frames: dt %s" % f.dt)
        await expect_error(s.subscribe(rate=5000), "bad_value", "/rate", "subscribe bad rate")
        un = await s.unsubscribe()
        check(un["type"] == "unsubscribed", "unsubscribe: %s" % un)
        events = [e["kind"] for e in s.events]
        check("input" in events, "input events: %s" % events)
    finally:
        closed = await s.close()
    check(closed and closed["type"] == "closed" and closed["reason"] == "closed",
          "close: %s" % closed)
    check(await s.close() == closed, "close twice")
    frames = []
    async for f in s.frames():
        frames.append(f)
    check(frames == [], "frames() after close ends at once")
    await expect_error(create(url, base(duration=-1)), "bad_scenario",
                       "/scenario/duration", "create with a bad scenario")
    await expect_error(create(url, LONG, channels=["t", "warp"]), "bad_value",
                       "/subscribe/channels/1", "create with an unknown channel")


async def check_finish(url):
    # pacing max: as fast as we read; frames() ends with the sample at t = duration.
    got_events = []
    s = await create(url, base(duration=0.5, output={"rate": 20}),
                                   channels=["t", "vx"], pacing="max", numpy=False,
                                   on_event=got_events.append)
    try:
        rows = []

        async def go():
            async for f in s.frames():
                rows.extend(f.samples)
        await asyncio.wait_for(go(), 60 * T)
        ts = [r[0] for r in rows]
        check(len(ts) == 11 and abs(ts[-1] - 0.5) < 1e-9 and isinstance(rows[0], list),
              "every sample up to the duration: %s" % ts)
        check(any(e["kind"] == "finished" for e in got_events) and s.state == "finished",
              "finished event through on_event: %s" % got_events)
        await expect_error(s.resume(), "bad_state", None, "resume after the end")
        await s.reset()
        rows.clear()
        await asyncio.wait_for(go(), 60 * T)
        check(len(rows) == 11, "after reset the session runs to the end again: %d rows"
              % len(rows))
    finally:
        await s.close()


async def check_reconnect(url, srv):
    s = await create(url, LONG, channels=["t", "steer"], rate=25, speed=2)
    try:
        before = await take(s, 3)
        # Cut the socket under the session, with a control on its way.
        s._ws.transport.abort()
        ack = await asyncio.wait_for(s.control(steer=0.01), 60 * T)
        check(ack["request"] == "control", "control across the drop: %s" % ack)
        check(s.reconnects == 1, "reconnected once: %d" % s.reconnects)
        after = await take(s, 4)
        k = ks(before + after)
        check(k == list(range(k[0], k[0] + len(k))),
              "no sample lost or repeated across the reconnect: %s" % k)
        f = await wait_for_frame(s, lambda f: f["t"][0] > ack["t"] + 0.05)
        check(all(abs(v - 0.01) < 1e-12 for v in f["steer"]), "control applied after reconnect")
        ok = await harness.wait_until(lambda: srv.metrics().get("tvsim_connections") == 1,
                                      timeout=30)
        check(ok, "one connection left on the server: %s" % srv.metrics().get("tvsim_connections"))

        # A second client attaches with the token and becomes the owner.
        t = await attach(url, s.id, s.token, channels=["t"], rate=10)
        try:
            check(t.id == s.id and t.info.get("t") is not None, "attach: %s" % t.info.get("t"))
            frames = await take(t, 2)
            check(frames and frames[0].channels == ["t"], "attached frames")
            ack = await t.pause()
            check(ack["state"] == "paused", "the attached owner pauses: %s" % ack)
        finally:
            await t._shutdown()
        await expect_error(attach(url, s.id, "0" * 32), "forbidden", None,
                           "attach with a wrong token")
    finally:
        await s.close()

    # Without reconnect, a drop ends frames() with connection_lost.
    s = await create(url, LONG, channels=["t"], rate=25, reconnect=False)
    try:
        await take(s, 1)
        s._ws.transport.abort()
        try:
            await take(s, 10 ** 6)
            check(False, "frames() went on after a drop without reconnect")
        except TvsimError as e:
            check(e.code == "connection_lost", "drop without reconnect: %r" % e)
        await expect_error(s.pause(), "connection_lost", None, "request after the loss")
    finally:
        await s.close()


async def check_watch(url):
    owner = await create(url, LONG, channels=["t"], rate=20, watchable=True)
    try:
        w = await tvsim.Session.watch(url, owner.id, channels=["t", "vx"], rate=10, **OPTS)
        try:
            check(w.subscription["read_only"] is True and w.info["sample_rate"] == 50,
                  "watch: %s %s" % (w.subscription, w.info))
            frames = await take(w, 2)
            check(frames[0].channels == ["t", "vx"] and abs(frames[-1].t[-1] -
                                                             frames[-1]["t"][-1]) < 1e-9,
                  "watcher frames: %r" % frames)
            await expect_error(w.control(steer=0.01), "forbidden", None, "watcher control")
            # A dropped watcher subscribes again and goes on, no sample repeated.
            w._ws.transport.abort()
            more = await take(w, 3)
            k = ks(frames + more)
            check(w.reconnects == 1 and k == sorted(set(k)), "watcher reconnect: %d, %s"
                  % (w.reconnects, k))
        finally:
            await w.close()
        ack = await owner.pause()
        check(ack["state"] == "paused", "the owner is unaffected by its watcher")
        await owner.share(False)
        await expect_error(tvsim.Session.watch(url, owner.id, **OPTS), "forbidden", None,
                           "watch of a session that is no longer watchable")
    finally:
        await owner.close()


async def check_key():
    seen = []

    async def handler(ws, path=None):
        req = getattr(ws, "request_headers", None) or ws.request.headers
        seen.append(req.get("Authorization"))
        msg = json.loads(await ws.recv())
        await ws.send(json.dumps({"type": "error", "id": msg["id"], "request": "create",
                                  "code": "forbidden", "path": "",
                                  "message": "no key, no session"}))
        await ws.wait_closed()

    server = await websockets.serve(handler, "127.0.0.1", 0, subprotocols=["tvsim.v1"])
    port = server.sockets[0].getsockname()[1]
    try:
        await expect_error(tvsim.Session.create("ws://127.0.0.1:%d/ws" % port, LONG, key="s3cret"),
                           "forbidden", "", "error reply to create")
        check(seen == ["Bearer s3cret"], "Authorization on the handshake: %s" % seen)
    finally:
        server.close()
        await server.wait_closed()
    await expect_error(tvsim.Session.create("ws://127.0.0.1:%d/ws" % port, LONG),
                           "unreachable", None, "nothing listening")


async def main(a):
    await check_key()
    srv = harness.Server(a.tvsim, a.source)
    srv.start()
    try:
        url = clienttest.http_url(srv)
        await check_basics(url)
        await check_finish(url)
        await check_reconnect(url, srv)
        await check_watch(url)
    finally:
        srv.stop()
        srv.cleanup()


if __name__ == "__main__":
    harness.run(main, "client.session", timeout=280 * T)
