#!/usr/bin/env bash
# Issue 17 item 12: the plan optimiser (now one predictor for every
# candidate, positioning error only) finds a plan better than the default,
# and --verify with plan.optimise: true does not run the optimiser again
# (its poses come from the default shape). Its time is in make bench
# (bench_plan: against the full-prediction search in the same run). ~5 s.
set -u
source "$(dirname "$0")/cli_common.bash"
LASERCALD=$BUILD/lasercald
SYNTH=$BUILD/lasercal-synth
need "$LASERCALD" "$SYNTH"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
sed 's/^plan:$/plan:\n  optimise: true/' "$ROOT/config/sim.yaml" >"$tmp/opt.yaml"
cd "$tmp" || exit 1
grep -q '^  optimise: true$' opt.yaml || { echo "FAIL - no plan: section in config/sim.yaml"; exit 1; }

check "--plan --optimise: exit 0" expect_exit 0 p.log "$LASERCALD" --plan --optimise
check "... the optimised plan predicts less positioning error than the default" \
	awk '/plan optimisation: .* positioning / { split($0, a, "positioning "); split(a[2], b, " "); if (b[3] + 0 < b[1] + 0) ok = 1 } END { exit !ok }' p.log
"$SYNTH" --cell paper-sim --out d --seed 5 --groups 2 --steps 2 >synth.log 2>&1 || { echo "FAIL - lasercal-synth"; exit 1; }
"$LASERCALD" --verify -c opt.yaml --result d/truth.yaml --dataset vds >v.log 2>&1
rc=$?
check "--verify with plan.optimise: true runs (exit 0 or 1)" test $rc -le 1
check "... without running the optimiser again" hasnt "plan optimisation:" v.log
check "... the check's poses recorded" bash -c "ls vds/*/verify.yaml >/dev/null 2>&1"
finish
