#!/usr/bin/env bash
# Install the Debian 12 packages TVSim builds and tests with, if missing.
set -euo pipefail
# clang-format runs the format check (lint.clang_format). chromium and
# firefox-esr run the dashboard's browser tests; node (>= 20, with
# npm) fetches their JS packages and is expected on the machine already.
# libmatio-dev writes MAT-files; python3-scipy and python3-h5py read them back
# in the tests (MAT 5 and 7.3).
# clang and libclang-rt-14-dev build the libFuzzer harnesses (tests/fuzz).
# libssl-dev gives libcrypto, the SHA-256 of API keys (tvsim keys).
# libpq-dev builds the PostgreSQL job store; postgresql and haproxy run its tests
# (tests/server/test_pg_*: a private cluster and proxy on loopback, not the services).
# python3-pip, -setuptools, -wheel and -venv install the Python client offline
# (tests/client/test_install.py, clients/python/README.md).
packages=(build-essential cmake pkg-config python3 python3-websockets python3-jsonschema clang-format
          libwebsockets-dev libcjson-dev libsundials-dev libsqlite3-dev libssl-dev
          libmatio-dev python3-scipy python3-h5py chromium firefox-esr
          libpq-dev postgresql haproxy python3-pip python3-setuptools python3-wheel
          python3-venv clang libclang-rt-14-dev)
missing=()
for p in "${packages[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
    sudo=""
    [ "$(id -u)" -ne 0 ] && sudo=sudo
    $sudo apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
# The dashboard's plotting library, the browser tests' driver and the API
# documents' linters (Redocly CLI, @asyncapi/parser), from their lock files
# (nothing third-party is committed).
cd "$(dirname "$0")/.."
for dir in web tests/browser tests/contracts; do
    if [ -f "$dir/package-lock.json" ] && command -v npm >/dev/null; then
        npm ci --prefix "$dir" --no-audit --no-fund --loglevel=error
    fi
done
