"""The dashboard's downloads (web/js/replay.js, matfile.js, downloads.js) against
a real live session: drive it over the protocol with controls at several
instants, build the replay scenario and the CSV / MAT downloads with the page's
own modules (run by node), replay the scenario with `tvsim run`, and compare the
yaw rate and wheel speeds with the live samples (within the solver tolerance);
the MAT-file is read back with scipy and must equal the CSV exactly.

usage: replay_test.py --tvsim TVSIM --source SRC --node NODE"""
import asyncio
import csv
import io
import json
import os
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "server"))
node = sys.argv[sys.argv.index("--node") + 1]
del sys.argv[sys.argv.index("--node"):sys.argv.index("--node") + 2]
import harness  # noqa: E402
from harness import check  # noqa: E402

CHANNELS = ["t", "yaw_rate", "omega_fl", "omega_fr", "omega_rl", "omega_rr", "steer", "vx"]
SCENARIO = {"name": "replay_drive", "mode": "vehicle", "vehicle": "toyota_new_ev",
            "duration": 3.0, "output": {"rate": 100},
            "driveline": {"mechanism": "ayc", "axle": "rear"},
            "driver": {"initial_speed": 16.7, "drive_torque": 6,
                       "steer": [[0, 0], [0.2, 0], [0.4, 0.01]]}}

# node runs the page's modules on what the page would hold.
NODE_SCRIPT = r"""
const fs = await import('node:fs');
const web = process.argv[1];
const { replayDoc, traceCSV, traceColumns } = await import(web + '/downloads.js');
const { matFile } = await import(web + '/matfile.js');
const { SampleStore } = await import(web + '/store.js');
const inp = JSON.parse(fs.readFileSync(0, 'utf8'));
const store = new SampleStore(inp.channels, 100000);
store.append(inp.samples);
const units = Object.fromEntries(inp.units);
const s = { doc: inp.doc, duration: inp.duration, inputInfo: inp.input_info, controls: inp.controls,
            subscribed: inp.channels, store, unit: (n) => units[n] };
const doc = await replayDoc(s, null);
fs.writeFileSync(inp.out + '/replay.json', JSON.stringify(doc));
fs.writeFileSync(inp.out + '/trace.csv', traceCSV(s));
fs.writeFileSync(inp.out + '/trace.mat', matFile(traceColumns(s), units, JSON.stringify(doc)));
"""


async def main(a):
    srv = harness.Server(a.tvsim, a.source).start()
    tmp = tempfile.mkdtemp()
    try:
        c = await harness.Client.open(srv)
        created = await c.create(SCENARIO, paused=True)
        sid = created["session"]
        r = await c.request({"type": "subscribe", "session": sid, "channels": CHANNELS})
        check(r.get("type") == "subscribed", "subscribed: %r" % r)
        controls = []
        # (step to, then set): a steer change while the table ramps, a second one,
        # a drive torque and mu change, then run to the end.
        plan = [(0.3, {"steer": 0.02}), (0.9, {"steer": 0.04, "drive_torque": 40}),
                (1.6, {"mu": 0.7}), (2.2, {"steer": 0.0})]
        now = 0.0
        for t_set, set_ in plan:
            r = await c.request({"type": "step", "session": sid, "dt": round(t_set - now, 9)})
            check(r.get("type") == "ack", "step: %r" % r)
            now = t_set
            r = await c.request({"type": "control", "session": sid, "set": set_})
            check(r.get("type") == "ack", "control: %r" % r)
            controls.append({"t": r["t"], "set": set_})
        r = await c.request({"type": "step", "session": sid, "dt": round(3.0 - now, 9)})
        for _ in range(400):  # frames of the last step (bounded wait)
            rows = [row for f in c.frames.get(sid, []) for row in f["samples"]]
            if rows and rows[-1][0] >= 3.0 - 1e-9:
                break
            await asyncio.sleep(0.05)
        rows = [row for f in c.frames.get(sid, []) for row in f["samples"]]
        check(rows and abs(rows[-1][0] - 3.0) < 1e-9, "the live session reached 3 s")
        units = [[ch["name"], ch["unit"]] for ch in created["channels"]]
        inp = {"doc": SCENARIO, "duration": created["duration"], "input_info": created["input_info"],
               "controls": controls, "channels": CHANNELS, "samples": rows, "units": units,
               "out": tmp}
        web = "file://" + os.path.join(os.path.abspath(a.source), "web", "js")
        p = subprocess.run([node, "--input-type=module", "-e", NODE_SCRIPT, web],
                           input=json.dumps(inp), capture_output=True, text=True, timeout=120)
        check(p.returncode == 0, "node ran the page's modules: %s" % p.stderr[-2000:])
        replay = json.load(open(os.path.join(tmp, "replay.json")))
        check(replay["driver"]["steer"][:2] == [[0, 0], [0.2, 0]], "the scenario's ramp is kept")
        check(len(replay["actuators"]["mu"]) == 3, "mu becomes a step table")
        ref = os.path.join(tmp, "ref.csv")
        r = subprocess.run([a.tvsim, "run", os.path.join(tmp, "replay.json"), "--channels",
                            ",".join(CHANNELS), "--out", ref], capture_output=True, text=True)
        check(r.returncode == 0, "tvsim run of the replay: %s" % r.stderr)
        with open(ref) as f:
            ref_rows = {round(float(x[0]) * 100): [float(v) for v in x[1:]]
                        for x in list(csv.reader(f))[1:]}
        rtol, atol = 1e-5, 1e-6  # the scenario's solver defaults
        worst = {}
        for row in rows:
            want = ref_rows.get(round(row[0] * 100))
            check(want is not None, "tvsim run has t = %g" % row[0])
            for i, name in enumerate(CHANNELS[1:6], start=1):
                # 9 digits on the wire, the solver's tolerances, and a modest factor.
                bound = 100 * (rtol * abs(want[i - 1]) + atol) + 1e-8 * abs(want[i - 1])
                worst[name] = max(worst.get(name, 0), abs(row[i] - want[i - 1]) / bound)
        print("replay: worst error / bound: " + ", ".join("%s %.3g" % kv for kv in worst.items()))
        check(all(w <= 1 for w in worst.values()), "the replay matches the live drive: %r" % worst)
        # The downloads: CSV (units row) and MAT with the same numbers.
        with open(os.path.join(tmp, "trace.csv")) as f:
            dl = list(csv.reader(f))
        check(dl[0] == CHANNELS and dl[1][:2] == ["s", "rad/s"], "CSV header and units row")
        cols = {n: [float(r[i]) for r in dl[2:]] for i, n in enumerate(CHANNELS)}
        check(cols["yaw_rate"] == [r[1] for r in rows], "the CSV holds the live samples exactly")
        import scipy.io
        m = scipy.io.loadmat(os.path.join(tmp, "trace.mat"))
        for n in CHANNELS:
            check(m[n].shape == (len(rows), 1) and m[n][:, 0].tolist() == cols[n],
                  "MAT %s equals the CSV exactly" % n)
        check(str(m["units"]["yaw_rate"][0, 0][0]) == "rad/s", "MAT units")
        check(json.loads(str(m["scenario"][0])) == replay, "MAT scenario is the replay scenario")
        await c.close()
        srv.stop()
    finally:
        srv.cleanup()


harness.run(main, "replay_test")
