"""The validation report from the server (docs/rest.md "Validation report"):

- GET /api/v1/report is "idle" and the page 409 until POST starts it (202);
- while it is generated on its own thread, the service thread carries on: a
  live session streams, /health answers, and progress (done of total) grows;
- once "done", the page is the same bytes as `tvsim report --out DIR` writes
  (the same code), served as text/html with a sandboxing CSP; the summary
  (figures passing, each section's verdict) matches the page's own marks;
- a second POST answers the cached report (200, no new run); wrong methods 405;
- a server stopped while a report is being generated exits cleanly at once.
"""
import asyncio
import os
import re
import subprocess
import tempfile
import time

import harness
from harness import check


async def main(a):
    srv = harness.Server(a.tvsim, a.source)
    srv.start()
    try:
        st, _, d = srv.json("GET", "/api/v1/report")
        check(st == 200 and d["state"] == "idle", "before: %d %r" % (st, d))
        st, _, d = srv.json("GET", "/api/v1/report/index.html")
        check(st == 409 and d["error"]["code"] == "not_ready" and
              "POST /api/v1/report" in d["error"]["message"], "page before: %d %r" % (st, d))
        for method, path in (("DELETE", "/api/v1/report"), ("PUT", "/api/v1/report"),
                             ("POST", "/api/v1/report/index.html")):
            st, hdrs, _ = srv.http(method, path, body={})
            check(st == 405 and "allow" in hdrs, "%s %s: %d, want 405 with Allow" % (method, path, st))

        c = await harness.Client.open(srv)
        created = await c.create(harness.vehicle_scenario(),
                                 subscribe={"channels": ["t", "vx"], "rate": 20})
        sid = created["session"]

        st, _, d = srv.json("POST", "/api/v1/report")
        check(st == 202 and d["state"] == "running", "POST: %d %r" % (st, d))
        # While it runs: the session keeps streaming and other requests answer.
        seen = {"running_polls": 0, "frames_grew": False, "health": 0, "progress": []}
        last = {"frames": len(c.frames.get(sid, [])), "status": d}
        at_post = last["frames"]

        def poll():
            st, _, s = srv.json("GET", "/api/v1/report")
            if st != 200:
                return False
            last["status"] = s
            if s["state"] == "running":
                seen["running_polls"] += 1
                seen["progress"].append(s["done"])
                n = len(c.frames.get(sid, []))
                if n > last["frames"]:
                    seen["frames_grew"] = True
                last["frames"] = n
                hs, _, h = srv.json("GET", "/api/v1/health")
                if hs == 200 and h["status"] == "ok":
                    seen["health"] += 1
            if s["state"] in ("done", "failed"):
                # On a fast machine the report can end between two polls: the frames
                # that came while it ran still count.
                if len(c.frames.get(sid, [])) > at_post:
                    seen["frames_grew"] = True
                return True
            return False

        deadline = time.monotonic() + 900 * harness.TIME_SCALE
        while not poll():
            if time.monotonic() > deadline:
                break
            await asyncio.sleep(0.2)  # let the WebSocket reader take the frames
        s = last["status"]
        check(s["state"] == "done", "the report did not finish: %r" % s)
        check(seen["running_polls"] > 0 and seen["frames_grew"] and seen["health"] > 0,
              "the service thread while the report ran: %r" % seen)
        check(seen["progress"] == sorted(seen["progress"]), "progress went back: %r" % seen["progress"])
        check(s.get("total") == 22 and s.get("done") == 22, "progress at the end: %r" % s)
        check(s.get("elapsed_s", 0) > 0, "elapsed_s: %r" % s.get("elapsed_s"))
        await c.close()

        st, hdrs, page = srv.http("GET", "/api/v1/report/index.html")
        check(st == 200 and hdrs.get("content-type", "").startswith("text/html"),
              "page: %d %r" % (st, hdrs.get("content-type")))
        csp = hdrs.get("content-security-policy", "")
        check("sandbox" in csp and "default-src 'none'" in csp, "page CSP: %r" % csp)
        with tempfile.TemporaryDirectory(prefix="tvsim-report-") as out:
            subprocess.run([a.tvsim, "report", "--out", out, "--scenarios",
                            os.path.join(a.source, "scenarios")], capture_output=True)
            with open(os.path.join(out, "index.html"), "rb") as f:
                want = f.read()
        check(page == want, "the served page differs from `tvsim report` (%d vs %d bytes)"
              % (len(page), len(want)))
        text = page.decode()
        m = re.search(r'id="summary">(\d+) of (\d+) figures pass', text)
        check(m and int(m.group(1)) == s["figures_pass"] and
              int(m.group(2)) == s["figures_pass"] + s["figures_fail"],
              "summary %r against the page's %r" % (s, m and m.group(0)))
        check(s["pass"] == (s["figures_fail"] == 0), "pass flag %r" % s)
        ids = re.findall(r'<section class="case" id="([^"]+)"', text)
        check([x["id"] for x in s["cases"]] == ids, "cases %r, page %r" % (s["cases"], ids))
        verdicts = re.findall(r'<p class="verdict (pass|fail)">', text)
        check([("pass" if x["pass"] else "fail") for x in s["cases"]] == verdicts,
              "case verdicts %r against the page's %r" % (s["cases"], verdicts))
        check(s["html"] == "/api/v1/report/index.html", "html link %r" % s.get("html"))
        # Cached: a second POST answers the same report at once.
        st, _, again = srv.json("POST", "/api/v1/report")
        check(st == 200 and again["state"] == "done" and again["elapsed_s"] == s["elapsed_s"],
              "second POST: %d %r" % (st, again))
    finally:
        srv.stop()
        srv.cleanup()

    # Stopped while generating: the server cancels the report and exits 0 (no leak
    # or sanitizer report: the harness checks its stderr).
    srv = harness.Server(a.tvsim, a.source)
    srv.start()
    try:
        st, _, d = srv.json("POST", "/api/v1/report")
        check(st == 202, "POST on the second server: %d" % st)
        t0 = time.monotonic()
        srv.stop(timeout=60)
        check(time.monotonic() - t0 < 60 * harness.TIME_SCALE, "stopping took too long")
    finally:
        srv.cleanup()


harness.run(main, "test_report", timeout=1200)
