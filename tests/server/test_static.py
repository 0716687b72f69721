"""Static files: the dashboard is served from the web root; path traversal
(/../, percent-encoded and double-encoded forms, backslashes, symlinks that leave
the web root) is refused and never leaks the file outside."""
import asyncio
import os
import socket

import harness
from harness import check

SECRET = "TOP-SECRET-OUTSIDE-WEB-ROOT"


def raw_get(port, target):
    """Sends the request line exactly as given (no client-side normalisation)."""
    s = socket.create_connection(("127.0.0.1", port), timeout=10)
    s.sendall(("GET %s HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n" % target).encode())
    data = b""
    try:
        while True:
            chunk = s.recv(65536)
            if not chunk:
                break
            data += chunk
    except socket.timeout:
        pass
    s.close()
    head, _, body = data.partition(b"\r\n\r\n")
    line = head.split(b"\r\n", 1)[0].decode(errors="replace")
    status = int(line.split()[1]) if len(line.split()) > 1 else 0
    return status, head.decode(errors="replace"), body.decode(errors="replace")


async def main(a):
    srv = harness.Server(a.tvsim, a.source)
    root = srv.tmp
    web = srv.web_dir
    with open(os.path.join(root, "secret.txt"), "w") as f:
        f.write(SECRET)
    os.makedirs(os.path.join(root, "outside"), exist_ok=True)
    with open(os.path.join(root, "outside", "also.txt"), "w") as f:
        f.write(SECRET)
    with open(os.path.join(web, "index.html"), "w") as f:
        f.write("<!doctype html><title>TVSim</title>")
    os.makedirs(os.path.join(web, "js"), exist_ok=True)
    with open(os.path.join(web, "js", "app.js"), "w") as f:
        f.write("console.log('tvsim');")
    os.symlink(os.path.join(root, "secret.txt"), os.path.join(web, "leak.txt"))
    os.symlink(os.path.join(root, "outside"), os.path.join(web, "outdir"))
    os.symlink(os.path.join(web, "js", "app.js"), os.path.join(web, "inside.js"))
    srv.start()
    try:
        st, head, body = raw_get(srv.port, "/")
        check(st == 200 and "TVSim" in body and "text/html" in head.lower(),
              "index served: %d" % st)
        st, head, body = raw_get(srv.port, "/js/app.js")
        check(st == 200 and "javascript" in head.lower(), "js served with its type: %d" % st)
        st, _, _ = raw_get(srv.port, "/inside.js")
        check(st == 200, "a symlink inside the web root is fine: %d" % st)
        st, _, _ = raw_get(srv.port, "/missing.html")
        check(st == 404, "missing file is 404: %d" % st)
        attacks = [
            "/../secret.txt", "/js/../../secret.txt", "/%2e%2e/secret.txt",
            "/%2E%2E/secret.txt", "/js/%2e%2e/%2e%2e/secret.txt", "/..%2fsecret.txt",
            "/%2e%2e%2fsecret.txt", "/%252e%252e/secret.txt", "/..\\secret.txt",
            "/js/..%5c..%5csecret.txt", "/leak.txt", "/outdir/also.txt",
            "/./../secret.txt", "//../secret.txt", "/js/./../../outside/also.txt",
            "/%2e%2e/%2e%2e/%2e%2e/etc/passwd", "/../../../../etc/passwd",
        ]
        for t in attacks:
            st, _, body = raw_get(srv.port, t)
            check(st in (400, 403, 404) and SECRET not in body and "root:" not in body,
                  "traversal %s refused: %d" % (t, st))
        # The server is still fine afterwards.
        st, _, doc = srv.json("GET", "/api/v1/health")
        check(st == 200, "health after the attacks: %d" % st)
        st, _, doc = srv.json("POST", "/index.html", {})
        check(st == 405, "static files are GET only: %d" % st)
        srv.stop()
    finally:
        srv.cleanup()


harness.run(main, "test_static")
