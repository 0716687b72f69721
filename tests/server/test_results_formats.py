"""REST batch results as MAT-files (`?format=mat`, `mat73`) and traces in long
form (`?format=csv&traces=true`), compared value for value with the JSON
results (scipy.io.loadmat and h5py as independent readers)."""
import asyncio
import csv
import io
import os
import tempfile
import time

import harness
from harness import check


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
    srv = harness.Server(a.tvsim, a.source).start()
    try:
        base = {"mode": "vehicle", "vehicle": "toyota_new_ev", "duration": 1.0,
                "output": {"rate": 50},
                "driver": {"initial_speed": 16.7, "steer": [[0, 0], [0.2, 0], [0.3, 0.02]]}}
        body = {"sweep": {"base": base, "grid": {"/driver/initial_speed": [10, 20]}},
                "channels": ["t", "yaw_rate", "omega_fl"]}
        st, _, doc = srv.json("POST", "/api/v1/batches", body)
        check(st == 202, "batch accepted: %r %r" % (st, doc))
        bid = doc["id"]
        check((wait_done(srv, bid) or {}).get("state") == "done", "the batch finishes")
        _, _, res = srv.json("GET", "/api/v1/batches/%s/results" % bid)
        runs = res["results"]
        check(len(runs) == 2 and all(r.get("traces") for r in runs), "JSON results with traces")

        # Long form: run, t, channels; one row per sample of every run.
        st, h, payload = srv.http("GET", "/api/v1/batches/%s/results?format=csv&traces=true"
                                  % bid)
        check(st == 200 and h.get("content-type", "").startswith("text/csv"), "long CSV: %r" % st)
        rows = list(csv.reader(io.StringIO(payload.decode())))
        check(rows[0] == ["run", "t", "yaw_rate", "omega_fl"], "long CSV header %r" % rows[:1])
        want = [[str(r["index"])] + [r["traces"][c][k] for c in ("t", "yaw_rate", "omega_fl")]
                for r in runs for k in range(len(r["traces"]["t"]))]
        got = [[row[0]] + [float(x) for x in row[1:]] for row in rows[1:]]
        check(got == want, "long CSV holds the JSON traces exactly (%d rows)" % len(got))
        st, _, doc = srv.json("GET", "/api/v1/batches/%s/results?format=csv&traces=maybe" % bid)
        check(st == 400 and doc["error"]["path"] == "traces", "traces=maybe is 400: %r" % doc)
        st, _, payload = srv.http("GET", "/api/v1/batches/%s/results?format=csv" % bid)
        check(st == 200 and payload.decode().startswith("index,status,"),
              "format=csv alone is still one row per run")
        st, _, doc = srv.json("GET", "/api/v1/batches/%s/results?format=xml" % bid)
        check(st == 400 and "mat" in doc["error"]["message"], "bad format names mat: %r" % doc)

        # MAT 5: one struct per run (params, KPIs, traces, units).
        st, h, payload = srv.http("GET", "/api/v1/batches/%s/results?format=mat" % bid)
        if st == 400 and b"no MAT-file support" in payload:
            print("MAT-file checks skipped: this build has no libmatio (MAT output)")
            return
        check(st == 200 and h.get("content-type") == "application/x-matlab-data",
              "MAT results: %r %r" % (st, h.get("content-type")))
        import scipy.io
        tmp = tempfile.mkdtemp()
        path = os.path.join(tmp, "r.mat")
        with open(path, "wb") as f:
            f.write(payload)
        m = scipy.io.loadmat(path, squeeze_me=True, struct_as_record=False)
        check(m["id"] == bid and m["state"] == "done" and m["total"] == 2, "status variables")
        mr = m["results"]
        check(len(mr) == 2, "a struct per run")
        for r, s in zip(runs, mr):
            check(s.index == r["index"] and s.status == "done", "index and status")
            check(s.params.driver_initial_speed == r["params"]["/driver/initial_speed"],
                  "params by pointer, named driver_initial_speed")
            for k, v in r["kpis"].items():
                got = getattr(s.kpis, k)
                if v["value"] is None:  # not evaluated (docs/kpi.md): an empty value, its reason
                    check(getattr(got.value, "size", 1) == 0 and got.unit == v["unit"] and
                          got.not_evaluated == v["not_evaluated"], "KPI %s not evaluated" % k)
                    continue
                check(got.value == v["value"] and got.unit == v["unit"], "KPI %s" % k)
            for c in ("t", "yaw_rate", "omega_fl"):
                check(list(getattr(s.traces, c)) == r["traces"][c], "trace %s exactly" % c)
                check(getattr(s.units, c) == r["units"][c], "unit of %s" % c)
        # MAT 7.3 through h5py.
        st, _, payload = srv.http("GET", "/api/v1/batches/%s/results?format=mat73" % bid)
        if st == 400 and b"cannot write MAT 7.3" in payload:
            print("MAT 7.3 checks skipped: this libmatio has no HDF5")
        else:
            import h5py
            check(st == 200, "MAT 7.3 results: %r" % st)
            path73 = os.path.join(tmp, "r73.mat")
            with open(path73, "wb") as f:
                f.write(payload)
            with h5py.File(path73, "r") as f:
                ref = f["results"]["traces"][0, 0] if f["results"]["traces"].shape[0] == 1 \
                    else f["results"]["traces"][0, 0]
                tr = f[ref]["yaw_rate"][()].ravel().tolist()
                check(tr == runs[0]["traces"]["yaw_rate"], "7.3: run 0 yaw_rate exactly")
        srv.stop()
    finally:
        srv.cleanup()


harness.run(main, "test_results_formats")
