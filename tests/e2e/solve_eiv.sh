#!/usr/bin/env bash
# lasercald --solve with the errors-in-variables estimator: --hand-sigma
# MM,DEG solves and records the estimator in the result (fit.estimator,
# fit.hand_sigma, fit.pixel_sigma); --robust and --pixel-sigma are accepted;
# bad values are refused with exit 2 and a message naming the option; the
# config's solver: section does the same for --calibrate.
set -u
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
BUILD=${BUILD:-build}
case $BUILD in /*) ;; *) BUILD=$ROOT/$BUILD ;; esac
LASERCALD=$BUILD/lasercald
SYNTH=$BUILD/lasercal-synth
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fails=0
check() { # description, condition...
	local what=$1; shift
	if "$@"; then echo "ok   - $what"; else echo "FAIL - $what"; fails=$((fails + 1)); fi
}
expect_exit() { # want, log, cmd...
	local want=$1 log=$2; shift 2
	"$@" >"$log" 2>&1
	local rc=$?
	[ "$rc" -eq "$want" ] || { echo "     exit $rc, wanted $want; output:"; sed 's/^/     | /' "$log" | tail -20; return 1; }
}

seed=${LC_SEED:-11}
echo "seed $seed (LC_SEED)"
"$SYNTH" --cell paper-sim --out "$tmp/d" --seed "$seed" --noise 0.5,0.5,0.02 >"$tmp/synth.log" 2>&1 ||
	{ echo "FAIL - lasercal-synth"; cat "$tmp/synth.log"; exit 1; }

check "--hand-sigma 0.5,0.02: converges (exit 0)" expect_exit 0 "$tmp/eiv.log" "$LASERCALD" --solve "$tmp/d" -o "$tmp/eiv.yaml" --hand-sigma 0.5,0.02 --no-report
check "result: fit.estimator eiv" grep -Eq '^  estimator: "?eiv"?$' "$tmp/eiv.yaml"
check "result: fit.hand_sigma [0.5, 0.02]" grep -Eq '^  hand_sigma: \[0.5, 0.02\]$' "$tmp/eiv.yaml"
check "result: fit.pixel_sigma from the data" grep -q '^  pixel_sigma_source: data$' "$tmp/eiv.yaml"
check "result: the contract's sigma block" grep -q '^sigma:' "$tmp/eiv.yaml"
check "summary names the estimator" grep -q 'estimator: eiv' "$tmp/eiv.log"

# Without --hand-sigma the hand noise is estimated from the data (issue 15).
check "default: the hand noise estimated, errors-in-variables" expect_exit 0 "$tmp/est.log" "$LASERCALD" --solve "$tmp/d" -o "$tmp/est.yaml" --no-report
check "result: fit.estimator eiv, hand_sigma_source estimated" bash -c "grep -Eq '^  estimator: \"?eiv\"?$' '$tmp/est.yaml' && grep -q '^  hand_sigma_source: estimated$' '$tmp/est.yaml'"
check "summary says the noise was estimated" grep -q 'estimated from the data' "$tmp/est.log"
check "--hand-sigma 0,0: the paper's estimator" expect_exit 0 "$tmp/zero.log" "$LASERCALD" --solve "$tmp/d" -o "$tmp/zero.yaml" --hand-sigma 0,0 --no-report
check "result: fit.estimator paper" grep -Eq '^  estimator: "?paper"?$' "$tmp/zero.yaml"
check "--hand-sigma 0,0 --keep-all: same refined cell (nothing to leave out)" expect_exit 0 "$tmp/paper.log" "$LASERCALD" --solve "$tmp/d" -o "$tmp/paper.yaml" --hand-sigma 0,0 --keep-all --no-report
fu_keep=$(sed -n 's/^  fu: //p' "$tmp/paper.yaml" | head -1); fu_zero=$(sed -n 's/^  fu: //p' "$tmp/zero.yaml" | head -1)
check "--hand-sigma 0,0: the same refined cell with and without the tests (fu $fu_zero, $fu_keep)" \
	awk -v a="$fu_keep" -v b="$fu_zero" 'BEGIN { d = a - b; if (d < 0) d = -d; exit !(d < 1e-6 * a) }'

check "--robust --pixel-sigma 0.5: converges" expect_exit 0 "$tmp/rob.log" "$LASERCALD" --solve "$tmp/d" -o "$tmp/rob.yaml" --robust --pixel-sigma 0.5 --no-report
check "result: robust_loss cauchy, pixel sigma given" bash -c "grep -q '^  robust_loss: cauchy$' '$tmp/rob.yaml' && grep -q '^  pixel_sigma_source: given$' '$tmp/rob.yaml'"

for bad in "1" "1,2,3" "-1,0.05" "1,-0.05" "abc,1" "1,x" "nan,1" "1e9,0" ","; do
	check "--hand-sigma '$bad': exit 2" expect_exit 2 "$tmp/bad.log" "$LASERCALD" --solve "$tmp/d" -o "$tmp/bad.yaml" --hand-sigma "$bad"
	check "--hand-sigma '$bad': message names the option" grep -q -- "--hand-sigma" "$tmp/bad.log"
done
check "bad --hand-sigma: no result written" test ! -e "$tmp/bad.yaml"
check "--pixel-sigma 0: exit 2" expect_exit 2 "$tmp/badp.log" "$LASERCALD" --solve "$tmp/d" --pixel-sigma 0
check "--pixel-sigma 0: message names the option" grep -q -- "--pixel-sigma" "$tmp/badp.log"

# The config's solver: section selects the estimator of --calibrate.
# (the built-in cell's own solver: section, its arm's accuracy, replaced)
without_solver() { awk '/^solver:/ {skip = 1; next} skip && /^[^ #]/ {skip = 0} !skip' "$ROOT/config/sim.yaml"; }
without_solver >"$tmp/eiv.yaml.cfg"
printf 'solver:\n  hand_sigma_mm: 0.05\n  hand_sigma_deg: 0.01\n  robust_loss: true\n' >>"$tmp/eiv.yaml.cfg"
check "config solver: accepted by --check-config" expect_exit 0 "$tmp/cc.log" "$LASERCALD" --check-config -c "$tmp/eiv.yaml.cfg"
check "config solver: --calibrate converges" expect_exit 0 "$tmp/cal.log" "$LASERCALD" --calibrate -c "$tmp/eiv.yaml.cfg" -o "$tmp/cal.yaml" --dataset "$tmp/cal-ds" --no-report
check "config solver: the result says eiv, [0.05, 0.01], cauchy" bash -c "grep -Eq '^  estimator: \"?eiv\"?$' '$tmp/cal.yaml' && grep -q '^  hand_sigma: \[0.05, 0.01\]$' '$tmp/cal.yaml' && grep -q '^  robust_loss: cauchy$' '$tmp/cal.yaml'"
# Points detected by the run carry the detector's noise (dataset point_sigma);
# the weighted solve uses it, and it agrees with the scatter the data show.
check "dataset: every sample has the detector's point_sigma" bash -c "[ \$(grep -c '^    point_sigma: ' '$tmp'/cal-ds/*/dataset.yaml) -eq \$(grep -c '^  - plane:' '$tmp'/cal-ds/*/dataset.yaml) ]"
check "config solver: pixel sigma from the detector" grep -q '^  pixel_sigma_source: detector$' "$tmp/cal.yaml"
ds=$(dirname "$(ls "$tmp"/cal-ds/*/dataset.yaml)")
mkdir -p "$tmp/nodet"
ln -s "$ds/frames" "$tmp/nodet/frames"
grep -v '^    point_sigma: ' "$ds/dataset.yaml" >"$tmp/nodet/dataset.yaml"
check "without point_sigma: pixel sigma from the data" expect_exit 0 "$tmp/nodet.log" "$LASERCALD" --solve "$tmp/nodet" -o "$tmp/nodet.yaml" --hand-sigma 0.05,0.01 --no-report
psd=$(sed -n 's/^  pixel_sigma: //p' "$tmp/cal.yaml"); psx=$(sed -n 's/^  pixel_sigma: //p' "$tmp/nodet.yaml")
echo "     pixel sigma: detector (median) $psd px, data $psx px"
check "detector and data pixel sigmas agree within 1.5x" awk -v a="$psd" -v b="$psx" 'BEGIN { r = a / b; exit !(r > 0.667 && r < 1.5) }'
mkdir -p "$tmp/negps"
sed '0,/^    point_sigma: .*/s//    point_sigma: -1/' "$ds/dataset.yaml" >"$tmp/negps/dataset.yaml"
ln -s "$ds/frames" "$tmp/negps/frames"
check "point_sigma -1: exit 4" expect_exit 4 "$tmp/negps.log" "$LASERCALD" --solve "$tmp/negps" -o "$tmp/negps.yaml"
check "point_sigma -1: message names sample 0 and the key" grep -q "sample 0.*point_sigma" "$tmp/negps.log"

for bad in "hand_sigma_mm: -1" "hand_sigma_deg: 11" "pixel_sigma: .nan" "robust_loss: 3" "hand_sigma: 1"; do
	without_solver >"$tmp/bad.cfg"
	printf 'solver:\n  %s\n' "$bad" >>"$tmp/bad.cfg"
	check "config solver: '$bad' refused, exit 2" expect_exit 2 "$tmp/badc.log" "$LASERCALD" --check-config -c "$tmp/bad.cfg"
	check "config solver: '$bad' message names the key" grep -q "solver" "$tmp/badc.log"
done

[ $fails -eq 0 ] && echo "all checks passed" || { echo "$fails check(s) failed"; exit 1; }
