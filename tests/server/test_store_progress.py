"""A batch's progress (GET /api/v1/batches/ID: counts by state and the failed
runs) comes from the index runs_batch_state (schema 4), not from reading every
run's scenario and result: the index exists on either backend, SQLite's planner
answers the counts from it alone, and a store of schema 3 (no such index) is
migrated at start with its batches intact (docs/rest.md "Persistence")."""
import asyncio
import os
import sqlite3

import harness
from harness import check

STATUS_SQL = "SELECT state, count(*) FROM runs WHERE batch_id=?1 GROUP BY state"
FAILED_SQL = ("SELECT idx, state, params, result, error FROM runs WHERE batch_id=?1 AND "
              "state='failed' ORDER BY idx")

# The current schema (server/serve_store.h): 4 made the index, 5 added runs.cpu_s.
SCHEMA = "5"


def base(duration=1.0):
    return {"mode": "vehicle", "vehicle": "toyota_new_ev", "duration": duration,
            "driver": {"initial_speed": 16.7, "steer": [[0, 0], [0.5, 0], [0.6, 0.02]]}}


def store_sql(srv, sql):
    """Rows of a query on the server's own store (either backend), as text."""
    if srv.store == "postgresql":
        out = harness.PG.psql(srv.store_db, sql)
        return [line.split("|") for line in out.strip().splitlines() if line.strip()]
    db = sqlite3.connect(os.path.join(srv.data_dir, "tvsim.db"))
    try:
        rows = db.execute(sql).fetchall()
        db.commit()
        return [[str(c) for c in r] for r in rows]
    finally:
        db.close()


def store_exec(srv, sql):
    if srv.store == "postgresql":
        harness.PG.psql(srv.store_db, sql)
        return
    db = sqlite3.connect(os.path.join(srv.data_dir, "tvsim.db"))
    try:
        db.executescript(sql)
    finally:
        db.close()


async def wait_done(srv, bid):
    last = {}

    def done():
        _, _, st = srv.json("GET", "/api/v1/batches/" + bid)
        last["st"] = st
        return bool(st) and st.get("state") in ("done", "cancelled")

    await harness.wait_until(done, timeout=120.0, poll=0.05)
    return last.get("st") or {}


def index_columns(srv):
    if srv.store == "postgresql":
        rows = store_sql(srv, "SELECT indexdef FROM pg_indexes WHERE indexname='runs_batch_state'")
        return rows[0][0].strip() if rows else ""
    rows = store_sql(srv, "SELECT name FROM pragma_index_info('runs_batch_state') ORDER BY seqno")
    return ",".join(r[0] for r in rows)


async def main(a):
    srv = harness.Server(a.tvsim, a.source)
    srv.start()
    try:
        failing = base(2)
        failing["solver"] = {"max_steps": 10, "rtol": 1e-10, "atol": 1e-12}
        st, _, doc = srv.json("POST", "/api/v1/batches",
                              {"scenarios": [base(), failing, base(0.5), failing, base(0.7)]})
        check(st == 202, "batch accepted: %r %r" % (st, doc))
        bid = doc["id"]
        final = await wait_done(srv, bid)
        check(final.get("state") == "done" and final.get("done") == 5
              and final.get("failed") == 2 and final.get("queued") == 0
              and final.get("running") == 0,
              "the progress counts: %r" % final)
        check([e["index"] for e in final.get("errors", [])] == [1, 3]
              and all("CV_" in e["message"] for e in final["errors"]),
              "the failed runs in order: %r" % final.get("errors"))

        cols = index_columns(srv)
        if srv.store == "postgresql":
            check("(batch_id, state, idx)" in cols, "PostgreSQL index runs_batch_state: %r" % cols)
        else:
            check(cols == "batch_id,state,idx", "SQLite index runs_batch_state: %r" % cols)
            # The planner counts from the index alone and finds the failed runs by it.
            db = sqlite3.connect(os.path.join(srv.data_dir, "tvsim.db"))
            try:
                plan = " ".join(str(r) for r in db.execute("EXPLAIN QUERY PLAN " + STATUS_SQL,
                                                           (bid,)))
                check("COVERING INDEX runs_batch_state" in plan, "status plan: %s" % plan)
                plan = " ".join(str(r) for r in db.execute("EXPLAIN QUERY PLAN " + FAILED_SQL,
                                                           (bid,)))
                check("runs_batch_state" in plan, "failed-runs plan: %s" % plan)
            finally:
                db.close()
        version = store_sql(srv, "SELECT version FROM tvsim_schema")
        check(version and version[0][0].strip() == SCHEMA, "schema version: %r" % version)
        srv.stop()

        # A store as schema 3 left it (no index, no CPU columns): migrated at start, batches intact.
        store_exec(srv, "DROP INDEX runs_batch_state; DROP INDEX runs_finished; "
                   "ALTER TABLE runs DROP COLUMN cpu_s; ALTER TABLE runs DROP COLUMN finished_s; "
                   "UPDATE tvsim_schema SET version=3;")
        srv.start()
        version = store_sql(srv, "SELECT version FROM tvsim_schema")
        check(version and version[0][0].strip() == SCHEMA, "migrated to %s: %r" % (SCHEMA, version))
        check(index_columns(srv), "the migration made the index")
        _, _, again = srv.json("GET", "/api/v1/batches/" + bid)
        check(again and again.get("done") == 5 and again.get("failed") == 2
              and [e["index"] for e in again.get("errors", [])] == [1, 3],
              "the batch after the migration: %r" % again)
        await asyncio.sleep(0)
    finally:
        srv.stop()
        srv.cleanup()


if __name__ == "__main__":
    harness.run(main, "test_store_progress")
    harness.finish("test_store_progress")
