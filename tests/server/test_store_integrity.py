"""A damaged job store (issue 11, finding 7): garbage inside the SQLite file must
not look like an empty store. The server starts (with --auth none its live
sessions, which need no store, carry on),
logs the integrity check's verdict, /api/v1/health says degraded and why, and
every batch request is 503 naming the damage, never 404 for a batch that exists.
Two kinds of damage: pages overwritten inside the file, and a ruined header.
"""
import asyncio
import os
import shutil

import harness
from harness import check

BASE = {"mode": "vehicle", "vehicle": "toyota_new_ev", "duration": 1.0,
        "driver": {"initial_speed": 16.7}}


async def wait_done(srv, bid, timeout=120.0):
    st = {}

    def done():
        nonlocal st
        _, _, st = srv.json("GET", "/api/v1/batches/" + bid)
        return bool(st) and st.get("state") == "done"
    await harness.wait_until(done, timeout, poll=0.05)
    return st


def damage_pages(path):
    """Overwrites the second half of the file (table and index pages) with a pattern."""
    size = os.path.getsize(path)
    with open(path, "r+b") as f:
        f.seek(size // 2)
        f.write(bytes((i * 37 + 11) % 256 for i in range(size - size // 2)))


def damage_header(path):
    with open(path, "r+b") as f:
        f.write(b"this is not an SQLite file at all")


async def check_damaged(a, data_dir, bid, what):
    srv = harness.Server(a.tvsim, a.source, data_dir=data_dir, store="sqlite")
    srv.start()
    try:
        err = srv.stderr()
        ok = await harness.wait_until(lambda: "integrity check" in srv.stderr(), 30)
        check(ok, "%s: the damage is logged at start: %r" % (what, err[-500:]))
        st, _, doc = srv.json("GET", "/api/v1/health")
        store = (doc or {}).get("store") or {}
        check(st == 200 and doc.get("status") == "degraded"
              and "integrity check" in str(store.get("integrity")),
              "%s: health reports the damage: %r" % (what, doc))
        st, _, doc = srv.json("GET", "/api/v1/batches/" + bid)
        msg = str(((doc or {}).get("error") or {}).get("message"))
        check(st == 503 and "integrity check" in msg,
              "%s: an existing batch is 503 with the reason, not 404: %d %r" % (what, st, doc))
        st, _, doc = srv.json("GET", "/api/v1/batches/%s/results" % bid)
        check(st == 503, "%s: its results are 503: %d %r" % (what, st, doc))
        st, _, doc = srv.json("POST", "/api/v1/batches", {"scenarios": [BASE]})
        check(st == 503 and "integrity check" in str(doc),
              "%s: a new batch is 503, not 500: %d %r" % (what, st, doc))
    finally:
        srv.stop()
        srv.cleanup()
    # The keys live in the store, so with access control possible (--auth auto) the
    # server fails closed; with --auth none live sessions, which need no store, work.
    srv = harness.Server(a.tvsim, a.source, "--auth", "none", data_dir=data_dir, store="sqlite")
    srv.start()
    try:
        c = await harness.Client.open(srv)
        created = await c.create(harness.vehicle_scenario(duration=30),
                                 subscribe={"channels": ["t", "yaw_rate"]})
        sid = created["session"]
        ok = await harness.wait_until(lambda: len(c.frames.get(sid, [])) >= 3, 60)
        check(ok, "%s: a live session streams beside the damaged store" % what)
        await c.ws.close()
    finally:
        srv.stop()
        srv.cleanup()


async def main(a):
    # A store with one finished batch in it.
    srv = harness.Server(a.tvsim, a.source, store="sqlite")
    srv.start()
    data_dir = srv.data_dir
    keep = os.path.join(srv.tmp + "-kept")
    try:
        st, _, doc = srv.json("POST", "/api/v1/batches",
                              {"sweep": {"base": BASE,
                                         "grid": {"/driver/initial_speed": [10, 12, 14, 16]}}})
        check(st == 202, "batch accepted: %d %r" % (st, doc))
        bid = doc["id"]
        final = await wait_done(srv, bid)
        check(final.get("state") == "done", "the batch finished: %r" % final)
        srv.stop()  # SQLite checkpoints its WAL into the file on close
        shutil.copytree(data_dir, keep)
    finally:
        srv.cleanup()
    db = os.path.join(keep, "tvsim.db")
    check(os.path.exists(db) and not os.path.exists(db + "-wal"),
          "the store is one file after a clean stop")

    # The same store undamaged: the batch is there (so 503 below is the damage's).
    intact = os.path.join(keep + "-intact")
    shutil.copytree(keep, intact)
    srv = harness.Server(a.tvsim, a.source, data_dir=intact, store="sqlite")
    srv.start()
    try:
        st, _, doc = srv.json("GET", "/api/v1/batches/" + bid)
        check(st == 200, "undamaged: the batch is found: %d %r" % (st, doc))
        st, _, doc = srv.json("GET", "/api/v1/health")
        check(doc.get("status") == "ok" and doc["store"].get("integrity") == "ok",
              "undamaged: health ok, integrity ok: %r" % doc)
    finally:
        srv.stop()
        srv.cleanup()

    pages = keep + "-pages"
    shutil.copytree(keep, pages)
    damage_pages(os.path.join(pages, "tvsim.db"))
    await check_damaged(a, pages, bid, "damaged pages")

    header = keep + "-header"
    shutil.copytree(keep, header)
    damage_header(os.path.join(header, "tvsim.db"))
    await check_damaged(a, header, bid, "damaged header")
    for d in (keep, intact, pages, header):
        shutil.rmtree(d, ignore_errors=True)


if __name__ == "__main__":
    harness.run(main, "test_store_integrity")
