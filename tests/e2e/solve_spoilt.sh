#!/usr/bin/env bash
# Issue 15 through the command a user runs, lasercald --solve DIR with no
# options, on datasets spoilt by lasercal-synth (--wrong, --missing):
#  - 10 % wrong stripes and 10 % missing poses, three start poses among them:
#    exit 0, fit.rejected lists exactly the wrong samples (synth.yaml's
#    `wrong:`, by index in dataset.yaml), the summary names them with their
#    pose, the result records the hand noise as estimated and one positioning
#    sigma per plane;
#  - 40 % wrong (hopeless): exit 1 saying what is wrong, the result file left
#    alone, the unconverged result beside it with converged: false and
#    fit.failure.
# The many-seed figures are build/bench/bench_robust. ~10 s.
set -u
source "$(dirname "$0")/cli_common.bash"
LASERCALD=$BUILD/lasercald
SYNTH=$BUILD/lasercal-synth
need "$LASERCALD" "$SYNTH"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cd "$tmp" || exit 1
seed=${LC_SEED:-11}
echo "seed $seed (LC_SEED)"

"$SYNTH" --cell paper-sim --out bad --seed "$seed" --noise 0.3,0.02,0.005 --wrong 0.1 --missing 0.1 \
	--missing-starts 3 >synth.log 2>&1 || { echo "FAIL - lasercal-synth"; cat synth.log; exit 1; }
# the wrong samples the generator made, by index, sorted
wanted=$(sed -n '/^wrong:/,/^[^ ]/p' bad/synth.yaml | sed -n 's/.*sample: \([0-9]*\).*/\1/p' | sort -n | tr '\n' ' ')
check "synth.yaml lists 8 or 9 wrong samples ($wanted)" bash -c "n=\$(echo '$wanted' | wc -w); [ \$n -ge 8 ] && [ \$n -le 9 ]"
check "10 % wrong + 10 % missing: converges (exit 0)" expect_exit 0 bad.log "$LASERCALD" --solve bad -o r.yaml --no-report
got=$(sed -n '/^  rejected:/,/^  [a-z_]*:/p' r.yaml | sed -n 's/.*{sample: \([0-9]*\),.*/\1/p' | sort -n | tr '\n' ' ')
echo "     wrong: $wanted; rejected: $got"
check "fit.rejected is exactly the wrong samples" test "$got" = "$wanted"
first=$(echo "$wanted" | cut -d' ' -f1)
check "the summary names sample $first with its pose" grep -Eq "^  sample $first \(plane [0-9], group [0-9], direction -?[0-9], step [0-9]" bad.log
check "converged: true" grep -Eq '^  converged: true' r.yaml
check "hand_sigma_source: estimated" grep -q '^  hand_sigma_source: estimated' r.yaml
check "sigma.positioning_mm: three numbers" grep -Eq '^  positioning_mm: \[[0-9.e-]+, [0-9.e-]+, [0-9.e-]+\]' r.yaml

"$SYNTH" --cell paper-sim --out hopeless --seed "$seed" --noise 0.3,0.02,0.005 --wrong 0.4 >synth2.log 2>&1 ||
	{ echo "FAIL - lasercal-synth (40 %)"; cat synth2.log; exit 1; }
echo "previous" >h.yaml
check "40 % wrong: exit 1" expect_exit 1 h.log "$LASERCALD" --solve hopeless -o h.yaml --no-report
check "... says what is wrong" grep -Eq "(samples inconsistent with the others|stripes contradict the other stripes of their group)" h.log
check "... the result file left alone" grep -qx previous h.yaml
if [ -e h.unconverged.yaml ]; then
	check "... the unconverged result says converged: false" grep -Eq '^  converged: false' h.unconverged.yaml
	check "... and why (fit.failure)" grep -q '^  failure: ' h.unconverged.yaml
else
	check "... no converged result anywhere" bash -c "! grep -lq 'converged: true' ./*.yaml"
fi
finish
