"""What a live client reads comes in the order of the simulation (docs/protocol.md
"ack", "event", "step"):

- the `finished` event comes after the session's last frame: a client that
  stops reading at `finished` has every sample up to the duration, at any
  subscription rate, in JSON and binary frames;
- a `step`'s ack comes once the step is done, after the step's frames, and its
  `t` is the time the step reached (t before + dt), also for steps that take
  several ticks and for a step cut short by the duration.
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


async def step_acks(srv):
    cl = await OrderedClient.open(srv)
    try:
        # At 1 kHz a tick spans at most 2.048 s (half the ring, --ring-samples 4096):
        # the 3 s step takes two ticks (and fits the ring: nothing is dropped).
        created = await cl.create(harness.vehicle_scenario(duration=4.0), paused=True,
                                  sample_rate=1000,
                                  subscribe={"channels": ["t", "vx"], "rate": 1000})
        sid = created["session"]
        t = 0.0
        # one tick; two ticks; cut short by the duration
        for dt, want in ((0.05, 0.05), (3.0, 3.05), (10.0, 4.0)):
            ack = await cl.request({"type": "step", "session": sid, "dt": dt}, timeout=60)
            if not check(ack.get("type") == "ack", "step %g: %r" % (dt, ack)):
                return
            check(abs(ack["t"] - want) < 1e-9, "step %g from t = %g: ack t = %r, want %g"
                  % (dt, t, ack["t"], want))
            check(ack["state"] == "paused", "step %g: state %r" % (dt, ack["state"]))
            before, _ = frames_before(cl.log, sid, lambda m: m is ack)
            ts = [row[0] for f in before for row in f["samples"]]
            check(ts and abs(ts[-1] - want) < 1e-9, "step %g: the ack came before the step's "
                  "last sample (samples end at %r, ack t = %r)" % (dt, ts[-1] if ts else None,
                                                                  ack["t"]))
            t = want
        check(harness.gaps(cl.frames.get(sid, []), 0.001) == [], "steps: gaps %r"
              % harness.gaps(cl.frames.get(sid, []), 0.001)[:3])
        # a step while running is still refused at once
        await cl.request({"type": "reset", "session": sid})
        await cl.request({"type": "resume", "session": sid})
        err = await cl.request({"type": "step", "session": sid, "dt": 0.1})
        check(err.get("type") == "error" and err.get("code") == "bad_state",
              "step while running: %r" % err)
    finally:
        await cl.close()


async def main(a):
    srv = Server(a.tvsim, a.source).start()
    try:
        for rate, enc in ((1000, "json"), (50, "json"), (2, "json"), (50, "f64")):
            await finished_after_last_frame(srv, rate, enc)
        await step_acks(srv)
    finally:
        srv.stop()


if __name__ == "__main__":
    run(main, "test_live_order")
