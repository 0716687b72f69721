"""GET /api/v1/schemas/scenario.json serves the same JSON Schema as `tvsim
schema` (generated from the core's parameter tables), as application/schema+json,
and refuses other methods."""
import asyncio
import json
import subprocess

import harness
from harness import check


async def main(a):
    srv = harness.Server(a.tvsim, a.source)
    srv.start()
    try:
        want = json.loads(subprocess.run([a.tvsim, "schema"], check=True, capture_output=True,
                                         text=True).stdout)
        status, hdrs, doc = srv.json("GET", "/api/v1/schemas/scenario.json")
        check(status == 200, "GET schema: status %d" % status)
        check(hdrs.get("content-type", "").startswith("application/schema+json"),
              "GET schema: content type %r" % hdrs.get("content-type"))
        check(doc == want, "the served schema differs from `tvsim schema`")
        check(isinstance(doc, dict) and doc.get("$schema", "").endswith("2020-12/schema"),
              "the served schema is not draft 2020-12")
        status, _, _ = srv.json("POST", "/api/v1/schemas/scenario.json", {})
        check(status == 405, "POST schema: status %d, want 405" % status)
        await asyncio.sleep(0)
    finally:
        srv.stop()
        srv.cleanup()


harness.run(main, "test_schema")
