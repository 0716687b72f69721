#!/usr/bin/env python3
"""The prose and the dashboard against the machine-readable documents.

Fails when docs/rest.md, docs/protocol.md or the dashboard (web/js/*.js) use an
endpoint, message type, field, error code or preset key that docs/api/openapi.json,
docs/api/asyncapi.json or `tvsim presets` do not have, and when a document has an
endpoint or message the prose never mentions. Also validates every example inside
the two documents against its own schema (python3-jsonschema; Redocly's example
rule is off, tests/contracts/redocly.yaml says why).

rest.md: the endpoint table and `## METHOD /path` headings (each must be an
operation), the error table (each status and code must be a response of that
status), the field tables under POST /runs, /batches and "Designed experiments"
(each field must be a property of the request body), every request example
(`POST /api/v1/...` followed by JSON: validated against the request body schema),
and every ```json example (each key must be one the section's schemas allow;
`"..."` keys are the prose's ellipses and are skipped).
protocol.md: the `### \\`type\\`` headings under "Client to server" and "Server to
client" (each a message of that direction), their field tables, every JSON
object in a ```json block (validated against its type's payload), the error code
and event kind tables.
web/js: `{ type: '...' }` message literals (client messages), `.type === '...'`
comparisons and the reply type awaited by `request(..., '...')` (server
messages), every `/api/v1/...` path (with its method when `method: '...'` is on
the line), and every `presets.a.b` chain (keys of `tvsim presets`).

Usage: check_docs.py --tvsim TVSIM --source DIR [--rest F] [--protocol F] [--web DIR]
Prints every problem and "N passed, M failed" last; exits 1 on any failure.
"""
import argparse
import glob
import json
import os
import re
import subprocess
import sys
import warnings

import jsonschema

ap = argparse.ArgumentParser()
ap.add_argument("--tvsim", required=True)
ap.add_argument("--source", required=True)
ap.add_argument("--rest")
ap.add_argument("--protocol")
ap.add_argument("--web", help="directory of the dashboard's modules (default SOURCE/web/js)")
args = ap.parse_args()
src = args.source
rest_md = args.rest or os.path.join(src, "docs", "rest.md")
protocol_md = args.protocol or os.path.join(src, "docs", "protocol.md")
web_js = args.web or os.path.join(src, "web", "js")

with open(os.path.join(src, "docs", "api", "openapi.json")) as f:
    OPENAPI = json.load(f)
with open(os.path.join(src, "docs", "api", "asyncapi.json")) as f:
    ASYNCAPI = json.load(f)
with open(os.path.join(src, "docs", "schema", "scenario.schema.json")) as f:
    SCENARIO = json.load(f)
PRESETS = json.loads(subprocess.run([args.tvsim, "presets"], check=True, capture_output=True,
                                    text=True).stdout)

BASE = "http://tvsim.invalid/api/v1/"
OA_URI, AA_URI, SC_URI = BASE + "openapi.json", BASE + "asyncapi.json", BASE + "schemas/scenario.json"
# The scenario schema is stored at its served URL, without its `$id` (a URN, which
# python's urljoin cannot resolve "#/$defs/..." against).
STORE = {OA_URI: OPENAPI, AA_URI: ASYNCAPI,
         SC_URI: {k: v for k, v in SCENARIO.items() if k != "$id"}}

passed = failed = 0


def check(ok, what):
    global passed, failed
    if ok:
        passed += 1
    else:
        failed += 1
        print("FAIL", what)
    return ok


def ptr(*parts):
    return "#/" + "/".join(str(p).replace("~", "~0").replace("/", "~1") for p in parts)


def validator(uri, draft=2020):
    cls = jsonschema.Draft202012Validator if draft == 2020 else jsonschema.Draft7Validator
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        res = jsonschema.RefResolver(uri.split("#")[0], STORE[uri.split("#")[0]], store=STORE)
    return cls({"$ref": uri}, resolver=res)


def errors(uri, value, draft=2020):
    return ["/%s: %s" % ("/".join(str(p) for p in e.absolute_path), e.message[:200])
            for e in list(validator(uri, draft).iter_errors(value))[:3]]


def deref(node, doc):
    """Follows local $refs (#/...) within doc, and the scenario schema's ref."""
    seen = 0
    while isinstance(node, dict) and "$ref" in node and seen < 50:
        ref = node["$ref"]
        seen += 1
        if ref.startswith("#/"):
            d = SCENARIO if ref.startswith("#/$defs/") else doc  # inside the scenario schema
            for p in ref[2:].split("/"):
                d = d[p.replace("~1", "/").replace("~0", "~")]
            node = d
        elif ref == "schemas/scenario.json":
            node, doc = SCENARIO, SCENARIO
        else:
            break
    return node


def schema_keys(schema, doc, depth=0, top=True):
    """(properties, additional) of an object schema, merging allOf/oneOf/anyOf:
    properties maps a key to its schemas; additional is a list of schemas for
    other keys, or None when no other key is allowed."""
    schema = deref(schema, doc)
    props, additional, closed = {}, [], False
    if not isinstance(schema, dict) or depth > 8:
        return props, [{}]
    for k, v in schema.get("properties", {}).items():
        props.setdefault(k, []).append(v)
    ap_ = schema.get("additionalProperties", None)
    if ap_ is False or (schema.get("unevaluatedProperties") is False and ap_ is None):
        closed = True
    elif isinstance(ap_, dict):
        additional.append(ap_)
    for kw in ("allOf", "oneOf", "anyOf"):
        for sub in schema.get(kw, []):
            p2, a2 = schema_keys(sub, doc, depth + 1, False)
            for k, v in p2.items():
                props.setdefault(k, []).extend(v)
            if a2 is not None and kw != "allOf":
                additional.extend(a2)
    # An object schema that names no properties is open, unless it only adds
    # constraints to its parent's (a oneOf branch such as {"required": [...]}).
    constraint_only = not top and set(schema) <= {"required", "not", "description", "minProperties"}
    if not closed and not additional and not constraint_only and "properties" not in schema and not any(
            kw in schema for kw in ("allOf", "oneOf", "anyOf")):
        additional.append({})  # an open object
    return props, (None if closed and not additional else additional or None)


def unknown_keys(value, schemas, doc, where=""):
    """The keys of value (recursively) that none of the schemas allows."""
    out = []
    if isinstance(value, dict):
        allp, alla, open_ = {}, [], False
        for s in schemas:
            p, a = schema_keys(s, doc)
            for k, v in p.items():
                allp.setdefault(k, []).extend(v)
            if a is not None:
                alla.extend(a)
                open_ = True
        for k, v in value.items():
            if k == "...":
                continue
            if k in allp:
                out += unknown_keys(v, allp[k], doc, where + "/" + k)
            elif open_:
                if any(a for a in alla):
                    out += unknown_keys(v, [a for a in alla if a], doc, where + "/" + k)
            else:
                out.append(where + "/" + k)
    elif isinstance(value, list):
        items = []
        for s in schemas:
            s = deref(s, doc)
            if isinstance(s, dict) and isinstance(s.get("items"), dict):
                items.append(s["items"])
        if items:
            for i, v in enumerate(value):
                out += unknown_keys(v, items, doc, "%s/%d" % (where, i))
    return out


def sections(text):
    """(heading, body) pairs, headings of any level."""
    parts = re.split(r"^(#{1,4} .*)$", text, flags=re.M)
    out = [("", parts[0])]
    for i in range(1, len(parts), 2):
        out.append((parts[i], parts[i + 1] if i + 1 < len(parts) else ""))
    return out


def tables(body):
    """Each markdown table as (header cells, rows of cells)."""
    out = []
    for block in re.findall(r"((?:^\|.*\|[ \t]*$\n?)+)", body, flags=re.M):
        rows = [[c.strip() for c in re.split(r"(?<!\\)\|", line.strip())[1:-1]]
                for line in block.strip().splitlines()]
        if len(rows) >= 2:
            out.append((rows[0], [r for r in rows[2:]]))
    return out


def codes_in(cell):
    return re.findall(r"`([^`]+)`", cell)


def json_objects(text):
    """The JSON values in text, one after another (a block may hold several)."""
    dec = json.JSONDecoder()
    out, i = [], 0
    while True:
        m = re.compile(r"[{\[]").search(text, i)
        if not m:
            return out
        try:
            v, end = dec.raw_decode(text, m.start())
            out.append(v)
            i = end
        except ValueError:
            i = m.start() + 1


# --- OpenAPI: operations -------------------------------------------------------

OPS = {}  # (METHOD, template) -> operation
for tpl, item in OPENAPI["paths"].items():
    for m, op in item.items():
        if m in ("get", "post", "delete", "put", "patch"):
            OPS[(m.upper(), tpl)] = op
TEMPLATES = sorted(OPENAPI["paths"], key=lambda t: (t.count("{"), t))


def template_of(path):
    path = path.split("?")[0]
    for tpl in TEMPLATES:
        rx = "^" + re.sub(r"\\\{[^}]+\\\}", "[^/]+", re.escape(tpl)) + "$"
        if re.match(rx, path):
            return tpl
    return None


def response_schemas(method, tpl, ok_only=True):
    op = OPS[(method, tpl)]
    out = []
    for st, r in op["responses"].items():
        if ok_only and not st.startswith("2"):
            continue
        r = deref(r, OPENAPI)
        c = r.get("content", {}).get("application/json")
        if c:
            out.append(c["schema"])
    return out


def request_schema(method, tpl):
    rb = OPS[(method, tpl)].get("requestBody")
    return rb["content"]["application/json"]["schema"] if rb else None


def path_uri_of_request(method, tpl):
    return OA_URI + ptr("paths", tpl, method.lower(), "requestBody", "content",
                        "application/json", "schema")


# --- the documents' own examples --------------------------------------------------

def walk_examples(node, path):
    if isinstance(node, dict):
        if "schema" in node and ("example" in node or "examples" in node):
            yield path, node
        for k, v in node.items():
            yield from walk_examples(v, path + [k])
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from walk_examples(v, path + [i])


for path, media in walk_examples(OPENAPI["paths"], ["paths"]):
    uri = OA_URI + ptr(*path, "schema")
    exs = []
    if "example" in media:
        exs.append(("example", media["example"]))
    for name, e in media.get("examples", {}).items():
        exs.append((name, e["value"]))
    for name, value in exs:
        if isinstance(value, str) and not str(path[-1]).endswith("json"):
            continue  # CSV and MAT examples are text
        errs = errors(uri, value)
        check(not errs, "openapi.json %s example %s does not match its schema: %s"
              % ("/".join(map(str, path)), name, "; ".join(errs)))
for name, m in ASYNCAPI["components"]["messages"].items():
    for ex in m.get("examples", []):
        errs = errors(AA_URI + ptr("components", "messages", name, "payload"), ex["payload"], 7)
        check(not errs, "asyncapi.json message %s example %s does not match its payload: %s"
              % (name, ex.get("name"), "; ".join(errs)))

# --- rest.md ----------------------------------------------------------------------

with open(rest_md) as f:
    rest = f.read()
mentioned = set()
ERR_SCHEMA = {"$ref": "#/components/schemas/Error"}
for heading, body in sections(rest):
    m = re.match(r"#+ (GET|POST|DELETE|PUT|PATCH) (/\S+)", heading)
    sec_ops = []
    if m:
        tpl = template_of(m.group(2))
        if check(tpl is not None and (m.group(1), tpl) in OPS,
                 "%s: heading %r: openapi.json has no such operation" % (rest_md, heading)):
            sec_ops.append((m.group(1), tpl))
            mentioned.add((m.group(1), tpl))
    for head, rows in tables(body):
        h = [c.lower() for c in head]
        if h[:2] == ["method", "path"]:
            for r in rows:
                for p in codes_in(r[1]) + re.findall(r"also `([^`]+)`", r[1]):
                    tpl = template_of(p)
                    ok = tpl is not None and (r[0], tpl) in OPS
                    check(ok, "%s: endpoint %s %s is not in openapi.json" % (rest_md, r[0], p))
                    if ok:
                        mentioned.add((r[0], tpl))
        elif h[:2] == ["status", "code"]:
            for r in rows:
                st = r[0]
                allowed = set()
                for (meth, tpl), op in OPS.items():
                    resp = op["responses"].get(st)
                    if resp:
                        s = deref(resp, OPENAPI)["content"]["application/json"]["schema"]
                        for sub in deref(s, OPENAPI).get("allOf", []):
                            e = sub.get("properties", {}).get("error", {})
                            allowed |= set(e.get("properties", {}).get("code", {}).get("enum", []))
                for code in codes_in(r[1]):
                    check(code in allowed, "%s: error %s %s is not a %s response of openapi.json"
                          % (rest_md, st, code, st))
        elif h[:1] in (["field"], ["member"]) and len(h) >= 2:
            title = heading.lower()
            if "designed experiments" in title:
                target = [{"$ref": "#/components/schemas/Design"}]
            elif sec_ops and request_schema(*sec_ops[0]):
                target = [request_schema(*sec_ops[0])]
            else:
                continue
            for r in rows:
                for name in codes_in(r[0]):
                    value, cur = None, {}
                    parts = name.split(".")
                    node = value = {}
                    for p in parts[:-1]:
                        node[p] = {}
                        node = node[p]
                    node[parts[-1]] = None
                    bad = unknown_keys(value, target, OPENAPI)
                    check(not bad, "%s: %s field `%s` is not in openapi.json"
                          % (rest_md, heading.strip("# "), name))
    # Request examples: "POST /api/v1/x" then the JSON body, in one ``` block or two.
    for m in re.finditer(r"```\n(GET|POST|DELETE) (/api/v1/\S+)\n(.*?)```", body, flags=re.S):
        meth, p, rest_body = m.group(1), m.group(2), m.group(3)
        tpl = template_of(p)
        if not check(tpl is not None and (meth, tpl) in OPS,
                     "%s: example request %s %s is not in openapi.json" % (rest_md, meth, p)):
            continue
        if rest_body.strip() and request_schema(meth, tpl):
            for v in json_objects(rest_body):
                errs = errors(path_uri_of_request(meth, tpl), v)
                check(not errs, "%s: example %s %s: the body does not match openapi.json: %s"
                      % (rest_md, meth, p, "; ".join(errs)))
    # JSON examples: responses of the section's operations, their bodies, or errors.
    for block in re.findall(r"```json\n(.*?)```", body, flags=re.S):
        for v in json_objects(block):
            if isinstance(v, dict) and "error" in v:
                cands = [ERR_SCHEMA]
            elif sec_ops:
                cands = response_schemas(*sec_ops[0]) + (
                    [request_schema(*sec_ops[0])] if request_schema(*sec_ops[0]) else [])
            else:
                cands = [s for (meth, tpl) in OPS for s in
                         response_schemas(meth, tpl) + [request_schema(meth, tpl)] if s]
            bad = unknown_keys(v, cands, OPENAPI)
            check(not bad, "%s: section %r: an example uses fields openapi.json does not have: %s"
                  % (rest_md, heading.strip("# "), ", ".join(bad)))
for (meth, tpl) in OPS:
    check((meth, tpl) in mentioned, "%s: openapi.json's %s %s is not in the endpoint table"
          % (rest_md, meth, tpl))

# --- protocol.md ----------------------------------------------------------------------

MSG = ASYNCAPI["components"]["messages"]
DIRECTION = {}
for op in ASYNCAPI["operations"].values():
    t = op["messages"][0]["$ref"].rsplit("/", 1)[1]
    DIRECTION[t] = "client" if op["action"] == "receive" else "server"
ERROR_CODES = set(ASYNCAPI["components"]["schemas"]["ErrorCode"]["enum"])
EVENT_KINDS = set(deref(MSG["event"]["payload"], ASYNCAPI)["properties"]["kind"]["enum"])
with open(protocol_md) as f:
    proto = f.read()
side = None
for heading, body in sections(proto):
    if heading.startswith("## "):
        side = ("client" if "client to server" in heading.lower() else
                "server" if "server to client" in heading.lower() else None)
    types = re.findall(r"`([a-z_]+)`", heading) if heading.startswith("### ") else []
    for t in types:
        check(t in MSG and DIRECTION.get(t) == side,
              "%s: %s message `%s` (%s) is not a %s message of asyncapi.json"
              % (protocol_md, side, t, heading.strip("# "), side))
    for head, rows in tables(body):
        h = [c.lower() for c in head]
        if h[:1] == ["field"] and len(types) == 1 and types[0] in MSG:
            payload = MSG[types[0]]["payload"]
            for r in rows:
                for name in codes_in(r[0]):
                    check(not unknown_keys({name: None}, [payload], ASYNCAPI),
                          "%s: `%s` field `%s` is not in asyncapi.json" % (protocol_md, types[0], name))
        elif h[:1] == ["code"]:
            for r in rows:
                for code in codes_in(r[0]):
                    check(code in ERROR_CODES, "%s: error code `%s` is not in asyncapi.json"
                          % (protocol_md, code))
        elif h[:1] == ["kind"]:
            for r in rows:
                for k in codes_in(r[0]):
                    check(k in EVENT_KINDS, "%s: event kind `%s` is not in asyncapi.json"
                          % (protocol_md, k))
    for block in re.findall(r"```json\n(.*?)```", body, flags=re.S):
        for v in json_objects(block):
            t = v.get("type") if isinstance(v, dict) else None
            if not check(t in MSG, "%s: example of type %r: asyncapi.json has no such message"
                         % (protocol_md, t)):
                continue
            errs = errors(AA_URI + ptr("components", "messages", t, "payload"), v, 7)
            check(not errs, "%s: example %s does not match asyncapi.json: %s"
                  % (protocol_md, json.dumps(v)[:80], "; ".join(errs)))
for t in MSG:
    check(re.search(r'`%s`|"type":"%s"' % (t, t), proto) is not None,
          "%s: asyncapi.json's message `%s` is never mentioned" % (protocol_md, t))

# --- the dashboard ------------------------------------------------------------------------

JS_BUILTINS = {"length", "map", "filter", "forEach", "find", "some", "every", "includes",
               "keys", "values", "entries", "indexOf", "slice", "join"}


def preset_chain_ok(chain):
    node = PRESETS
    for k in chain:
        if isinstance(node, dict):
            if k not in node:
                return k in JS_BUILTINS and k != chain[0]
            node = node[k]
        else:
            return True  # an array or a value: JS properties from here on
    return True


for js in sorted(glob.glob(os.path.join(web_js, "*.js"))):
    name = os.path.relpath(js, src) if js.startswith(src) else js
    with open(js) as f:
        lines = f.read().splitlines()
    for no, line in enumerate(lines, 1):
        where = "%s:%d" % (name, no)
        code = line.split("//")[0] if not line.lstrip().startswith("//") else ""
        for m in re.finditer(r"\{\s*type:\s*'([A-Za-z_]+)'", code):
            if re.search(r"\bel\(\s*'[^']*'\s*,\s*$", code[:m.start()]):
                continue  # a DOM element's attributes
            check(DIRECTION.get(m.group(1)) == "client",
                  "%s: message type '%s' is not a client message of asyncapi.json" % (where, m.group(1)))
        for m in re.finditer(r"\bmsg\.type\s*[!=]==?\s*'([A-Za-z_]+)'", code):
            check(DIRECTION.get(m.group(1)) == "server",
                  "%s: message type '%s' is not a server message of asyncapi.json" % (where, m.group(1)))
        for m in re.finditer(r"\brequest\(.*\}\s*,\s*'([A-Za-z_]+)'\)", code):
            check(DIRECTION.get(m.group(1)) == "server",
                  "%s: reply type '%s' is not a server message of asyncapi.json" % (where, m.group(1)))
        meth = re.search(r"method:\s*'([A-Z]+)'", code)
        for m in re.finditer(r"(/api/v1/[A-Za-z0-9_.\-/${}]*)", line):
            p = re.sub(r"\$\{[^}]*\}", "X", m.group(1)).rstrip("./")
            p = re.sub(r"\{[^}]*\}", "X", p)
            tpl = template_of(p)
            check(tpl is not None, "%s: path %s is not in openapi.json" % (where, m.group(1)))
            if tpl and meth and "fetch" in code:
                check((meth.group(1), tpl) in OPS, "%s: %s %s is not in openapi.json"
                      % (where, meth.group(1), tpl))
        for m in re.finditer(r"\bpresets((?:\??\.[A-Za-z_]\w*)+)", code):
            chain = [k for k in re.split(r"\??\.", m.group(1)) if k]
            check(preset_chain_ok(chain), "%s: presets.%s is not in `tvsim presets`"
                  % (where, ".".join(chain)))

print("%d passed, %d failed" % (passed, failed))
sys.exit(1 if failed else 0)
