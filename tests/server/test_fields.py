"""Request fields: one validator (the core's tvsim_json_check_fields) serves the
WebSocket messages, REST runs and batches, so an unknown field gets the same
message and "did you mean" suggestion everywhere, and a repeated field is refused
the same way. The unknown-type error lists exactly the handler table's types."""
import asyncio
import json
import os
import re

import harness
from harness import check

TYPO = "/sample_rte: unknown field 'sample_rte' (did you mean 'sample_rate'?)"


def handler_types(source):
    """The message types of the handler table in server/serve_requests.c, in order."""
    with open(os.path.join(source, "server", "serve_requests.c")) as f:
        text = f.read()
    table = text[text.index("} tvsim__handlers[] = {"):]
    table = table[:table.index("};")]
    return re.findall(r'\{"(\w+)",\s*tvsim__on_\w+', table)


def rest_error(st, doc, status, code, path):
    e = (doc or {}).get("error", {})
    return st == status and e.get("code") == code and e.get("path") == path, e.get("message")


async def raw_request(c, rid, text):
    """Sends text as it is (JSON with repeated keys) and waits for the reply to rid."""
    fut = asyncio.get_event_loop().create_future()
    c.waiters[rid] = fut
    await c.ws.send(text)
    return await asyncio.wait_for(fut, 20)


async def main(a):
    srv = harness.Server(a.tvsim, a.source).start()
    try:
        c = await harness.Client.open(srv)
        scenario = harness.vehicle_scenario(duration=5)

        # An unknown field with a near miss: the same words over WebSocket, REST and
        # batches, in the core's form.
        r = await c.request({"type": "create", "scenario": scenario, "sample_rte": 100})
        check(r.get("type") == "error" and r.get("code") == "unknown_field"
              and r.get("path") == "/sample_rte" and r.get("message") == TYPO,
              "WebSocket unknown field: %r" % r)
        st, _, doc = srv.json("POST", "/api/v1/runs", {"scenario": scenario, "sample_rte": 100})
        ok, msg = rest_error(st, doc, 400, "unknown_field", "/sample_rte")
        check(ok and msg == TYPO, "REST run unknown field: %r %r" % (st, doc))
        sweep = {"base": scenario, "grid": {"/driver/initial_speed": [10, 12]}}
        st, _, doc = srv.json("POST", "/api/v1/batches", {"sweep": sweep, "sample_rte": 100})
        ok, msg = rest_error(st, doc, 400, "unknown_field", "/sample_rte")
        check(ok and msg == TYPO, "batch sweep body unknown field: %r %r" % (st, doc))

        # Nested objects: the subscribe inside create, and the sweep itself.
        r = await c.request({"type": "create", "scenario": scenario,
                             "subscribe": {"channels": ["t"], "rtae": 50}})
        check(r.get("code") == "unknown_field" and r.get("path") == "/subscribe/rtae"
              and r.get("message") == "/subscribe/rtae: unknown field 'rtae' "
              "(did you mean 'rate'?)", "nested subscribe unknown field: %r" % r)
        st, _, doc = srv.json("POST", "/api/v1/batches",
                              {"sweep": {"base": scenario,
                                         "gird": {"/driver/initial_speed": [10]}}})
        ok, msg = rest_error(st, doc, 400, "unknown_field", "/sweep/gird")
        check(ok and msg == "/sweep/gird: unknown field 'gird' (did you mean 'grid'?)",
              "sweep unknown field: %r %r" % (st, doc))
        # No near miss: no suggestion, the field still named.
        r = await c.request({"type": "ping", "colour": "red"})
        check(r.get("code") == "unknown_field" and r.get("message") ==
              "/colour: unknown field 'colour'", "unknown field without a near miss: %r" % r)

        # Repeated fields are refused, not silently resolved to one of them.
        r = await raw_request(c, 901, '{"type":"ping","id":901,"colour":1,"id":901}')
        check(r.get("code") == "unknown_field", "the first bad field is reported: %r" % r)
        r = await raw_request(c, 902, '{"type":"speed","id":902,"session":"s_x",'
                              '"factor":2,"factor":3}')
        check(r.get("type") == "error" and r.get("code") == "duplicate_field"
              and r.get("path") == "/factor"
              and r.get("message") == "/factor: duplicate field 'factor'",
              "WebSocket duplicate field: %r" % r)
        body = '{"scenario":%s,"traces":false,"traces":true}' % json.dumps(scenario)
        st, _, doc = srv.json("POST", "/api/v1/runs", raw_body=body.encode())
        ok, msg = rest_error(st, doc, 400, "duplicate_field", "/traces")
        check(ok and msg == "/traces: duplicate field 'traces'",
              "REST duplicate field: %r %r" % (st, doc))
        body = '{"sweep":{"base":%s,"list":[{}],"list":[{}]}}' % json.dumps(scenario)
        st, _, doc = srv.json("POST", "/api/v1/batches", raw_body=body.encode())
        ok, msg = rest_error(st, doc, 400, "duplicate_field", "/sweep/list")
        check(ok and msg == "/sweep/list: duplicate field 'list'",
              "batch duplicate field: %r %r" % (st, doc))

        # The unknown-type error lists exactly the handler table's types, and each
        # of them is dispatched (refused for its content, never as an unknown type).
        types = handler_types(a.source)
        check(len(types) >= 10 and "create" in types and "ping" in types,
              "the handler table was read: %r" % types)
        r = await c.request({"type": "launch_missiles"})
        m = re.search(r"\(known: ([^)]*)\)$", r.get("message", ""))
        listed = m.group(1).split(", ") if m else None
        check(r.get("code") == "unknown_type" and listed == types,
              "unknown type lists the handler table %r: %r" % (types, r))
        for t in types:
            r = await c.request({"type": t, "session": "s_none"} if t not in ("create", "ping")
                                else {"type": t})
            check(r.get("code") != "unknown_type", "%s is dispatched: %r" % (t, r))

        await c.close()
        srv.stop()
    finally:
        srv.cleanup()


harness.run(main, "test_fields")
