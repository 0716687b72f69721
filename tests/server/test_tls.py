"""TLS (issue 11): `--tls-cert FILE --tls-key FILE` serves https:// and wss:// on the
one port. A self-signed certificate for 127.0.0.1 is made here with Debian's openssl;
the clients trust exactly it. Also the dashboard's security headers (CSP and friends,
docs/security.md) over both plain HTTP and TLS.
"""
import asyncio
import os
import socket
import ssl
import subprocess
import tempfile

import harness
from harness import check


def make_certificate(directory):
    cert, key = os.path.join(directory, "cert.pem"), os.path.join(directory, "key.pem")
    subprocess.run(["openssl", "req", "-x509", "-newkey", "ec", "-pkeyopt",
                    "ec_paramgen_curve:prime256v1", "-nodes", "-keyout", key, "-out", cert,
                    "-days", "2", "-subj", "/CN=localhost",
                    "-addext", "subjectAltName=DNS:localhost,IP:127.0.0.1"],
                   check=True, capture_output=True)
    return cert, key


def start_fails(a, *extra):
    """Runs `tvsim serve` with bad TLS options: it must exit 2 at once, naming why."""
    p = subprocess.run([a.tvsim, "serve", "--port", "0", "--data-dir",
                        tempfile.mkdtemp(prefix="tvsim-tls-bad-")] + list(extra),
                       capture_output=True, text=True, timeout=60 * harness.TIME_SCALE)
    return p.returncode, p.stderr


def check_dashboard_headers(srv, what):
    status, hdrs, body = srv.http("GET", "/")
    check(status == 200, "%s: GET / is %d" % (what, status))
    csp = hdrs.get("content-security-policy", "")
    check("script-src 'self'" in csp and "object-src 'none'" in csp
          and "frame-ancestors 'self'" in csp,
          "%s: the dashboard's Content-Security-Policy allows only its own scripts: %r"
          % (what, csp))
    check(hdrs.get("x-content-type-options") == "nosniff", "%s: nosniff on /" % what)
    check(hdrs.get("x-frame-options") == "SAMEORIGIN", "%s: x-frame-options on /" % what)
    check(hdrs.get("referrer-policy") == "no-referrer", "%s: referrer-policy on /" % what)
    status, hdrs, _ = srv.http("GET", "/api/v1/health")
    check(status == 200 and hdrs.get("x-content-type-options") == "nosniff",
          "%s: REST answers carry nosniff: %d %r" % (what, status, hdrs))


async def main(a):
    tmp = tempfile.mkdtemp(prefix="tvsim-tls-")
    cert, key = make_certificate(tmp)

    # Bad options are startup errors that name the option or the file.
    rc, err = start_fails(a, "--tls-cert", cert)
    check(rc == 2 and "--tls-key" in err, "cert without key: exit %d, %r" % (rc, err))
    missing = os.path.join(tmp, "nope.pem")
    rc, err = start_fails(a, "--tls-cert", missing, "--tls-key", key)
    check(rc == 2 and missing in err, "unreadable cert: exit %d, %r" % (rc, err))
    rc, err = start_fails(a, "--tls-cert", key, "--tls-key", cert)
    check(rc != 0 and "TLS" in err, "cert and key swapped: exit %d, %r" % (rc, err))

    plain = harness.Server(a.tvsim, a.source)
    plain.start()
    try:
        with open(os.path.join(plain.web_dir, "index.html"), "w") as f:
            f.write("<!doctype html><title>t</title>")
        check_dashboard_headers(plain, "http")
    finally:
        plain.stop()
        plain.cleanup()

    srv = harness.Server(a.tvsim, a.source, "--tls-cert", cert, "--tls-key", key)
    srv.ssl_context = ssl.create_default_context(cafile=cert)
    srv.start()
    try:
        with open(os.path.join(srv.web_dir, "index.html"), "w") as f:
            f.write("<!doctype html><title>t</title>")
        # https:// with the certificate verified against its name.
        status, _, doc = srv.json("GET", "/api/v1/health")
        check(status == 200 and doc and doc.get("status") == "ok",
              "https health: %d %r" % (status, doc))
        check_dashboard_headers(srv, "https")
        status, _, doc = srv.json("POST", "/api/v1/validate", harness.vehicle_scenario(duration=2))
        check(status == 200, "https POST validate: %d %r" % (status, doc))

        # HTTP/1.1 is what ALPN settles on, even when the client offers h2 first.
        ctx = ssl.create_default_context(cafile=cert)
        ctx.set_alpn_protocols(["h2", "http/1.1"])
        with socket.create_connection(("127.0.0.1", srv.port), timeout=30) as raw:
            with ctx.wrap_socket(raw, server_hostname="127.0.0.1") as tls:
                check(tls.selected_alpn_protocol() in (None, "http/1.1"),
                      "ALPN chose %r" % tls.selected_alpn_protocol())

        # Plain HTTP on the TLS port gets no HTTP answer.
        with socket.create_connection(("127.0.0.1", srv.port), timeout=30) as raw:
            raw.sendall(b"GET /api/v1/health HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")
            try:
                got = raw.recv(64)
            except (ConnectionResetError, socket.timeout):
                got = b""
            check(not got.startswith(b"HTTP/1.1 200"), "plain HTTP answered on TLS: %r" % got)

        # A client that does not trust the certificate is refused by its own check.
        untrusting = ssl.create_default_context()
        try:
            await harness.connect(srv, ssl=untrusting)
            check(False, "wss connected without trusting the certificate")
        except (ssl.SSLError, OSError):
            pass

        # wss://: a live session, its created reply naming a wss:// reconnect URL, frames.
        c = await harness.Client.open(srv)
        created = await c.create(harness.vehicle_scenario(duration=30),
                                 subscribe={"channels": ["t", "yaw_rate"]})
        check(str(created.get("reconnect", "")).startswith("wss://"),
              "created names a wss:// reconnect URL when TLS is on: %r"
              % created.get("reconnect"))
        sid = created["session"]
        ok = await harness.wait_until(lambda: len(c.frames.get(sid, [])) >= 3, 30)
        check(ok, "frames over wss: %d" % len(c.frames.get(sid, [])))
        # The browser case: an Origin of the server's own https:// origin is accepted.
        own = "https://127.0.0.1:%d" % srv.port
        ws = await harness.connect(srv, origin=own)
        await ws.close()
        await c.ws.close()
    finally:
        srv.stop()
        srv.cleanup()


if __name__ == "__main__":
    harness.run(main, "test_tls")
