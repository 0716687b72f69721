"""The API documents (docs/api/openapi.json, docs/api/asyncapi.json) as checks.

harness.Server.http() hands every REST exchange to check_http(), and
harness.Client every WebSocket message it sends or receives to check_ws_in() /
check_ws_out(). A response must be one the OpenAPI document lists for that path,
method and status (an unlisted 2xx is a failure; other statuses fall back to the
operation's `default`, the error object), with a listed media type, and its JSON
body must validate against the schema given there. A request body the document
refuses must be refused by the server (a 4xx). A received WebSocket message must
validate against the AsyncAPI payload of its `type`; a sent request the document
refuses must get an `error` reply. Mismatches go to harness.check(), so they fail
the test that met them.

Validation is Debian's python3-jsonschema (OpenAPI 3.1 schemas are draft
2020-12; AsyncAPI's are draft 7), with a RefResolver whose store resolves
`#/components/...` inside each document and `schemas/scenario.json` (relative to
the served /api/v1/openapi.json) to docs/schema/scenario.schema.json.
"""
import json
import os
import re
import urllib.parse

import warnings

import jsonschema

BASE = "http://tvsim.invalid/api/v1/"
OPENAPI_URI = BASE + "openapi.json"
ASYNCAPI_URI = BASE + "asyncapi.json"
SCENARIO_URI = BASE + "schemas/scenario.json"

_docs = {}


def _pointer(*parts):
    return "#/" + "/".join(str(p).replace("~", "~0").replace("/", "~1") for p in parts)


class Contracts:
    def __init__(self, source):
        api = os.path.join(source, "docs", "api")
        with open(os.path.join(api, "openapi.json")) as f:
            self.openapi = json.load(f)
        with open(os.path.join(api, "asyncapi.json")) as f:
            self.asyncapi = json.load(f)
        with open(os.path.join(source, "docs", "schema", "scenario.schema.json")) as f:
            scenario = json.load(f)
        # The scenario schema at its served URL, without its `$id` (a URN, which
        # python's urljoin cannot resolve "#/$defs/..." against).
        self.store = {OPENAPI_URI: self.openapi, ASYNCAPI_URI: self.asyncapi,
                      SCENARIO_URI: {k: v for k, v in scenario.items() if k != "$id"}}
        self._validators = {}
        self._frame_rules = None
        self._ws_validators = {}
        self._ws_seen = {}
        self._rules = {}
        self._frames_seen = {}
        # Path templates, most literal first, as regular expressions.
        self.paths = []
        for tpl in self.openapi["paths"]:
            rx = "^" + re.sub(r"\\\{[^}]+\\\}", "[^/]+", re.escape(tpl)) + "$"
            self.paths.append((tpl.count("{"), tpl, re.compile(rx)))
        self.paths.sort()
        self.messages = self.asyncapi["components"]["messages"]
        client_ops = [o for o in self.asyncapi["operations"].values() if o["action"] == "receive"]
        self.client_types = {o["messages"][0]["$ref"].rsplit("/", 1)[1] for o in client_ops}
        self.server_types = {o["messages"][0]["$ref"].rsplit("/", 1)[1]
                             for o in self.asyncapi["operations"].values() if o["action"] == "send"}

    # --- helpers ---------------------------------------------------------------

    def _validator(self, uri, draft):
        v = self._validators.get(uri)
        if v is None:
            cls = (jsonschema.Draft202012Validator if draft == 2020 else jsonschema.Draft7Validator)
            base = uri.split("#")[0]
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", DeprecationWarning)  # RefResolver, newer releases
                resolver = jsonschema.RefResolver(base, self.store[base], store=self.store)
            v = cls({"$ref": uri}, resolver=resolver)
            self._validators[uri] = v
        return v

    def errors(self, uri, value, draft=2020, limit=3):
        out = []
        for e in self._validator(uri, draft).iter_errors(value):
            where = "/" + "/".join(str(p) for p in e.absolute_path)
            out.append("%s: %s" % (where, e.message[:300]))
            if len(out) >= limit:
                break
        return out

    def _resolve_local(self, node, parts):
        """Follows a local $ref (#/components/responses/X); returns (node, parts)."""
        while isinstance(node, dict) and "$ref" in node and node["$ref"].startswith("#/"):
            parts = [urllib.parse.unquote(p).replace("~1", "/").replace("~0", "~")
                     for p in node["$ref"][2:].split("/")]
            node = self.openapi
            for p in parts:
                node = node[p]
        return node, parts

    def operation(self, path):
        for _, tpl, rx in self.paths:
            if rx.match(path):
                return tpl
        return None

    # --- REST --------------------------------------------------------------------

    def check_http(self, method, target, status, headers, payload, request_body):
        """Problems of one exchange (a list of sentences)."""
        path = urllib.parse.urlsplit(target).path
        what = "%s %s -> %d" % (method, target[:120], status)
        ctype = (headers.get("content-type") or "").split(";")[0].strip().lower()
        tpl = self.operation(path)
        problems = []
        if tpl is None or method.lower() not in self.openapi["paths"][tpl]:
            # Not an API operation: a static file, or an error the server gives
            # for any path (404, 405, 403, 421, ...): then it is the error object.
            if status >= 400 and (path.startswith("/api") or ctype == "application/json"):
                if ctype != "application/json":
                    return ["%s: an error with Content-Type %r, want application/json" %
                            (what, ctype)]
                return self._check_json(what, payload, OPENAPI_URI + _pointer(
                    "components", "schemas", "Error"))
            return []
        op = self.openapi["paths"][tpl][method.lower()]
        base = ["paths", tpl, method.lower()]
        # A request body the document refuses must not be accepted.
        rb = op.get("requestBody")
        if rb and request_body is not None and status < 400:
            try:
                body = json.loads(request_body)
            except ValueError:
                body = None
                problems.append("%s: the server accepted a body that is not JSON" % what)
            if body is not None:
                errs = self.errors(OPENAPI_URI + _pointer(*base, "requestBody", "content",
                                                          "application/json", "schema"), body)
                if errs:
                    problems.append("%s: the server accepted a request body that %s refuses: %s"
                                    % (what, "openapi.json", "; ".join(errs)))
        key = str(status)
        if key not in op["responses"]:
            if 200 <= status < 300 or "default" not in op["responses"]:
                return problems + ["%s: status %d is not a response of %s %s in openapi.json" %
                                   (what, status, method, tpl)]
            key = "default"
        resp, rparts = self._resolve_local(op["responses"][key], base + ["responses", key])
        content = resp.get("content")
        if not content:
            return problems
        if ctype not in content:
            return problems + ["%s: Content-Type %r is not one of %s" %
                               (what, ctype, ", ".join(sorted(content)))]
        if ctype.endswith("json"):
            problems += self._check_json(what, payload, OPENAPI_URI + _pointer(
                *rparts, "content", ctype, "schema"))
        return problems

    def _check_json(self, what, payload, uri):
        try:
            doc = json.loads(payload)
        except ValueError as e:
            return ["%s: the body is not JSON (%s)" % (what, e)]
        errs = self.errors(uri, doc)
        return ["%s: the body does not match openapi.json %s: %s" %
                (what, uri.split("#", 1)[1], "; ".join(errs))] if errs else []

    # --- WebSocket ---------------------------------------------------------------

    def _fields(self, t, schema, msg):
        """The top-level rules of a payload: required fields, no others, JSON types."""
        rules = self._rules.get(t)
        if rules is None:
            kinds = {"integer": int, "number": (int, float), "string": str, "array": list,
                     "object": dict, "boolean": bool}
            props = {}
            for k, sub in schema.get("properties", {}).items():
                ty = sub.get("type") if isinstance(sub, dict) else None
                props[k] = kinds.get(ty) if isinstance(ty, str) else None
            rules = self._rules[t] = (set(schema.get("required", [])), props)
        required, props = rules
        out = []
        if not required <= set(msg):
            out.append("missing %s" % sorted(required - set(msg)))
        for k, val in msg.items():
            if k not in props:
                out.append("/%s: not a field of %s in asyncapi.json" % (k, t))
            elif props[k] and not isinstance(val, props[k]) or (
                    props[k] in (int, (int, float)) and isinstance(val, bool)):
                out.append("/%s: %r is not of the type asyncapi.json says" % (k, val))
        return out

    def _frame_fields(self, msg):
        if self._frame_rules is None:
            sch = self.asyncapi["components"]["schemas"]["FrameMessage"]
            kinds = {"integer": int, "number": (int, float), "string": str, "array": list}
            self._frame_rules = (set(sch["required"]), {
                k: kinds.get(v.get("type")) for k, v in sch["properties"].items()})
            self._frames_seen = {}
        required, props = self._frame_rules
        out = []
        if not required <= set(msg):
            out.append("missing %s" % sorted(required - set(msg)))
        for k, v in msg.items():
            if k not in props:
                out.append("/%s: not a field of frame in asyncapi.json" % k)
            elif props[k] and (isinstance(v, bool) or not isinstance(v, props[k])):
                out.append("/%s: %r is not of the type asyncapi.json says" % (k, v))
        return out

    def ws_errors(self, msg, sender):
        """Problems of one message sent by sender ("client" or "server")."""
        types = self.client_types if sender == "client" else self.server_types
        t = msg.get("type") if isinstance(msg, dict) else None
        if t not in types:
            return ["a %s message of type %r, which asyncapi.json does not have" % (sender, t)]
        if t == "frame" and sender == "server":
            # Hundreds of sessions stream thousands of frames a second: every frame
            # gets the payload's field and type rules read from the document, the
            # full schema the first frame of each session and every 1000th.
            problems = self._frame_fields(msg)
            n = self._frames_seen.get(msg.get("session"), 0)
            self._frames_seen[msg.get("session")] = n + 1
            if problems or n >= 1 and n % 1000:
                return problems
        v = self._ws_validators.get(t)
        if v is None:
            # The payload with its $refs replaced by what they point at (the AsyncAPI
            # document has no cycles): a RefResolver costs ms a message, too slow
            # for hundreds of sessions.
            v = jsonschema.Draft7Validator(self._inline(self.messages[t]["payload"]))
            self._ws_validators[t] = v
        # The first messages of each type are checked whole; later ones with long
        # arrays cut to their ends (a created message lists ~60 channels, and
        # python3-jsonschema takes ms for it), so 200 sessions stay real time.
        n = self._ws_seen.get(t, 0)
        self._ws_seen[t] = n + 1
        if n >= 5:
            # After the first five: the payload's field and type rules on every
            # message, the whole schema (long arrays cut) on every 20th.
            fast = self._fields(t, v.schema, msg)
            if fast or n % 20:
                return fast
            msg = _ends(msg)
        out = []
        for e in v.iter_errors(msg):
            out.append("/%s: %s" % ("/".join(str(p) for p in e.absolute_path), e.message[:300]))
            if len(out) >= 3:
                break
        return out

    def _inline(self, node, depth=0):
        if depth > 40:
            raise ValueError("asyncapi.json: $refs nest too deep (a cycle?)")
        if isinstance(node, dict):
            if "$ref" in node and node["$ref"].startswith("#/"):
                target = self.asyncapi
                for p in node["$ref"][2:].split("/"):
                    target = target[p.replace("~1", "/").replace("~0", "~")]
                return self._inline(target, depth + 1)
            return {k: self._inline(v, depth + 1) for k, v in node.items()}
        if isinstance(node, list):
            return [self._inline(v, depth + 1) for v in node]
        return node


def _ends(v):
    """v with every array longer than 6 cut to its first and last 3 items."""
    if isinstance(v, dict):
        return {k: _ends(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_ends(x) for x in (v[:3] + v[-3:] if len(v) > 6 else v)]
    return v


def frame_sample(msg):
    """A frame with at most its first and last two rows: the schema checks those,
    frame_rows() the rest (a frame holds up to 2000 rows of every channel)."""
    if isinstance(msg, dict) and msg.get("type") == "frame":
        rows = msg.get("samples")
        if isinstance(rows, list) and len(rows) > 4:
            return dict(msg, samples=rows[:2] + rows[-2:])
    return msg


def frame_rows(msg):
    """Problems of a frame's rows: each as long as the first, numbers or null."""
    if not isinstance(msg, dict) or msg.get("type") != "frame":
        return []
    rows = msg.get("samples")
    if not isinstance(rows, list) or not rows or not isinstance(rows[0], list):
        return []
    n = len(rows[0])
    for i, row in enumerate(rows):
        if not isinstance(row, list) or len(row) != n:
            return ["/samples/%d: a row of %s values, the first has %d" %
                    (i, len(row) if isinstance(row, list) else "no", n)]
        for v in row:
            if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float))):
                return ["/samples/%d: %r is not a number or null" % (i, v)]
    return []


def get(source):
    c = _docs.get(source)
    if c is None:
        c = _docs[source] = Contracts(source)
    return c

