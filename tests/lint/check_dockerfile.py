#!/usr/bin/env python3
"""Checks the Dockerfile against the tree and the built binary (lint.dockerfile),
since no Docker engine runs here to build it (docs/deploy.md "In a container").

usage: check_dockerfile.py TVSIM_BINARY DOCKERFILE INSTALL_DEPS_SH

The image's last stage must run as an unprivileged user, declare the data directory
as a volume (the same directory TVSIM_DATA_DIR names), have a HEALTHCHECK on
/api/v1/health, set only TVSIM_* variables that are `tvsim serve` options, and
install the Debian package of every shared library the binary links directly. The
build stage must install every library -dev package tests/install-deps.sh does.
Prints each problem and "N problem(s)"; exit 1 when there is any.
"""
import os
import re
import shlex
import subprocess
import sys

# Build-time-only libraries of the test suite, not of the binary.
TEST_ONLY_DEV = {"libclang-rt-14-dev"}
# In every Debian image already (essential packages).
ESSENTIAL = {"libc6", "libgcc-s1"}


def stages(text):
    """The Dockerfile's instructions per stage: [(name, [(INSTR, args), ...]), ...]."""
    text = re.sub(r"\\\n", " ", text)
    out = []
    for line in text.splitlines():
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        instr, _, args = line.partition(" ")
        instr = instr.upper()
        if instr == "FROM":
            out.append((args, []))
        elif out:
            out[-1][1].append((instr, args.strip()))
    return out


def apt_packages(instrs):
    pkgs = set()
    for instr, args in instrs:
        if instr != "RUN":
            continue
        for cmd in re.split(r"&&|;", args):
            words = shlex.split(cmd)
            if "apt-get" in words and "install" in words:
                pkgs.update(w for w in words[words.index("install") + 1:] if not w.startswith("-"))
    return pkgs


def env_names(instrs):
    names = []
    for instr, args in instrs:
        if instr == "ENV":
            names += re.findall(r"(\w+)=", args)
    return names


def env_value(instrs, name):
    for instr, args in instrs:
        if instr == "ENV":
            m = re.search(r"\b%s=(\S+)" % re.escape(name), args)
            if m:
                return m.group(1)
    return None


def linked_packages(binary):
    """Debian packages of the binary's direct NEEDED libraries."""
    dyn = subprocess.run(["readelf", "-d", binary], capture_output=True, text=True,
                         check=True).stdout
    needed = re.findall(r"\(NEEDED\).*\[(.+?)\]", dyn)
    resolved = {}
    for line in subprocess.run(["ldd", binary], capture_output=True, text=True).stdout.splitlines():
        m = re.match(r"\s*(\S+) => (\S+)", line)
        if m:
            resolved[m.group(1)] = m.group(2)
    pkgs = {}
    for so in needed:
        path = resolved.get(so)
        if not path:
            pkgs[so] = None
            continue
        real = subprocess.run(["readlink", "-f", path], capture_output=True, text=True).stdout.strip()
        found = None
        for candidate in (real, path, re.sub(r"^/usr", "", real), "/usr" + real):
            r = subprocess.run(["dpkg", "-S", candidate], capture_output=True, text=True)
            if r.returncode == 0:
                found = r.stdout.split(":")[0]
                break
        pkgs[so] = found
    return pkgs


def serve_options(binary):
    text = subprocess.run([binary, "serve", "--help"], capture_output=True, text=True).stdout
    return {m.replace("-", "_").upper() for m in re.findall(r"^\s+--([a-z0-9-]+)", text, re.M)}


def main():
    binary, dockerfile, install_deps = sys.argv[1:4]
    problems = []
    st = stages(open(dockerfile).read())
    if len(st) < 2:
        problems.append("Dockerfile: want a build stage and a runtime stage, got %d stage(s)" % len(st))
        st = st + [("", [])] * (2 - len(st))
    build, final = st[0][1], st[-1][1]

    users = [a for i, a in final if i == "USER"]
    if not users:
        problems.append("runtime stage: no USER (the server would run as root)")
    elif users[-1].split(":")[0] in ("root", "0"):
        problems.append("runtime stage: USER %s is root" % users[-1])
    volumes = [a for i, a in final if i == "VOLUME"]
    data_dir = env_value(final, "TVSIM_DATA_DIR")
    if not volumes:
        problems.append("runtime stage: no VOLUME for the data directory")
    elif data_dir is None or data_dir not in " ".join(volumes):
        problems.append("runtime stage: TVSIM_DATA_DIR (%s) is not a VOLUME (%s)"
                        % (data_dir, ", ".join(volumes)))
    health = [a for i, a in final if i == "HEALTHCHECK"]
    if not health or "/api/v1/health" not in health[-1]:
        problems.append("runtime stage: no HEALTHCHECK on /api/v1/health")

    options = serve_options(binary)
    for name in env_names(final):
        if name.startswith("TVSIM_") and name[6:] not in options and name != "TVSIM_CONFIG":
            problems.append("runtime stage: ENV %s is not a `tvsim serve` option" % name)

    # tvsim hands the server's commands to tvsim-full beside it (docs/cli.md "Two
    # binaries"): the image holds both, in one directory, with both one's libraries.
    binaries = [binary]
    full = os.path.join(os.path.dirname(binary), "tvsim-full")
    if os.path.exists(full):
        binaries.append(full)
        copies = [a.split() for i, a in final if i == "COPY"]
        dest = {os.path.basename(c[-2]): c[-1] for c in copies if len(c) >= 2}
        if "tvsim-full" not in dest:
            problems.append("runtime stage: no COPY of tvsim-full (tvsim runs it for serve)")
        elif os.path.dirname(dest["tvsim-full"]) != os.path.dirname(dest.get("tvsim", "")):
            problems.append("runtime stage: tvsim-full (%s) is not beside tvsim (%s)"
                            % (dest["tvsim-full"], dest.get("tvsim")))
    runtime = apt_packages(final)
    for b in binaries:
        for so, pkg in sorted(linked_packages(b).items()):
            if pkg is None:
                problems.append("%s links %s, which no Debian package provides here" % (b, so))
            elif pkg not in ESSENTIAL and pkg not in runtime:
                problems.append("runtime stage: %s links %s (package %s), not installed"
                                % (b.rsplit("/", 1)[-1], so, pkg))

    deps = re.search(r"packages=\((.*?)\)", open(install_deps).read(), re.S)
    wanted = {p for p in (deps.group(1).split() if deps else [])
              if p.startswith("lib") and p.endswith("-dev")} - TEST_ONLY_DEV
    have = apt_packages(build)
    for pkg in sorted(wanted - have):
        problems.append("build stage: %s (in tests/install-deps.sh) is not installed" % pkg)

    for p in problems:
        print(p)
    print("%d problem(s)" % len(problems))
    sys.exit(1 if problems else 0)


if __name__ == "__main__":
    main()
