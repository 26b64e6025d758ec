#!/usr/bin/env bash
# Stop means stop (issue 14 item 1): a calibration with the robot behind
# build/staubli-emu in real time (--time-scale 1, the issue's reproduction) is
# stopped by SIGTERM and SIGINT (the one-shot `lasercald --calibrate`) and by
# `lasercalctl abort` (the service), over loopback TCP and over a pty, at
# three points: 1 s into a move, while the arm settles after it, and during
# the capture (the laser on, the sim camera's frame_time_s). The assertions
# are on the ORDER of events in the emulator's log, never on a duration:
#   - "STOP received" before "move M reached" (a stop in a move), before the
#     laser is switched on (in the settling), after it (in the capture),
#   - no "DOUT 0 = 1" and no move accepted after the STOP, the laser off last,
#   - nothing recorded after the request: the samples of the poses before the
#     stopped one are kept, with their frames, and no other frame is there.
# A request that a loaded machine sent after the phase it aims at (seen on the
# emulator's clock, through its clock line) is tried again, up to 3 times, then
# that case is skipped and said so; it is not a failure (the test fails when
# no case at all could be aimed). Printed, not asserted: request -> STOP at the emulator, and the
# daemon's STOP round trip (its log), the numbers doc/reliability.md quotes.
set -u
BUILD=${BUILD:-build}
ROOT=$(pwd)
case $BUILD in /*) ;; *) BUILD=$ROOT/$BUILD ;; esac
LASERCALD=$BUILD/lasercald
CTL_BIN=$BUILD/lasercalctl
EMU=$BUILD/staubli-emu
SHIM=$BUILD/tests/pty_shim.so
for b in "$LASERCALD" "$CTL_BIN" "$EMU"; do
	[ -x "$b" ] || { echo "missing $b"; exit 77; }
done
[ -n "${EPOCHREALTIME:-}" ] || { echo "bash without EPOCHREALTIME"; exit 77; }
if [ ! -e "$SHIM" ] || [ "$ROOT/tests/shim/pty_shim.c" -nt "$SHIM" ]; then
	mkdir -p "$(dirname "$SHIM")"
	cc -shared -fPIC -O2 -Wall -Wextra -Werror -o "$SHIM" "$ROOT/tests/shim/pty_shim.c" -ldl ||
		{ echo "FAIL - building the pty shim"; exit 1; }
fi
tmp=$(mktemp -d)
emu_pid= run_pid= svc_pid=
cleanup() {
	[ -n "$run_pid" ] && kill -KILL "$run_pid" 2>/dev/null
	[ -n "$svc_pid" ] && kill -KILL "$svc_pid" 2>/dev/null
	[ -n "$emu_pid" ] && kill "$emu_pid" 2>/dev/null
	[ -n "${KEEP:-}" ] || rm -rf "$tmp"
}
trap cleanup EXIT
[ -n "${KEEP:-}" ] && echo "keeping $tmp"
cd "$tmp" || exit 1
fails=0
check() {
	local what=$1; shift
	if "$@"; then echo "ok   - $what"; else echo "FAIL - $what"; fails=$((fails + 1)); fi
}
SOCK=$tmp/ctl
STATE=$tmp/state
source "$ROOT/tests/e2e/service_common.bash"

SETTLE=0.8      # the emulator's settling time, s
FRAME=0.8       # the sim camera's frame time, s
SCALE=1         # real time: the first move takes ~3 s, a later one ~1 s

# wait_line REGEX FILE: up to 30 s (a loaded machine starts slowly)
wait_line() {
	local i
	for ((i = 0; i < 3000; i++)); do
		grep -Eq -- "$1" "$2" 2>/dev/null && return 0
		sleep 0.01
	done
	return 1
}
# t_of REGEX LOG [FROM]: the emulator time of the first matching line (from line FROM on)
t_of() { sed -n "${3:-1},\$p" "$2" | grep -E -m1 -- "$1" | sed -n 's/^\[ *\([0-9.]*\)\].*/\1/p'; }
# line_of REGEX LOG [FROM]: its line number (0: none)
line_of() {
	local n
	n=$(grep -En -- "$1" "$2" | awk -F: -v f="${3:-1}" '$1 >= f { print $1; exit }')
	echo "${n:-0}"
}
# emu_time REALTIME LOG: that instant on the log's clock
emu_time() {
	sed -n 's/.*clock: at \([0-9.]*\) CLOCK_MONOTONIC [0-9.]* s, CLOCK_REALTIME \([0-9.]*\) s$/\1 \2/p' "$2" |
		awk -v r="$1" '{ printf "%.4f", $1 + (r - $2) }'
}

start_emu() { # transport log
	if [ "$1" = tcp ]; then
		"$EMU" --tcp 127.0.0.1:0 --reach 920 --settle $SETTLE --time-scale $SCALE --log "$2" >emu.out 2>&1 &
	else
		"$EMU" --pty --reach 920 --settle $SETTLE --time-scale $SCALE --log "$2" >emu.out 2>&1 &
	fi
	emu_pid=$!
	wait_line '^(listening|pty) ' emu.out || return 1
	local robot
	if [ "$1" = tcp ]; then
		robot="    transport: tcp\n    host: 127.0.0.1\n    port: $(sed -n 's/^listening .*:\([0-9]*\)$/\1/p' emu.out)"
	else
		robot="    transport: serial\n    device: $(sed -n 's/^pty //p' emu.out)\n    baud: 115200"
	fi
	# config/sim.yaml with the robot behind the emulator; the sim camera with
	# the arm's noise and a frame time
	awk -v opts="$(printf "$robot")" -v frame=$FRAME '
		/^robot:/ { print "robot:\n  driver: staubli\n  options:"; print opts; skip = 1; next }
		skip && /^$/ { skip = 0 }
		skip { next }
		/^camera:/ { cam = 1 }
		cam && /^    seed: 1$/ { print; print "    hand_noise_mm: 0.02\n    hand_noise_deg: 0.005\n    frame_time_s: " frame; cam = 0; next }
		/^  groups: 3$/ { print "  groups: 2"; next }
		{ print }' "$ROOT/config/sim.yaml" >cell.yaml
}
stop_emu() {
	[ -n "$emu_pid" ] && kill "$emu_pid" 2>/dev/null && wait "$emu_pid" 2>/dev/null
	emu_pid=
}

# wait_point POINT MOVE LOG: until the moment to send the request; sets
# bound_end (the emulator time the phase aimed at would end) and phase
wait_point() {
	local m=$2 log=$3 t d at
	wait_line "move $m started" "$log" || return 1
	d=$(sed -n "s/.*move $m started (\([0-9.]*\) s).*/\1/p" "$log" | head -n 1)
	t=$(t_of "move $m started" "$log")
	case $1 in
	moving) sleep "$(awk -v b="$d" 'BEGIN { print (b > 1.6 ? 1 : b / 2) }')"
		bound_end=$(awk -v a="$t" -v b="$d" 'BEGIN { print a + b }')
		phase="move $m reached" ;;
	settle) wait_line "move $m reached" "$log" || return 1
		sleep 0.2; bound_end=$(awk -v a="$(t_of "move $m reached" "$log")" -v s=$SETTLE 'BEGIN { print a + s }')
		phase="the end of the settling" ;;
	capture) wait_line "move $m reached" "$log" || return 1
		at=$(line_of "move $m reached" "$log")
		local i
		for ((i = 0; i < 3000; i++)); do
			[ "$(line_of 'DOUT 0 = 1' "$log" "$at")" -gt 0 ] && break
			sleep 0.01
		done
		sleep 0.2; bound_end=$(awk -v a="$(t_of 'DOUT 0 = 1' "$log" "$at")" -v f=$FRAME 'BEGIN { print a + f }')
		phase="the end of the capture" ;;
	esac
}

table=()
n_case=0
missed=0 aimed=0
# one_case TRANSPORT POINT MOVE REQUEST(TERM|INT|abort) TRY: returns 2 when
# the request came after the phase it aimed at (a loaded machine): try again
one_case() {
	local tr=$1 point=$2 m=$3 req=$4 try=$5 name="$n_case-$1-$2-move$3-$4-$5" pre= dlog
	local log=$name.emu.log
	[ "$tr" = pty ] && pre=$SHIM
	start_emu "$tr" "$log" || { check "$name: emulator up" false; return; }
	rm -rf ds "$STATE"
	if [ "$req" = abort ]; then
		dlog=$name.svc.log
		LD_PRELOAD=$pre start_service "$dlog" -c cell.yaml || { check "$name: service up" false; stop_emu; return; }
		ctl calibrate >/dev/null
	else
		dlog=$name.log
		LD_PRELOAD=$pre "$LASERCALD" --calibrate -c cell.yaml -o result.yaml --dataset ds >"$dlog" 2>&1 </dev/null &
		run_pid=$!
	fi
	local rc ok=1
	if ! wait_point "$point" "$m" "$log"; then
		check "$name: the run reached $point of move $m" false
		ok=0
	fi
	local t_req=$EPOCHREALTIME
	if [ "$req" = abort ]; then
		ctl --json abort >"$name.abort.json"
		check "$name: abort answered, outcome aborted" test "$(jfield outcome <"$name.abort.json")" = aborted
		ds=$(ls -d "$STATE"/datasets/*/ 2>/dev/null | head -n 1)
		stop_service
	else
		kill -"$req" "$run_pid"
		wait "$run_pid"
		rc=$?
		run_pid=
		check "$name: lasercald exits 1 (stopped)" test "$rc" -eq 1
		check "$name: says it was stopped" grep -q 'stopped on request at pose' "$dlog"
		ds=$(ls -d ds/*/ 2>/dev/null | head -n 1)
	fi
	stop_emu
	[ $ok = 1 ] || return
	local treq tstop lat rtt
	treq=$(emu_time "$t_req" "$log")
	if ! awk -v a="$treq" -v b="$bound_end" 'BEGIN { exit !(a < b) }'; then
		echo "     $name: the request came after $phase (this machine is slow)"
		[ "$try" -lt 3 ] && return 2
		# a machine this loaded cannot aim at the phase: not a failure of
		# the daemon; the test fails only when no case could be aimed
		echo "skip - $name: could not send the request before $phase in 3 tries"
		missed=$((missed + 1))
		return
	fi
	aimed=$((aimed + 1))
	tstop=$(t_of 'STOP received' "$log")
	check "$name: the emulator got STOP" test -n "$tstop"
	[ -n "$tstop" ] || return
	lat=$(awk -v a="$treq" -v b="$tstop" 'BEGIN { printf "%.1f", 1000 * (b - a) }')
	# the daemon's own view (its clock): request -> STOP and laser off
	# confirmed, the wait for the request in flight, STOP's round trip
	local told waited
	told=$(sed -n 's/.*stop requested: .* off \([0-9.]*\) ms later.*/\1/p' "$dlog" | head -n 1)
	waited=$(sed -n 's/.*STOP sent \([0-9.]*\) ms after the stop.*/\1/p' "$dlog" | head -n 1)
	rtt=$(sed -n 's/.*STOP sent .* confirmed in \([0-9.]*\) ms.*/\1/p' "$dlog" | head -n 1)
	echo "     $name: request at $treq s, STOP at $tstop s: $lat ms; in the daemon: STOP after ${waited:-?} ms" \
		"(the request in flight), its round trip ${rtt:-?} ms, stop and laser off confirmed ${told:-?} ms after the request"
	table+=("$(printf '%-5s %-8s %4s %-6s %8s ms %8s ms %8s ms %8s ms' "$tr" "$point" "$m" "$req" "$lat" \
		"${waited:-?}" "${rtt:-?}" "${told:-?}")")
	local stop_line reached_line laser_line
	stop_line=$(line_of 'STOP received' "$log")
	reached_line=$(line_of "move $m reached" "$log")
	laser_line=$(line_of 'DOUT 0 = 1' "$log" "${reached_line/#0/1}")
	case $point in
	moving) check "$name: STOP before move $m reached" \
		test "$reached_line" -eq 0 -o "$reached_line" -gt "$stop_line" ;;
	settle) check "$name: STOP after move $m reached, the laser never switched on for it" \
		test "$reached_line" -gt 0 -a "$reached_line" -lt "$stop_line" -a "$laser_line" -eq 0 ;;
	capture) check "$name: STOP after the laser came on for move $m" \
		test "$laser_line" -gt 0 -a "$laser_line" -lt "$stop_line" ;;
	esac
	check "$name: no DOUT 0 = 1 after STOP" \
		bash -c "! sed -n '$stop_line,\$p' '$log' | grep -q 'DOUT 0 = 1'"
	check "$name: no move accepted after STOP" \
		bash -c "! sed -n '$stop_line,\$p' '$log' | grep -q 'move [0-9]* accepted'"
	check "$name: the laser off last" \
		test "$(grep 'DOUT 0 =' "$log" | tail -n 1 | sed 's/.*= //;s/ .*//')" = 0
	# the poses before move m recorded (kept), nothing after: every frame on
	# disk is a kept sample's
	local n_samples n_frames unnamed=0 f
	n_samples=$(grep -c '^  - plane:' "$ds/dataset.yaml" 2>/dev/null)
	n_frames=$(ls "$ds/frames" 2>/dev/null | wc -l)
	for f in $(ls "$ds/frames" 2>/dev/null); do
		grep -q "frames/$f" "$ds/dataset.yaml" || unnamed=$((unnamed + 1))
	done
	check "$name: the dataset kept: $((m - 1)) sample(s) of the poses before (has ${n_samples:-0})" \
		test -n "$ds" -a "${n_samples:-0}" -eq $((m - 1))
	check "$name: no frame recorded after the request ($n_frames frame(s), $unnamed not a kept sample's)" \
		test "$n_frames" -eq $((m - 1)) -a "$unnamed" -eq 0
}

# Each request and each point at least once, both transports; a stop in the
# settling after move 2 shows the first pose's sample kept (later moves are
# too short, ~0.3 s, to aim 1 s into one). ~40 s on 2 idle cores.
# CASES="tcp:capture:1:abort ..." runs those only; under the sanitizers
# (LASERCAL_SAN_QUICK, make check-san) three cases and one sim case.
all_cases="tcp:moving:1:TERM tcp:moving:1:abort tcp:settle:2:INT tcp:capture:1:abort pty:moving:1:INT"
[ -n "${LASERCAL_SAN_QUICK:-}" ] && all_cases="tcp:moving:1:TERM tcp:capture:1:abort pty:moving:1:INT"
for c in ${CASES:-$all_cases}; do
	IFS=: read -r tr point m req <<<"$c"
	n_case=$((n_case + 1))
	for try in 1 2 3; do
		one_case "$tr" "$point" "$m" "$req" $try
		[ $? -eq 2 ] || break
	done
done

# The simulated robot the same way (drivers/robot/sim.c, motion_time): it
# says where a STOP found it; SIGTERM 1 s into the first move (~3 s), and
# SIGINT in the settling after the second (the first pose's sample kept).
sim_case() { # REQUEST POINT(moving|settle)
	local name="sim-$2-$1" rc i
	sed -e 's/^    motion_time: false.*/    motion_time: true/' -e 's/^    settle_s: 0.0$/    settle_s: 1.0/' \
		"$ROOT/config/sim.yaml" >sim.yaml
	rm -rf ds
	"$LASERCALD" --calibrate -c sim.yaml -o result.yaml --dataset ds >"$name.log" 2>&1 </dev/null &
	run_pid=$!
	wait_line 'recording [0-9]* poses' "$name.log" || { check "$name: the run started" false; return; }
	if [ "$2" = settle ]; then
		# the first pose: its move, 1 s settling, the capture; then move 2 (~0.3 s) and 0.5 s of its settling
		for ((i = 0; i < 3000; i++)); do
			[ -n "$(ls ds/*/frames 2>/dev/null)" ] && break
			sleep 0.01
		done
		sleep 0.8
	else
		sleep 1
	fi
	kill -"$1" "$run_pid"
	wait "$run_pid"
	rc=$?
	run_pid=
	local want=$([ "$2" = settle ] && echo 2 || echo 1) kept=$([ "$2" = settle ] && echo 1 || echo 0)
	local ds
	ds=$(ls -d ds/*/ 2>/dev/null | head -n 1)
	check "$name: lasercald exits 1 (stopped)" test "$rc" -eq 1
	check "$name: the sim robot got STOP during move $want" grep -q "sim robot: STOP during move $want," "$name.log"
	check "$name: one STOP" test "$(grep -c 'sim robot: STOP' "$name.log")" -eq 1
	check "$name: the dataset kept: $kept sample(s), as many frames, nothing after" \
		test -n "$ds" -a "$(grep -c '^  - plane:' "$ds/dataset.yaml")" -eq $kept -a "$(ls "$ds/frames" | wc -l)" -eq $kept
	sed -n 's/.*\(stop requested: .*\)/     '"$name"': \1/p' "$name.log"
}
if [ -z "${CASES:-}" ] || [ -n "${SIM:-}" ]; then
	sim_case TERM moving
	[ -n "${LASERCAL_SAN_QUICK:-}" ] || sim_case INT settle
fi

[ -n "${CASES:-}" ] && [ "$CASES" = " " ] ||
	check "at least one emulator case was aimed ($aimed aimed, $missed could not be on this machine)" test "$aimed" -gt 0
echo
echo "request -> STOP at the emulator (its log; the request as the test sent it, so with a signal's"
echo "delivery or lasercalctl's start), and in the daemon: the wait for the request in flight, STOP's"
echo "round trip, request -> STOP and laser off confirmed"
echo "link  point    move req    req->STOP    in flight    STOP rtt    confirmed"
printf '%s\n' "${table[@]}"
[ $fails -eq 0 ] && echo "all stop checks passed" || echo "$fails stop check(s) failed"
[ $fails -eq 0 ]
