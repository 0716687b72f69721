"""CSV formula injection (issue 11, finding 8): client-chosen values in a batch's
results CSV are neutralised by OWASP's rule, numbers excepted. The cases are in
tests/data/server/csv_formulas.json."""
import csv
import io
import json
import os
import time

from harness import Server, check, run


def wait_done(srv, bid, timeout=200.0):
    deadline = time.time() + timeout
    st = None
    while time.time() < deadline:
        _, _, st = srv.json("GET", "/api/v1/batches/" + bid)
        if st and st["state"] in ("done", "cancelled"):
            return st
        time.sleep(0.05)
    return st


async def main(a):
    with open(os.path.join(a.source, "tests/data/server/csv_formulas.json")) as f:
        cases = json.load(f)["cases"]
    srv = Server(a.tvsim, a.source).start()
    try:
        base = {"mode": "vehicle", "vehicle": "toyota_new_ev", "duration": 0.2}
        body = {"sweep": {"base": base, "list": [{"/name": c["value"]} for c in cases]}}
        st, _, doc = srv.json("POST", "/api/v1/batches", body)
        check(st == 202, "batch accepted: %s %r" % (st, doc))
        bid = (doc or {}).get("id", "")
        st = wait_done(srv, bid)
        check(st and st["state"] == "done", "batch done: %r" % (st,))
        status, hdrs, payload = srv.http("GET", "/api/v1/batches/%s/results?format=csv" % bid)
        check(status == 200, "CSV results: %s" % status)
        rows = list(csv.reader(io.StringIO(payload.decode(), newline="")))
        col = rows[0].index("/name") if rows and "/name" in rows[0] else -1
        check(col >= 0, "a /name column: %r" % (rows[:1],))
        for i, c in enumerate(cases):
            got = rows[i + 1][col] if col >= 0 and len(rows) > i + 1 else None
            check(got == c["cell"], "value %r: cell %r, want %r" % (c["value"], got, c["cell"]))
        srv.stop()
    finally:
        srv.cleanup()


if __name__ == "__main__":
    run(main, "test_csv")
