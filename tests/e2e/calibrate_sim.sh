#!/usr/bin/env bash
# lasercald --calibrate on the simulated cell, end to end: the built-in cell
# converges with sub-0.2 mm positioning error; a paused plane change continues
# on confirmation and aborts cleanly (dataset kept); an unreachable pose is
# refused before any motion; a frame without a stripe is retried then
# skipped; a bad config exits 2 naming file:line.
set -u
BUILD=${BUILD:-build}
LASERCALD=$(cd "$(dirname "$BUILD/lasercald")" && pwd)/lasercald
CONFIG=$(pwd)/config/sim.yaml
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fails=0
check() {
	local what=$1; shift
	if "$@"; then echo "ok   - $what"; else echo "FAIL - $what"; fails=$((fails + 1)); fi
}
expect_exit() { # want, log, cmd...
	local want=$1 log=$2; shift 2
	"$@" >"$log" 2>&1 </dev/null
	local rc=$?
	[ "$rc" -eq "$want" ] || { echo "     exit $rc, wanted $want; output:"; tail -20 "$log" | sed 's/^/     | /'; return 1; }
}
# Every positioning error line of a run's output below $2 mm.
pos_err_below() {
	awk -v lim="$2" '/^  plane [0-9]+: mean/ { n++; if ($4 + 0 >= lim) bad++ } END { exit !(n > 0 && !bad) }' "$1"
}

cd "$tmp" || exit 1

# 1. No config: the built-in simulated cell, said on the first line.
check "built-in cell: converges (exit 0)" expect_exit 0 run1.log "$LASERCALD" --calibrate
check "built-in cell: first line says so" bash -c "head -n 1 run1.log | grep -q 'built-in simulated cell'"
check "built-in cell: positioning error < 0.2 mm on every plane" pos_err_below run1.log 0.2
grep '^  plane [0-9]*: mean' run1.log | sed 's/^/     /'
check "result written" grep -q '^lasercal_result: 1' lasercal-result.yaml
check "dataset kept with frames" bash -c 'ls lasercal-dataset/*/frames/000000.pgm >/dev/null && ls lasercal-dataset/*/dataset.yaml >/dev/null'
check "progress in the log" grep -q 'pose 90 of 90' run1.log
check "second run keeps the previous result as .prev" expect_exit 0 run1b.log "$LASERCALD" --calibrate -c "$CONFIG" -o lasercal-result.yaml
check ".prev exists" test -s lasercal-result.yaml.prev

# The recorded dataset replays: as recorded, re-detected from its frames, and
# with the points removed (detected from the images then).
ds=$(ls -d lasercal-dataset/*/ | head -n 1)
check "recorded dataset solves again" expect_exit 0 replay.log "$LASERCALD" --solve "$ds" -o replay.yaml --no-report
check "--redetect from the frames converges" expect_exit 0 redetect.log "$LASERCALD" --solve "$ds" --redetect -o redetect.yaml --no-report
mkdir -p nopoints && ln -s "$(cd "$ds" && pwd)/frames" nopoints/frames
grep -v '^    points:' "$ds/dataset.yaml" >nopoints/dataset.yaml
check "images without points: detected, converges" expect_exit 0 nopoints.log "$LASERCALD" --solve nopoints -o nopoints.yaml --no-report
check "images without points: all 90 samples used" grep -q '90 samples' nopoints.log

# 2. Plane change by the operator: confirmed, and aborted.
sed 's/^  plane_change: stations.*/  plane_change: operator/' "$CONFIG" >operator.yaml
printf '\n\n' >enter.txt
"$LASERCALD" --calibrate -c operator.yaml -o op.yaml --dataset op-ds <enter.txt >op.log 2>&1
rc=$?
check "paused plane change: continues on confirmation (exit 0)" test $rc -eq 0
check "paused plane change: prompted twice" test "$(grep -c 'Plane change: put the working plane' op.log)" -eq 2
echo abort >abort.txt
"$LASERCALD" --calibrate -c operator.yaml -o ab.yaml --dataset ab-ds <abort.txt >ab.log 2>&1
rc=$?
check "aborted plane change: exit 1" test $rc -eq 1
check "aborted plane change: no result" test ! -e ab.yaml
check "aborted plane change: dataset kept (30 samples of plane 0)" \
	test "$(grep -c '^  - plane: 0' ab-ds/*/dataset.yaml)" -eq 30
check "aborted plane change: message points at the dataset" grep -q 'dataset recorded so far is kept' ab.log

# 3. An unreachable pose: refused before any motion.
sed 's/^    max: \[850.0, 450.0, 700.0\]/    max: [850.0, 450.0, 250.0]/' "$CONFIG" >box.yaml
check "unreachable pose: exit 2" expect_exit 2 box.log "$LASERCALD" --calibrate -c box.yaml -o box-r.yaml --dataset box-ds
check "unreachable pose: message names the pose and the box" grep -q 'pose [0-9]*.*outside the safety box' box.log
check "unreachable pose: nothing recorded" test ! -e box-ds
check "--plan refuses it too (exit 2)" expect_exit 2 plan-box.log "$LASERCALD" --plan -c box.yaml

# 4. A frame without a stripe: retried, then skipped with a warning.
awk '{ print } /^    bits: 8$/ { print "    no_stripe_poses: [4]" }' "$CONFIG" >nostripe.yaml
check "no stripe at pose 4: still converges" expect_exit 0 ns.log "$LASERCALD" --calibrate -c nostripe.yaml -o ns.yaml --dataset ns-ds
check "no stripe at pose 4: retried" grep -q 'pose 4: no stripe in the frame; capturing again' ns.log
check "no stripe at pose 4: skipped with a warning" grep -q 'pose 4 .*no stripe after 3 captures; pose skipped' ns.log
check "no stripe at pose 4: 89 samples recorded" test "$(grep -c '^  - plane:' ns-ds/*/dataset.yaml)" -eq 89

# 5. A bad config: exit 2 with file:line.
sed 's/^  groups: 3/  groups: three/' "$CONFIG" >bad.yaml
check "bad config: exit 2" expect_exit 2 bad.log "$LASERCALD" --calibrate -c bad.yaml
check "bad config: message names file:line and key" grep -q 'bad.yaml:[0-9]*: .*plan.groups' bad.log
sed 's/^  groups: 3/  groups: 3\n  gropus: 3/' "$CONFIG" >unknown.yaml
check "unknown key: exit 2" expect_exit 2 unk.log "$LASERCALD" --calibrate -c unknown.yaml
check "unknown key: named" grep -q "unknown.yaml:[0-9]*: .*gropus" unk.log

# 6. --plan prints the plan and moves nothing.
check "--plan: exit 0" expect_exit 0 plan.log "$LASERCALD" --plan
check "--plan: 90 poses listed" test "$(grep -cE '^ +[0-9]+ +[0-9]+ +[0-9]+ +-?[0-9]+ +[0-9]+ ' plan.log)" -eq 90

[ $fails -eq 0 ] && echo "all checks passed" || echo "$fails check(s) failed"
[ $fails -eq 0 ]
