#!/usr/bin/env python3
"""Writes the fuzzers' dictionaries and generated seeds (tests/fuzz/README.md):

- scenario.dict: every field name and enum value of the scenario schema (`tvsim
  schema`), so the fuzzer builds documents the parser accepts far enough to reach
  the model (only when TVSIM_BINARY is given);
- rest.dict and seeds/rest/openapi-*: the paths, methods, headers and field
  names of the REST API (docs/api/openapi.json) for fuzz_rest.c, and each
  operation as a request with each of its body examples;
- ws.dict and seeds/ws/: the message types, field names and enum values of the
  WebSocket protocol (docs/api/asyncapi.json), and its client messages' examples,
  alone and as one create -> subscribe -> control -> step -> ... -> close sequence
  (NUL-separated, session ids and tokens written $S0 and $T0: fuzz_ws.c).

Usage: make_dict.py [TVSIM_BINARY]"""
import json
import os
import re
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


HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
SESSION_EXAMPLE = "s_305842fb02a8b6fa670bdd6bb341ef83"


def quoted(word):
    return '"%s"\n' % "".join(
        "\\x%02x" % ord(c) if c in '"\\' or ord(c) < 32 else c for c in word)


def asyncapi_examples(api):
    """The client messages' example payloads, in the order the channel lists them."""
    out = []
    for op in api["operations"].values():
        if op.get("action") != "receive":
            continue
        for ref in op.get("messages", []):
            name = ref["$ref"].rsplit("/", 1)[-1]
            msg = api["components"]["messages"].get(name) or {}
            for ex in msg.get("examples", []):
                out.append(ex["payload"])
    return out


def placeholders(payload, token_example):
    """An example with its session id and token as the harness's $S0 and $T0."""
    text = json.dumps(payload, separators=(",", ":"))
    text = text.replace(SESSION_EXAMPLE, "$S0")
    if token_example:
        text = text.replace(token_example, "$T0")
    return text


def write_ws(api):
    schemas = api["components"]["schemas"]
    words = set(words_of(api["components"]))
    words.update(api["components"]["messages"].keys())
    with open(os.path.join(HERE, "ws.dict"), "w") as f:
        f.write("# tvsim.v1 message types, field names and enum values, from\n"
                "# docs/api/asyncapi.json (regenerate: python3 tests/fuzz/make_dict.py)\n")
        for k in sorted(words):
            f.write(quoted('"%s"' % k))
        for t in ("$S0", "$S1", "$T0", "$T1", "B:", "\0", "1e308", "-1", "0", "[]", "{}",
                  "null", "true"):
            f.write(quoted(t))
    examples = asyncapi_examples(api)
    token = next((e.get("token") for e in examples if e.get("type") == "attach"), None)
    seeds = os.path.join(HERE, "seeds", "ws")
    os.makedirs(seeds, exist_ok=True)
    for old in os.listdir(seeds):
        if old.startswith("example-") or old.startswith("sequence-"):
            os.unlink(os.path.join(seeds, old))
    texts = []
    for i, ex in enumerate(examples):
        text = placeholders(ex, token)
        texts.append((ex.get("type"), text))
        with open(os.path.join(seeds, "example-%02d-%s" % (i, ex.get("type"))), "w") as f:
            f.write(text)
    # A session's life on one server: every example after the first create, in
    # order, attach from the second connection, close last.
    creates = [t for ty, t in texts if ty == "create"]
    rest = [t for ty, t in texts if ty not in ("create", "close", "attach", "hello")]
    attach = ["B:" + t for ty, t in texts if ty == "attach"]
    closes = [t for ty, t in texts if ty == "close"]
    for i, create in enumerate(creates):
        seq = [create] + rest + attach + ["B:" + c for c in closes] + closes
        with open(os.path.join(seeds, "sequence-%02d" % i), "w") as f:
            f.write("\0".join(seq))


def words_of(o):
    """Field names, enum and const values anywhere in o."""
    keys = set()

    def walk(v):
        if isinstance(v, dict):
            for k, w in v.items():
                if k == "properties" and isinstance(w, dict):
                    keys.update(w.keys())
                if k == "enum" and isinstance(w, list):
                    keys.update(e for e in w if isinstance(e, str))
                if k == "const" and isinstance(w, str):
                    keys.add(w)
                walk(w)
        elif isinstance(v, list):
            for w in v:
                walk(w)

    walk(o)
    return keys


def write_rest(api):
    """rest.dict: the paths, methods, headers and body field names of
    docs/api/openapi.json."""
    words = set(words_of(api.get("components", {})))
    words.update(words_of(api.get("paths", {})))
    with open(os.path.join(HERE, "rest.dict"), "w") as f:
        f.write("# REST paths, methods, headers and fields, from docs/api/openapi.json\n"
                "# (regenerate: python3 tests/fuzz/make_dict.py)\n")
        for path in sorted(api["paths"]):
            f.write(quoted(path.replace("{id}", "$B0")))
            for part in path.strip("/").split("/"):
                words.add(part)
        for k in sorted(w for w in words if not w.startswith("{")):
            f.write(quoted('"%s"' % k))
        for t in ("GET ", "POST ", "DELETE ", "PUT ", "OPTIONS ", "\n\n",
                  "Content-Type: application/json\n", "Content-Length: ",
                  "Transfer-Encoding: chunked\n", "Host: ", "Origin: http://",
                  "Authorization: Bearer ", "?format=", "csv", "mat", "&traces=true",
                  "?kpi=", "$B0", "$B1", "\0", "1e308", "-1", "[]", "{}", "null"):
            f.write(quoted(t))


def write_rest_seeds(api):
    """seeds/rest/openapi-*: each operation of docs/api/openapi.json as a request
    (fuzz_rest.c's format), with each of its body examples; {id} is $B0."""
    seeds = os.path.join(HERE, "seeds", "rest")
    os.makedirs(seeds, exist_ok=True)
    for old in os.listdir(seeds):
        if old.startswith("openapi-"):
            os.unlink(os.path.join(seeds, old))
    n = 0
    for path, item in sorted(api["paths"].items()):
        for method, op in sorted(item.items()):
            if method not in ("get", "post", "delete", "put", "patch", "options"):
                continue
            name = "protocol.md" if path.startswith("/docs/") else "toyota_step_steer"
            target = path.replace("{id}", "$B0").replace("{name}", name)
            content = (op.get("requestBody") or {}).get("content", {})
            examples = [e.get("value") for e in
                        (content.get("application/json") or {}).get("examples", {}).values()]
            if not examples:
                examples = [None]
            for ex in examples:
                text = "%s %s\nHost: localhost\n" % (method.upper(), target)
                if ex is not None:
                    text += "Content-Type: application/json\n\n" + json.dumps(
                        ex, separators=(",", ":"))
                else:
                    text += "\n"
                slug = re.sub(r"[^a-z0-9]+", "-", (method + path).lower()).strip("-")
                with open(os.path.join(seeds, "openapi-%02d-%s" % (n, slug)), "w") as f:
                    f.write(text)
                n += 1


def main():
    with open(os.path.join(ROOT, "docs", "api", "asyncapi.json")) as f:
        write_ws(json.load(f))
    with open(os.path.join(ROOT, "docs", "api", "openapi.json")) as f:
        api = json.load(f)
    write_rest(api)
    write_rest_seeds(api)
    if len(sys.argv) < 2:
        return
    schema = json.loads(subprocess.check_output([sys.argv[1], "schema"]))
    out = os.path.join(HERE, "scenario.dict")
    with open(out, "w") as f:
        f.write("# Scenario field names and enum values, from `tvsim schema`\n"
                "# (regenerate: python3 tests/fuzz/make_dict.py build/server/tvsim)\n")
        for k in words(schema):
            f.write('"\\"%s\\""\n' % k.replace("\\", "\\\\").replace('"', '\\"'))
        for t in ("1e308", "-1e-308", "0", "-0", "[]", "{}", "null", "true"):
            f.write('"%s"\n' % t)


if __name__ == "__main__":
    main()
