"""Every example of clients/python/examples runs against a real server (with
--quick) and says what it should: the gain study's table has a row per gain,
the Python yaw controller tracks better than no control, the LHS study has
every run and finds the speed the strongest effect on the steady yaw rate."""
import os
import re
import subprocess
import sys

import clienttest
from clienttest import harness
from harness import check

EXAMPLES = os.path.join(clienttest.ROOT, "clients", "python", "examples")


def run_example(name, url, *extra):
    env = dict(os.environ, PYTHONPATH=os.path.join(clienttest.ROOT, "clients", "python"))
    r = subprocess.run([sys.executable, os.path.join(EXAMPLES, name), "--url", url, "--quick"]
                       + list(extra), capture_output=True, text=True, env=env,
                       timeout=240 * harness.TIME_SCALE)
    print("--- %s (exit %d)\n%s%s" % (name, r.returncode, r.stdout, r.stderr), flush=True)
    check(r.returncode == 0, "%s exited %d: %s" % (name, r.returncode, r.stderr[-2000:]))
    return r.stdout


def numbers_after(text, label):
    m = re.search(re.escape(label) + r"\s+RMS ([0-9.eE+-]+)", text)
    return float(m.group(1)) if m else None


async def main(a):
    srv = harness.Server(a.tvsim, a.source)
    srv.start()
    try:
        url = clienttest.http_url(srv)
        out = run_example("tvd_gain_study.py", url)
        rows = [ln.split() for ln in out.splitlines() if re.match(r"\s+\d+\s+0\.\d+", ln)]
        check([r[0] for r in rows] == ["0", "4000", "16000"], "gain study rows: %s" % rows)
        # More P gain, a quicker yaw response (docs/kpi.md yaw_rate_response_time).
        resp = [float(r[3]) for r in rows]
        check(len(resp) == 3 and resp[0] > resp[2], "response time falls with kp: %s" % resp)

        out = run_example("live_controller.py", url)
        off = numbers_after(out, "without control:")
        on = numbers_after(out, "Python PI over the WS:")
        check(off is not None and on is not None and on < 0.5 * off,
              "the Python controller tracks the reference better: %s vs %s" % (on, off))

        png = os.path.join(srv.tmp, "lhs.png")
        out = run_example("lhs_study.py", url, "--out", png)
        check("16 of 16 runs done" in out, "lhs: every run")
        sens = dict(re.findall(r"^\s+(/\S+)\s+([0-9.]+)$", out.split("max_sideslip")[0], re.M))
        check(sens and max(sens, key=lambda k: float(sens[k])) == "/driver/manoeuvre/speed",
              "lhs: speed drives the steady yaw rate most: %s" % sens)
        try:
            import matplotlib  # noqa: F401
            check(os.path.getsize(png) > 1000, "lhs: the plot was written")
        except ImportError:
            check("matplotlib is not installed" in out and len(re.findall(r"^\s+\d+\s+\d+\.\d",
                                                                            out, re.M)) == 16,
                  "lhs: without matplotlib, a table of the 16 runs")
    finally:
        srv.stop()
        srv.cleanup()


if __name__ == "__main__":
    harness.run(main, "client.examples", timeout=900 * harness.TIME_SCALE)
