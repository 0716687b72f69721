"""Live sessions: create, stream, control (steer flips the yaw rate's sign), pause,
resume, reset, step, speed, close; another connection is refused control; a
reconnect with the token resumes; shutdown closes WebSockets with 1001."""
import asyncio
import time
import json

import websockets

import harness
from harness import check


def mean(xs):
    return sum(xs) / len(xs) if xs else 0.0


async def main(a):
    srv = harness.Server(a.tvsim, a.source, "--grace", "30").start()
    try:
        c = await harness.Client.open(srv)
        sub = {"channels": ["t", "yaw_rate", "steer"], "rate": 50}
        created = await c.create(harness.vehicle_scenario(), subscribe=sub)
        sid = created["session"]
        token = created["token"]
        check(created["id"] == 1, "created names request id 1: %r" % created.get("id"))
        names = [ch["name"] for ch in created["channels"]]
        check("t" in names and "yaw_rate" in names, "channel list has t and yaw_rate: %r" % names)
        check(all("unit" in ch for ch in created["channels"]), "every channel has a unit")
        check("steer" in created["inputs"], "steer is an input: %r" % created["inputs"])
        info = {i["name"]: i for i in created.get("input_info", [])}
        check(info.get("steer", {}).get("unit") == "rad" and info["steer"]["min"] == -1.0
              and info["steer"]["max"] == 1.0, "input_info gives steer's unit and range: %r"
              % info.get("steer"))
        check(len(sid) >= 32 and len(token) >= 32, "id and token are long random strings")
        subd = c.replies.get(2) or []
        ok = await harness.wait_until(lambda: len(c.frames.get(sid, [])) >= 20)
        frames = c.frames.get(sid, [])
        check(ok, "frames stream: %d" % len(frames))
        dt = 1.0 / created["sample_rate"]
        check(not harness.gaps(frames, dt), "no gaps: %r" % harness.gaps(frames, dt)[:5])

        # Steer left, then right: the yaw rate follows the sign.
        ack = await c.request({"type": "control", "session": sid, "set": {"steer": 0.03}})
        check(ack["type"] == "ack" and ack["request"] == "control", "control ack: %r" % ack)
        def advanced(span):
            t_from = c.samples(sid, 0)[-1]
            return lambda: c.samples(sid, 0)[-1] >= t_from + span

        await harness.wait_until(advanced(1.5))
        left = c.samples(sid, 1)[-20:]
        await c.request({"type": "control", "session": sid, "set": {"steer": -0.03}})
        await harness.wait_until(advanced(1.5))
        right = c.samples(sid, 1)[-20:]
        check(mean(left) > 0.01 and mean(right) < -0.01,
              "yaw rate follows steer: left %.4f right %.4f" % (mean(left), mean(right)))

        # Pause: no new samples; resume: samples continue without a gap.
        ack = await c.request({"type": "pause", "session": sid})
        check(ack.get("state") == "paused", "pause ack says paused: %r" % ack)
        # The window is measured on another session's simulated clock (it runs in
        # real time), not by fixed sleeps: on a busy machine both slow down alike.
        clock = await c.create(harness.vehicle_scenario(), subscribe={"channels": ["t"],
                                                                      "rate": 20})

        def clock_past(dt_s):
            t0 = (c.samples(clock["session"], 0) or [0.0])[-1]
            return lambda: (c.samples(clock["session"], 0) or [0.0])[-1] >= t0 + dt_s
        await harness.wait_until(clock_past(0.3))
        n_paused = len(c.samples(sid, 0))
        await harness.wait_until(clock_past(0.7))
        check(len(c.samples(sid, 0)) == n_paused, "no samples while paused")
        await c.request({"type": "close", "session": clock["session"]})
        t_paused = c.samples(sid, 0)[-1]
        step = await c.request({"type": "step", "session": sid, "dt": 0.1})
        check(step["type"] == "ack", "step acked: %r" % step)
        await harness.wait_until(lambda: c.samples(sid, 0)[-1] >= t_paused + 0.1 - 0.5 * dt,
                                 timeout=20)
        t_stepped = c.samples(sid, 0)[-1]
        check(abs(t_stepped - (t_paused + 0.1)) < 1.5 * dt,
              "single step advanced 0.1 s: %.3f -> %.3f" % (t_paused, t_stepped))
        ack = await c.request({"type": "resume", "session": sid})
        check(ack.get("state") == "running", "resume ack says running: %r" % ack)
        await harness.wait_until(advanced(0.5))
        frames = c.frames.get(sid, [])
        check(not harness.gaps(frames, dt), "no gaps across pause/step/resume: %r"
              % harness.gaps(frames, dt)[:5])

        # Speed x4: sim time advances about four times faster than wall time.
        await c.request({"type": "speed", "session": sid, "factor": 4})
        await harness.wait_until(advanced(0.5))  # the new speed has reached the stream
        t0, w0 = c.samples(sid, 0)[-1], time.monotonic()
        await harness.wait_until(advanced(4.0))
        t1, w1 = c.samples(sid, 0)[-1], time.monotonic()
        # Pacing follows the wall clock, so sim time over the wall time it took is the
        # factor (a busy machine delays frames but does not change the ratio much).
        check(2.5 < (t1 - t0) / (w1 - w0) < 6.0,
              "speed 4 advances ~4 s of sim per s: %.2f" % ((t1 - t0) / (w1 - w0)))
        await c.request({"type": "speed", "session": sid, "factor": 1})

        # Reset: a new epoch starting at t = 0.
        ack = await c.request({"type": "reset", "session": sid})
        check(ack["type"] == "ack" and ack["t"] == 0, "reset ack at t = 0: %r" % ack)
        await harness.wait_until(lambda: c.frames[sid][-1]["epoch"] >= 1)
        last = c.frames[sid][-1]
        check(last["epoch"] >= 1 and last["samples"][-1][0] < 1.0,
              "after reset the epoch bumps and t restarts: %r" % (last["epoch"],))

        # A preset plus overrides; created names the mechanism.
        pr = await c.request({"type": "create", "preset": "ntu_vehicle_brake",
                              "overrides": {"duration": 30}})
        check(pr["type"] == "created" and pr["duration"] == 30 and pr["mechanism"] == "ntu",
              "preset with overrides: %r" % {k: pr.get(k) for k in ("type", "duration",
                                                                    "mechanism", "axle")})
        await c.request({"type": "close", "session": pr["session"]})

        # Another connection may neither control nor watch (not watchable) ...
        other = await harness.Client.open(srv)
        r = await other.request({"type": "control", "session": sid, "set": {"steer": 0}})
        check(r["type"] == "error" and r["code"] == "forbidden" and r["path"] == "/session",
              "foreign control refused: %r" % r)
        r = await other.request({"type": "subscribe", "session": sid})
        check(r["type"] == "error" and r["code"] == "forbidden", "foreign watch refused: %r" % r)
        r = await other.request({"type": "close", "session": sid})
        check(r["type"] == "error" and r["code"] == "forbidden", "foreign close refused: %r" % r)
        r = await other.request({"type": "share", "session": sid, "watchable": True})
        check(r["type"] == "error" and r["code"] == "forbidden", "foreign share refused: %r" % r)
        # The owner allows watchers later on; then the other connection may watch.
        r = await c.request({"type": "share", "session": sid, "watchable": True})
        check(r["type"] == "shared" and r["watchable"] is True, "share: %r" % r)
        r = await other.request({"type": "subscribe", "session": sid, "channels": ["t"],
                                 "rate": 5})
        check(r["type"] == "subscribed" and r["read_only"] is True, "watch once shared: %r" % r)
        await other.request({"type": "unsubscribe", "session": sid})
        await c.request({"type": "share", "session": sid, "watchable": False})
        # ... but may with the token.
        r = await other.request({"type": "pause", "session": sid, "token": token})
        check(r["type"] == "ack", "control with the token accepted: %r" % r)
        await other.request({"type": "resume", "session": sid, "token": token})
        await other.close()

        # A watchable session accepts read-only watchers.
        w = await c.create(harness.vehicle_scenario(), watchable=True)
        watcher = await harness.Client.open(srv)
        r = await watcher.request({"type": "subscribe", "session": w["session"],
                                   "channels": ["t"], "rate": 10})
        check(r["type"] == "subscribed" and r["read_only"] is True, "watcher subscribed: %r" % r)
        r = await watcher.request({"type": "pause", "session": w["session"]})
        check(r["type"] == "error" and r["code"] == "forbidden", "watcher cannot control: %r" % r)
        await harness.wait_until(lambda: len(watcher.frames.get(w["session"], [])) >= 2)
        check(len(watcher.frames.get(w["session"], [])) >= 2, "watcher receives frames")
        await watcher.close()

        # Disconnect, reconnect with the token, resume where it was.
        t_before = c.samples(sid, 0)[-1]
        await c.close()
        # The server has seen the close once it counts no connection.
        await harness.wait_until(lambda: srv.json("GET", "/api/v1/health")[2]["connections"] == 0,
                                 30, poll=0.05)
        c2 = await harness.Client.open(srv)
        r = await c2.request({"type": "attach", "session": sid, "token": "0" * 32})
        check(r["type"] == "error" and r["code"] == "forbidden", "wrong token refused: %r" % r)
        r = await c2.request({"type": "attach", "session": sid, "token": token})
        check(r["type"] == "attached" and r["session"] == sid, "attach with token: %r" % r)
        check(abs(r["t"] - t_before) < 0.5, "the session waited while orphaned: %.3f vs %.3f"
              % (r["t"], t_before))
        r = await c2.request({"type": "subscribe", "session": sid, "channels": ["t", "yaw_rate"]})
        check(r["type"] == "subscribed", "resubscribed: %r" % r)
        await harness.wait_until(lambda: len(c2.samples(sid, 0)) > 20 and
                                 c2.samples(sid, 0)[-1] > t_before)
        ts = c2.samples(sid, 0)
        check(len(ts) > 20 and ts[-1] > t_before, "streaming resumed after reconnect")
        # The first frame of the new subscription may report samples dropped while
        # no one was subscribed (on a busy machine the session ticks before the
        # pause lands); from it on, the stream must be continuous.
        after = [p for p in harness.gaps(c2.frames.get(sid, []), dt)
                 if not p.startswith("frame 0 reports")]
        check(not after, "no gaps after reconnect: %r" % after[:5])
        r = await c2.request({"type": "control", "session": sid, "set": {"steer": 0.01}})
        check(r["type"] == "ack", "the re-attached connection controls: %r" % r)

        # As fast as the client reads: a 5 s scenario arrives whole, quickly, then finishes.
        fast = await c2.create(harness.vehicle_scenario(duration=5), pacing="max",
                               subscribe={"channels": ["t", "yaw_rate"], "rate": 50})
        # The finished event may overtake the last frame: wait for both.
        await harness.wait_until(lambda: any(e["session"] == fast["session"] and
                                             e["kind"] == "finished" for e in c2.events) and
                                 abs((c2.samples(fast["session"], 0) or [0])[-1] - 5.0) < 1e-6,
                                 60)
        ffr = c2.frames.get(fast["session"], [])
        fts = c2.samples(fast["session"], 0)
        check(fts and abs(fts[-1] - 5.0) < 1e-6, "max pacing reached the duration: %r"
              % (fts[-1] if fts else None))
        check(not harness.gaps(ffr, 1.0 / fast["sample_rate"]), "max pacing without gaps")
        check(any(e["session"] == fast["session"] and e["kind"] == "finished" for e in c2.events),
              "a finished event at the end")
        r = await c2.request({"type": "resume", "session": fast["session"]})
        check(r["type"] == "error" and r["code"] == "bad_state", "resume after the end: %r" % r)

        # A solver failure ends that session with an error message, nothing else.
        failing = harness.vehicle_scenario(duration=10)
        failing["solver"] = {"max_steps": 10, "rtol": 1e-10, "atol": 1e-12}
        failing["driver"]["steer"] = [[0, 0], [1, 0], [1.1, 0.03]]
        doomed = await c2.create(failing, subscribe={"channels": ["t"]})
        await harness.wait_until(lambda: any(m["session"] == doomed["session"]
                                             for m in c2.closed), 30)
        closed = [m for m in c2.closed if m["session"] == doomed["session"]]
        check(closed and closed[0]["reason"] == "error" and "CV_" in closed[0]["message"],
              "solver failure closes the session with its message: %r" % closed)
        errs = [e for e in c2.events if e["session"] == doomed["session"] and e["kind"] == "error"]
        check(len(errs) == 1, "one error event: %r" % errs)
        n = len(c2.samples(sid, 0))
        check(await harness.wait_until(lambda: len(c2.samples(sid, 0)) > n, 30),
              "the other session kept streaming")

        # Close: the reply names the request; the session is gone afterwards.
        r = await c2.request({"type": "close", "session": sid})
        check(r["type"] == "closed" and r["session"] == sid, "close reply: %r" % r)
        r = await c2.request({"type": "pause", "session": sid})
        check(r["type"] == "error" and r["code"] == "not_found", "closed session gone: %r" % r)

        m = srv.metrics()
        check(m.get('tvsim_sessions{state="running"}', 0) +
              m.get('tvsim_sessions{state="stopped"}', 0) >= 1, "metrics count sessions")
        check(m.get("tvsim_frames_sent_total", 0) > 100, "metrics count frames")

        # Shutdown closes open WebSockets with 1001.
        srv.terminate()
        try:
            await asyncio.wait_for(c2.reader, 15)
        except asyncio.TimeoutError:
            pass
        check(c2.ws.close_code == 1001, "shutdown closes with 1001: %r" % c2.ws.close_code)
        srv.stop()
    finally:
        srv.cleanup()

    # Grace period expiry, on its own short-grace server.
    srv = harness.Server(a.tvsim, a.source, "--grace", "0.5").start()
    try:
        c = await harness.Client.open(srv)
        created = await c.create(harness.vehicle_scenario())
        await c.close()
        # Freed once the grace period is over: health counts no session.
        check(await harness.wait_until(
            lambda: srv.json("GET", "/api/v1/health")[2]["sessions"] == 0, 30, poll=0.1),
            "the orphan is freed after the grace period")
        c = await harness.Client.open(srv)
        r = await c.request({"type": "attach", "session": created["session"],
                             "token": created["token"]})
        check(r["type"] == "error" and r["code"] == "not_found",
              "session freed after the grace period: %r" % r)
        await c.close()
        srv.stop()
    finally:
        srv.cleanup()


harness.run(main, "test_sessions")
