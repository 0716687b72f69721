#!/usr/bin/env python3
"""`tvsim fmu`: export each case of tests/data/fmu/cases.json, unpack it with
Python's zipfile (an independent reader of our zip writer), check the
modelDescription against the FMI 2.0 rules a test can check, check that the
library needs no SUNDIALS, then run it in the C host (fmi_host) with 1 ms and
10 ms communication steps and an input changed mid-run, and compare with
`tvsim run` of the same scenario with the change in its input table.

usage: test_fmu.py TVSIM FMI_HOST SOURCE_DIR"""
import csv
import json
import os
import re
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
import zipfile

tvsim, host, src = sys.argv[1:4]
failures = []
passed = 0


def check(cond, what):
    global passed
    if cond:
        passed += 1
    else:
        failures.append(what)
        print("FAIL:", what, file=sys.stderr)


def run(*args, **kw):
    return subprocess.run(list(args), capture_output=True, text=True, timeout=600, **kw)


# FMI 2.0 §2.2.7: the causality / variability combinations that are allowed,
# and for each the allowed values of `initial` (first one is the default).
ALLOWED = {
    ("parameter", "fixed"): ["exact"], ("parameter", "tunable"): ["exact"],
    ("calculatedParameter", "fixed"): ["calculated", "approx"],
    ("calculatedParameter", "tunable"): ["calculated", "approx"],
    ("input", "discrete"): [None], ("input", "continuous"): [None],
    ("output", "constant"): ["exact"], ("output", "discrete"): ["calculated", "exact", "approx"],
    ("output", "continuous"): ["calculated", "exact", "approx"],
    ("local", "constant"): ["exact"], ("local", "fixed"): ["calculated", "approx"],
    ("local", "tunable"): ["calculated", "approx"],
    ("local", "discrete"): ["calculated", "exact", "approx"],
    ("local", "continuous"): ["calculated", "exact", "approx"],
    ("independent", "continuous"): [None],
}


def check_model_description(md, model_id, tmp, case):
    root = md.getroot()
    check(root.tag == "fmiModelDescription" and root.get("fmiVersion") == "2.0", "fmiVersion 2.0")
    guid = root.get("guid", "")
    check(re.fullmatch(r"\{[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}\}", guid),
          f"GUID {guid}")
    cs = root.find("CoSimulation")
    check(cs is not None and cs.get("modelIdentifier") == model_id, "CoSimulation modelIdentifier")
    check(cs is not None and cs.get("canHandleVariableCommunicationStepSize") == "true",
          "canHandleVariableCommunicationStepSize")
    check(root.find("ModelExchange") is None, "Co-Simulation only")
    units = [u.get("name") for u in root.iter("Unit")]
    check(len(units) == len(set(units)), "unit names are unique")
    variables = list(root.find("ModelVariables"))
    names = [v.get("name") for v in variables]
    check(len(names) == len(set(names)), "variable names are unique")
    vrs = {}
    for i, v in enumerate(variables, start=1):
        types = [t for t in v if t.tag in ("Real", "Integer", "Boolean", "String", "Enumeration")]
        check(len(types) == 1, f"{v.get('name')}: one type element")
        t = types[0]
        vr = int(v.get("valueReference"))
        check((t.tag, vr) not in vrs, f"value reference {vr} of {t.tag} is unique")
        vrs[(t.tag, vr)] = v
        caus = v.get("causality", "local")
        var = v.get("variability", "continuous")
        key = (caus, var)
        check(key in ALLOWED, f"{v.get('name')}: causality {caus} with variability {var}")
        initial = v.get("initial")
        allowed = ALLOWED.get(key, [])
        check(initial in allowed or (initial is None and allowed), f"{v.get('name')}: initial")
        eff = initial if initial is not None else allowed[0] if allowed else None
        has_start = t.get("start") is not None
        if caus in ("input", "parameter") or eff in ("exact", "approx"):
            check(has_start, f"{v.get('name')}: a start value")
        if eff == "calculated":
            check(not has_start, f"{v.get('name')}: no start value when calculated")
        if t.get("unit") is not None:
            check(t.get("unit") in units, f"{v.get('name')}: unit {t.get('unit')} is defined")
        if t.get("min") is not None and has_start:
            check(float(t.get("min")) <= float(t.get("start")) <= float(t.get("max")),
                  f"{v.get('name')}: start within min..max")
    ms = root.find("ModelStructure")
    outs = [int(u.get("index")) for u in ms.find("Outputs")]
    want = [i for i, v in enumerate(variables, start=1) if v.get("causality") == "output"]
    check(outs == want, "ModelStructure/Outputs lists every output, in order")
    init = [int(u.get("index")) for u in ms.find("InitialUnknowns")]
    check(init == sorted(init) and set(want) <= set(init), "InitialUnknowns has every output")
    # The outputs are the channels of `tvsim run` (but t), with their units.
    scen = os.path.join(tmp, case["name"] + ".json")
    r = run(tvsim, "run", scen, "--rate", "1", "--units-row", "--out", os.path.join(tmp, "u.csv"))
    with open(os.path.join(tmp, "u.csv")) as f:
        rows = list(csv.reader(f))
    chans = dict(zip(rows[0], rows[1]))
    outputs = {v.get("name"): v.find("Real").get("unit") for v in variables
               if v.get("causality") == "output"}
    check(outputs == {k: u for k, u in chans.items() if k != "t"},
          "one output per channel (t is the FMU's time), with its unit")
    return {v.get("name"): v for v in variables}


def read_csv(path, header=True):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows


cases = json.load(open(os.path.join(src, "tests", "data", "fmu", "cases.json")))["cases"]
tmp = tempfile.mkdtemp()
for case in cases:
    name = case["name"]
    base = os.path.join(tmp, name + ".json")
    with open(base, "w") as f:
        json.dump(case["base"], f, indent=1)
    model_id = "tvsim_" + name
    fmu = os.path.join(tmp, model_id + ".fmu")
    r = run(tvsim, "fmu", base, "-o", fmu)
    check(r.returncode == 0, f"{name}: tvsim fmu: {r.stderr}")
    with zipfile.ZipFile(fmu) as z:
        check(z.testzip() is None, f"{name}: every CRC in the zip is right")
        listing = sorted(z.namelist())
        check(listing == sorted(["modelDescription.xml", f"binaries/linux64/{model_id}.so",
                                 "binaries/linux64/libcjson.so.1", "resources/scenario.json"]),
              f"{name}: FMU layout {listing}")
        d = os.path.join(tmp, model_id)
        z.extractall(d)
        check(z.read("resources/scenario.json") == open(base, "rb").read(),
              f"{name}: resources/scenario.json is the scenario")
    md = ET.parse(os.path.join(d, "modelDescription.xml"))
    variables = check_model_description(md, model_id, tmp, case)
    so = os.path.join(d, "binaries", "linux64", model_id + ".so")
    dyn = run("readelf", "-d", so).stdout
    needed = re.findall(r"\(NEEDED\).*\[(.+)\]", dyn)
    check(not any("sundials" in n for n in needed), f"{name}: no SUNDIALS needed: {needed}")
    check(all(n in ("libc.so.6", "libm.so.6", "libcjson.so.1") or n.startswith(("libasan", "libubsan"))
              for n in needed), f"{name}: only libc, libm and the shipped libcjson: {needed}")
    check(re.search(r"\((RUNPATH|RPATH)\).*\[\$ORIGIN\]", dyn), f"{name}: $ORIGIN runpath")
    exported = run("nm", "-D", "--defined-only", so).stdout.split()
    check(not any(s.startswith(("CVode", "N_V", "tvsim_")) for s in exported),
          f"{name}: only the fmi2 functions are exported")

    ch = case["change"]
    guid = md.getroot().get("guid")
    in_vr = variables["input." + ch["input"]].get("valueReference")
    out_vrs = ",".join(variables[c].get("valueReference") for c in case["compare"])
    # tvsim run of the same scenario with the change as a step in its table.
    replay = json.loads(json.dumps(case["base"]))
    start = float(variables["input." + ch["input"]].find("Real").get("start"))
    node = replay
    for key in ch["path"][:-1]:
        node = node.setdefault(key, {})
    node[ch["path"][-1]] = [[0, start], [ch["t"], start], [ch["t"], ch["value"]]]
    replay_path = os.path.join(tmp, name + "_replay.json")
    with open(replay_path, "w") as f:
        json.dump(replay, f)
    ref_csv = os.path.join(tmp, name + "_ref.csv")
    r = run(tvsim, "run", replay_path, "--rate", "1000", "--channels",
            ",".join(["t"] + case["compare"]), "--out", ref_csv)
    check(r.returncode == 0, f"{name}: tvsim run of the replay: {r.stderr}")
    ref = {round(float(row[0]) * 1000): [float(x) for x in row[1:]]
           for row in read_csv(ref_csv)[1:]}
    rtol = case["base"].get("solver", {}).get("rtol", 1e-5)
    atol = case["base"].get("solver", {}).get("atol", 1e-6)
    for step in (0.001, 0.01):
        out_csv = os.path.join(tmp, f"{name}_{step}.csv")
        r = run(host, d, model_id, guid, repr(step), repr(case["base"]["duration"]), out_csv,
                out_vrs, f"{ch['t']}:{in_vr}={ch['value']}")
        check(r.returncode == 0, f"{name} step {step}: fmi_host: {r.stderr[-2000:]}")
        if r.returncode != 0:
            continue
        rows = read_csv(out_csv)
        check(len(rows) == round(case["base"]["duration"] / step) + 1,
              f"{name} step {step}: a row per communication point")
        worst = [0.0] * len(case["compare"])
        for row in rows:
            t = float(row[0])
            ref_row = ref.get(round(t * 1000))
            if ref_row is None:
                continue
            for i, (a, b) in enumerate(zip([float(x) for x in row[1:]], ref_row)):
                # Global error bound: the local tolerances times a modest factor.
                err = abs(a - b) / (100 * (rtol * abs(b) + atol))
                worst[i] = max(worst[i], err)
        for c, w in zip(case["compare"], worst):
            check(w <= 1.0, f"{name} step {step}: {c} within the solver tolerance "
                            f"(worst {w:.3g} of the bound)")
        print(f"{name} step {step}: worst error / bound: "
              + ", ".join(f"{c} {w:.3g}" for c, w in zip(case["compare"], worst)))
        # The change really happened: the trace moves after it.
        first, last = [float(x) for x in rows[0][1:]], [float(x) for x in rows[-1][1:]]
        check(any(abs(a - b) > 1e-3 * (abs(b) + 1e-3) for a, b in zip(first, last)),
              f"{name} step {step}: the outputs respond to the change")

# Errors of `tvsim fmu`.
bad = os.path.join(tmp, "bad.json")
with open(bad, "w") as f:
    f.write('{"driveline": {"mechanism": "ntu", "params": {"r3": -0.01}}}')
r = run(tvsim, "fmu", bad, "-o", os.path.join(tmp, "bad.fmu"))
check(r.returncode == 2 and "/driveline/params/r3: must be > 0" in r.stderr,
      f"an invalid scenario exits 2 naming the path: {r.stderr}")
check(not os.path.exists(os.path.join(tmp, "bad.fmu")), "no FMU from an invalid scenario")
r = run(tvsim, "fmu", bad)
check(r.returncode == 2 and "usage" in r.stderr, "tvsim fmu without -o exits 2")
r = run(tvsim, "fmu", os.path.join(tmp, "toyota_ayc_steer_step.json"), "-o",
        os.path.join(tmp, "no", "dir", "x.fmu"))
check(r.returncode == 3 and "cannot create" in r.stderr, f"an unwritable FMU path: {r.stderr}")

print(f"{passed} passed, {len(failures)} failed")
sys.exit(1 if failures else 0)
