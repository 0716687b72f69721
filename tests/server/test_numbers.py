"""The server's numbers read back as the doubles computed (docs/outputs.md
"Numbers"):

- POST /api/v1/tyres/curves: the kappa and alpha sweeps are min + k * step, the
  same doubles as computed here (0.1 + 2 * 0.1 is 0.30000000000000004, which 9
  or 15 digits write as 0.3); every number is the shortest text that reads
  back, and the forces carry more digits than 9;
- POST /api/v1/runs: each KPI is the same double as `tvsim run --kpi` gives,
  and the extremes and end values of channels equal those of the run's CSV;
- a batch's results: the CSV's KPI cells are the same doubles as its JSON's.
"""
import csv
import io
import json
import os
import subprocess

import harness
from harness import Server, check, run


def digits(text):
    mant = text.lower().lstrip("-").split("e")[0].replace(".", "").lstrip("0").rstrip("0")
    return len(mant) or 1


def texts_of(payload):
    """The text of every fractional number of a JSON document, in order."""
    out = []
    json.loads(payload, parse_float=lambda t: out.append(t) or 0.0)
    return out


def shortest(texts, what):
    bad = [t for t in texts if digits(t) != digits(repr(float(t)))]
    check(not bad, "%s: not the shortest round-trip text: %r" % (what, bad[:5]))


def grid(a, step, b):
    n = int((b - a) / step + 1e-9) + 1
    return [0.0 if abs(a + k * step) < 1e-9 * step else a + k * step for k in range(n)]


def tyre_curves(srv):
    body = {"preset": "mf_passenger_step_steer", "fz": [4000.1],
            "kappa": {"min": -0.1, "max": 0.7, "step": 0.1},
            "alpha": {"min": 0.1, "max": 0.5, "step": 0.1}}
    status, _, payload = srv.http("POST", "/api/v1/tyres/curves", body)
    if not check(status == 200, "tyre curves: status %d %r" % (status, payload[:200])):
        return
    doc = json.loads(payload)
    kappa, alpha = grid(-0.1, 0.1, 0.7), grid(0.1, 0.1, 0.5)
    check(0.30000000000000004 in kappa and 0.30000000000000004 in alpha,
          "the sweeps hold a value 15 digits cannot write")
    check(doc["kappa"] == kappa, "kappa %r, want %r" % (doc["kappa"], kappa))
    check(doc["alpha"] == alpha, "alpha %r, want %r" % (doc["alpha"], alpha))
    check(doc["axles"][0]["fz"] == [4000.1], "fz %r" % doc["axles"][0]["fz"])
    texts = texts_of(payload)
    shortest(texts, "tyre curves")
    forces = [f for ax in doc["axles"] for fam in ("longitudinal", "lateral")
              for c in ax[fam] for f in c["fx"] + c["fy"]]
    long_ = sum(digits(repr(f)) > 9 for f in forces)
    check(long_ > len(forces) // 2, "only %d of %d forces have more than 9 digits: rounded"
          % (long_, len(forces)))


def kpi_values(kpis):
    return {k: (v["value"] if isinstance(v, dict) else v) for k, v in kpis.items()}


def runs(a, srv):
    name = "iso7401_step_steer"
    path = os.path.join(a.source, "scenarios", name + ".json")
    cli = json.loads(subprocess.run([a.tvsim, "run", path, "--kpi"], check=True,
                                    capture_output=True, text=True).stdout)
    rows = list(csv.DictReader(io.StringIO(subprocess.run(
        [a.tvsim, "run", path, "--channels", "t,yaw_rate,beta,ay,vx"], check=True,
        capture_output=True, text=True).stdout)))
    col = {c: [float(r[c]) for r in rows] for c in ("t", "yaw_rate", "beta", "ay", "vx")}
    with open(path) as f:
        scenario = json.load(f)
    status, _, payload = srv.http("POST", "/api/v1/runs", {"scenario": scenario}, timeout=200)
    if not check(status == 200, "POST /runs: status %d %r" % (status, payload[:200])):
        return scenario, {}
    doc = json.loads(payload)
    got = kpi_values(doc["kpis"])
    want = kpi_values(cli)
    diff = [(k, got.get(k), v) for k, v in want.items() if got.get(k) != v]
    check(not diff, "REST KPIs differ from tvsim run --kpi: %r" % diff[:5])
    exact = {
        "duration": col["t"][-1] - col["t"][0],
        "max_yaw_rate": max(abs(v) for v in col["yaw_rate"]),
        "max_sideslip": max(abs(v) for v in col["beta"]),
        "max_lateral_acceleration": max(abs(v) for v in col["ay"]),
        "initial_speed": col["vx"][0],
        "final_speed": col["vx"][-1],
    }
    for k, v in exact.items():
        check(got.get(k) == v, "REST KPI %s: %r, from the CSV %r" % (k, got.get(k), v))
    shortest(texts_of(payload), "POST /runs")
    return scenario, got


async def batch(srv, scenario, kpis):
    body = {"sweep": {"base": scenario, "list": [{"/driver/manoeuvre/speed": 20.1},
                                                  {"/driver/manoeuvre/speed": 0.1 + 0.2 + 20}]}}
    status, _, doc = srv.json("POST", "/api/v1/batches", body)
    if not check(status == 202, "batch: %s %r" % (status, doc)):
        return
    bid = doc["id"]
    state = {}

    def done():
        _, _, st = srv.json("GET", "/api/v1/batches/" + bid)
        state["st"] = st
        return bool(st) and st.get("state") == "done"

    if not check(await harness.wait_until(done, timeout=200), "batch done: %r" % state.get("st")):
        return
    status, _, payload = srv.http("GET", "/api/v1/batches/%s/results" % bid)
    check(status == 200, "results: %d" % status)
    res = json.loads(payload)["results"]
    shortest(texts_of(payload), "batch results JSON")
    check(res[1]["params"]["/driver/manoeuvre/speed"] == 0.1 + 0.2 + 20,
          "params: %r" % res[1]["params"])
    status, _, text = srv.http("GET", "/api/v1/batches/%s/results?format=csv" % bid)
    check(status == 200, "results CSV: %d" % status)
    rows = list(csv.reader(io.StringIO(text.decode(), newline="")))
    head = rows[0]
    n = 0
    for r, row in zip(res, rows[1:]):
        check(float(row[head.index("/driver/manoeuvre/speed")]) ==
              r["params"]["/driver/manoeuvre/speed"], "CSV param %r" % row)
        for k, v in kpi_values(r["kpis"]).items():
            if isinstance(v, float):
                cell = [c for h, c in zip(head, row) if h.split(" [")[0] == k]
                n += 1
                check(cell and float(cell[0]) == v, "CSV %s: %r, JSON %r" % (k, cell, v))
                if cell:
                    check(digits(cell[0]) == digits(repr(v)), "CSV %s: %r not shortest" % (k, cell))
    check(n > 20, "only %d KPI cells compared" % n)


async def main(a):
    srv = Server(a.tvsim, a.source).start()
    try:
        tyre_curves(srv)
        scenario, kpis = runs(a, srv)
        await batch(srv, scenario, kpis)
    finally:
        srv.stop()


if __name__ == "__main__":
    run(main, "test_numbers")
