#!/usr/bin/env bash
# lasercald -n on the simulated cell, driven with lasercalctl over a control
# socket in a temporary dir: a full calibration with progress seen in status,
# calibrate while running refused, several clients at once (one of them
# holding a half-sent line), malformed and oversized lines (ER, the run is not
# disturbed), a second instance refused (exit 2), SIGHUP reload, a
# plane-change pause with continue and abort (dataset kept, idle again),
# SIGTERM during a run (exit 0, dataset kept), systemd notifications.
# Every wait is a bounded loop of short sleeps.
set -u
# svc_test_setup, check, ctl, jfield, state_is, wait_state, start_service, samples
. tests/e2e/service_common.bash
svc_test_setup
rx_pid=
cleanup_extra() { [ -n "$rx_pid" ] && kill "$rx_pid" 2>/dev/null; }
wait_exit() { # pid, max tenths; sets exit_rc
	local i
	exit_rc=
	for ((i = 0; i < $2; i++)); do
		if ! kill -0 "$1" 2>/dev/null; then
			wait "$1"; exit_rc=$?
			return 0
		fi
		sleep 0.1
	done
	return 1
}

# ---- 1. the built-in simulated cell (no -c) ----
check "service starts on the built-in cell" start_service svc1.log
check "first line names the built-in cell" bash -c "head -n 1 svc1.log | grep -q 'built-in simulated cell'"
check "socket mode 0660" test "$(stat -c %a "$SOCK")" = 660
ctl --json status >st0.json
check "idle status: state idle, pose/poses/last_result null" \
	grep -q '"state":"idle".*"pose":null,"poses":null.*"last_result":null' st0.json
check "readable status says idle" bash -c "'$CTL_BIN' --socket '$SOCK' status | grep -q '^state: idle'"
check "lasercalctl with no service: exit 3" bash -c "'$CTL_BIN' --socket '$tmp/nothing' status 2>/dev/null; test \$? -eq 3"
check "lasercalctl unknown command: exit 2" bash -c "'$CTL_BIN' --socket '$SOCK' frobnicate 2>/dev/null; test \$? -eq 2"
check "continue when not paused: exit 1" bash -c "'$CTL_BIN' --socket '$SOCK' continue 2>/dev/null; test \$? -eq 1"
check "abort when idle: exit 1" bash -c "'$CTL_BIN' --socket '$SOCK' abort 2>/dev/null; test \$? -eq 1"
check "verify before any calibration: exit 1, no calibration to verify" \
	bash -c "'$CTL_BIN' --socket '$SOCK' verify >verify0.out 2>&1; [ \$? -eq 1 ] && grep -q 'no calibration to verify' verify0.out"
check "result before any run: exit 1" bash -c "'$CTL_BIN' --socket '$SOCK' result 2>/dev/null; test \$? -eq 1"

# ---- 2. a full calibration, progress polled; other clients meanwhile ----
check "calibrate: exit 0" ctl calibrate
check "calibrate while running: exit 1 (busy)" bash -c "'$CTL_BIN' --socket '$SOCK' calibrate 2>&1 | grep -q busy"
# Garbage while the run is on: every line answered ER, then status still OK.
{
	head -c 5000 /dev/zero | tr '\0' 'x'; echo
	echo bogus
	echo 'status now'
	printf 'sta\001tus\n'
	echo status
} >bad.txt
ctl --raw <bad.txt >bad.out 2>&1
check "oversized line: ER line too long" grep -q '^ER line too long' bad.out
check "unknown command: ER" grep -q "^ER unknown command 'bogus'" bad.out
check "argument to status: ER" grep -q "^ER 'status' takes no argument" bad.out
check "control bytes: ER malformed" grep -q '^ER malformed' bad.out
check "after the garbage: status still answered OK" bash -c "tail -n 1 bad.out | grep -q '^OK {\"state\"'"
check "five replies for five lines" test "$(wc -l <bad.out)" -eq 5
# One client holds a half-sent line while others are served.
(printf 'stat'; sleep 1; printf 'us\n') | ctl --raw >slow.out 2>&1 &
slow_pid=$!
par_ok=1
par_pids=()
for k in 1 2 3 4; do ctl --timeout 2 --json status >par$k.json 2>&1 & par_pids+=($!); done
wait "${par_pids[@]}"
for k in 1 2 3 4; do grep -q '"state"' par$k.json || par_ok=0; done
check "four clients at once while one holds a partial line: all answered" test $par_ok -eq 1
poses=() last=-1 advances=0 seen_running=0
for ((i = 0; i < 600; i++)); do
	j=$(ctl --json status)
	st=$(jfield state <<<"$j")
	[ "$st" = running ] || break
	seen_running=1
	p=$(jfield pose <<<"$j")
	if [ "$p" != null ] && [ -n "$p" ]; then
		[ "$p" -gt "$last" ] && [ "$last" -ge 0 ] && advances=$((advances + 1))
		[ "$p" -lt "$last" ] && echo "     pose went back: $last -> $p"
		last=$p
		[ "$(jfield poses <<<"$j")" = 90 ] || echo "     poses is not 90: $j"
	fi
	sleep 0.05
done
check "status while running: state running seen" test $seen_running -eq 1
check "status while running: pose advanced (seen $advances times, last $last)" test $advances -ge 1
check "the held client got its reply" bash -c "wait_for() { for i in \$(seq 30); do grep -q '^OK' slow.out && return 0; sleep 0.1; done; return 1; }; wait_for"
wait "$slow_pid" 2>/dev/null
wait_state idle 300
ctl --json status >st1.json
check "after the run: idle, last run converged" grep -q '"state":"idle".*"outcome":"converged"' st1.json
res=$(jfield last_result <st1.json)
check "last_result is a file in results/" test -f "$res" -a "$(dirname "$res")" = "$STATE/results"
check "results/current.yaml points to it" test "$(readlink -f "$STATE/results/current.yaml")" = "$(readlink -f "$res")"
check "result file is a version 1 result" grep -q '^lasercal_result: 1' "$res"
ds=$(sed -n 's/.*"last_run":{[^}]*"dataset":"\([^"]*\)".*/\1/p' st1.json)
check "dataset of the run in datasets/ with 90 samples" test "$(samples "$ds")" -eq 90 -a "$(dirname "$ds")" = "$STATE/datasets"
check "result: exit 0, readable" bash -c "'$CTL_BIN' --socket '$SOCK' result | grep -q '^fit: converged'"
check "result --json: the path and rms_px" bash -c "'$CTL_BIN' --socket '$SOCK' --json result | grep -q '\"path\":\"$res\".*\"rms_px\":0\\.'"
check "result --json: the lens model and all its terms (k3 too)" bash -c "'$CTL_BIN' --socket '$SOCK' --json result | grep -q '\"camera\":{\"model\":\"paper\",\"image_size\":\[[0-9]*,[0-9]*\],.*\"p2\":[-0-9.e]*,\"k3\":0},\"camera_in_base\"'"

# ---- 3. a second instance is refused ----
"$LASERCALD" -n --socket "$tmp/ctl2" --state-dir "$STATE" >second.log 2>&1 </dev/null &
second_pid=$!
if wait_exit $second_pid 100; then
	check "second instance: exit 2" test "$exit_rc" -eq 2
else
	kill -KILL $second_pid 2>/dev/null
	check "second instance: exits at once" false
fi
check "second instance: says another one is running" grep -q 'already running' second.log
"$LASERCALD" -n --socket "$SOCK" --state-dir "$STATE" >second2.log 2>&1 </dev/null &
second_pid=$!
wait_exit $second_pid 100 || kill -KILL $second_pid 2>/dev/null
check "second instance on the same socket: refused, the first still answers" ctl status
"$LASERCALD" -n --socket "$SOCK" --state-dir "$tmp/state-other" >second3.log 2>&1 </dev/null &
second_pid=$!
if wait_exit $second_pid 100; then
	check "another state dir on the same socket: exit 2" test "$exit_rc" -eq 2
else
	kill -KILL $second_pid 2>/dev/null
	check "another state dir on the same socket: exits at once" false
fi
check "another state dir on the same socket: says so" grep -q 'already running on this socket' second3.log
check "... and the first keeps its socket" ctl status

# ---- 4. SIGTERM when idle: exit 0, socket removed ----
kill -TERM "$svc_pid"
if wait_exit "$svc_pid" 100; then check "SIGTERM when idle: exit 0" test "$exit_rc" -eq 0; else check "SIGTERM when idle: exits" false; fi
svc_pid=
check "socket removed on exit" test ! -e "$SOCK"

# ---- 5. a config file, SIGHUP reload, plane-change pause: continue, then abort ----
cp "$ROOT/config/sim.yaml" cell.yaml
# systemd's notify protocol, received where python3 is there.
NOTIFY=()
if command -v python3 >/dev/null 2>&1; then
	python3 -c '
import socket, sys, time
s = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM); s.bind(sys.argv[1]); s.settimeout(0.5)
end = time.time() + 120
with open(sys.argv[2], "a") as f:
    while time.time() < end:
        try: f.write(s.recv(4096).decode() + "\n"); f.flush()
        except socket.timeout: pass
' "$tmp/notify" "$tmp/notify.txt" &
	rx_pid=$!
	for ((i = 0; i < 100; i++)); do [ -S "$tmp/notify" ] && break; sleep 0.05; done
	NOTIFY=(env NOTIFY_SOCKET="$tmp/notify" WATCHDOG_USEC=400000)
fi
SOCK_B=$SOCK
"${NOTIFY[@]}" "$LASERCALD" -n -c cell.yaml --socket "$SOCK_B" --state-dir "$STATE" >svc2.log 2>&1 &
svc_pid=$!
for ((i = 0; i < 100; i++)); do ctl status >/dev/null 2>&1 && break; sleep 0.05; done
check "service with -c: names the file" bash -c "head -n 1 svc2.log | grep -q 'using configuration cell.yaml'"
check "restart: the current result is remembered" bash -c "'$CTL_BIN' --socket '$SOCK' --json status | grep -q '\"last_result\":\"$res\"'"
sed -i 's/^  plane_change: stations.*/  plane_change: operator/' cell.yaml
kill -HUP "$svc_pid"
for ((i = 0; i < 50; i++)); do grep -q 'configuration reloaded' svc2.log && break; sleep 0.1; done
check "SIGHUP when idle: configuration reloaded" grep -q 'configuration reloaded from cell.yaml' svc2.log
check "calibrate (operator plane change): exit 0" ctl calibrate
check "pauses at the first plane change" wait_state paused 300
ctl --json status >st2.json
check "paused status: pose 30 of 90, paused_plane 1" grep -q '"pose":30,"poses":90.*"paused_plane":1' st2.json
check "readable status tells what to do" bash -c "'$CTL_BIN' --socket '$SOCK' status | grep -q 'lasercalctl continue'"
check "calibrate while paused: exit 1" bash -c "'$CTL_BIN' --socket '$SOCK' calibrate 2>/dev/null; test \$? -eq 1"
check "continue: exit 0" ctl continue
# Paused again at the second change (pose 60).
for ((i = 0; i < 300; i++)); do
	j=$(ctl --json status)
	[ "$(jfield state <<<"$j")" = paused ] && [ "$(jfield paused_plane <<<"$j")" = 2 ] && break
	sleep 0.1
done
check "paused again at plane pose 2 after 60 poses" bash -c "'$CTL_BIN' --socket '$SOCK' --json status | grep -q '\"pose\":60,.*\"paused_plane\":2'"
ctl --json abort >abort.json
check "abort: exit 0, outcome aborted" grep -q '"outcome":"aborted"' abort.json
ds2=$(jfield dataset <abort.json)
check "abort: dataset on disk with 60 samples" test "$(samples "$ds2")" -eq 60
check "abort: idle again" state_is idle
check "abort: the current result is unchanged" bash -c "'$CTL_BIN' --socket '$SOCK' --json status | grep -q '\"last_result\":\"$res\"'"
# A deferred abort reply keeps the order of replies on one connection.
check "calibrate again: exit 0" ctl calibrate
check "pauses again" wait_state paused 300
printf 'abort\nstatus\n' | ctl --raw >order.out 2>&1
check "abort then status on one connection: replies in order" \
	bash -c "sed -n 1p order.out | grep -q '\"outcome\":\"aborted\"' && sed -n 2p order.out | grep -q '^OK {\"state\":\"idle\"'"

# A run that fails (a pose outside the safety box): state error, then a new run is allowed.
cp cell.yaml cell-good.yaml
sed -i 's/^    max: \[850.0, 450.0, 700.0\]/    max: [850.0, 450.0, 250.0]/' cell.yaml
kill -HUP "$svc_pid"
for ((i = 0; i < 50; i++)); do [ "$(grep -c 'configuration reloaded' svc2.log)" -ge 2 ] && break; sleep 0.1; done
check "calibrate (pose outside the box): exit 0 (started)" ctl calibrate
check "refused plan: state error" wait_state error 100
check "refused plan: last run failed, says why" bash -c "'$CTL_BIN' --socket '$SOCK' --json status | grep -q '\"outcome\":\"failed\",\"message\":\"[^\"]*safety box'"
check "refused plan: readable status shows it" bash -c "'$CTL_BIN' --socket '$SOCK' status | grep -q '^last run: failed'"
cp cell-good.yaml cell.yaml

# ---- 6. SIGTERM during a run: robot stopped, laser off, dataset kept, exit 0 ----
sed -i -e 's/^  plane_change: operator.*/  plane_change: stations/' -e 's/^    motion_time: false.*/    motion_time: true/' cell.yaml
kill -HUP "$svc_pid"
for ((i = 0; i < 50; i++)); do [ "$(grep -c 'configuration reloaded' svc2.log)" -ge 3 ] && break; sleep 0.1; done
check "calibrate (slow arm): exit 0" ctl calibrate
seen=" "
for ((i = 0; i < 300; i++)); do
	p=$(ctl --json status | jfield pose)
	[ -n "$p" ] && [ "$p" != null ] && { [[ $seen == *" $p "* ]] || seen="$seen$p "; [ "$p" -ge 3 ] && break; }
	sleep 0.1
done
check "slow run: status shows the poses advance (seen:$seen)" test "$(wc -w <<<"$seen")" -ge 3 -a "${p:-0}" != null -a "${p:-0}" -ge 3
kill -HUP "$svc_pid"
for ((i = 0; i < 50; i++)); do grep -q 'reloading the configuration when it ends' svc2.log && break; sleep 0.1; done
check "SIGHUP during a run: deferred" grep -q 'reloading the configuration when it ends' svc2.log
kill -TERM "$svc_pid"
if wait_exit "$svc_pid" 150; then check "SIGTERM during a run: exit 0" test "$exit_rc" -eq 0; else check "SIGTERM during a run: exits" false; fi
svc_pid=
ds3=$(ls -d "$STATE"/datasets/* | sort | tail -n 1)
n3=$(samples "$ds3")
check "SIGTERM during a run: dataset kept ($n3 samples in $(basename "$ds3"))" test "$n3" -ge 3 -a "$n3" -lt 90
check "SIGTERM during a run: logged as aborted, dataset named" grep -q 'calibration aborted.*kept in' svc2.log
check "SIGTERM during a run: no new result" test "$(ls "$STATE"/results/*.yaml | grep -cv -e current -e opencv -e camera_info)" -eq 1
if [ -n "$rx_pid" ]; then
	sleep 0.3
	check "notify: READY=1" grep -q '^READY=1' notify.txt
	check "notify: STATUS with the progress" grep -q '^STATUS=calibrating: pose [0-9]* of 90' notify.txt
	check "notify: STATUS when paused" grep -q '^STATUS=paused' notify.txt
	check "notify: WATCHDOG=1 (at half of WATCHDOG_USEC)" test "$(grep -c '^WATCHDOG=1' notify.txt)" -ge 3
	check "notify: RELOADING=1 on SIGHUP" grep -q '^RELOADING=1' notify.txt
	check "notify: STOPPING=1" grep -q '^STOPPING=1' notify.txt
	kill "$rx_pid" 2>/dev/null; rx_pid=
else
	echo "skip - notify checks (no python3)"
fi

checks_done
