#!/usr/bin/env bash
# Faults end to end on the simulated cell (config/sim.yaml), one case per row
# of the table below, each printed with what happened: the camera lost mid-run,
# the disk full while the dataset is recorded and while the result is
# written, SIGKILL after k poses and inside a sample's write. For each: the
# exit code and message, the dataset recorded so far loads (`--solve` reads
# it), the previous result is byte-for-byte what it was and still loads, no
# half-written result or temporary is left (a disk too small for the run's
# frames is refused before the first move), and `--calibrate --resume` then
# finishes the run without repeating the recorded poses, with the same
# positioning errors as an uninterrupted run (0.01 mm; the arm errors of the
# simulated cell are keyed on the pose, the pixel noise is not). The robot
# link lost mid-run, and SIGKILL with the robot behind the emulator, are in
# staubli_calibrate.sh. Disk full uses a small tmpfs (root, or an
# unprivileged user+mount namespace); without either those rows are skipped
# (printed) and the rest still runs.
set -u
BUILD=${BUILD:-build}
ROOT=$(pwd)
case $BUILD in /*) ;; *) BUILD=$ROOT/$BUILD ;; esac
LASERCALD=$BUILD/lasercald
CONFIG=$ROOT/config/sim.yaml
[ -x "$LASERCALD" ] || { echo "missing $LASERCALD"; exit 77; }
tmp=$(mktemp -d)
mounts=()
cleanup() {
	for m in "${mounts[@]}"; do umount "$m" 2>/dev/null; done
	[ -n "${KEEP:-}" ] || rm -rf "$tmp"
}
trap cleanup EXIT
source "$ROOT/tests/e2e/calibrate_common.bash"
[ -n "${KEEP:-}" ] && echo "keeping $tmp"
cd "$tmp" || exit 1
samples() { local n; n=$(grep -c '^  - plane:' "$1"/dataset.yaml 2>/dev/null); echo "${n:-0}"; }
# every (plane, group, direction, step) of the dataset once
unique_poses() {
	awk '/^  - plane:/ { k = $3 } /^    group:/ { k = k " " $2 } /^    direction:/ { k = k " " $2 }
	     /^    step:/ { k = k " " $2; if (seen[k]++) dup++; n++ } END { exit !(n > 0 && !dup) }' "$1/dataset.yaml"
}
the_ds() { ls -d "$1"/*/ 2>/dev/null | head -n 1 | sed 's#/$##'; }
calibrate() { # log, args...
	local log=$1; shift
	"$LASERCALD" --calibrate "$@" >"$log" 2>&1 </dev/null
	rc=$?
}
# A result another run wrote before: it must stay valid whatever happens.
prev_result() { cp ref.yaml "$1" && cp "$1" "$1.orig"; }
prev_intact() { # path: byte for byte the result written before, no temporary beside it
	cmp -s "$1" "$1.orig" && [ ! -e "$1.tmp" ] && grep -q '^lasercal_result: 1' "$1"
}
# The dataset of an interrupted run still loads: --solve reads it (a part of
# the plan may not determine the calibration: then it says so, and no reader
# error "DIR/dataset.yaml:LINE: ..." comes). --resume then counts its samples.
loads() { # dir
	"$LASERCALD" --solve "$1" -o "$tmp/loads.yaml" --no-report >loads.log 2>&1
	local r=$?
	[ $r -eq 0 ] && return 0
	if grep -q 'dataset.yaml' loads.log || ! grep -Eq 'cannot determine the calibration|did not converge' loads.log; then
		echo "     --solve exit $r"
		tail -n 3 loads.log | sed 's/^/     | /'
		return 1
	fi
}
# The dataset without its last sample (cut at that sample's first line) loads.
loads_before_last() { # dir
	local cut=$tmp/cut-ds
	rm -rf "$cut" && cp -r "$1" "$cut"
	head -c "$(grep -b '^  - plane:' "$1/dataset.yaml" | tail -n 1 | cut -d: -f1)" "$1/dataset.yaml" >"$cut/dataset.yaml"
	loads "$cut"
}
# The dataset loads, or all of it but a last sample torn inside its write;
# whole: its whole samples.
loads_whole() { # dir
	whole=$(samples "$1")
	loads "$1" >/dev/null && return 0
	whole=$((whole - 1))
	echo "     the last sample is torn: $whole whole samples"
	loads_before_last "$1"
}
# resume_ok NAME DIR [BEFORE]: finish the run; checks exit 0, that only the
# 90 - BEFORE poses not recorded (default: the samples in DIR) were run, 90
# unique poses, the same errors as the reference
resume_ok() {
	local name=$1 dir=$2 before=${3:-$(samples "$2")}
	calibrate "$name.resume.log" --resume "$dir" -c "$CONFIG" -o "$name.resumed.yaml"
	check "$name: --resume finishes the run (exit 0)" test $rc -eq 0 ||
		tail -n 8 "$name.resume.log" | sed 's/^/     | /'
	check "$name: --resume recorded only the $((90 - before)) missing poses" \
		grep -q "resumed: $before poses were recorded before the interruption, $((90 - before)) recorded now" \
		"$name.resume.log"
	check "$name: dataset complete, no pose twice (90 samples)" \
		bash -c "[ $(samples "$dir") -eq 90 ] && $(declare -f unique_poses); unique_poses '$dir'"
	check "$name: same positioning errors as the uninterrupted run (0.01 mm)" same_errors "$name.resume.log" ref.log
	pos_errs "$name.resume.log" | sed "s/^/     resumed plane /"
}
table=()
row() { table+=("$(printf '%-34s %-5s %s' "$1" "$2" "$3")"); }

# The uninterrupted reference run.
calibrate ref.log -c "$CONFIG" -o ref.yaml --dataset ref-ds
check "reference run converges (exit 0)" test $rc -eq 0
pos_errs ref.log | sed 's/^/     reference plane /'

# -- camera lost after 50 frames (the sim camera's fail_after_frames: the
#    error a vanished V4L2 device gives); the camera is back for --resume.
awk '{ print } /^    bits: 8$/ { print "    fail_after_frames: 50" }' "$CONFIG" >camlost.yaml
prev_result camlost.result.yaml
calibrate camlost.log -c camlost.yaml -o camlost.result.yaml --dataset camlost-ds
ds=$(the_ds camlost-ds)
check "camera lost: exit 3" test $rc -eq 3
check "camera lost: message names the device loss" grep -q 'camera: sim camera: device lost' camlost.log
check "camera lost: the previous result is intact and loads" prev_intact camlost.result.yaml
n=$(samples "$ds")
check "camera lost: dataset kept, $n samples, loads" loads "$ds"
row "camera lost after 50 frames" $rc "$(grep -m1 -o 'camera: sim camera: device lost[^;]*' camlost.log)"
resume_ok camlost "$ds"

# -- SIGKILL after k poses (the kill lands between or inside writes).
for k in 12 47; do
	"$LASERCALD" --calibrate -c "$CONFIG" -o kill$k.result.yaml --dataset kill$k-ds >kill$k.log 2>&1 </dev/null &
	pid=$!
	for ((i = 0; i < 1200; i++)); do
		[ "$(samples "$(the_ds kill$k-ds)")" -ge $k ] && break
		sleep 0.05
	done
	kill -KILL $pid
	wait $pid
	rc=$?
	ds=$(the_ds kill$k-ds)
	n=$(samples "$ds")
	check "SIGKILL after $k poses: killed (exit 137)" test $rc -eq 137
	check "SIGKILL after $k poses: no result, no temporary" bash -c "! ls kill$k.result.yaml* 2>/dev/null | grep -q ."
	# A sample (~20 KB) is one write() of several pages: a kill inside it
	# leaves that last sample torn, which --solve refuses and --resume cuts.
	# Everything before it must be whole either way.
	check "SIGKILL after $k poses: dataset loads ($n samples), or all but a last sample torn in its write" \
		loads_whole "$ds"
	row "SIGKILL after $k poses" $rc "dataset of $whole whole samples loads; resumed"
	resume_ok kill$k "$ds" $whole
	[ $whole -eq $n ] ||
		check "kill$k: --resume said it cut the torn sample" grep -q 'last sample was torn by the crash' kill$k.resume.log
done

# -- --resume with a configuration that plans otherwise: refused before anything moves
sed 's/^  groups: 3$/  groups: 2/' "$CONFIG" >otherplan.yaml
calibrate otherplan.log --resume "$(the_ds kill12-ds)" -c otherplan.yaml -o otherplan.result.yaml
check "--resume with another plan: refused (exit 2)" test $rc -eq 2
check "--resume with another plan: says so" grep -q 'cannot resume: the dataset was recorded for another plan' otherplan.log
check "--resume with another plan: dataset untouched (90 samples)" test "$(samples "$(the_ds kill12-ds)")" -eq 90
row "--resume with another plan" $rc "refused: recorded for another plan (both fingerprints shown)"

# -- SIGKILL inside the write of a sample: a recorded run whose dataset.yaml
#    ends 200 bytes into sample 40, as a crash inside that write() leaves it.
cp -r "$(the_ds ref-ds)" torn-ds
head -c "$(( $(grep -b '^  - plane:' "$(the_ds ref-ds)/dataset.yaml" | sed -n 41p | cut -d: -f1) + 200 ))" \
	"$(the_ds ref-ds)/dataset.yaml" >torn-ds/dataset.yaml
check "torn write: the dataset as left does not load" bash -c "! '$LASERCALD' --solve torn-ds -o x.yaml --no-report >/dev/null 2>&1"
resume_ok torn torn-ds 40
check "torn write: --resume said it cut the torn sample" grep -q 'last sample was torn by the crash' torn.resume.log
row "SIGKILL inside a sample's write" 0 "torn sample cut by --resume, re-recorded"

# -- disk full: a small tmpfs (root, or an unprivileged user+mount namespace).
mount_tmpfs() { # dir size
	mkdir -p "$1"
	if [ "$(id -u)" = 0 ] && mount -t tmpfs -o "size=$2" tmpfs "$1" 2>/dev/null; then
		mounts+=("$1")
		return 0
	fi
	return 1
}
if mount_tmpfs full1 24m; then
	# too small for the run's frames (24 MB hold about a third): refused
	# before the first move, nothing recorded
	calibrate small.log -c "$CONFIG" -o small-result.yaml --dataset full1
	check "disk too small for the run: exit 4" test $rc -eq 4
	check "disk too small for the run: refused before the robot moves, both sizes shown" \
		grep -Eq "full1/?[^ ]*: [0-9.]+ MiB free, but the run's 90 poses need about [0-9.]+ MiB .*nothing has moved" small.log
	check "disk too small for the run: no dataset directory made" bash -c "[ -z \"\$(ls full1)\" ]"
	row "disk too small for the run" $rc "refused before the first move (free and needed MiB shown)"
	rm -rf full1/*
	# while recording: room for the run at the start, then another writer
	# fills the disk after 25 poses
	mount -o remount,size=200m "$tmp/full1"
	prev_result full-result.yaml
	"$LASERCALD" --calibrate -c "$CONFIG" -o full-result.yaml --dataset full1 >full1.log 2>&1 </dev/null &
	pid=$!
	for ((i = 0; i < 1200; i++)); do
		[ "$(samples "$(the_ds full1)")" -ge 25 ] && break
		sleep 0.05
	done
	head -c 300M /dev/zero >full1/filler 2>/dev/null
	wait $pid
	rc=$?
	ds=$(the_ds full1)
	n=$(samples "$ds")
	check "disk full while recording: exit 4" test $rc -eq 4
	check "disk full while recording: message names the file and ENOSPC" \
		grep -Eq "full1/.*: write (error|failed): No space left on device" full1.log
	check "disk full while recording: the previous result is intact and loads" prev_intact full-result.yaml
	check "disk full while recording: dataset kept, $n samples, loads" loads "$ds"
	row "disk full while recording" $rc "$(grep -m1 -Eo 'full1/[^ ]*: write (error|failed): No space left on device' full1.log)"
	# room again (the operator freed space), then finish the run
	rm -f full1/filler
	resume_ok full1 "$ds"
	umount full1 && mounts=()

	# while writing the result: the result's directory is full
	mount_tmpfs full2 64k
	prev_result full2/result.yaml
	head -c 1M /dev/zero >full2/filler 2>/dev/null
	calibrate full2.log -c "$CONFIG" -o full2/result.yaml --dataset full2-ds
	check "disk full writing the result: exit 4" test $rc -eq 4
	check "disk full writing the result: message names the file and ENOSPC" \
		grep -Eq "full2/result.yaml.*No space left on device" full2.log
	check "disk full writing the result: the previous result is intact and loads" prev_intact full2/result.yaml
	check "disk full writing the result: the dataset is complete and solves" \
		bash -c "[ $(samples "$(the_ds full2-ds)") -eq 90 ] && '$LASERCALD' --solve '$(the_ds full2-ds)' -o full2.solved.yaml --no-report >/dev/null 2>&1"
	row "disk full writing the result" $rc "$(grep -m1 -Eo 'full2/result.yaml: [^;]*No space left on device' full2.log | sed "s#$tmp/##")"
else
	echo "skip - disk full: no tmpfs here (needs root)"
	row "disk full (both)" skip "no tmpfs (needs root)"
fi

echo
echo "fault                              exit  what happened"
printf '%s\n' "${table[@]}"
echo
[ $fails -eq 0 ] && echo "all fault checks passed" || echo "$fails fault check(s) failed"
[ $fails -eq 0 ]
