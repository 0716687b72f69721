#!/usr/bin/env python3
"""`tvsim report --out DIR` (docs/report.md): the page parses as HTML, is
self-contained (no external references), has one section per case each with a
pass mark, and its figures match a direct `tvsim run` of the same scenario.

    test_report.py TVSIM ROOT
"""
import csv
import html.parser
import io
import json
import os
import re
import subprocess
import sys
import tempfile

CASES = ["ntu-tb", "ntu-r3", "ntu-brake", "conventional", "ayc", "hirano-beta0", "hirano-yaw",
         "inwheel", "iso"]
VOID = {"meta", "br", "img", "input", "link", "hr", "col", "source", "wbr"}
SVG_EMPTY = {"line", "rect", "polyline", "path", "circle"}


class Page(html.parser.HTMLParser):
    def __init__(self):
        super().__init__(convert_charrefs=True)
        self.stack, self.errors, self.sections, self.rows, self.verdicts = [], [], [], [], []
        self.external = []
        self.cur = None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        for k, v in attrs:
            if v and k in ("src", "href", "xlink:href", "action") and not v.startswith("#"):
                self.external.append(f"{tag} {k}={v}")
        if tag in ("script", "iframe", "object", "embed", "link", "img"):
            self.external.append(tag)
        if tag == "section":
            self.sections.append(a.get("id"))
        if tag == "tr" and "data-scenario" in a:
            self.rows.append(a)
        if tag == "p" and "verdict" in a.get("class", "") and self.sections:
            self.verdicts.append((self.sections[-1], a["class"]))
        if tag not in VOID:
            self.stack.append(tag)

    def handle_startendtag(self, tag, attrs):
        self.handle_starttag(tag, attrs)
        if tag not in VOID:
            self.stack.pop()

    def handle_endtag(self, tag):
        if tag in VOID:
            return
        if not self.stack or self.stack[-1] != tag:
            self.errors.append(f"</{tag}> closes <{self.stack[-1] if self.stack else None}>")
            if tag in self.stack:
                while self.stack.pop() != tag:
                    pass
            return
        self.stack.pop()


def run_csv(tvsim, path):
    text = subprocess.run([tvsim, "run", path], capture_output=True, text=True, check=True).stdout
    rows = list(csv.DictReader(io.StringIO(text)))
    return [{k: float(v) for k, v in r.items()} for r in rows]


def interp(rows, ch, t):
    for a, b in zip(rows, rows[1:]):
        if a["t"] <= t <= b["t"]:
            w = (t - a["t"]) / (b["t"] - a["t"]) if b["t"] > a["t"] else 1.0
            return a[ch] + w * (b[ch] - a[ch])
    return rows[-1][ch] if t >= rows[-1]["t"] else rows[0][ch]


def main():
    tvsim, root = sys.argv[1], sys.argv[2]
    problems = []
    with tempfile.TemporaryDirectory() as out:
        p = subprocess.run([tvsim, "report", "--out", out, "--scenarios",
                            os.path.join(root, "scenarios")], capture_output=True, text=True)
        if p.returncode != 0:
            problems.append(f"tvsim report exit {p.returncode}: {p.stdout} {p.stderr}")
        bad = subprocess.run([tvsim, "report"], capture_output=True, text=True)
        if bad.returncode != 2:
            problems.append(f"tvsim report without --out: exit {bad.returncode}, not 2")
        path = os.path.join(out, "index.html")
        if not os.path.exists(path):
            print("FAIL: no index.html", *problems, sep="\n")
            return 1
        text = open(path, encoding="utf-8").read()
    if not text.startswith("<!DOCTYPE html>"):
        problems.append("no doctype")
    page = Page()
    page.feed(text)
    page.close()
    problems += page.errors[:5]
    if page.stack:
        problems.append(f"unclosed elements: {page.stack}")
    if page.external:
        problems.append(f"external references: {page.external[:5]}")
    if re.search(r"(https?:)?//[a-z0-9.-]+\.[a-z]{2,}/|@import|url\(", text, re.I):
        problems.append("a URL, @import or url() in the page")
    if page.sections != CASES:
        problems.append(f"sections {page.sections}, expected {CASES}")
    for sec in CASES:
        marks = [c for s, c in page.verdicts if s == sec]
        if marks != ["verdict pass"]:
            problems.append(f"section {sec}: verdict {marks}, expected one pass mark")
    if any("fail" in r.get("class", "") for r in page.rows):
        problems.append("rows marked fail: " + ", ".join(
            r["data-scenario"] for r in page.rows if "fail" in r.get("class", "")))
    if text.count("<svg") < 14:
        problems.append(f"only {text.count('<svg')} plots")
    # The figures against direct runs.
    csvs, kpis, checked = {}, {}, 0
    for r in page.rows:
        name = r["data-scenario"]
        spath = os.path.join(root, "scenarios", name + ".json")
        ours = float(r["data-ours"])
        if "data-kpi" in r:
            if name not in kpis:
                kpis[name] = json.loads(subprocess.run([tvsim, "run", spath, "--kpi"], capture_output=True,
                                                       text=True, check=True).stdout)
            v = kpis[name][r["data-kpi"]]
            v = v["value"] if isinstance(v, dict) else v
            if v is None:  # not evaluated for this scenario (docs/kpi.md): nothing to compare
                problems.append(f"{name} {r['data-kpi']}: the report shows a KPI the run did not evaluate")
                continue
            v = float(v) if not isinstance(v, bool) else float(v)
        elif "data-channel" in r:
            if name not in csvs:
                csvs[name] = run_csv(tvsim, spath)
            v = interp(csvs[name], r["data-channel"], float(r["data-t"]))
        else:
            continue
        checked += 1
        # A KPI is the same double as the run's (both round-trip, docs/outputs.md
        # "Numbers"); a channel at a time is interpolated here and there.
        if "data-kpi" in r and v != ours:
            problems.append(f"{name} {r['data-kpi']}: report {ours!r}, run {v!r} (not the same double)")
        elif abs(v - ours) > 1e-8 * max(1.0, abs(v)):
            problems.append(f"{name} {r.get('data-kpi') or r.get('data-channel')}: report {ours}, run {v}")
    if checked < 40:
        problems.append(f"only {checked} figures checked against direct runs")
    for p_ in problems:
        print("FAIL:", p_)
    print(f"{len(page.rows)} figures in {len(page.sections)} sections, {checked} checked against direct runs")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
