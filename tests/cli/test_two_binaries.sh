#!/usr/bin/env bash
# tvsim and tvsim-full (server/CMakeLists.txt, docs/cli.md "Two binaries"): tvsim
# loads none of the server's or MAT-file libraries, hands serve, worker, sweep,
# keys and --format mat to tvsim-full beside it, and says so when that is missing.
# usage: test_two_binaries.sh TVSIM SOURCE_DIR WITH_SERVER
set -u
tvsim=$1 src=$2 with_server=$3
fail=0
check() { if eval "$2"; then echo "ok   $1"; else echo "FAIL $1"; fail=1; fi; }
tmp=$(mktemp -d /tmp/tvsim-two-binaries.XXXXXX)
trap 'rm -rf "$tmp"' EXIT
needed=$(readelf -d "$tvsim" | sed -n 's/.*Shared library: \[\(.*\)\]/\1/p')
echo "tvsim needs: $(echo $needed)"
# The core's (libcjson, SUNDIALS, libm, libc), and a sanitizer build's runtimes.
check "tvsim needs a handful of shared libraries" \
  '[ "$(echo "$needed" | grep -cvE "^lib(a|t|ub)san[.]")" -le 10 ]'
for lib in libwebsockets libsqlite3 libssl libcrypto libpq; do
  check "tvsim does not load $lib" '! echo "$needed" | grep -q "^$lib"'
done
if [ "$with_server" = ON ]; then
  check "tvsim does not load libmatio" '! echo "$needed" | grep -q "^libmatio"'
  full=$(dirname "$tvsim")/tvsim-full
  check "tvsim-full is built beside tvsim" '[ -x "$full" ]'
  for cmd in serve worker sweep keys; do
    out=$("$tvsim" "$cmd" --help 2>&1)
    check "tvsim $cmd --help through tvsim-full" '[ $? -eq 0 ] && echo "$out" | grep -q "usage: tvsim $cmd"'
  done
  out=$("$tvsim" keys list --data-dir "$tmp/data" 2>&1)
  check "tvsim keys list runs in tvsim-full (exit 0)" '[ $? -eq 0 ] && echo "$out" | grep -q "no keys"'
  # Alone in a directory, tvsim names what it could not run.
  cp "$tvsim" "$tmp/tvsim"
  out=$("$tmp/tvsim" serve --port 0 2>&1)
  rc=$?
  check "without tvsim-full, serve exits 2 naming it (rc $rc: $out)" \
    '[ $rc -eq 2 ] && echo "$out" | grep -q "cannot run $tmp/tvsim-full"'
  out=$("$tmp/tvsim" run "$src/scenarios/toyota_step_steer.json" --format mat --out "$tmp/x.mat" 2>&1)
  rc=$?
  check "without tvsim-full, run --format mat exits 2 (rc $rc)" \
    '[ $rc -eq 2 ] && echo "$out" | grep -q "tvsim-full" && [ ! -e "$tmp/x.mat" ]'
  out=$("$tmp/tvsim" run "$src/scenarios/toyota_step_steer.json" --kpi 2>&1)
  check "without tvsim-full, run --kpi still works" '[ $? -eq 0 ] && echo "$out" | grep -q "{"'
fi
exit $fail
