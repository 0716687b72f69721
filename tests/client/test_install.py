"""`pip install` of clients/python works offline with Debian's own python3,
setuptools and wheel (no index, no build isolation), both ways the README
gives (--target, and a venv with --system-site-packages), and the installed
package imports and works without the source tree on sys.path.

Installs from a copy of the package, so the build leaves nothing in the tree."""
import argparse
import os
import shutil
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--python", default=sys.executable)
    a = p.parse_args()
    tmp = tempfile.mkdtemp(prefix="tvsim-client-install-")
    failures = []
    try:
        src = os.path.join(tmp, "src")
        shutil.copytree(os.path.join(ROOT, "clients", "python"), src,
                        ignore=shutil.ignore_patterns("build", "*.egg-info", "__pycache__"))
        target = os.path.join(tmp, "site")
        env = dict(os.environ, PIP_NO_INDEX="1", PIP_DISABLE_PIP_VERSION_CHECK="1",
                   PIP_NO_CACHE_DIR="1")
        cmd = [a.python, "-m", "pip", "install", "--no-build-isolation", "--no-deps",
               "--no-index", "--target", target, src]
        r = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
        if r.returncode != 0:
            failures.append("pip install failed (%d):\n%s\n%s" % (r.returncode, r.stdout,
                                                                  r.stderr))
        else:
            code = ("import sys, tvsim, tvsim.session; "
                    "assert tvsim.__file__.startswith(sys.argv[1]), tvsim.__file__; "
                    "assert tvsim.Session is tvsim.session.Session; "
                    "e = tvsim.TvsimError('bad_value', '/x: bad', path='/x', status=400); "
                    "assert (e.code, e.path, e.status) == ('bad_value', '/x', 400); "
                    "print(tvsim.__version__, tvsim.Client('http://127.0.0.1:1').url)")
            # Run from an empty directory with only the target on the path.
            r = subprocess.run([a.python, "-I", "-c",
                                "import sys; sys.path.insert(0, %r); " % target + code,
                                target], cwd=tmp, capture_output=True, text=True, timeout=60)
            if r.returncode != 0 or not r.stdout.startswith("0.1.0 http://127.0.0.1:1"):
                failures.append("the installed package does not import or work: %s %s"
                                % (r.stdout, r.stderr))
            meta = [d for d in os.listdir(target) if d.startswith("tvsim-")
                    and d.endswith(".dist-info")]
            if not meta:
                failures.append("no tvsim-*.dist-info in the target: %s" % os.listdir(target))
        # The other documented way: a venv that sees the system's packages.
        venv = os.path.join(tmp, "venv")
        r = subprocess.run([a.python, "-m", "venv", "--system-site-packages", venv],
                           capture_output=True, text=True, timeout=300)
        if r.returncode != 0:
            failures.append("venv failed: %s" % r.stderr)
        else:
            r = subprocess.run([os.path.join(venv, "bin", "pip"), "install", "--no-build-isolation",
                                "--no-deps", "--no-index", src], env=env, capture_output=True,
                               text=True, timeout=300)
            if r.returncode != 0:
                failures.append("pip install into the venv failed: %s %s" % (r.stdout, r.stderr))
            r = subprocess.run([os.path.join(venv, "bin", "python"), "-c",
                                "import tvsim, tvsim.session; print(tvsim.__file__)"], cwd=tmp,
                               capture_output=True, text=True, timeout=60)
            if r.returncode != 0 or not r.stdout.startswith(venv):
                failures.append("the venv's tvsim: %s %s" % (r.stdout, r.stderr))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    for f in failures:
        print("FAIL:", f)
    print("client.install: %s" % ("%d failure(s)" % len(failures) if failures else "ok"))
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
