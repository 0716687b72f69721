"""Slow clients: a reader that never reads stays within the bound. With policy
"drop" its frames are dropped (and counted in the next frame it reads); with
policy "disconnect" it is cut off. Server memory stays bounded meanwhile, and a
normal client keeps streaming without gaps."""
import asyncio
import json
import socket

import websockets

import harness
from harness import check

RING_SAMPLES = 4096


async def stalled_connection(srv, policy):
    """A WebSocket whose owner never reads: tiny receive buffer, queue of one."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    sock.connect(("127.0.0.1", srv.port))
    ws = await websockets.connect(srv.url("/ws"), subprotocols=[harness.PROTOCOL], sock=sock,
                                  max_queue=1, read_limit=4096, max_size=None,
                                  close_timeout=1)
    await ws.send(json.dumps({"type": "create", "id": 1, "speed": 200,
                              "scenario": harness.vehicle_scenario(duration=3600),
                              "subscribe": {"rate": 100, "policy": policy}}))
    return ws


async def main(a):
    srv = harness.Server(a.tvsim, a.source, "--ring-samples", str(RING_SAMPLES),
                         "--ring-frames", "64").start()
    try:
        normal = await harness.Client.open(srv)
        ok = await normal.create(harness.vehicle_scenario(),
                                 subscribe={"channels": ["t", "yaw_rate"], "rate": 50})
        dropper = await stalled_connection(srv, "drop")
        cutter = await stalled_connection(srv, "disconnect")
        # The stall has taken hold once the server drops frames for one reader and
        # has cut the other off (events, not a fixed wait).
        def stalled():
            m = srv.metrics()
            return m.get("tvsim_frames_dropped_total", 0) > 0 and \
                m.get("tvsim_ws_slow_disconnects_total", 0) >= 1
        check(await harness.wait_until(stalled, 60, poll=0.1),
              "the server dropped frames and cut off the stalled readers")
        rss0 = srv.rss_kib()
        # Watch memory while the normal client receives 100 more frames.
        samples_max = 0
        target = len(normal.frames.get(ok["session"], [])) + 100

        def watched():
            nonlocal samples_max
            samples_max = max(samples_max, srv.metrics().get("tvsim_ring_samples", 0))
            return len(normal.frames.get(ok["session"], [])) >= target
        check(await harness.wait_until(watched, 60, poll=0.25),
              "the normal client received 100 frames while the readers stalled")
        rss1 = srv.rss_kib()
        m = srv.metrics()
        check(m.get("tvsim_frames_dropped_total", 0) > 0,
              "frames were dropped for the stalled reader: %r" % m.get("tvsim_frames_dropped_total"))
        check(m.get("tvsim_ws_slow_disconnects_total", 0) >= 1,
              "the disconnect-policy reader was cut off: %r"
              % m.get("tvsim_ws_slow_disconnects_total"))
        check(samples_max <= 3 * RING_SAMPLES,
              "ring memory bounded: %d samples held (bound %d)" % (samples_max, 3 * RING_SAMPLES))
        check(rss1 - rss0 < 30 * 1024, "server RSS grew %d KiB while the reader stalled"
              % (rss1 - rss0))
        # The dropping reader is still connected and learns how much it missed.
        dropped = 0
        got_frame = False
        try:
            for _ in range(400):
                msg = json.loads(await asyncio.wait_for(dropper.recv(), 5))
                if msg.get("type") == "frame":
                    got_frame = True
                    dropped += msg.get("dropped", 0)
                    if dropped:
                        break
        except (asyncio.TimeoutError, websockets.ConnectionClosed) as e:
            check(False, "drop-policy reader lost its connection: %r" % (e,))
        check(got_frame and dropped > 0, "a frame reports the dropped count: %d" % dropped)
        # The cut-off reader finds its connection closed once it reads.
        closed = False
        try:
            for _ in range(100000):
                await asyncio.wait_for(cutter.recv(), 5)
        except websockets.ConnectionClosed:
            closed = True
        except asyncio.TimeoutError:
            pass
        check(closed, "disconnect-policy reader was disconnected")
        frames = normal.frames.get(ok["session"], [])
        check(len(frames) > 100, "the normal client kept streaming (%d frames)" % len(frames))
        check(not harness.gaps(frames, 1.0 / ok["sample_rate"]), "normal client without gaps")
        dropper.transport.abort()  # it cannot read the close handshake
        await normal.close()
        srv.stop()
    finally:
        srv.cleanup()


harness.run(main, "test_slow_client")
