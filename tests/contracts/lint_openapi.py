#!/usr/bin/env python3
"""Lints an OpenAPI document with Redocly CLI (tests/contracts/node_modules).

The document's scenario bodies refer to `schemas/scenario.json`, relative to the
document, as served (/api/v1/openapi.json next to /api/v1/schemas/scenario.json).
This script lays the same out in a private directory: the document, and beside
it schemas/scenario.json written by `tvsim schema`, then runs `redocly lint`
offline (no telemetry, no update check, no remote references) with
tests/contracts/redocly.yaml: every warning of the recommended rules fails.
"""
import argparse
import os
import shutil
import subprocess
import sys
import tempfile

ap = argparse.ArgumentParser()
ap.add_argument("--tvsim", required=True)
ap.add_argument("--node", required=True)
ap.add_argument("document")
args = ap.parse_args()
here = os.path.dirname(os.path.abspath(__file__))
redocly = os.path.join(here, "node_modules", "@redocly", "cli", "bin", "cli.js")
if not os.path.exists(redocly):
    print("FAIL: Redocly CLI is not installed: npm ci --prefix tests/contracts "
          "(tests/install-deps.sh does it)")
    sys.exit(1)
tmp = tempfile.mkdtemp(prefix="tvsim-openapi-lint-")
try:
    os.mkdir(os.path.join(tmp, "schemas"))
    shutil.copy(args.document, os.path.join(tmp, "openapi.json"))
    with open(os.path.join(tmp, "schemas", "scenario.json"), "w") as f:
        subprocess.run([args.tvsim, "schema"], stdout=f, check=True)
    env = dict(os.environ, REDOCLY_TELEMETRY="off", REDOCLY_SUPPRESS_UPDATE_NOTICE="true",
               NO_UPDATE_NOTIFIER="1", CI="true")
    r = subprocess.run([args.node, redocly, "lint", "--config", os.path.join(here, "redocly.yaml"),
                        "--format", "stylish", os.path.join(tmp, "openapi.json")],
                       env=env, cwd=tmp, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                       text=True, timeout=300)
    # The Node.js version banner is noise; the problems and the verdict are not.
    out = "\n".join(l for l in r.stdout.splitlines() if not l.strip().startswith(("║", "╔", "╚")))
    print(out)
    print("redocly lint %s: exit %d" % (os.path.basename(args.document), r.returncode))
    sys.exit(1 if r.returncode else 0)
finally:
    shutil.rmtree(tmp, ignore_errors=True)
