"""GET /api/v1/openapi.json and /api/v1/asyncapi.json serve the checked-in
documents docs/api/openapi.json and docs/api/asyncapi.json byte for byte (they are
compiled in), as application/json, also at /openapi.json and /asyncapi.json, and
refuse other methods."""
import asyncio
import json
import os

import harness
from harness import check


async def main(a):
    srv = harness.Server(a.tvsim, a.source)
    srv.start()
    try:
        for name, version_key, version in (("openapi", "openapi", "3.1.0"),
                                           ("asyncapi", "asyncapi", "3.0.0")):
            with open(os.path.join(a.source, "docs", "api", name + ".json"), "rb") as f:
                want = f.read()
            for path in ("/api/v1/%s.json" % name, "/%s.json" % name):
                status, hdrs, body = srv.http("GET", path)
                check(status == 200, "GET %s: status %d" % (path, status))
                check(hdrs.get("content-type", "").startswith("application/json"),
                      "GET %s: content type %r" % (path, hdrs.get("content-type")))
                check(body == want, "GET %s: differs from docs/api/%s.json (%d bytes, want %d)"
                      % (path, name, len(body), len(want)))
                doc = json.loads(body) if body else {}
                check(doc.get(version_key) == version,
                      "GET %s: %s is %r, want %s" % (path, version_key, doc.get(version_key), version))
                status, hdrs, _ = srv.json("DELETE", path)
                check(status == 405 and hdrs.get("allow") == "GET",
                      "DELETE %s: status %d allow %r, want 405 GET" % (path, status, hdrs.get("allow")))
        # The document lists the endpoints the server routes.
        _, _, doc = srv.json("GET", "/api/v1/openapi.json")
        for p in ("/api/v1/health", "/api/v1/batches/{id}/results", "/api/v1/openapi.json"):
            check(p in doc.get("paths", {}), "openapi.json has no path %s" % p)
        await asyncio.sleep(0)
    finally:
        srv.stop()
        srv.cleanup()


harness.run(main, "test_api_docs")
