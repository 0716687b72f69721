"""Binary frames (issue 15, docs/protocol.md "Binary frames"): subscribe with
"encoding" "f64" or "f32" gets binary WebSocket messages whose rows equal the JSON
frames' values of the same session (f64 exactly up to JSON's 9 digits, f32 as the
float32 rounding of the f64 value), with seq and k0 continuous, the header naming
the session, epoch and dt; a bad encoding is an error naming the field; the
default stays JSON text."""
import math
import struct

from harness import Client, Server, check, gaps, run, vehicle_scenario, wait_until

CHANNELS = ["t", "yaw_rate", "vx", "steer"]


def by_k(frames):
    """Rows by sample index k, and the problems of the frame sequence."""
    rows = {}
    for f in frames:
        dt = f["dt"]
        step = max(1, round(dt * 100))  # 100 Hz sessions: decimate
        for i, row in enumerate(f["samples"]):
            rows[f["k0"] + step * i] = row
    return rows


def f32(v):
    return struct.unpack("<f", struct.pack("<f", v))[0]


async def main(a):
    srv = Server(a.tvsim, a.source).start()
    try:
        owner = await Client.open(srv)
        sc = vehicle_scenario(duration=60.0)
        sc["driver"]["steer"] = [[0, 0], [0.3, 0], [0.4, 0.03]]
        created = await owner.create(sc, subscribe={"channels": CHANNELS, "rate": 50})
        sid, token = created["session"], created["token"]

        watchers = {}
        for enc in ("f64", "f32"):
            c = await Client.open(srv)
            r = await c.request({"type": "subscribe", "session": sid, "token": token,
                                 "channels": CHANNELS, "rate": 50, "encoding": enc})
            check(r.get("type") == "subscribed" and r.get("encoding") == enc,
                  "subscribe %s: %r" % (enc, r))
            check(r.get("channels") == CHANNELS, "subscribed channels %r" % r.get("channels"))
            watchers[enc] = c
        dec = await Client.open(srv)
        r = await dec.request({"type": "subscribe", "session": sid, "token": token,
                               "channels": ["t", "vx"], "decimate": 5, "encoding": "f64"})
        check(r.get("type") == "subscribed" and r.get("dt") == 0.05, "decimated: %r" % r)

        def enough():
            return all(len(by_k(c.frames.get(sid, []))) >= 100
                       for c in list(watchers.values()) + [owner])
        check(await wait_until(enough, 60), "one second of samples on every subscription")
        await owner.request({"type": "pause", "session": sid})

        json_frames = owner.frames.get(sid, [])
        check(json_frames and all("encoding" not in f for f in json_frames),
              "the default subscription gets JSON text frames")
        jrows = by_k(json_frames)
        brow = {enc: by_k(c.frames.get(sid, [])) for enc, c in watchers.items()}
        for enc, c in watchers.items():
            frames = c.frames.get(sid, [])
            check(frames and all(f.get("encoding") == enc for f in frames),
                  "%s: every frame binary (%d frames)" % (enc, len(frames)))
            check([f["seq"] for f in frames] == list(range(len(frames))),
                  "%s: seq continuous from 0" % enc)
            check(all(f["session"] == sid and f["epoch"] == 0 for f in frames),
                  "%s: header names the session and epoch 0" % enc)
            check(all(f["dt"] == 0.01 and f["t0"] == f["k0"] / 100.0 for f in frames),
                  "%s: dt 0.01 s and t0 = k0 / rate" % enc)
            probs = gaps(frames, 0.01, tol=1e-6)
            check(not probs, "%s: frames continuous: %s" % (enc, probs[:3]))
            check(all(len(row) == len(CHANNELS) for f in frames for row in f["samples"]),
                  "%s: rows of %d values" % (enc, len(CHANNELS)))

        common = sorted(set(jrows) & set(brow["f64"]) & set(brow["f32"]))
        check(len(common) >= 80, "%d samples common to the three subscriptions" % len(common))
        bad64 = bad32 = badj32 = 0
        moving = 0
        for k in common:
            j, d, s = jrows[k], brow["f64"][k], brow["f32"][k]
            check(d[0] == k / 100.0 or abs(d[0] - k / 100.0) < 1e-12, "t of sample %d" % k)
            for jv, dv, sv in zip(j, d, s):
                if jv is None:
                    bad64 += not math.isnan(dv) and not math.isinf(dv)
                    continue
                # JSON carries 9 significant digits of the same double.
                bad64 += abs(jv - dv) > 1e-8 * abs(dv) + 1e-300
                bad32 += sv != f32(dv)
                badj32 += abs(sv - jv) > 1.2e-7 * abs(jv) + 1e-38
            moving += j[1] != 0.0
        check(bad64 == 0, "%d f64 values differ from the JSON ones" % bad64)
        check(bad32 == 0, "%d f32 values are not the float32 of the f64 ones" % bad32)
        check(badj32 == 0, "%d f32 values differ from JSON beyond float32 rounding" % badj32)
        check(moving > 10, "the yaw rate moves in the compared samples (%d)" % moving)

        dframes = dec.frames.get(sid, [])
        check(dframes and all(f["k0"] % 5 == 0 and f["dt"] == 0.05 for f in dframes),
              "decimated binary frames start on multiples of 5, dt 0.05")
        drows = by_k(dframes)
        check(all(drows[k] == [brow["f64"][k][0], brow["f64"][k][2]]
                  for k in drows if k in brow["f64"]),
              "decimated f64 rows carry t and vx of the same samples")

        # Bad encodings: an error naming the field, the rule and the value.
        r = await watchers["f64"].request({"type": "subscribe", "session": sid, "token": token,
                                           "encoding": "f16"})
        check(r.get("type") == "error" and r.get("code") == "bad_value" and
              r.get("path") == "/encoding" and "f16" in r.get("message", "") and
              "f32" in r.get("message", ""), "encoding f16: %r" % r)
        r = await watchers["f64"].request({"type": "subscribe", "session": sid, "token": token,
                                           "encoding": 32})
        check(r.get("type") == "error" and r.get("code") == "bad_type" and
              r.get("path") == "/encoding", "encoding 32: %r" % r)
        r = await owner.request({"type": "create", "scenario": vehicle_scenario(duration=5.0),
                                 "subscribe": {"encoding": "F64"}})
        check(r.get("type") == "error" and r.get("path") == "/subscribe/encoding" and
              "F64" in r.get("message", ""), "create with encoding F64: %r" % r)
        # The refused subscribe left the f64 stream as it was.
        n = len(watchers["f64"].frames.get(sid, []))
        await owner.request({"type": "resume", "session": sid})
        check(await wait_until(lambda: len(watchers["f64"].frames.get(sid, [])) > n + 2, 30),
              "the f64 subscription goes on after a refused change")
        check(all(f.get("encoding") == "f64" for f in watchers["f64"].frames.get(sid, [])),
              "... still binary f64")

        # Subscribing again with "json" switches the stream back to text.
        c = watchers["f32"]
        r = await c.request({"type": "subscribe", "session": sid, "token": token,
                             "channels": CHANNELS, "encoding": "json"})
        check(r.get("encoding") == "json", "back to json: %r" % r)
        n = len(c.frames.get(sid, []))
        check(await wait_until(lambda: any("encoding" not in f
                                           for f in c.frames.get(sid, [])[n:]), 30),
              "text frames again after encoding json")

        for cl in [owner, dec] + list(watchers.values()):
            await cl.close()
    finally:
        srv.stop()


if __name__ == "__main__":
    run(main, "test_binary_frames")
