"""created and attached label the session's driveline from the core's reading of
the scenario (tvsim_scenario_axle_mechanism, tvsim_scenario_driveline_label), for
single-axle, two-axle, in-wheel and rig scenarios alike (tests/data/server/
driveline_labels.json)."""
import json
import os

import harness
from harness import check

FIELDS = ("mechanism", "axle", "driveline")


async def main(a):
    with open(os.path.join(a.source, "tests", "data", "server", "driveline_labels.json")) as f:
        cases = json.load(f)["cases"]
    srv = harness.Server(a.tvsim, a.source).start()
    try:
        c = await harness.Client.open(srv)
        other = await harness.Client.open(srv)
        for case in cases:
            msg = {"type": "create", "preset": case["preset"], "paused": True}
            if "overrides" in case:
                msg["overrides"] = case["overrides"]
            r = await c.request(msg)
            got = {k: r.get(k, "absent") for k in FIELDS}
            want = {k: case[k] for k in FIELDS}
            check(r.get("type") == "created" and got == want,
                  "created for %s: want %r, got %r" % (case["preset"], want, got
                                                        if r.get("type") == "created" else r))
            if r.get("type") != "created":
                continue
            # attach tells the same (another connection, with the token).
            at = await other.request({"type": "attach", "session": r["session"],
                                      "token": r["token"]})
            got = {k: at.get(k, "absent") for k in FIELDS}
            check(at.get("type") == "attached" and got == want,
                  "attached for %s: want %r, got %r" % (case["preset"], want, at))
            await other.request({"type": "close", "session": r["session"]})
        await c.close()
        await other.close()
        srv.stop()
    finally:
        srv.cleanup()


harness.run(main, "test_labels")
