"""The agent thread returns freed heap memory to the system every --heap-trim
seconds (malloc_trim; docs/deploy.md "Memory"): /metrics counts the passes and
the resident bytes they gave back, and --heap-trim 0 turns it off. Run beside
each other, a server trimming every 0.2 s has made several passes while one
with --heap-trim 0 has made none. Sessions that are created, run and closed
leave freed pages between live chunks that a pass gives back (a glibc heap:
under ASan or TSan the sanitizer's allocator has no such pages: CMake sets
TVSIM_SANITIZED for those builds and that one figure is not asserted)."""
import os
import subprocess

import harness
from harness import check

SESSIONS = 150  # more than one connection may own: two connections


async def churn(srv):
    """Sessions created, run a little, and closed: their memory is freed."""
    clients = [await harness.Client.open(srv) for _ in range(2)]
    ids = []
    for i in range(SESSIONS):
        c = clients[i % 2]
        created = await c.create(harness.vehicle_scenario(duration=2.0), pacing="max",
                                 subscribe={"channels": ["t", "yaw_rate"], "rate": 50})
        ids.append((c, created["session"]))
    for c, sid in ids:
        ack = await c.request({"type": "close", "session": sid})
        check(ack.get("type") == "closed", "close answered: %r" % ack)
    for c in clients:
        await c.close()


async def main(a):
    on = harness.Server(a.tvsim, a.source, "--heap-trim", "0.2").start()
    off = harness.Server(a.tvsim, a.source, "--heap-trim", "0").start()
    try:
        for name in ("tvsim_heap_trims_total", "tvsim_heap_released_bytes_total",
                     "tvsim_heap_trim_seconds_total", "tvsim_heap_in_use_bytes"):
            check(name in on.metrics(), "/metrics has %s" % name)
        await churn(on)
        await churn(off)
        n0 = on.metrics()["tvsim_heap_trims_total"]
        ok = await harness.wait_until(lambda: on.metrics()["tvsim_heap_trims_total"] >= n0 + 3)
        check(ok, "passes every 0.2 s: %r" % on.metrics().get("tvsim_heap_trims_total"))
        check(off.metrics()["tvsim_heap_trims_total"] == 0,
              "--heap-trim 0: no pass while the other server made %d"
              % on.metrics()["tvsim_heap_trims_total"])
        if os.environ.get("TVSIM_SANITIZED", "0") == "0":
            check(on.metrics()["tvsim_heap_in_use_bytes"] > 0, "the heap in use at the last pass")
            ok = await harness.wait_until(
                lambda: on.metrics()["tvsim_heap_released_bytes_total"] > 0)
            check(ok, "the closed sessions' pages were given back: %r"
                  % on.metrics().get("tvsim_heap_released_bytes_total"))
        r = subprocess.run([a.tvsim, "serve", "--heap-trim", "-1"], capture_output=True,
                           text=True, timeout=60)
        check(r.returncode != 0 and "heap-trim must be a number in [0, 3600]" in r.stderr,
              "--heap-trim -1 refused: %r" % (r.stderr,))
    finally:
        on.stop()
        off.stop()


if __name__ == "__main__":
    harness.run(main, "test_heap_trim")
