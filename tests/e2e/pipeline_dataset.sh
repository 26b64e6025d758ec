#!/usr/bin/env bash
# Issue 21 item 1: the pipelined run (plan.pipeline, the default: the next
# move starts once a pose's frames are taken, detection and writes while the
# arm moves) records the same dataset as the run that judges each pose before
# the next move. In process (the sim robot): byte for byte. With the arm
# behind staubli-emu over TCP: the same poses in the same order, the same hand
# poses, every stripe centre within 0.05 px. A pipelined run killed (SIGKILL)
# mid-run and finished with --resume has every pose once and the same
# samples. lasercald prints how long the arm waited for it per pose. ~30 s.
set -u
BUILD=${BUILD:-build}
ROOT=$(pwd)
case $BUILD in /*) ;; *) BUILD=$ROOT/$BUILD ;; esac
LASERCALD=$BUILD/lasercald
EMU=$BUILD/staubli-emu
for b in "$LASERCALD" "$EMU"; do
	[ -x "$b" ] || { echo "missing $b"; exit 77; }
done
tmp=$(mktemp -d)
emu_pid=
stop_emu() { [ -n "$emu_pid" ] && kill "$emu_pid" 2>/dev/null && wait "$emu_pid" 2>/dev/null; emu_pid=; }
trap 'stop_emu; [ -n "${KEEP:-}" ] || rm -rf "$tmp"' EXIT
source "$ROOT/tests/e2e/calibrate_common.bash"
cd "$tmp" || exit 1

# config/sim.yaml with plan.pipeline set, and the robot section replaced when
# options are given (robot behind the emulator; the sim camera keeps the
# arm's positioning noise)
make_config() { # out.yaml pipeline [robot option lines...]
	local out=$1 pipe=$2; shift 2
	awk -v pipe="$pipe" -v opts="$(printf '%s\n' "$@")" -v emu=$# '
		/^plan:/ { print; print "  pipeline: " pipe; next }
		emu && /^robot:/ { print "robot:\n  driver: staubli\n  options:"; print opts; skip = 1; next }
		skip && /^$/ { skip = 0 }
		skip { next }
		emu && /^camera:/ { cam = 1 }
		cam && /^    seed: 1$/ { print; print "    hand_noise_mm: 0.02\n    hand_noise_deg: 0.005"; cam = 0; next }
		{ print }' "$ROOT/config/sim.yaml" >"$out"
}
start_emu() { # name
	stop_emu
	"$EMU" --tcp 127.0.0.1:0 --settle 0.02 --time-scale 20 --log "$1.emu.log" >"$1.emu.out" 2>&1 &
	emu_pid=$!
	for ((i = 0; i < 200; i++)); do grep -qs '^listening ' "$1.emu.out" && break; sleep 0.05; done
	port=$(sed -n 's/^listening .*:\([0-9]*\)$/\1/p' "$1.emu.out")
}
calibrate() { # name [--resume DIR]
	local name=$1; shift
	"$LASERCALD" --calibrate -c "$name.yaml" -o "$name.result.yaml" --dataset "$name-ds" "$@" >"$name.log" 2>&1 </dev/null
}
dataset() { ls -d "$1"-ds/*/ | head -n 1; }
# one line per sample: plane group direction step, hand_t, the centres
samples() {
	awk '/^  - plane:/ { if (k != "") print k, t, p; k = $3; t = ""; p = "" }
	     /^    (group|direction|step):/ { k = k "/" $2 }
	     /^    hand_t:/ { t = $0 }
	     /^    points:/ { p = $0 }
	     END { if (k != "") print k, t, p }' "$1/dataset.yaml" | sed 's/  */ /g'
}
# the same poses in the same order, the same hand poses, centres within tol px
same_samples() { # dir_a dir_b tol
	paste -d '\n' <(samples "$1") <(samples "$2") | awk -v tol="$3" '
		NR % 2 == 1 { a = $0; next }
		{ n++
		  split(a, x, " "); split($0, y, " ")
		  if (x[1] != y[1]) { bad++; print "     sample " n ": pose " x[1] " against " y[1]; next }
		  ta = a; sub(/ points:.*/, "", ta); tb = $0; sub(/ points:.*/, "", tb)
		  if (ta != tb) { bad++; print "     sample " n " (" x[1] "): hand poses differ"; next }
		  pa = a; sub(/.* points: /, "", pa); pb = $0; sub(/.* points: /, "", pb)
		  gsub(/[][,]/, " ", pa); gsub(/[][,]/, " ", pb)
		  na = split(pa, u, " "); nb = split(pb, v, " ")
		  if (na != nb) { bad++; print "     sample " n " (" x[1] "): " na / 2 " against " nb / 2 " centres"; next }
		  for (i = 1; i <= na; i++) { d = u[i] - v[i]; if (d < 0) d = -d; if (d > worst) worst = d }
		}
		END { printf "     %d samples compared, largest centre difference %.4f px\n", n, worst
		      exit !(n > 0 && !bad && worst <= tol) }'
}

# in process: the sim robot, byte for byte
make_config sim-seq.yaml false
make_config sim-pipe.yaml true
calibrate sim-seq
check "in process, each pose judged before the next move: converges (exit 0)" test $? -eq 0
calibrate sim-pipe
check "in process, pipelined: converges (exit 0)" test $? -eq 0
check "... the same dataset.yaml byte for byte" cmp -s "$(dataset sim-seq)/dataset.yaml" "$(dataset sim-pipe)/dataset.yaml"
check "... the same positioning errors" same_errors sim-seq.log sim-pipe.log
check "... it says how long the arm waited for it" grep -Eq '^robot: .* it waited for lasercald [0-9.]+ ms a pose' sim-pipe.log
# judged while the arm moved: all but the run's first pose and each plane's last (3 planes)
judged_moving() { sed -n 's/^robot: .*; \([0-9]*\) poses judged while it moved.*/\1/p' "$1"; }
check "... 86 of the 90 poses judged while the arm moved (not the first, nor a plane's last)" \
	test "$(judged_moving sim-pipe.log)" = 86
check "... none with plan.pipeline: false" test "$(judged_moving sim-seq.log)" = 0

# behind the emulator
for mode in seq pipe; do
	start_emu emu-$mode
	make_config emu-$mode.yaml "$([ $mode = pipe ] && echo true || echo false)" "    transport: tcp" \
		"    host: 127.0.0.1" "    port: $port"
	calibrate emu-$mode
	check "staubli-emu, $mode: converges (exit 0)" test $? -eq 0
done
check "staubli-emu: the pipelined run's samples are the other's (poses, order, hand poses; centres within 0.05 px)" \
	same_samples "$(dataset emu-seq)" "$(dataset emu-pipe)" 0.05
check "... the same positioning errors" same_errors emu-seq.log emu-pipe.log
check "... 86 poses judged while the arm moved, against none" \
	test "$(judged_moving emu-pipe.log)/$(judged_moving emu-seq.log)" = 86/0
grep '^robot: ' emu-seq.log emu-pipe.log | sed 's/^/     /'

# SIGKILL mid-run, then --resume
start_emu kill
make_config kill.yaml true "    transport: tcp" "    host: 127.0.0.1" "    port: $port"
# lasercald itself, not a subshell running it, is killed
"$LASERCALD" --calibrate -c kill.yaml -o kill.result.yaml --dataset kill-ds >kill.log 2>&1 </dev/null &
lpid=$!
for ((i = 0; i < 400; i++)); do
	grep -q 'move 40 accepted' kill.emu.log 2>/dev/null && break
	sleep 0.05
done
kill -KILL $lpid
wait $lpid
check "pipelined, SIGKILL mid-run: killed (exit 137)" test $? -eq 137
kept=$(dataset kill)
n_kept=$(grep -c '^  - plane:' "$kept/dataset.yaml")
check "... the dataset kept its samples ($n_kept)" test "$n_kept" -ge 30
start_emu kill-resume
make_config kill.yaml true "    transport: tcp" "    host: 127.0.0.1" "    port: $port"
calibrate kill --resume "$kept"
check "--resume finishes it (exit 0)" test $? -eq 0
grep -m1 'recorded already' kill.log | sed 's/^/     /'
check "... only the poses not recorded are moved to" \
	test "$(grep -c 'move [0-9]* accepted' kill-resume.emu.log)" -eq $((90 - n_kept))
check "... every pose once: 90 samples" test "$(grep -c '^  - plane:' "$kept/dataset.yaml")" -eq 90
check "... the same poses as the uninterrupted run" \
	cmp -s <(samples "$kept" | awk '{ print $1 }' | sort) <(samples "$(dataset emu-pipe)" | awk '{ print $1 }' | sort)
check "... the same positioning errors" same_errors emu-pipe.log kill.log

echo
[ $fails -eq 0 ] && echo "all pipeline dataset checks passed" || echo "$fails pipeline dataset checks failed"
[ $fails -eq 0 ]
