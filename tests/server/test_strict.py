"""Strict protocols and cross-site checks (issue 11, findings 5 and 9): reason
phrases, chunked and negative Content-Length bodies, 414/431, one JSON value per
message or body, an escaped request id echoed, application/json bodies only, the
Host allow-list and the WebSocket Origin check."""
import asyncio
import json
import socket

import websockets

from harness import PROTOCOL, Client, Server, check, run
from harness import wait_until as harness_wait


def raw(srv, data, timeout=30.0):
    """Sends raw bytes and returns the status line and the reply ("" when closed)."""
    s = socket.create_connection(("127.0.0.1", srv.port), timeout=timeout)
    try:
        s.sendall(data)
        buf = b""
        while b"\r\n\r\n" not in buf:
            chunk = s.recv(65536)
            if not chunk:
                break
            buf += chunk
        return buf.split(b"\r\n", 1)[0].decode(errors="replace"), buf
    except socket.timeout:
        return "timeout", b""
    finally:
        s.close()


def req(method, path, headers=(), body=b""):
    lines = ["%s %s HTTP/1.1" % (method, path), "Host: 127.0.0.1"] + list(headers)
    return ("\r\n".join(lines) + "\r\n\r\n").encode() + body


async def ws_status(srv, **kw):
    """Opens a WebSocket; returns "open" or the refusal."""
    try:
        ws = await websockets.connect(srv.url("/ws"), subprotocols=[PROTOCOL],
                                      open_timeout=20, **kw)
        await ws.close()
        return "open"
    except (websockets.InvalidStatusCode, websockets.InvalidHandshake) as e:
        return "refused: %s" % (e,)
    except (OSError, EOFError) as e:
        return "refused: %r" % (e,)


async def main(a):
    srv = Server(a.tvsim, a.source, "--allowed-origins", "http://app.example",
                 "--allowed-hosts", "tvsim.example").start()
    try:
        # Reason phrases on every status line.
        line, _ = raw(srv, req("GET", "/api/v1/health"))
        check(line == "HTTP/1.1 200 OK", "health status line: %r" % line)
        line, _ = raw(srv, req("GET", "/api/v1/nothing"))
        check(line == "HTTP/1.1 404 Not Found", "404 status line: %r" % line)
        body = json.dumps({"scenarios": [{"mode": "vehicle", "vehicle": "toyota_new_ev",
                                          "duration": 0.1}]}).encode()
        line, _ = raw(srv, req("POST", "/api/v1/batches", ["Content-Type: application/json",
                                                           "Content-Length: %d" % len(body)],
                               body))
        check(line == "HTTP/1.1 202 Accepted", "202 status line: %r" % line)

        # A chunked body: refused with 411, not a hang.
        line, _ = raw(srv, req("POST", "/api/v1/validate",
                               ["Content-Type: application/json", "Transfer-Encoding: chunked"],
                               b"2\r\n{}\r\n0\r\n\r\n"))
        check(line.startswith("HTTP/1.1 411"), "chunked body: %r" % line)
        # A negative Content-Length: 400, not a hang.
        line, _ = raw(srv, req("POST", "/api/v1/validate",
                               ["Content-Type: application/json", "Content-Length: -5"]))
        check(line.startswith("HTTP/1.1 400"), "Content-Length -5: %r" % line)
        # Long request targets and headers: 414 and 431, not a closed socket.
        line, _ = raw(srv, req("GET", "/api/v1/health?" + "a" * 10000))
        check(line.startswith("HTTP/1.1 414"), "10,000-byte URL: %r" % line)
        line, _ = raw(srv, req("GET", "/api/v1/health", ["Cookie: " + "c" * 20000]))
        check(line.startswith("HTTP/1.1 431"), "20,000-byte header: %r" % line)

        # Bodies: one JSON value, application/json only.
        st, _, doc = srv.json("POST", "/api/v1/runs", None,
                              raw_body=b'{"preset":"toyota_new_ev"} {"x":1}')
        check(st == 400 and doc["error"]["code"] == "bad_json", "trailing JSON: %s %r" % (st, doc))
        before = srv.metrics().get("tvsim_batches_accepted_total", 0)
        st, _, doc = srv.json("POST", "/api/v1/batches", None, raw_body=body,
                              headers={"Content-Type": "text/plain", "Origin": "http://evil.example"})
        check(st == 415, "a text/plain POST is refused: %s %r" % (st, doc))
        check(srv.metrics().get("tvsim_batches_accepted_total", 0) == before,
              "the text/plain POST queued nothing")

        # Host allow-list (DNS rebinding): loopback and listed names only.
        st, _, _ = srv.http("GET", "/api/v1/health", headers={"Host": "evil.example"})
        check(st == 421, "Host evil.example: %s" % st)
        for host in ("localhost:%d" % srv.port, "tvsim.example", "[::1]:%d" % srv.port):
            st, _, _ = srv.http("GET", "/api/v1/health", headers={"Host": host})
            check(st == 200, "Host %s: %s" % (host, st))

        # The WebSocket handshake checks Origin: own origin and the allowed list.
        own = "http://127.0.0.1:%d" % srv.port
        check(await ws_status(srv, origin=own) == "open", "own origin is accepted")
        check(await ws_status(srv, origin="http://app.example") == "open",
              "an --allowed-origins origin is accepted")
        check(await ws_status(srv) == "open", "no Origin (not a browser) is accepted")
        got = await ws_status(srv, origin="http://evil.example")
        check(got != "open", "a foreign origin is refused: %s" % got)

        # WebSocket messages: an id that needs escaping comes back; one JSON value only.
        c = await Client.open(srv)
        rid = '"\\' * 32
        await c.ws.send(json.dumps({"type": "ping", "id": rid}))
        await c.ws.send('{"type":"ping","id":"t1"} {"type":"ping"}')
        deadline = asyncio.get_event_loop().time() + 20
        while asyncio.get_event_loop().time() < deadline and (rid not in c.replies or
                                                              not c.errors):
            await asyncio.sleep(0.05)
        check(rid in c.replies, "the reply carries the escaped id: %r" % list(c.replies)[:3])
        check(any(e.get("code") == "bad_json" for e in c.errors),
              "trailing bytes after the message: %r" % c.errors)
        check("t1" not in c.replies, "the message with trailing bytes was not run")
        # A raw control character is no JSON whitespace (RFC 8259): cJSON would skip it.
        n_errors = len(c.errors)
        await c.ws.send('{"type":"ping",\x11"id":"t2"}')
        await harness_wait(lambda: len(c.errors) > n_errors or "t2" in c.replies)
        check("t2" not in c.replies and any(e.get("code") == "bad_json"
                                            for e in c.errors[n_errors:]),
              "a control character between tokens is bad_json: %r" % c.errors[n_errors:])
        await c.close()
        body = json.dumps({"scenarios": [{"duration": 1}]}).replace(":", ":\x11", 1).encode()
        st, _, doc = srv.json("POST", "/api/v1/batches", None, raw_body=body)
        check(st == 400 and (doc or {}).get("error", {}).get("code") == "bad_json",
              "a control character in a batch body is 400 bad_json: %d %r" % (st, doc))
        srv.stop()
    finally:
        srv.cleanup()


if __name__ == "__main__":
    run(main, "test_strict")
