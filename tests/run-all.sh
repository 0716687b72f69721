#!/usr/bin/env bash
# The whole test suite on a fresh Debian 12 machine: install what is missing,
# build with warnings as errors, run ctest (the lint label first: formatting and
# the physics references, then everything else); then again under
# AddressSanitizer and UndefinedBehaviorSanitizer; then the libFuzzer harnesses for
# a short time each; then the server tests (not their PostgreSQL variants) and the
# thread test under ThreadSanitizer. .ci/run runs exactly this.
set -euo pipefail
cd "$(dirname "$0")/.."
bash tests/install-deps.sh
jobs=$(nproc)
cmake -S . -B build -DTVSIM_WERROR=ON
cmake --build build -j"$jobs"
ctest --test-dir build --output-on-failure -j"$jobs" -L lint
ctest --test-dir build --output-on-failure -j"$jobs" -LE lint
cmake -S . -B build-asan -DTVSIM_WERROR=ON -DTVSIM_SANITIZE=ON -DCMAKE_BUILD_TYPE=Debug
cmake --build build-asan -j"$jobs"
ASAN_OPTIONS=detect_leaks=1:abort_on_error=1:quarantine_size_mb=16:thread_local_quarantine_size_kb=256 \
    UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 \
    ctest --test-dir build-asan --output-on-failure -j"$jobs"
# libFuzzer (clang): each harness in tests/fuzz replays its regression inputs,
# then fuzzes for TVSIM_FUZZ_SECONDS (20 s) from its seed corpora.
cmake -S . -B build-fuzz -DCMAKE_C_COMPILER=clang -DTVSIM_WERROR=ON -DTVSIM_FUZZ=ON
cmake --build build-fuzz -j"$jobs" --target tvsim_fuzzers
ctest --test-dir build-fuzz --output-on-failure -j"$jobs" -L fuzz
# ThreadSanitizer: only what runs threads (the server's workers and pool, and
# sessions on two threads at once). TSan exits 66 on any report and the server
# harness fails on a report in the server's stderr.
cmake -S . -B build-tsan -DTVSIM_WERROR=ON -DTVSIM_TSAN=ON -DCMAKE_BUILD_TYPE=Debug
cmake --build build-tsan -j"$jobs" --target tvsim test_threads
export TSAN_OPTIONS="halt_on_error=0:second_deadlock_stack=1" TVSIM_TEST_TIME_SCALE=4
# Not the PostgreSQL variants (label pg): they would double this slowest stage
# (server.pg.test_batches alone took 990 s under TSan on the shared 2-core VM at a
# load average of 50 and ran out of its wait bounds); they run in the normal and
# ASan stages above.
ctest --test-dir build-tsan --output-on-failure -L server -LE pg
ctest --test-dir build-tsan --output-on-failure -R '^test_threads$'
