"""Unmasked client frames (issue 11, finding 9; RFC 6455 §5.1): after a real
handshake, a raw-socket client's masked frames of every length form (7-bit, 16-bit
and 64-bit lengths, split across writes) are answered, and the first frame without
the mask bit closes the connection with 1002 and is not read; an unmasked control
frame (ping) too. Other connections are untouched. Over TLS (wss://) as well."""
import asyncio
import base64
import json
import os
import socket
import ssl
import struct

import harness
from harness import Server, check
from test_tls import make_certificate


class RawWs:
    """A WebSocket client on a plain socket, framing by hand."""

    def __init__(self, srv, tls=None):
        self.srv = srv
        s = socket.create_connection(("127.0.0.1", srv.port), timeout=30 * harness.TIME_SCALE)
        self.sock = tls.wrap_socket(s, server_hostname="localhost") if tls else s
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall(("GET /ws HTTP/1.1\r\nHost: 127.0.0.1:%d\r\nUpgrade: websocket\r\n"
                           "Connection: Upgrade\r\nSec-WebSocket-Key: %s\r\n"
                           "Sec-WebSocket-Version: 13\r\nSec-WebSocket-Protocol: %s\r\n\r\n"
                           % (srv.port, key, harness.PROTOCOL)).encode())
        self.buf = b""
        while b"\r\n\r\n" not in self.buf:
            chunk = self.sock.recv(65536)
            if not chunk:
                break
            self.buf += chunk
        head, _, self.buf = self.buf.partition(b"\r\n\r\n")
        self.status = head.split(b"\r\n", 1)[0].decode()

    def send_frame(self, payload, opcode=0x1, masked=True, split=False):
        n = len(payload)
        hdr = bytes([0x80 | opcode])
        bit = 0x80 if masked else 0
        if n < 126:
            hdr += bytes([bit | n])
        elif n < 65536:
            hdr += bytes([bit | 126]) + struct.pack(">H", n)
        else:
            hdr += bytes([bit | 127]) + struct.pack(">Q", n)
        if masked:
            key = os.urandom(4)
            payload = bytes(b ^ key[i % 4] for i, b in enumerate(payload))
            hdr += key
        data = hdr + payload
        if split:  # the header and the payload in pieces: the server reads them apart
            for i in range(0, len(data), 3 if len(data) < 64 else 4096):
                self.sock.sendall(data[i:i + (3 if len(data) < 64 else 4096)])
        else:
            self.sock.sendall(data)

    def _need(self, n):
        while len(self.buf) < n:
            chunk = self.sock.recv(65536)
            if not chunk:
                raise EOFError("closed")
            self.buf += chunk

    def read_frame(self):
        """(opcode, payload) of the next server frame (never masked)."""
        self._need(2)
        op, b1 = self.buf[0] & 0x0f, self.buf[1]
        check(not (b1 & 0x80), "server frames are not masked")
        n, off = b1 & 0x7f, 2
        if n == 126:
            self._need(4)
            n, off = struct.unpack(">H", self.buf[2:4])[0], 4
        elif n == 127:
            self._need(10)
            n, off = struct.unpack(">Q", self.buf[2:10])[0], 10
        self._need(off + n)
        payload, self.buf = self.buf[off:off + n], self.buf[off + n:]
        return op, payload

    def reply(self):
        """The next text message as JSON, or ("close", code, reason)."""
        while True:
            op, p = self.read_frame()
            if op == 0x1:
                return json.loads(p)
            if op == 0x8:
                code = struct.unpack(">H", p[:2])[0] if len(p) >= 2 else None
                return ("close", code, p[2:].decode(errors="replace"))

    def close(self):
        self.sock.close()


def send_json(ws, msg, **kw):
    ws.send_frame(json.dumps(msg).encode(), **kw)


def run_case(srv, tls, what):
    ws = RawWs(srv, tls)
    check(ws.status.startswith("HTTP/1.1 101"), "%s: handshake: %r" % (what, ws.status))
    # Masked frames of each length form are read and answered.
    send_json(ws, {"type": "ping", "id": 1})
    r = ws.reply()
    check(isinstance(r, dict) and r.get("type") == "pong" and r.get("id") == 1,
          "%s: a masked ping is answered: %r" % (what, r))
    for i, pad in enumerate((300, 70000)):
        send_json(ws, {"type": "ping", "id": 10 + i, "pad": "x" * pad}, split=True)
        r = ws.reply()
        check(isinstance(r, dict) and r.get("code") == "unknown_field" and r.get("id") == 10 + i,
              "%s: a masked %d-byte message is read: %r" % (what, pad, r))
    send_json(ws, {"type": "ping", "id": 2}, split=True)
    r = ws.reply()
    check(isinstance(r, dict) and r.get("id") == 2, "%s: masked, split: %r" % (what, r))
    # The first unmasked frame: closed with 1002, the message is not answered.
    send_json(ws, {"type": "ping", "id": 3}, masked=False)
    r = ws.reply()
    check(r[0] == "close" and r[1] == 1002 and "masked" in r[2],
          "%s: an unmasked frame closes with 1002: %r" % (what, r))
    ws.close()
    # An unmasked ping control frame on a new connection: closed too.
    ws = RawWs(srv, tls)
    ws.send_frame(b"hi", opcode=0x9, masked=False)
    r = ws.reply()
    check(r[0] == "close" and r[1] == 1002, "%s: an unmasked ping closes with 1002: %r"
          % (what, r))
    ws.close()


async def main(a):
    srv = Server(a.tvsim, a.source).start()
    try:
        bystander = await harness.Client.open(srv)
        created = await bystander.create(harness.vehicle_scenario(),
                                         subscribe={"channels": ["t"], "rate": 20})
        await asyncio.get_event_loop().run_in_executor(None, run_case, srv, None, "ws://")
        r = await bystander.request({"type": "ping"})
        check(r.get("type") == "pong", "the other connection still answers: %r" % r)
        n = len(bystander.frames.get(created["session"], []))
        check(await harness.wait_until(
            lambda: len(bystander.frames.get(created["session"], [])) > n + 3, 30),
            "the other connection keeps streaming")
        await bystander.close()
        srv.stop()
    finally:
        srv.cleanup()

    srv = Server(a.tvsim, a.source)
    try:
        cert, key = make_certificate(srv.tmp)
        srv.extra += ["--tls-cert", cert, "--tls-key", key]
        srv.start()
        ctx = ssl.create_default_context(cafile=cert)
        await asyncio.get_event_loop().run_in_executor(None, run_case, srv, ctx, "wss://")
        srv.stop()
    finally:
        srv.cleanup()


if __name__ == "__main__":
    harness.run(main, "test_ws_mask")
