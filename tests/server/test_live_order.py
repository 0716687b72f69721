"""What a live client reads comes in the order of the simulation (docs/protocol.md
"event"):

- the `finished` event comes after the session's last frame: a client that
  stops reading at `finished` has every sample up to the duration, at any
  subscription rate, in JSON and binary frames.
Every message is checked against docs/api/asyncapi.json (harness.Client).
"""
import asyncio

import harness
from harness import Client, Server, check, run


class OrderedClient(Client):
    """harness.Client that also keeps every message in the order it arrived."""

    def __init__(self, ws):
        self.log = []
        super().__init__(ws)

    def _check_contract(self, msg):
        self.log.append(msg)
        super()._check_contract(msg)


def frames_before(log, session, pred):
    """The frames of session that came before the first message matching pred."""
    out = []
    for m in log:
        if pred(m):
            return out, m
        if m.get("type") == "frame" and m.get("session") == session:
            out.append(m)
    return out, None


async def finished_after_last_frame(srv, rate, encoding, duration=0.6, sample_rate=100):
    cl = await OrderedClient.open(srv)
    try:
        sub = {"channels": ["t", "vx"], "rate": rate}
        if encoding != "json":
            sub["encoding"] = encoding
        created = await cl.create(harness.vehicle_scenario(duration=duration), pacing="max",
                                  sample_rate=sample_rate, subscribe=sub)
        sid = created["session"]
        what = "rate %g %s" % (rate, encoding)

        def finished(m):
            return m.get("type") == "event" and m.get("kind") == "finished" and \
                m.get("session") == sid
        ok = await harness.wait_until(lambda: any(finished(m) for m in cl.log), timeout=60)
        if not check(ok, "%s: no finished event" % what):
            return
        if encoding == "json":
            before, ev = frames_before(cl.log, sid, finished)
        else:  # binary frames bypass the JSON log: all frames read before the event
            before, ev = cl.frames.get(sid, []), next(m for m in cl.log if finished(m))
        ts = [row[0] for f in before for row in f["samples"]]
        n_want = int(round(duration * sample_rate)) + 1
        check(len(ts) == n_want and ts and abs(ts[-1] - duration) < 1e-9,
              "%s: before finished (t = %r) the client had %d samples ending at t = %r, "
              "want %d ending at %g" % (what, ev.get("t"), len(ts), ts[-1] if ts else None,
                                        n_want, duration))
        check(harness.gaps(before, 1.0 / sample_rate) == [], "%s: gaps %r"
              % (what, harness.gaps(before, 1.0 / sample_rate)[:3]))
    finally:
        await cl.close()


async def main(a):
    srv = Server(a.tvsim, a.source).start()
    try:
        for rate, enc in ((1000, "json"), (50, "json"), (2, "json"), (50, "f64")):
            await finished_after_last_frame(srv, rate, enc)
    finally:
        srv.stop()


if __name__ == "__main__":
    run(main, "test_live_order")
