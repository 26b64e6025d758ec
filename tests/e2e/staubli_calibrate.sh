#!/usr/bin/env bash
# A whole calibration of the simulated cell (config/sim.yaml) with the robot
# behind staubli-emu, over loopback TCP and over a pty (libserialport through
# tests/shim/pty_shim.c): it converges like the in-process run (same
# positioning errors to 0.01 mm; the link quantises poses to 0.001 mm and
# 0.0001 deg). Then faults in the middle of a run: a lost reply (the run
# still converges), an E-stop and a lost link during motion (the run stops
# with exit 3, STOP and laser off reach the arm, the dataset is kept), and
# SIGTERM to lasercald (exit 1, STOP and laser off, dataset kept). Over TCP,
# the runs cut by the lost link and by SIGKILL are finished with
# `--calibrate --resume` on a fresh emulator: only the poses not recorded are
# moved to, and the result matches the uninterrupted run.
set -u
BUILD=${BUILD:-build}
ROOT=$(pwd)
case $BUILD in /*) ;; *) BUILD=$ROOT/$BUILD ;; esac
LASERCALD=$BUILD/lasercald
EMU=$BUILD/staubli-emu
SHIM=$BUILD/tests/pty_shim.so
for b in "$LASERCALD" "$EMU"; do
	[ -x "$b" ] || { echo "missing $b"; exit 77; }
done
if [ ! -e "$SHIM" ] || [ tests/shim/pty_shim.c -nt "$SHIM" ]; then
	mkdir -p "$(dirname "$SHIM")"
	cc -shared -fPIC -O2 -Wall -Wextra -Werror -o "$SHIM" tests/shim/pty_shim.c -ldl ||
		{ echo "FAIL - building the pty shim"; exit 1; }
fi
tmp=$(mktemp -d)
emu_pid=
trap '[ -n "$emu_pid" ] && kill $emu_pid 2>/dev/null; [ -n "${KEEP:-}" ] || rm -rf "$tmp"' EXIT
source "$ROOT/tests/e2e/calibrate_common.bash"
[ -n "${KEEP:-}" ] && echo "keeping $tmp"
cd "$tmp" || exit 1
below() { pos_errs "$1" | awk -v lim="$2" '{ n++; if ($2 >= lim) bad++ } END { exit !(n == 3 && !bad) }'; }
samples() { grep -c '^  - plane:' "$1"/*/dataset.yaml 2>/dev/null || echo 0; }

# The in-process reference run.
"$LASERCALD" --calibrate -c "$ROOT/config/sim.yaml" -o ref.yaml --dataset ref-ds >ref.log 2>&1 </dev/null
check "in-process reference run converges" test $? -eq 0

# config/sim.yaml with the robot behind the emulator; the simulated camera
# keeps the arm's positioning noise the sim robot would have given it.
make_config() { # out.yaml, robot options (indented 4)...
	local out=$1; shift
	awk -v opts="$(printf '%s\n' "$@")" '
		/^robot:/ { print "robot:\n  driver: staubli\n  options:"; print opts; skip = 1; next }
		skip && /^$/ { skip = 0 }
		skip { next }
		/^camera:/ { cam = 1 }
		cam && /^    seed: 1$/ { print; print "    hand_noise_mm: 0.02\n    hand_noise_deg: 0.005"; cam = 0; next }
		{ print }' "$ROOT/config/sim.yaml" >"$out"
}
# The emulator at its default reach (issue 17 item 5: it fits the built-in plan).
start_emu() { # transport name emu-args...
	local tr=$1 name=$2; shift 2
	[ -n "$emu_pid" ] && kill "$emu_pid" 2>/dev/null && wait "$emu_pid" 2>/dev/null
	local args=(--settle 0.02 --time-scale 20 --log "$name.emu.log" "$@")
	if [ "$tr" = tcp ]; then
		"$EMU" --tcp 127.0.0.1:0 "${args[@]}" >"$name.emu.out" 2>&1 &
	else
		"$EMU" --pty "${args[@]}" >"$name.emu.out" 2>&1 &
	fi
	emu_pid=$!
	for ((i = 0; i < 200; i++)); do
		grep -Eq '^(listening|pty) ' "$name.emu.out" && break
		sleep 0.05
	done
	if [ "$tr" = tcp ]; then
		make_config "$name.yaml" "    transport: tcp" "    host: 127.0.0.1" \
			"    port: $(sed -n 's/^listening .*:\([0-9]*\)$/\1/p' "$name.emu.out")"
	else
		make_config "$name.yaml" "    transport: serial" "    device: $(sed -n 's/^pty //p' "$name.emu.out")" \
			"    baud: 115200"
	fi
}
run() { # transport name
	local pre=
	[ "$1" = pty ] && pre=$SHIM
	LD_PRELOAD=$pre "$LASERCALD" --calibrate -c "$2.yaml" -o "$2.result.yaml" --dataset "$2-ds" \
		>"$2.log" 2>&1 </dev/null
	rc=$?
}
last_laser() { grep 'DOUT 0 =' "$1" | tail -n 1 | sed 's/.*= //;s/ .*//'; }
# the move targets (x y z rx ry rz) an emulator accepted, in order, each once
targets() { sed -n 's/.*move [0-9]* accepted: \([^ ]* [^ ]* [^ ]* [^ ]* [^ ]* [^ ]*\) at .*/\1/p' "$1" | awk '!seen[$0]++'; }
# resume_ok NAME: finish NAME's interrupted run (dataset NAME-ds, emulator
# log NAME.emu.log) on a fresh emulator
resume_ok() {
	local name=$1 ds n
	ds=$(ls -d "$name"-ds/*/ | head -n 1)
	n=$(samples "$name-ds")
	start_emu tcp "$name-resume"
	"$LASERCALD" --calibrate --resume "$ds" -c "$name-resume.yaml" -o "$name-resume.result.yaml" \
		>"$name-resume.log" 2>&1 </dev/null
	rc=$?
	check "$name: --resume finishes the run (exit 0)" test $rc -eq 0 ||
		tail -n 5 "$name-resume.log" | sed 's/^/     | /'
	check "$name: --resume moved only to the $((90 - n)) poses not recorded" \
		test "$(targets "$name-resume.emu.log" | wc -l)" -eq $((90 - n))
	check "$name: --resume moved to none of the $n recorded poses" \
		test -z "$(comm -12 <(targets "$name.emu.log" | head -n "$n" | sort) <(targets "$name-resume.emu.log" | sort))"
	check "$name: dataset complete (90 samples)" test "$(samples "$name-ds")" -eq 90
	check "$name: same positioning errors as the uninterrupted run (0.01 mm)" same_errors "$name-resume.log" tcp-ok.log
}

for tr in tcp pty; do
	start_emu $tr $tr-ok
	run $tr $tr-ok
	check "$tr: calibration over the link converges (exit 0)" test $rc -eq 0
	check "$tr: positioning error < 0.2 mm on every plane" below $tr-ok.log 0.2
	check "$tr: same positioning errors as in-process (0.01 mm)" same_errors $tr-ok.log ref.log
	pos_errs $tr-ok.log | sed "s/^/     $tr plane /"
	check "$tr: 90 samples recorded" test "$(samples $tr-ok-ds)" -eq 90
	# --plan's predicted travel (issue 21) against the emulator's own move
	# durations from pose 1 on (at --time-scale 20: times 20)
	pred=$("$LASERCALD" --plan -c $tr-ok.yaml | sed -n 's/^# predicted robot time: .* (\([0-9.]*\) s travel.*/\1/p')
	emu_travel=$(awk '/move [0-9]+ started/ { if (n++) { d = $0; sub(/.*started \(/, "", d); sub(/ s\).*/, "", d); s += d } }
		END { printf "%.2f", 20 * s }' $tr-ok.emu.log)
	echo "     $tr: predicted travel ${pred:-?} s, the emulator's ${emu_travel} s"
	check "$tr: --plan's predicted travel within 5 % of the emulator's" \
		awk -v p="${pred:-0}" -v e="$emu_travel" 'BEGIN { exit !(e > 0 && p > 0.95 * e && p < 1.05 * e) }'
	check "$tr: laser off at the end" test "$(last_laser $tr-ok.emu.log)" = 0

	start_emu $tr $tr-drop --drop MOVL:40 --corrupt POSE:50 --garbage WAIT:60
	run $tr $tr-drop
	check "$tr: lost reply, corrupted byte, garbage mid-run: still converges" test $rc -eq 0
	check "$tr: ... the retries were answered from the cache" test "$(grep -c 'answered from cache' $tr-drop.emu.log)" -ge 2
	check "$tr: ... and the same result as without faults" same_errors $tr-drop.log $tr-ok.log

	start_emu $tr $tr-estop --estop 30
	run $tr $tr-estop
	check "$tr: E-stop at move 30: run stops (exit 3)" test $rc -eq 3
	check "$tr: E-stop: dataset kept (poses before it)" test "$(samples $tr-estop-ds)" -ge 20
	check "$tr: E-stop: STOP and laser off sent after it" bash -c \
		"sed -n '/E-STOP engaged/,\$p' $tr-estop.emu.log | grep -q 'STOP received' && [ \"\$(grep 'DOUT 0 =' $tr-estop.emu.log | tail -n 1 | sed 's/.*= //;s/ .*//')\" = 0 ]"
	check "$tr: E-stop: no result file" test ! -e $tr-estop.result.yaml

	start_emu $tr $tr-term
	pre=
	[ $tr = pty ] && pre=$SHIM
	LD_PRELOAD=$pre "$LASERCALD" --calibrate -c $tr-term.yaml -o $tr-term.result.yaml --dataset $tr-term-ds \
		>$tr-term.log 2>&1 </dev/null &
	lpid=$!
	for ((i = 0; i < 200; i++)); do
		grep -q 'move 20 accepted' $tr-term.emu.log 2>/dev/null && break
		sleep 0.05
	done
	kill -TERM $lpid
	wait $lpid
	rc=$?
	check "$tr: SIGTERM mid-run: run stops (exit 1)" test $rc -eq 1 ||
		{ echo "     exit $rc"; tail -n 5 $tr-term.log $tr-term.emu.log | sed 's/^/     | /'; }
	check "$tr: SIGTERM: STOP and laser off reached the arm" bash -c \
		"grep -q 'STOP received' $tr-term.emu.log && [ \"\$(grep 'DOUT 0 =' $tr-term.emu.log | tail -n 1 | sed 's/.*= //;s/ .*//')\" = 0 ]"
	check "$tr: SIGTERM: dataset kept" test "$(samples $tr-term-ds)" -ge 15

	silent=
	[ $tr = pty ] && silent=:5
	start_emu $tr $tr-disc --disconnect MOVL:30$silent
	run $tr $tr-disc
	check "$tr: link lost during motion: clean stop (exit 3)" test $rc -eq 3
	check "$tr: link lost: reconnected, STOP and laser off reached the arm" bash -c \
		"sed -n '/fault: /,\$p' $tr-disc.emu.log | grep -q 'STOP received' && [ \"\$(grep 'DOUT 0 =' $tr-disc.emu.log | tail -n 1 | sed 's/.*= //;s/ .*//')\" = 0 ]"
	check "$tr: link lost: dataset kept" test "$(samples $tr-disc-ds)" -ge 20
	grep -m1 -E 'lost during motion' $tr-disc.log | sed 's/^/     /'
	[ $tr = tcp ] || continue
	resume_ok tcp-disc

	start_emu tcp tcp-kill
	"$LASERCALD" --calibrate -c tcp-kill.yaml -o tcp-kill.result.yaml --dataset tcp-kill-ds >tcp-kill.log 2>&1 </dev/null &
	lpid=$!
	for ((i = 0; i < 400; i++)); do
		grep -q 'move 40 accepted' tcp-kill.emu.log 2>/dev/null && break
		sleep 0.05
	done
	kill -KILL $lpid
	wait $lpid
	check "tcp: SIGKILL mid-run: killed (exit 137)" test $? -eq 137
	check "tcp: SIGKILL: no result file" test ! -e tcp-kill.result.yaml
	resume_ok tcp-kill
done

echo
[ $fails -eq 0 ] && echo "all staubli calibration checks passed" || echo "$fails staubli calibration checks failed"
[ $fails -eq 0 ]
