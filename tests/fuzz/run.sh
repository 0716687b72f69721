#!/usr/bin/env bash
# One fuzz test: run.sh HARNESS DICT REGRESSION_DIR SECONDS SEED_DIR...
# First replays every regression input (corpus/NAME/: crashes and timeouts found
# before, each must now pass), then fuzzes for SECONDS from the seed corpora.
# A crash, leak, sanitizer report or timeout (10 s on one input) fails the test
# and leaves the input in the printed artifact path: add it to corpus/NAME/.
set -euo pipefail
harness=$1 dict=$2 regressions=$3 seconds=$4
shift 4
work=$(mktemp -d "${TMPDIR:-/tmp}/tvsim-fuzz.XXXXXX")
trap 'rm -rf "$work"' EXIT
mkdir -p "$work/corpus" "$work/artifacts"
opts=(-timeout=10 -rss_limit_mb=2048 -max_len=65536 -print_final_stats=1
      "-artifact_prefix=$work/artifacts/")
[ -f "$dict" ] && opts+=("-dict=$dict")
if compgen -G "$regressions/*" >/dev/null; then
    echo "replaying $(ls "$regressions" | wc -l) regression inputs from $regressions"
    "$harness" "${opts[@]}" "$regressions"/*
fi
seeds=()
for d in "$@"; do [ -d "$d" ] && seeds+=("$d"); done
status=0
"$harness" "${opts[@]}" -max_total_time="$seconds" "$work/corpus" "${seeds[@]}" || status=$?
if [ "$status" -ne 0 ]; then
    for a in "$work/artifacts"/*; do
        [ -e "$a" ] || continue
        keep="${TMPDIR:-/tmp}/tvsim-fuzz-$(basename "$harness")-$(basename "$a")"
        cp "$a" "$keep"
        echo "failing input kept at $keep: add it to $regressions/ once fixed"
    done
fi
exit "$status"
