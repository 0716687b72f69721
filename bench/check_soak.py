#!/usr/bin/env python3
"""The shape of bench/soak's JSON: a 5-session soak of a few seconds against a
fresh server, then every figure is there with its type. Asserts no time and no
figure's value (a busy machine may drop frames). usage: check_soak.py TVSIM OUT_DIR"""
import json
import os
import subprocess
import sys

tvsim, out_dir = sys.argv[1], sys.argv[2]
here = os.path.dirname(os.path.abspath(__file__))
os.makedirs(out_dir, exist_ok=True)
path = os.path.join(out_dir, "soak_shape.json")
if os.path.exists(path):
    os.remove(path)
subprocess.run(["/usr/bin/python3", os.path.join(here, "soak"), "--sessions", "5",
                "--minutes", "0.05", "--tvsim", tvsim, "--json", path], check=True,
               timeout=600)
with open(path) as f:
    doc = json.load(f)

problems = []


def check(cond, what):
    if not cond:
        problems.append(what)


def count(v):
    return isinstance(v, int) and not isinstance(v, bool) and v >= 0


def number(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool)


check(doc.get("sessions") == 5, f"sessions: {doc.get('sessions')!r}")
check(doc.get("minutes") == 0.05, f"minutes: {doc.get('minutes')!r}")
for k in ("sessions_created", "connections", "frames", "samples", "errors", "sessions_closed"):
    check(count(doc.get(k)), f"{k}: {doc.get(k)!r}")
check(count(doc.get("sessions_created")) and doc["sessions_created"] <= 5,
      f"sessions_created: {doc.get('sessions_created')!r}")
check(number(doc.get("measured_s")) and doc["measured_s"] > 0, f"measured_s: {doc.get('measured_s')!r}")
holes = doc.get("holes") or {}
for k in ("seq_gaps", "frames_missing", "sample_gaps", "samples_missing", "dropped_frames"):
    check(count(holes.get(k)), f"holes.{k}: {holes.get(k)!r}")
late = doc.get("lateness_ms") or {}
for k in ("p50", "p99", "max"):
    # None only when no frame came while measuring.
    check(number(late.get(k)) or (late.get(k) is None and doc.get("frames") == 0),
          f"lateness_ms.{k}: {late.get(k)!r}")
if all(number(late.get(k)) for k in ("p50", "p99", "max")):
    check(late["p50"] <= late["p99"] <= late["max"], f"lateness_ms not ordered: {late}")
rss = doc.get("rss_mib") or {}
check(number(rss.get("start")) and rss["start"] > 0, f"rss_mib.start: {rss.get('start')!r}")
check(number(rss.get("end")) and rss["end"] > 0, f"rss_mib.end: {rss.get('end')!r}")
check(number(rss.get("growth_per_min")), f"rss_mib.growth_per_min: {rss.get('growth_per_min')!r}")
check(count(rss.get("samples")) and rss["samples"] >= 2, f"rss_mib.samples: {rss.get('samples')!r}")
check(number(doc.get("cpu_percent")) and doc["cpu_percent"] >= 0,
      f"cpu_percent: {doc.get('cpu_percent')!r}")
la = doc.get("load_average") or {}
check(all(isinstance(la.get(k), list) and len(la[k]) == 3 for k in ("start", "end")),
      f"load_average: {la!r}")
if problems:
    sys.exit("bench/soak JSON shape:\n  " + "\n  ".join(problems))
print("bench/soak JSON has its shape")
