#!/usr/bin/env bash
# Verify (issue 7) on the simulated cell: a fresh calibration passes the check
# and a camera moved after the calibration (the sim camera's true pose shifted
# by 2 mm through its `camera: {t}` override) is flagged, both one-shot
# (`lasercald --verify`, exit 0 / 1, verify.yaml next to the dataset) and
# through the service with lasercalctl in a temporary state dir (readable and
# --json, exit 0 / 1, the verify's dataset kept under STATE/verify, status
# shows it); verify without a calibration or during a run is refused.
# Every wait is a bounded loop of short sleeps.
set -u
BUILD=${BUILD:-build}
ROOT=$(pwd)
case $BUILD in /*) ;; *) BUILD=$ROOT/$BUILD ;; esac
LASERCALD=$BUILD/lasercald
CTL_BIN=$BUILD/lasercalctl
for b in "$LASERCALD" "$CTL_BIN"; do
	[ -x "$b" ] || { echo "missing $b"; exit 77; }
done
tmp=$(mktemp -d)
svc_pid=
cleanup() {
	[ -n "$svc_pid" ] && kill -KILL "$svc_pid" 2>/dev/null
	[ -n "${KEEP:-}" ] || rm -rf "$tmp"
}
trap cleanup EXIT
[ -n "${KEEP:-}" ] && echo "keeping $tmp"
fails=0
check() {
	local what=$1; shift
	if "$@"; then echo "ok   - $what"; else echo "FAIL - $what"; fails=$((fails + 1)); fi
}
SOCK=$tmp/ctl
STATE=$tmp/state
. "$ROOT/tests/e2e/service_common.bash"

# The built-in simulated cell as a file, with a verify section; the shifted
# copy moves the true camera 2 mm along x after the calibration.
{ cat "$ROOT/config/sim.yaml"; printf 'verify:\n  poses: 6\n  drift_px: 1.0\n  drift_mm: 0.5\n'; } >"$tmp/cell.yaml"
sed 's/^      k2: 0.05$/&\n      t: [512.0, 151.0, 430.0]          # the true camera moved +2 mm in x/' \
	"$tmp/cell.yaml" >"$tmp/shifted.yaml"
check "the shifted config moves the sim camera's true position" grep -q '^      t: \[512.0, 151.0, 430.0\]' "$tmp/shifted.yaml"
check "both configs are valid" bash -c "'$LASERCALD' --check-config -c '$tmp/cell.yaml' >/dev/null &&
	'$LASERCALD' --check-config -c '$tmp/shifted.yaml' >/dev/null"
{ cat "$ROOT/config/sim.yaml"; printf 'verify:\n  poses: 0\n'; } >"$tmp/bad-verify.yaml"
"$LASERCALD" --check-config -c "$tmp/bad-verify.yaml" >"$tmp/bad.out" 2>&1
check "verify.poses 0 is a config error naming the key (exit 2)" \
	bash -c "[ $? -eq 2 ] && grep -q \"key 'verify.poses'\" '$tmp/bad.out'"

# ---- 1. one-shot ----
cd "$tmp" || exit 1
"$LASERCALD" --verify -c cell.yaml --result none.yaml --dataset v0 >v0.out 2>&1
check "one-shot verify without a calibration: exit 4 naming the file" \
	bash -c "[ $? -eq 4 ] && grep -q 'none.yaml: no calibration to verify' v0.out"
"$LASERCALD" --calibrate -q -c cell.yaml -o cal.yaml --dataset cal-ds >cal.out 2>&1
check "fresh calibration converges" test $? -eq 0 -a -s cal.yaml

sum0=$(md5sum <cal.yaml)
ls0=$(ls)
"$LASERCALD" --verify -c cell.yaml --result cal.yaml --dataset v1 >v1.out 2>&1
rc=$?
sed 's/^/     | /' v1.out | grep -E 'RMS|pass|drift'
check "one-shot verify against the fresh calibration: exit 0, pass" bash -c "[ $rc -eq 0 ] && grep -q '^pass: ' v1.out"
vds=$(ls -d v1/*/ 2>/dev/null | head -n 1)
check "one-shot verify: dataset of 6 poses kept" test "$(samples "$vds")" -eq 6
check "one-shot verify: verify.yaml says pass" grep -q '^outcome: pass$' "$vds/verify.yaml"
check "one-shot verify: no result or report written (only the verify dataset dir and its output)" \
	test "$(ls | tr '\n' ' ')" = "$(echo $ls0 v1 v1.out | tr ' ' '\n' | sort | tr '\n' ' ')" -a \
	"$(ls "$vds" | grep -c -e result -e '\.png$' -e opencv -e pose.txt)" -eq 0
check "one-shot verify: the calibration untouched" test "$(md5sum <cal.yaml)" = "$sum0" -a ! -e cal.yaml.prev
rms1=$(sed -n 's/^rms_px: //p' "$vds/verify.yaml")

"$LASERCALD" --verify -c shifted.yaml --result cal.yaml --dataset v2 >v2.out 2>&1
rc=$?
sed 's/^/     | /' v2.out | grep -E 'RMS|pass|drift'
check "one-shot verify with the camera moved 2 mm: exit 1, drift" bash -c "[ $rc -eq 1 ] && grep -q '^drift: ' v2.out"
vds2=$(ls -d v2/*/ 2>/dev/null | head -n 1)
check "one-shot drift: verify.yaml says drift, dataset kept" \
	bash -c "grep -q '^outcome: drift$' '$vds2/verify.yaml' && [ \$(grep -c '^  - plane:' '$vds2/dataset.yaml') -ge 3 ]"
rms2=$(sed -n 's/^rms_px: //p' "$vds2/verify.yaml")
rmm2=$(sed -n 's/^rms_mm: //p' "$vds2/verify.yaml")
echo "     residual RMS: fresh $rms1 px, camera moved 2 mm $rms2 px ($rmm2 mm in the plane)"
check "the moved camera's residual is several times the fresh one" awk -v a="$rms1" -v b="$rms2" 'BEGIN { exit !(b > 4 * a) }'
check "the moved camera's plane error is a fair part of the 2 mm" awk -v m="$rmm2" 'BEGIN { exit !(m > 0.3 && m < 3) }'

# ---- 2. the service and lasercalctl ----
cp cell.yaml svc.yaml
check "service up" start_service svc.log -c svc.yaml
ctl verify >nocal.out 2>&1
check "verify before any calibration: exit 1, 'no calibration'" bash -c "[ $? -eq 1 ] && grep -q 'no calibration to verify' nocal.out"
check "calibrate starts" ctl calibrate >/dev/null
ctl verify >busy.out 2>&1
check "verify during a calibration: exit 1, busy" bash -c "[ $? -eq 1 ] && grep -q 'busy' busy.out"
wait_state idle 600
res=$(ctl --json status | jfield last_result)
check "calibration converged: a current result" test -s "$res"

ctl verify >sv1.out 2>&1
rc=$?
sed 's/^/     | /' sv1.out
check "lasercalctl verify on the fresh calibration: exit 0, pass" bash -c "[ $rc -eq 0 ] && grep -q '^verify: pass' sv1.out"
ctl --json status >st1.json
lv=$(sed -n 's/.*"last_verify":{\([^}]*\)}.*/\1/p' st1.json)
check "status: last_verify pass with its figures" bash -c "echo '{$lv}' | grep -q '\"outcome\":\"pass\"' &&
	echo '{$lv}' | grep -q '\"rms_px\":[0-9]'"
check "status: last_run is the verify" grep -q '"kind":"verify"' st1.json
check "status: idle, the current result unchanged" \
	test "$(jfield state <st1.json)" = idle -a "$(jfield last_result <st1.json)" = "$res"
sds=$(echo "{$lv}" | jfield dataset)
check "service verify: dataset under STATE/verify with 6 samples and verify.yaml" \
	bash -c "case '$sds' in '$STATE'/verify/*) ;; *) exit 1 ;; esac && [ \$(grep -c '^  - plane:' '$sds/dataset.yaml') -eq 6 ] &&
	grep -q '^outcome: pass$' '$sds/verify.yaml'"

# the camera moves: the service reloads the config (SIGHUP) and verifies again
cp shifted.yaml svc.yaml
kill -HUP "$svc_pid"
for ((i = 0; i < 50; i++)); do grep -q 'configuration reloaded' svc.log && break; sleep 0.1; done
ctl --json verify >sv2.json 2>sv2.err
rc=$?
sed 's/^/     | /' sv2.json
check "lasercalctl --json verify with the camera moved: exit 1, outcome drift" \
	test $rc -eq 1 -a "$(jfield outcome <sv2.json)" = drift -a "$(jfield drift <sv2.json)" = true
check "the drift reply names the limit exceeded" grep -q 'verify.drift_' sv2.json
ctl status >st2.out
sed 's/^/     | /' st2.out
check "readable status shows the last verify flagged drift" grep -q '^last verify (.*): drift' st2.out
check "the service is idle again" state_is idle
# the camera is put back: the next check passes again
cp cell.yaml svc.yaml
kill -HUP "$svc_pid"
for ((i = 0; i < 50; i++)); do [ "$(grep -c 'configuration reloaded' svc.log)" -ge 2 ] && break; sleep 0.1; done
ctl verify >sv3.out 2>&1
check "camera back in place: lasercalctl verify passes again (exit 0)" bash -c "[ $? -eq 0 ] && grep -q '^verify: pass' sv3.out"
check "every verify's dataset is kept" test "$(ls -d "$STATE"/verify/*/ | wc -l)" -eq 3
check "the log names the verdict" grep -q 'verify of .*: drift' svc.log

stop_service
check "SIGTERM: the service exits 0" test "$exit_rc" = 0
[ $fails -eq 0 ] && echo "all checks passed" || echo "$fails check(s) failed"
[ $fails -eq 0 ]
