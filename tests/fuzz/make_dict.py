#!/usr/bin/env python3
"""Writes tests/fuzz/scenario.dict: every field name and enum value of the
scenario schema (`tvsim schema`), so the fuzzer builds documents the parser
accepts far enough to reach the model. Usage: make_dict.py TVSIM_BINARY"""
import json
import os
import subprocess
import sys


def words(schema):
    keys = set()

    def walk(o):
        if isinstance(o, dict):
            for k, v in o.items():
                if k == "properties" and isinstance(v, dict):
                    keys.update(v.keys())
                if k == "enum" and isinstance(v, list):
                    keys.update(e for e in v if isinstance(e, str))
                walk(v)
        elif isinstance(o, list):
            for v in o:
                walk(v)

    walk(schema)
    return sorted(keys)


def main():
    schema = json.loads(subprocess.check_output([sys.argv[1], "schema"]))
    out = os.path.join(os.path.dirname(os.path.abspath(__file__)), "scenario.dict")
    with open(out, "w") as f:
        f.write("# Scenario field names and enum values, from `tvsim schema`\n"
                "# (regenerate: python3 tests/fuzz/make_dict.py build/server/tvsim)\n")
        for k in words(schema):
            f.write('"\\"%s\\""\n' % k.replace("\\", "\\\\").replace('"', '\\"'))
        for t in ("1e308", "-1e-308", "0", "-0", "[]", "{}", "null", "true"):
            f.write('"%s"\n' % t)


if __name__ == "__main__":
    main()
