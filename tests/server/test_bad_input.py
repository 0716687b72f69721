"""Bad input: malformed, oversized, invalid UTF-8, binary, unknown types and fields,
wrong types, non-finite and out-of-range values, bad scenarios, rate and session
limits; each gets the documented error, while other sessions keep streaming
without gaps."""
import asyncio
import json
import random

import websockets

import harness
from harness import check


async def expect_error(c, msg, code, path, what):
    r = await c.request(msg)
    ok = r.get("type") == "error" and r.get("code") == code and r.get("path") == path \
        and isinstance(r.get("message"), str) and len(r["message"]) > 10
    check(ok, "%s: want %s at %r, got %r" % (what, code, path, r))
    # An error answering a request names it: its id and its type (also when the
    # error comes from inside the session, e.g. step while running).
    if code != "unknown_type":
        check(r.get("id") is not None and r.get("request") == msg.get("type"),
              "%s: the error names the request: %r" % (what, r))
    return r


async def raw_error(c, payload, code, what, binary=False):
    """Sends a raw payload (no id can be matched) and waits for the next id-less error."""
    before = len(c.errors)
    if binary:
        await c.ws.send(payload)
    elif isinstance(payload, bytes):
        await c.ws.write_frame(True, 0x1, payload)  # a text frame with these bytes
    else:
        await c.ws.send(payload)
    await harness.wait_until(lambda: len(c.errors) > before, 20)
    got = c.errors[before] if len(c.errors) > before else None
    check(got is not None and got["code"] == code and "path" in got and got["message"],
          "%s: want %s, got %r" % (what, code, got))


async def main(a):
    srv = harness.Server(a.tvsim, a.source, "--max-conn-sessions", "4",
                         "--max-message-bytes", "1048576", "--max-msg-rate", "50",
                         "--msg-burst", "100").start()
    try:
        # Bystanders: sessions that must keep streaming through all of this.
        good = await harness.Client.open(srv)
        sub = {"channels": ["t", "yaw_rate"], "rate": 50}
        bystanders = [await good.create(harness.vehicle_scenario(), subscribe=sub)
                      for _ in range(3)]

        bad = await harness.Client.open(srv)
        await raw_error(bad, "{not json", "bad_json", "malformed JSON")
        await raw_error(bad, b'{"type":"ping","x":"\xff\xfe"}', "bad_utf8", "invalid UTF-8")
        await raw_error(bad, b"\x00\x01binary", "bad_message", "binary message", binary=True)
        await raw_error(bad, "[1,2,3]", "bad_message", "not an object")
        await raw_error(bad, '{"id":{"x":1},"type":"ping"}', "bad_value", "bad request id")
        r = await bad.request({})
        check(r.get("code") == "missing_field" and r.get("path") == "/type", "no type: %r" % r)
        await expect_error(bad, {"type": "launch_missiles"}, "unknown_type", "/type",
                           "unknown type")
        r = await expect_error(bad, {"type": "ping", "colour": "red"}, "unknown_field",
                               "/colour", "unknown field")
        check("colour" in r["message"], "the error names the field: %r" % r["message"])
        await expect_error(bad, {"type": "create", "scenario": harness.vehicle_scenario(),
                                 "speed": "fast"}, "bad_type", "/speed", "wrong type")
        await expect_error(bad, {"type": "create", "scenario": harness.vehicle_scenario(),
                                 "speed": -3}, "bad_value", "/speed", "out of range")
        await expect_error(bad, {"type": "create", "scenario": harness.vehicle_scenario(
            duration=-1)}, "bad_scenario", "/scenario/duration", "bad scenario")
        await expect_error(bad, {"type": "create", "scenario": harness.vehicle_scenario(),
                                 "subscribe": {"rate": 50, "flavour": 1}},
                           "unknown_field", "/subscribe/flavour", "unknown nested field")
        await expect_error(bad, {"type": "create"}, "missing_field", "/scenario",
                           "no scenario")
        await expect_error(bad, {"type": "create", "preset": "../../etc/passwd"},
                           "bad_value", "/preset", "preset path traversal")
        await expect_error(bad, {"type": "pause", "session": "s_nope"}, "not_found",
                           "/session", "unknown session")
        await expect_error(bad, {"type": "pause", "session": 7}, "bad_type", "/session",
                           "session id type")
        mine = await bad.create(harness.vehicle_scenario())
        sid = mine["session"]
        r = await expect_error(bad, {"type": "control", "session": sid,
                                     "set": {"warp_drive": 1}}, "unknown_input",
                               "/set/warp_drive", "unknown input")
        check("steer" in r["message"], "unknown input lists the inputs: %r" % r["message"])
        # 1e999 parses to infinity: not a finite number.
        before = len(bad.replies)
        await bad.ws.send('{"type":"control","id":999,"session":"%s","set":{"steer":1e999}}'
                          % sid)
        await harness.wait_until(lambda: 999 in bad.replies, 20)
        r = (bad.replies.get(999) or [{}])[0]
        check(r.get("code") == "bad_value" and r.get("path") == "/set/steer",
              "non-finite value refused: %r" % r)
        await expect_error(bad, {"type": "control", "session": sid, "set": {"steer": "left"}},
                           "bad_type", "/set/steer", "input value type")
        await expect_error(bad, {"type": "subscribe", "session": sid, "channels": ["nope"]},
                           "bad_value", "/channels/0", "unknown channel")
        await expect_error(bad, {"type": "subscribe", "session": sid, "rate": 0},
                           "bad_value", "/rate", "zero rate")
        await expect_error(bad, {"type": "subscribe", "session": sid, "policy": "maybe"},
                           "bad_value", "/policy", "bad policy")
        await expect_error(bad, {"type": "step", "session": sid}, "bad_state", "/type",
                           "step while running")
        # The per-connection session limit (4 here).
        for _ in range(3):
            await bad.create(harness.vehicle_scenario())
        await expect_error(bad, {"type": "create", "scenario": harness.vehicle_scenario()},
                           "too_many_sessions", "", "session limit per connection")

        # Message rate: a burst well past 100 messages gets rate_limited errors.
        flood = await harness.Client.open(srv)
        for i in range(300):
            await flood.ws.send(json.dumps({"type": "ping", "id": 10000 + i}))
        def flood_limited():
            return [e for e in flood.errors if e["code"] == "rate_limited"] + \
                [m for k, v in flood.replies.items() for m in v if m.get("code") == "rate_limited"]
        await harness.wait_until(lambda: len(flood_limited()) > 100, 30)
        limited = flood_limited()
        check(len(limited) > 100, "rate limit answered %d floods" % len(limited))
        await flood.close()

        # Oversized: closed with 1009, the rest of the server carries on.
        big = await harness.Client.open(srv)
        await big.ws.send(json.dumps({"type": "ping", "pad": "x" * (1536 * 1024)}))
        try:
            await asyncio.wait_for(big.reader, 10)
        except asyncio.TimeoutError:
            pass
        check(big.ws.close_code == 1009, "oversized message closed with 1009: %r"
              % big.ws.close_code)

        # A message just under the cap is parsed (and refused for its unknown field).
        await expect_error(bad, {"type": "ping", "pad": "y" * (1000 * 1024)},
                           "unknown_field", "/pad", "large but allowed message")

        # Mutation fuzz: random edits of valid messages, over WebSocket and REST.
        # Every one must be answered (or refused) and nothing else may change.
        rng = random.Random(4)
        seeds = [
            {"type": "create", "scenario": harness.vehicle_scenario(duration=2),
             "subscribe": {"channels": ["t"], "rate": 5}},
            {"type": "control", "session": sid, "set": {"steer": 0.01, "mu": 0.9}},
            {"type": "subscribe", "session": sid, "channels": ["t", "vx"], "rate": 7},
            {"type": "speed", "session": sid, "factor": 2, "pacing": "realtime"},
            {"type": "step", "session": sid, "dt": 0.01},
        ]
        fuzz = await harness.Client.open(srv)
        answered = 0
        for i in range(200):
            text = bytearray(json.dumps(rng.choice(seeds)).encode())
            for _ in range(rng.randint(1, 4)):
                op = rng.random()
                pos = rng.randrange(len(text))
                if op < 0.4:
                    text[pos] = rng.randrange(256)
                elif op < 0.7:
                    del text[pos]
                else:
                    text[pos:pos] = rng.choice([b"{", b"}", b"[", b'"', b"1e999", b"-",
                                                b"null", b"\\u0000", b"\xc3", b","])
            try:
                await fuzz.ws.write_frame(True, 0x1, bytes(text))
            except websockets.ConnectionClosed:
                break
            # Paces the sending under the 50/s rate limit (so the parser, not the
            # limiter, sees the messages); not a wait for anything: load only slows it.
            await asyncio.sleep(0.012)

        def fuzz_answered():
            return len(fuzz.errors) + sum(len(v) for v in fuzz.replies.values())
        await harness.wait_until(lambda: fuzz_answered() >= 190, 30)
        answered = fuzz_answered()
        check(fuzz.ws.open, "the fuzzing connection is still open")
        limited = sum(1 for e in fuzz.errors if e["code"] == "rate_limited")
        check(answered >= 190 and limited < 20,
              "fuzzed messages answered: %d of 200 (%d rate-limited)" % (answered, limited))
        await fuzz.close()
        for i in range(100):
            body = bytearray(json.dumps({"sweep": {"base": harness.vehicle_scenario(1),
                                                   "grid": {"/duration": [1, 2]}}}).encode())
            for _ in range(rng.randint(1, 3)):
                body[rng.randrange(len(body))] = rng.randrange(256)
            st, _, doc = srv.json("POST", "/api/v1/batches", raw_body=bytes(body))
            ok = st == 202 or (400 <= st < 500 and doc and "error" in doc)
            if not check(ok, "fuzzed batch answered with a documented status: %d %r" % (st, doc)):
                break
        st, _, doc = srv.json("GET", "/api/v1/health")
        check(st == 200, "health after the fuzz: %d" % st)

        await harness.wait_until(lambda: all(len(good.frames.get(c["session"], [])) > 50
                                             for c in bystanders), 30)
        for created in bystanders:
            s = created["session"]
            frames = good.frames.get(s, [])
            dt = 1.0 / created["sample_rate"]
            check(len(frames) > 50, "bystander %s kept streaming (%d frames)" % (s, len(frames)))
            check(not harness.gaps(frames, dt), "bystander %s without gaps: %r"
                  % (s, harness.gaps(frames, dt)[:3]))
        for c in (good, bad):
            await c.close()
        srv.stop()
    finally:
        srv.cleanup()


harness.run(main, "test_bad_input")
