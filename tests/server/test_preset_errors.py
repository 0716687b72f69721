"""Errors of requests that name a preset point at a field the client sent
(docs/rest.md "Errors", docs/protocol.md "create"): an unknown preset is
`bad_value` at `/preset` with the known names and a "did you mean" (not
`/preset/vehicle`, `/overrides/vehicle` or `/scenario/vehicle`, fields of the
document it would have become), and a bad override is at `/overrides/...`, over
the WebSocket `create`, POST /api/v1/runs and POST /api/v1/tyres/curves alike.
The cases are in tests/data/server/preset_errors.json."""
import json
import os

import harness
from harness import Server, check, run

URLS = {"runs": "/api/v1/runs", "tyres": "/api/v1/tyres/curves"}


def judge(case, where, code, path, message):
    what = "%s (%s)" % (case["name"], where)
    check(code == case["code"] and path == case["path"],
          "%s: got %s at %r, want %s at %r: %s" % (what, code, path, case["code"],
                                                  case["path"], message))
    missing = [m for m in case["message"] if m not in (message or "")]
    check(not missing, "%s: the message %r lacks %r" % (what, message, missing))


async def main(a):
    with open(os.path.join(a.source, "tests/data/server/preset_errors.json")) as f:
        cases = json.load(f)["cases"]
    srv = Server(a.tvsim, a.source).start()
    try:
        cl = await harness.Client.open(srv)
        n = 0
        for case in cases:
            for where in case["where"]:
                n += 1
                if where == "ws":
                    r = await cl.request(dict(case["body"], type="create"))
                    if not check(r.get("type") == "error", "%s (ws): %r" % (case["name"], r)):
                        continue
                    judge(case, where, r.get("code"), r.get("path"), r.get("message"))
                else:
                    status, _, doc = srv.json("POST", URLS[where], case["body"], timeout=60)
                    e = (doc or {}).get("error", {})
                    check(status == 400, "%s (%s): status %d" % (case["name"], where, status))
                    judge(case, where, e.get("code"), e.get("path"), e.get("message"))
        check(n >= 20, "only %d requests" % n)
        await cl.close()
    finally:
        srv.stop()


if __name__ == "__main__":
    run(main, "test_preset_errors")
