#!/usr/bin/env bash
# lasercald --plan prints the predicted uncertainty (Cramer-Rao bound of every
# parameter, positioning error per plane) after the plan table; a plan that
# cannot determine the cell (translations along one direction only, one hand
# orientation per plane) is refused with exit 2 naming the combination, by
# --plan and by --calibrate before the robot moves; --optimise predicts a
# smaller positioning error than the default shape.
set -u
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
BUILD=${BUILD:-build}
case $BUILD in /*) ;; *) BUILD=$ROOT/$BUILD ;; esac
LASERCALD=$BUILD/lasercald
CONFIG=$ROOT/config/sim.yaml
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
# The mean of the per-plane predicted positioning errors of a --plan output.
pos_mean() {
	awk '/positioning error \(RMS over the image\)/ { s += $NF == "mm" ? $(NF - 1) : $NF; n++ } END { if (n) printf "%.6f\n", s / n }' "$1"
}
cd "$tmp" || exit 1

check "default plan accepted (exit 0)" expect_exit 0 plan.log "$LASERCALD" --plan -c "$CONFIG"
check "prints the bound of fu" grep -Eq '^#   fu [0-9.e+-]+ ' plan.log
check "prints the camera translation bound" grep -q '^#   camera zyx .* t .* mm' plan.log
check "prints the positioning error of every plane" bash -c "[ \$(grep -c 'positioning error (RMS over the image)' plan.log) -eq 3 ]"
check "prints the noise it assumes" grep -q '^# noise assumed: 0.1 px' plan.log
grep '^#   \(fu\|plane\)' plan.log | sed 's/^/     /'

sed 's/^  directions: 3/  directions: 1/' "$CONFIG" >onedir.yaml
check "one translation direction: --plan refused (exit 2)" expect_exit 2 onedir.log "$LASERCALD" --plan -c onedir.yaml
check "... naming the laser plane combination" grep -q 'undetermined combination laser normal tilt 1 .*laser offset' onedir.log
sed 's/^/     /' onedir.log | tail -1
check "one translation direction: --calibrate refused (exit 2)" expect_exit 2 cal.log "$LASERCALD" --calibrate -c onedir.yaml -o r.yaml --dataset ds
check "... before anything moved (no dataset, no result)" bash -c '! ls ds/*/dataset.yaml >/dev/null 2>&1 && [ ! -e r.yaml ]'
check "... with the reason" grep -q 'cannot determine the cell' cal.log

sed 's/^  groups: 3/  groups: 1/' "$CONFIG" >onegroup.yaml
check "one orientation per plane: --plan refused (exit 2)" expect_exit 2 onegroup.log "$LASERCALD" --plan -c onegroup.yaml
check "... saying how many combinations" grep -q 'undetermined combination [0-9] combinations, mostly of' onegroup.log

check "--optimise accepted (exit 0)" expect_exit 0 opt.log "$LASERCALD" --plan --optimise -c "$CONFIG"
check "--optimise says so" grep -q 'shape optimised' opt.log
d=$(pos_mean plan.log) o=$(pos_mean opt.log)
echo "     predicted positioning error, mean over planes: default $d mm, optimised $o mm"
check "optimised plan predicts a smaller positioning error" awk -v d="$d" -v o="$o" 'BEGIN { exit !(o > 0 && o < d) }'

[ "$fails" -eq 0 ] && echo "all checks passed"
exit $((fails > 0))
