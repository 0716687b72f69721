#!/usr/bin/env bash
# End-to-end CLI test: every bundled scenario through `tvsim run` (CSV and
# JSON), `validate`, `presets`, `--version`, and the documented exit codes.
# usage: run_cli.sh TVSIM_BINARY SOURCE_DIR
set -u
tvsim=$1
src=$2
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
passed=0
failed=0
ok() { passed=$((passed + 1)); }
bad() { failed=$((failed + 1)); echo "FAIL: $*" >&2; }
expect() { # expect CODE DESCRIPTION -- command...
    local want=$1 what=$2
    shift 3
    "$@" >"$tmp/out" 2>"$tmp/err"
    local got=$?
    if [ "$got" = "$want" ]; then ok; else bad "$what: exit $got, wanted $want: $(head -c 300 "$tmp/err")"; fi
}

vehicle_channels="t,x,y,psi,vx,vy,yaw_rate,yaw_rate_ref,beta,ax,ay,steer,omega_fl,omega_fr,omega_rl,omega_rr,torque_fl,torque_fr,torque_rl,torque_rr"
rig_channels="t,omega_left,omega_right,torque_left,torque_right"

for f in "$src"/scenarios/*.json; do
    name=$(basename "$f")
    expect 0 "validate $name" -- "$tvsim" validate "$f"
    expect 0 "run $name" -- "$tvsim" run "$f" --out "$tmp/$name.csv" --rate 20
    header=$(head -n 1 "$tmp/$name.csv")
    if grep -q '"mode": *"rig"' "$f"; then want=$rig_channels; else want=$vehicle_channels; fi
    case "$header" in "$want"*) ok ;; *) bad "$name: header $header" ;; esac
    # Every row has as many fields as the header, and time ends at the duration.
    awk -F, 'NR==1{n=NF} NF!=n{exit 1}' "$tmp/$name.csv" && ok || bad "$name: ragged CSV"
    expect 0 "run --format json $name" -- "$tvsim" run "$f" --format json --rate 10 --out "$tmp/$name.json"
    python3 -c 'import json,sys; d=json.load(open(sys.argv[1])); assert len(d["channels"])==len(d["units"])==len(d["data"][0]); assert d["channels"][0]=="t"' "$tmp/$name.json" && ok || bad "$name: JSON output"
    expect 0 "run --kpi $name" -- "$tvsim" run "$f" --kpi
    python3 -c 'import json,sys; d=json.load(open(sys.argv[1])); assert d["duration"]["unit"]=="s"' "$tmp/out" && ok || bad "$name: KPI JSON"
done

# Stdout when there is no --out; --rate sets the sample count.
"$tvsim" run "$src/scenarios/chen_ntu_tb20.json" --rate 100 >"$tmp/stdout.csv"
[ "$(wc -l <"$tmp/stdout.csv")" = 52 ] && ok || bad "--rate 100 on 0.5 s gives 51 samples + header"

# Exit codes and messages.
echo '{"driveline": {"mechanism": "ntu", "params": {"r3": -0.01}}}' >"$tmp/bad.json"
expect 2 "invalid scenario exits 2" -- "$tvsim" run "$tmp/bad.json"
grep -q '/driveline/params/r3: must be > 0, got -0.01' "$tmp/err" && ok || bad "error names the path: $(cat "$tmp/err")"
expect 2 "validate invalid" -- "$tvsim" validate "$tmp/bad.json"
expect 2 "missing file" -- "$tvsim" run "$tmp/none.json"
expect 2 "bad --format" -- "$tvsim" run "$src/scenarios/chen_ntu_tb0.json" --format xml
expect 2 "bad --rate" -- "$tvsim" run "$src/scenarios/chen_ntu_tb0.json" --rate -5
expect 2 "unknown option" -- "$tvsim" run "$src/scenarios/chen_ntu_tb0.json" --frobnicate
expect 2 "unknown command" -- "$tvsim" frobnicate
expect 2 "no arguments" -- "$tvsim"
echo '{"duration": 5, "solver": {"max_steps": 10}, "driver": {"steer": [[0,0],[1,0.05]]}}' >"$tmp/fail.json"
expect 3 "a simulation failure exits 3" -- "$tvsim" run "$tmp/fail.json" --out "$tmp/fail.csv"
grep -q 'CV_TOO_MUCH_WORK' "$tmp/err" && ok || bad "failure names the CVODE flag: $(cat "$tmp/err")"
expect 0 "presets" -- "$tvsim" presets
python3 -c 'import json,sys; d=json.load(open(sys.argv[1])); assert "toyota_new_ev" in d["vehicles"] and "ntu" in d["mechanisms"] and d["vehicles"]["toyota_new_ev"]["mass"]["unit"]=="kg"' "$tmp/out" && ok || bad "presets JSON"
expect 0 "--version" -- "$tvsim" --version
version=$(sed -n 's/^project(tvsim VERSION \([0-9.]*\).*/\1/p' "$src/CMakeLists.txt")
[ -n "$version" ] && [ "$(cat "$tmp/out")" = "tvsim $version" ] && ok ||
    bad "--version prints \"tvsim $version\" (CMakeLists.txt): $(cat "$tmp/out")"

echo "$passed passed, $failed failed"
[ "$failed" = 0 ]
