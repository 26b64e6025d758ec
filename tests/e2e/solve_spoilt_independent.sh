#!/usr/bin/env bash
# Issue 15 against a spoiler that is not the project's: spoil_independent.py
# edits a clean lasercal-synth dataset.yaml as an outsider would (lines and
# arcs elsewhere, shifted and mirrored stripes, half-wrong stripes, stripes
# with most points off, copies of other poses' stripes, a neighbour's hand
# pose, a few gross outlier points in right stripes, deleted poses with start
# poses and a whole direction of a group). With the default
# `lasercald --solve DIR`, per seed (LC_SEEDS, default "3 7", "3" with
# LASERCAL_SAN_QUICK; printed):
#  - 10 % wrong + 10 % missing + one direction gone: exit 0, every wrong
#    sample in fit.rejected, at most 2 % of the good ones, positioning error
#    within 1.25 x + 0.01 mm that of the same dataset without its wrong
#    samples (the spoiler's --oracle: with 23 % of the poses gone the clean
#    dataset's error is not reachable, seed 7: 0.059 mm, the oracle's too,
#    against the clean 0.034);
#  - 5 % wrong + 10 % right stripes with a few outlier points: the issue's
#    targets against the clean dataset (those stripes are good: kept, their
#    outliers trimmed);
# and once: 40 % wrong ends with exit 1 and no converged result; the project's
# own generator's seed 20264952 (10 % wrong + 10 % missing, 40 points), whose
# other-pose stripe 1 px off its own was kept before the deletion test; a
# 3.3 px reflection at 1 px noise, kept before the line test went to 5 %; a
# 42-pose plan whose spoilt start led to a wrong minimum.
# The many-seed table is tools/bench/robust_independent.sh. ~15 s.
set -u
source "$(dirname "$0")/cli_common.bash"
LASERCALD=$BUILD/lasercald
SYNTH=$BUILD/lasercal-synth
SPOIL=$ROOT/tests/e2e/spoil_independent.py
need "$LASERCALD" "$SYNTH"
python3 -c 'import yaml' 2>/dev/null || { echo "skip: python3 with yaml (python3-yaml) not installed"; exit 77; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cd "$tmp" || exit 1
# one seed under the sanitizers (LASERCAL_SAN_QUICK, make check-san): the
# code is the same, and seed 8 below is a third
default_seeds="3 7"
[ -n "${LASERCAL_SAN_QUICK:-}" ] && default_seeds="3"
seeds=${LC_SEEDS:-$default_seeds}
echo "seeds $seeds (LC_SEEDS)"

posmean() { awk '/^  plane [0-9]+: mean/ { s += $4; n++ } END { if (n) printf "%.5f", s / n; else print "nan" }' "$1"; }
rejected() { sed -n '/^  rejected:/,/^  [a-z_]*:/p' "$1" 2>/dev/null | sed -n 's/.*{sample: \([0-9]*\),.*/\1/p' | LC_ALL=C sort; }
# targets DIR LOG RESULT CLEAN_POS: the issue's targets for a spoilt dataset
targets() {
	local d=$1 log=$2 res=$3 p0=$4
	local w r p n nw found lost
	w=$(awk '$1 == "wrong" { print $2 }' "$d/spoil.txt" | LC_ALL=C sort)
	r=$(rejected "$res")
	p=$(posmean "$log")
	n=$(grep -c '^  - plane:' "$d/dataset.yaml")
	nw=$(echo "$w" | grep -c .)
	found=$(comm -12 <(echo "$w") <(echo "$r") | grep -c .)
	lost=$(comm -13 <(echo "$w") <(echo "$r") | grep -c .)
	echo "     wrong $found/$nw rejected ($(comm -23 <(echo "$w") <(echo "$r") | while read -r i; do
		awk -v i="$i" '$1 == "wrong" && $2 == i { printf "kept %s %s ", i, $3 }' "$d/spoil.txt"; done)), good lost $lost/$((n - nw)), positioning $p mm (against $p0)"
	[ "$found" -eq "$nw" ] && [ $((lost * 50)) -le $((n - nw)) ] &&
		awk -v p="$p" -v p0="$p0" 'BEGIN { exit !(p != "nan" && p <= 1.25 * p0 + 0.01) }'
}

for seed in $seeds; do
	"$SYNTH" --cell paper-sim --out "clean$seed" --seed "$seed" --noise 0.3,0.02,0.005 >synth.log 2>&1 ||
		{ echo "FAIL - lasercal-synth"; cat synth.log; exit 1; }
	check "seed $seed clean: exit 0" expect_exit 0 "clean$seed.log" "$LASERCALD" --solve "clean$seed" -o "clean$seed.yaml" \
		--no-report --truth "clean$seed/truth.yaml"
	p0=$(posmean "clean$seed.log")
	python3 "$SPOIL" "clean$seed" "mix$seed" --seed "$seed" --wrong 0.1 --missing 0.1 --missing-starts 2 \
		--drop-direction --oracle "oracle$seed" >/dev/null || { echo "FAIL - spoil_independent.py"; exit 1; }
	check "seed $seed, the same without its wrong samples: exit 0" expect_exit 0 "oracle$seed.log" "$LASERCALD" \
		--solve "oracle$seed" -o "oracle$seed.yaml" --no-report --truth "oracle$seed/truth.yaml"
	check "seed $seed, 10 % wrong + 10 % missing + a direction gone: exit 0" expect_exit 0 "mix$seed.log" \
		"$LASERCALD" --solve "mix$seed" -o "mix$seed.yaml" --no-report --truth "mix$seed/truth.yaml"
	check "... every wrong sample rejected, <= 2 % good lost, positioning <= 1.25 x the oracle's + 0.01 mm" \
		targets "mix$seed" "mix$seed.log" "mix$seed.yaml" "$(posmean "oracle$seed.log")"
	python3 "$SPOIL" "clean$seed" "noisy$seed" --seed "$seed" --wrong 0.05 --outliers 0.1 >/dev/null ||
		{ echo "FAIL - spoil_independent.py"; exit 1; }
	check "seed $seed, 5 % wrong + 10 % stripes with outlier points: exit 0" expect_exit 0 "noisy$seed.log" \
		"$LASERCALD" --solve "noisy$seed" -o "noisy$seed.yaml" --no-report --truth "noisy$seed/truth.yaml"
	check "... the same targets (the stripes with outliers kept)" \
		targets "noisy$seed" "noisy$seed.log" "noisy$seed.yaml" "$p0"
done

seed=${seeds%% *}
python3 "$SPOIL" "clean$seed" hopeless --seed "$seed" --wrong 0.4 >/dev/null || { echo "FAIL - spoil_independent.py"; exit 1; }
echo previous >h.yaml
check "40 % wrong: exit 1" expect_exit 1 h.log "$LASERCALD" --solve hopeless -o h.yaml --no-report
check "... the result file left alone, no converged result" bash -c "grep -qx previous h.yaml && ! grep -lq 'converged: true' ./h*.yaml"

"$SYNTH" --cell paper-sim --out known --seed 20264952 --noise 0.3,0.02,0.005 --points 40 --wrong 0.1 --missing 0.1 \
	--missing-starts 3 >synth.log 2>&1 || { echo "FAIL - lasercal-synth"; cat synth.log; exit 1; }
check "lasercal-synth seed 20264952: exit 0" expect_exit 0 known.log "$LASERCALD" --solve known -o known.yaml --no-report
wanted=$(sed -n '/^wrong:/,/^[^ ]/p' known/synth.yaml | sed -n 's/.*sample: \([0-9]*\).*/\1/p' | LC_ALL=C sort | tr '\n' ' ')
got=$(rejected known.yaml | tr '\n' ' ')
echo "     wrong: $wanted; rejected: $got"
check "... fit.rejected is exactly the wrong samples (the other-pose stripe 70 too)" test "$got" = "$wanted"

# A reflection 3.3 px off its stripe at 1 px / 0.1 mm / 0.01 deg noise (the
# spoiler's seed 8, sample 24): line chi^2 15.3, kept under the 0.1 % cut of
# 22.6 before the line test went to 5 % (14.8 for these 81 samples).
"$SYNTH" --cell paper-sim --out noisy1px --seed 8 --noise 1,0.1,0.01 >synth.log 2>&1 ||
	{ echo "FAIL - lasercal-synth"; cat synth.log; exit 1; }
python3 "$SPOIL" noisy1px shift1px --seed 8 --noise 1 --wrong 0.1 --missing 0.1 --missing-starts 3 \
	--oracle shift1px.oracle >/dev/null || { echo "FAIL - spoil_independent.py"; exit 1; }
check "1 px seed 8, without its wrong samples: exit 0" expect_exit 0 shift1px.oracle.log "$LASERCALD" \
	--solve shift1px.oracle -o shift1px.oracle.yaml --no-report --truth shift1px.oracle/truth.yaml
check "1 px seed 8, 10 % wrong + 10 % missing: exit 0" expect_exit 0 shift1px.log "$LASERCALD" \
	--solve shift1px -o shift1px.yaml --no-report --truth shift1px/truth.yaml
check "... every wrong sample rejected (the 3.3 px reflection too), the same targets against the oracle" \
	targets shift1px shift1px.log shift1px.yaml "$(posmean shift1px.oracle.log)"

# A thin plan (42 poses: 2 hand orientations a plane, 2 steps) with 4 wrong
# stripes (paper-real, spoiler seed 6): the start they spoilt led to a wrong
# minimum that the tests accepted, converged 48 mm off with the hand noise
# estimated at 0.96 mm (truth 0.02), until a solve that left samples out runs
# again with them out of the starts. Not under the sanitizers (the code path
# is every spoilt solve's).
if [ -z "${LASERCAL_SAN_QUICK:-}" ]; then
	"$SYNTH" --cell paper-real --out thin --seed 6 --noise 0.3,0.02,0.005 --groups 2 --steps 2 >synth.log 2>&1 ||
		{ echo "FAIL - lasercal-synth"; cat synth.log; exit 1; }
	python3 "$SPOIL" thin thinw --seed 6 --noise 0.3 --wrong 0.1 --oracle thinw.oracle >/dev/null ||
		{ echo "FAIL - spoil_independent.py"; exit 1; }
	check "42 poses, 4 wrong, without its wrong samples: exit 0" expect_exit 0 thinw.oracle.log "$LASERCALD" \
		--solve thinw.oracle -o thinw.oracle.yaml --no-report --truth thinw.oracle/truth.yaml
	check "42 poses, 4 wrong: exit 0" expect_exit 0 thinw.log "$LASERCALD" --solve thinw -o thinw.yaml --no-report \
		--truth thinw/truth.yaml
	check "... every wrong sample rejected, positioning within 1.25 x + 0.01 mm of the oracle's (not 48 mm off)" \
		targets thinw thinw.log thinw.yaml "$(posmean thinw.oracle.log)"
	# 40 % wrong in a 42-pose plan at 1 px (seed 2): no start at all, and the
	# failure is the stripes' (exit 1), not "cannot determine" (exit 4)
	"$SYNTH" --cell paper-real --out thin1px --seed 2 --noise 1,0.1,0.01 --groups 2 --steps 2 >synth.log 2>&1 ||
		{ echo "FAIL - lasercal-synth"; cat synth.log; exit 1; }
	python3 "$SPOIL" thin1px thinh --seed 2 --noise 1 --wrong 0.4 >/dev/null || { echo "FAIL - spoil_independent.py"; exit 1; }
	check "42 poses, 40 % wrong: exit 1, the stripes named" expect_exit 1 thinh.log "$LASERCALD" --solve thinh \
		-o thinh.yaml --no-report
	check "... says the stripes contradict their groups, no converged result" \
		bash -c "grep -q 'stripes contradict the other stripes of their group' thinh.log && ! cat ./thinh*.yaml 2>/dev/null | grep -q 'converged: true'"
fi
finish
