#!/usr/bin/env python3
"""The scenario JSON Schema (`tvsim schema`) against an independent validator.

Debian's python3-jsonschema (draft 2020-12) checks that:
- the schema itself is a valid 2020-12 schema;
- every bundled scenario (scenarios/*.json) and every good corpus document
  (tests/data/good/*.json) validates;
- every bad corpus document (tests/data/bad/*.json) fails it, except those
  listed in tests/data/bad/SEMANTIC (rules a schema cannot state), and each of
  those does pass it (so the list stays honest);
- docs/schema/scenario.schema.json, the copy editors use, is the same document.
Prints "N passed, M failed" last; exits 1 on any failure.
"""
import argparse
import glob
import json
import os
import subprocess
import sys

import jsonschema

ap = argparse.ArgumentParser()
ap.add_argument("--tvsim", required=True)
ap.add_argument("--source", required=True)
args = ap.parse_args()
passed = failed = 0


def check(ok, what):
    global passed, failed
    if ok:
        passed += 1
    else:
        failed += 1
        print("FAIL", what)


def no_constants(name):
    raise ValueError("not JSON: " + name)


text = subprocess.run([args.tvsim, "schema"], check=True, capture_output=True, text=True).stdout
schema = json.loads(text)
try:
    jsonschema.Draft202012Validator.check_schema(schema)
    check(True, "")
except jsonschema.SchemaError as e:
    check(False, "the schema is not a valid 2020-12 schema: %s" % e.message)
validator = jsonschema.Draft202012Validator(schema)

src = args.source
for path in sorted(glob.glob(os.path.join(src, "scenarios", "*.json")) +
                   glob.glob(os.path.join(src, "tests", "data", "good", "*.json"))):
    with open(path) as f:
        doc = json.load(f)
    errors = list(validator.iter_errors(doc))
    check(not errors, "%s: %s at %s" % (os.path.relpath(path, src),
                                        errors[0].message[:200] if errors else "",
                                        "/".join(map(str, errors[0].absolute_path)) if errors else ""))

semantic = {}
with open(os.path.join(src, "tests", "data", "bad", "SEMANTIC")) as f:
    for line in f:
        if line.strip() and not line.startswith("#"):
            name, why = line.rstrip("\n").split("\t", 1)
            semantic[name] = why
bad = sorted(glob.glob(os.path.join(src, "tests", "data", "bad", "*.json")))
check(len(bad) > 100, "the bad corpus has only %d documents" % len(bad))
for path in bad:
    name = os.path.basename(path)
    try:
        with open(path, encoding="utf-8") as f:
            doc = json.load(f, parse_constant=no_constants)
    except (ValueError, UnicodeDecodeError):
        check(name not in semantic, "%s is not JSON, so it needs no SEMANTIC line" % name)
        continue
    ok = validator.is_valid(doc)
    if name in semantic:
        check(ok, "%s fails the schema now: remove it from SEMANTIC" % name)
    else:
        check(not ok, "%s passes the schema (a schema-level error it should refuse)" % name)
for name in semantic:
    check(os.path.exists(os.path.join(src, "tests", "data", "bad", name)),
          "SEMANTIC names %s, which is not in the corpus" % name)

with open(os.path.join(src, "docs", "schema", "scenario.schema.json")) as f:
    check(json.load(f) == schema,
          "docs/schema/scenario.schema.json differs from `tvsim schema` "
          "(regenerate: tvsim schema > docs/schema/scenario.schema.json)")

print("%d passed, %d failed" % (passed, failed))
sys.exit(1 if failed else 0)
