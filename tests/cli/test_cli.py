#!/usr/bin/env python3
"""The tvsim command line (README "Using it", docs/cli.md): every command's
--help (exit 0, usage and examples), --opt=value beside --opt value, unknown
options named in the error (exit 2), `validate` reporting every error with its
JSON path, `presets --text`, and progress on stderr only when it is a terminal
(a pty).

    test_cli.py TVSIM ROOT
"""
import json
import os
import pty
import select
import subprocess
import sys
import tempfile
import time

COMMANDS = ["run", "validate", "presets", "tire", "report", "schema", "fmu", "serve", "worker",
            "sweep"]
TIME_SCALE = float(os.environ.get("TVSIM_TEST_TIME_SCALE", "1"))
problems = []


def check(cond, what):
    if not cond:
        problems.append(what)


def tv(tvsim, *args, env=None, timeout=600):
    return subprocess.run([tvsim, *args], capture_output=True, text=True, timeout=timeout * TIME_SCALE,
                          env=env)


def test_help(tvsim, has_server):
    for cmd in COMMANDS:
        if cmd in ("serve", "worker", "sweep") and not has_server:
            continue
        for form in (["--help"], ["-h"]):
            p = tv(tvsim, cmd, *form)
            check(p.returncode == 0, f"tvsim {cmd} {form[0]}: exit {p.returncode}: {p.stderr[:200]}")
            check(f"usage: tvsim {cmd}" in p.stdout, f"tvsim {cmd} --help: no usage line")
            check("example" in p.stdout and f"tvsim {cmd}" in p.stdout.split("example", 1)[1],
                  f"tvsim {cmd} --help: no examples")
        p = tv(tvsim, "help", cmd)
        check(p.returncode == 0 and f"usage: tvsim {cmd}" in p.stdout, f"tvsim help {cmd}")
    p = tv(tvsim, "--help")
    check(p.returncode == 0 and all(c in p.stdout for c in COMMANDS if c not in ("serve", "worker", "sweep")),
          "tvsim --help lists the commands")


def test_unknown_options(tvsim, root, has_server):
    s = os.path.join(root, "scenarios", "toyota_step_steer.json")
    cases = {"run": [s], "validate": [s], "presets": [], "tire": ["x.tir"], "report": ["--out", "/nonexistent"],
             "schema": [], "fmu": [s], "sweep": [s], "serve": [], "worker": []}
    for cmd, rest in cases.items():
        if cmd in ("serve", "worker", "sweep") and not has_server:
            continue
        for bad, name in (("--bogus-option", "--bogus-option"), ("--bogus-option=3", "--bogus-option")):
            p = tv(tvsim, cmd, *rest, bad, timeout=60)
            check(p.returncode == 2, f"tvsim {cmd} {bad}: exit {p.returncode}, wanted 2")
            if cmd == "serve":  # its own parser (docs/rest.md): names the option, exit 2
                check(name.lstrip("-") in p.stderr and "unknown option" in p.stderr
                      and "needs a value" not in p.stderr, f"tvsim serve {bad}: {p.stderr[:200]!r}")
                continue
            check(name in p.stderr and "unknown option" in p.stderr,
                  f"tvsim {cmd} {bad}: error does not name the option: {p.stderr[:200]!r}")
    if has_server:  # a known option at the end without its value
        p = tv(tvsim, "serve", "--max-sessions", timeout=60)
        check(p.returncode == 2 and "--max-sessions" in p.stderr and "needs a value" in p.stderr,
              f"serve --max-sessions without a value: {p.returncode} {p.stderr[:200]!r}")
    p = tv(tvsim, "run", s, "--rate")
    check(p.returncode == 2 and "--rate" in p.stderr and "needs a value" in p.stderr,
          f"run --rate without a value: {p.returncode} {p.stderr[:200]!r}")


def test_equals_form(tvsim, root):
    s = os.path.join(root, "scenarios", "toyota_step_steer.json")
    a = tv(tvsim, "run", s, "--rate", "20", "--channels", "t,vx,yaw_rate")
    b = tv(tvsim, "run", s, "--rate=20", "--channels=t,vx,yaw_rate")
    c = tv(tvsim, "run", "-r", "20", "-c", "t,vx,yaw_rate", s)
    check(a.returncode == 0 and a.stdout.startswith("t,vx,yaw_rate\n"), f"run --rate 20: {a.stderr[:200]}")
    check(a.stdout == b.stdout == c.stdout, "--opt=value, --opt value and -o value give the same run")
    check(len(a.stdout.splitlines()) == 10 * 20 + 2, "--rate=20 over 10 s gives 201 rows")
    k1 = tv(tvsim, "run", s, "--kpi", "--rate=50")
    k2 = tv(tvsim, "run", "--rate", "50", s, "--kpi")
    check(k1.returncode == 0 and k1.stdout == k2.stdout, "options before or after the scenario")
    tir = os.path.join(root, "scenarios", "tyres", "passenger_205_55r16.tir")
    t1 = tv(tvsim, "tire", tir, "--format=json", "--alpha=-0.1:0.05:0.1")
    t2 = tv(tvsim, "tire", tir, "--format", "json", "--alpha", "-0.1:0.05:0.1")
    check(t1.returncode == 0 and t1.stdout == t2.stdout and len(json.loads(t1.stdout)["data"]) == 5,
          f"tire --format=json --alpha=...: {t1.returncode} {t1.stderr[:200]}")


def test_validate(tvsim, root):
    with open(os.path.join(root, "scenarios", "toyota_step_steer.json")) as f:
        doc = json.load(f)
    doc["duration"] = -1                      # out of range
    doc["driver"]["drive_torque"] = "six"     # wrong type
    doc["driver"]["inital_speed"] = 10        # unknown field (did you mean)
    with tempfile.TemporaryDirectory(prefix="tvsim-cli-") as tmp:
        path = os.path.join(tmp, "three_errors.json")
        with open(path, "w") as f:
            json.dump(doc, f)
        p = tv(tvsim, "validate", path)
        lines = [l for l in p.stderr.splitlines() if l.startswith("tvsim: ")]
        check(p.returncode == 2, f"validate with 3 errors: exit {p.returncode}")
        for ptr, part in (("/duration", "must be"), ("/driver/drive_torque", "must be a number"),
                          ("/driver/inital_speed", "did you mean 'initial_speed'")):
            check(any(f": {ptr}: " in l and part in l for l in lines),
                  f"validate: no error for {ptr} ({part}): {p.stderr!r}")
        check(any("3 errors" in l for l in lines), f"validate: no count of 3 errors: {p.stderr!r}")
        check(p.stdout == "", "validate: nothing on stdout when invalid")
        # One error: one line, no count; the run refuses with the first error.
        doc2 = dict(doc)
        doc2["duration"] = 5
        doc2["driver"] = {"initial_speed": 16.667, "steer": 0.01, "drive_torque": -1e9}
        with open(path, "w") as f:
            json.dump(doc2, f)
        p = tv(tvsim, "validate", path)
        check(p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1 and "/driver/drive_torque" in p.stderr,
              f"validate with 1 error: {p.returncode} {p.stderr!r}")
        # Many errors: bounded at 50.
        doc3 = dict(doc)
        doc3["driver"] = {f"unknown_{i}": i for i in range(80)}
        with open(path, "w") as f:
            json.dump(doc3, f)
        p = tv(tvsim, "validate", path)
        n = sum(1 for l in p.stderr.splitlines()
                if len(l.split(": ")) > 3 and l.split(": ")[2].startswith("/"))
        check(p.returncode == 2 and n == 50 and "the first 50" in p.stderr,
              f"validate with 80 errors: {n} reported, wanted 50: {p.stderr[-200:]!r}")
        # A valid scenario still says ok.
        p = tv(tvsim, "validate", os.path.join(root, "scenarios", "toyota_step_steer.json"))
        check(p.returncode == 0 and p.stdout.startswith("ok: toyota_step_steer"), "validate ok")


def test_presets_text(tvsim):
    j = tv(tvsim, "presets")
    check(j.returncode == 0 and "vehicles" in json.loads(j.stdout), "presets: JSON by default")
    t = tv(tvsim, "presets", "--text")
    check(t.returncode == 0, f"presets --text: exit {t.returncode}")
    lines = t.stdout.splitlines()
    header = next((l for l in lines if l.strip().startswith("parameter") and "toyota_new_ev" in l), "")
    check("generic_sedan" in header and "unit" in header, f"presets --text: vehicle header {header!r}")
    mass = next((l.split() for l in lines if l.strip().startswith("mass ")), [])
    check(mass[:5] == ["mass", "750", "1240", "1700", "1500"] and "kg" in mass,
          f"presets --text: the mass row {mass}")
    check(any(l.strip().startswith("ntu:") for l in lines) and any("tv_brake" in l for l in lines),
          "presets --text: mechanisms with their actuators")
    check(not t.stdout.lstrip().startswith("{"), "presets --text is not JSON")


def read_pty(fd, proc, bound):
    out = b""
    deadline = time.monotonic() + bound
    while time.monotonic() < deadline:
        r, _, _ = select.select([fd], [], [], 0.5)
        if r:
            try:
                chunk = os.read(fd, 65536)
            except OSError:
                break
            if not chunk:
                break
            out += chunk
        elif proc.poll() is not None:
            break
    return out


def test_progress(tvsim, root):
    s = os.path.join(root, "scenarios", "hirano_r60_40kmh_yaw.json")
    env = dict(os.environ, TVSIM_PROGRESS_DELAY="0")
    with tempfile.TemporaryDirectory(prefix="tvsim-cli-") as tmp:
        out = os.path.join(tmp, "o.csv")
        master, slave = pty.openpty()
        proc = subprocess.Popen([tvsim, "run", s, "--out", out], stdin=subprocess.DEVNULL,
                                stdout=subprocess.DEVNULL, stderr=slave, env=env)
        os.close(slave)
        text = read_pty(master, proc, 600 * TIME_SCALE).decode(errors="replace")
        proc.wait(timeout=600 * TIME_SCALE)
        os.close(master)
        check(proc.returncode == 0, f"run on a pty: exit {proc.returncode}")
        check("tvsim run [" in text and "%" in text and "of 30 s" in text,
              f"no progress on a terminal: {text[:300]!r}")
        with open(out) as f:
            with_tty = f.read()
        # Not a terminal: no progress, even with no delay; and the same samples.
        p = subprocess.run([tvsim, "run", s, "--out", out], capture_output=True, text=True, env=env,
                           timeout=600 * TIME_SCALE)
        check(p.returncode == 0 and p.stderr == "", f"progress on a pipe: {p.stderr[:200]!r}")
        with open(out) as f:
            check(f.read() == with_tty, "the run's samples do not depend on the terminal")
        # The default second: a run that ends sooner shows nothing (bounded by
        # nothing here: it only checks that a quick --help-like call is quiet).
        master, slave = pty.openpty()
        proc = subprocess.Popen([tvsim, "validate", s], stdout=subprocess.DEVNULL, stderr=slave)
        os.close(slave)
        text = read_pty(master, proc, 60 * TIME_SCALE).decode(errors="replace")
        proc.wait(timeout=60 * TIME_SCALE)
        os.close(master)
        check("[" not in text, f"validate shows no progress: {text!r}")


def main():
    tvsim, root = sys.argv[1], sys.argv[2]
    has_server = "this build has no server" not in tv(tvsim, "serve", "--help").stderr
    test_help(tvsim, has_server)
    test_unknown_options(tvsim, root, has_server)
    test_equals_form(tvsim, root)
    test_validate(tvsim, root)
    test_presets_text(tvsim)
    test_progress(tvsim, root)
    for p_ in problems:
        print("FAIL:", p_)
    print(f"{len(problems)} problems")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
