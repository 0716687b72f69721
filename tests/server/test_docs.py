"""GET /docs/NAME.md serves the documentation compiled in from docs/ (every
docs/*.md, byte for byte, text/markdown; charset=utf-8, with the dashboard's
security headers), without any source tree (the harness's web root is empty);
anything else under /docs/ is 404, traversal and encoded forms never leave the
table, other methods are 405. Every "NAME.md §n" reference the dashboard links
(bundled scenarios' descriptions, the presets' docs, web/) names a served
document and one of its numbered headings (the rule of web/js/docs.js)."""
import asyncio
import glob
import os
import re
import socket

import harness
from harness import check

NUM = r"[0-9]+[a-z]?(?:\.[0-9]+)*"
REF = re.compile(r"\b([A-Za-z0-9_-]+\.md)((?:\s*§\s*%s)(?:(?:,\s*|\s+and\s+|\s+or\s+|/)§\s*%s)*)?"
                 % (NUM, NUM))
HEADING = re.compile(r"^\s{0,3}#{1,6}\s+(%s)\.?(?=\s|$)" % NUM, re.M)


def strings(v):
    if isinstance(v, str):
        yield v
    elif isinstance(v, dict):
        for x in v.values():
            yield from strings(x)
    elif isinstance(v, list):
        for x in v:
            yield from strings(x)


def raw_get(port, target):
    """Sends the request line exactly as given (no client-side normalisation)."""
    s = socket.create_connection(("127.0.0.1", port), timeout=10 * harness.TIME_SCALE)
    s.sendall(("GET %s HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n" % target)
              .encode())
    data = b""
    while True:
        chunk = s.recv(65536)
        if not chunk:
            break
        data += chunk
    s.close()
    head, _, body = data.partition(b"\r\n\r\n")
    line = head.split(b"\r\n", 1)[0].decode(errors="replace").split()
    return (int(line[1]) if len(line) > 1 else 0), head.decode(errors="replace"), \
        body.decode(errors="replace")


async def main(a):
    docs = sorted(glob.glob(os.path.join(a.source, "docs", "*.md")))
    check(len(docs) >= 10, "docs/*.md: %d files" % len(docs))
    srv = harness.Server(a.tvsim, a.source)
    srv.start()
    try:
        sections = {}
        for f in docs:
            name = os.path.basename(f)
            with open(f, "rb") as fh:
                want = fh.read()
            st, hdrs, body = srv.http("GET", "/docs/" + name)
            check(st == 200, "GET /docs/%s: %d" % (name, st))
            check(hdrs.get("content-type") == "text/markdown; charset=utf-8",
                  "GET /docs/%s: content type %r" % (name, hdrs.get("content-type")))
            check(body == want, "GET /docs/%s differs from docs/%s (%d bytes, want %d)"
                  % (name, name, len(body), len(want)))
            csp = hdrs.get("content-security-policy", "")
            check("default-src 'self'" in csp and "frame-ancestors 'self'" in csp,
                  "GET /docs/%s: the dashboard's CSP, got %r" % (name, csp))
            check(hdrs.get("x-content-type-options") == "nosniff" and
                  hdrs.get("x-frame-options") == "SAMEORIGIN" and
                  hdrs.get("referrer-policy") == "no-referrer",
                  "GET /docs/%s: security headers %r" % (name, hdrs))
            sections[name] = set(HEADING.findall(want.decode()))
        check("3.3" in sections.get("physics.md", set()), "physics.md has no §3.3 heading")
        # Nothing but the table's names: missing, case, no extension, directories,
        # traversal in every spelling, NUL.
        secret = open(os.path.join(a.source, "CMakeLists.txt")).read()[:60]
        for t in ["/docs", "/docs/", "/docs/nope.md", "/docs/PHYSICS.md", "/docs/physics",
                  "/docs/physics.md/", "/docs/physics.md.bak", "/docs/api/openapi.json",
                  "/docs/schema", "/docs/../CMakeLists.txt", "/docs/%2e%2e/CMakeLists.txt",
                  "/docs/..%2fCMakeLists.txt", "/docs/%252e%252e/CMakeLists.txt",
                  "/docs/..\\CMakeLists.txt", "/docs/physics.md%00",
                  "/docs/../../../etc/passwd"]:
            st, head, body = raw_get(srv.port, t)
            # 0: libwebsockets closes on a NUL in the URL before any handler runs.
            check(st in ((0, 400, 403, 404) if "%00" in t else (400, 403, 404)) and
                  secret not in body and "root:" not in body,
                  "GET %s: %d, want 404 (or 400/403) and no file" % (t, st))
        # "//" and "/./" are normalised by libwebsockets: the same document.
        for t in ["/docs//physics.md", "/docs/./physics.md"]:
            st, head, body = raw_get(srv.port, t)
            check(st == 200 and "text/markdown" in head and body.startswith("# The physics"),
                  "GET %s: %d" % (t, st))
        st, _, _ = srv.json("GET", "/api/v1/health")
        check(st == 200, "health after the attempts: %d" % st)
        for t in ["/docs/nope.md", "/docs/PHYSICS.md", "/docs/"]:
            st, hdrs, doc = srv.json("GET", t)
            check(st == 404 and doc and doc["error"]["code"] == "not_found" and
                  "/docs/README.md" in doc["error"]["message"],
                  "GET %s: %d %r" % (t, st, doc))
        st, hdrs, _ = srv.json("POST", "/docs/physics.md", {})
        check(st == 405 and hdrs.get("allow") == "GET", "POST /docs/physics.md: %d" % st)
        st, hdrs, _ = srv.json("DELETE", "/docs/physics.md")
        check(st == 405, "DELETE /docs/physics.md: %d" % st)
        # Every reference the dashboard links resolves to a served document and heading.
        texts = []
        st, _, scen = srv.json("GET", "/api/v1/scenarios")
        lst = scen if isinstance(scen, list) else (scen or {}).get("scenarios", [])
        texts += [s.get("description", "") for s in lst]
        check(len(lst) > 5, "GET /api/v1/scenarios: %d scenarios" % len(lst))
        st, _, presets = srv.json("GET", "/api/v1/presets")
        texts += list(strings(presets))
        for f in glob.glob(os.path.join(a.source, "web", "*.html")) + \
                glob.glob(os.path.join(a.source, "web", "js", "*.js")):
            with open(f, encoding="utf-8") as fh:
                texts.append(fh.read())
        bad, n = [], 0
        for text in texts:
            for m in REF.finditer(text):
                doc = m.group(1)
                if doc not in sections:
                    continue  # the dashboard links only the served documents
                for num in re.findall(r"§\s*(%s)" % NUM, m.group(2) or ""):
                    n += 1
                    if num not in sections[doc]:
                        bad.append("%s §%s (in %r)" % (doc, num, text[max(0, m.start() - 40):m.end()]))
        check(n >= 10, "only %d section references found" % n)
        check(not bad, "references to sections that do not exist: %s" % "; ".join(bad[:10]))
        await asyncio.sleep(0)
    finally:
        srv.stop()
        srv.cleanup()


harness.run(main, "test_docs")
