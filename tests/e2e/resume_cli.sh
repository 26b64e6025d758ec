#!/usr/bin/env bash
# Issue 17 item 2: --resume says the right thing.
#  - lasercald --calibrate --resume nope: exit 2 (a missing dataset root is 2
#    too; it was 4), naming --resume and the way out, never "--solve nope";
#  - a run stopped at the plane change (the operator's stdin closed) points
#    to --calibrate --resume DIR, not to --solve;
#  - --resume without DIR takes the newest calibration run, not a newer
#    --verify dataset (which it refused as "recorded for another plan");
#    --resume VERIFY-DIR says it is a verify run's dataset.
# config/sim.yaml with plane_change: operator pauses after plane 0's 30 poses. ~10 s.
set -u
source "$(dirname "$0")/cli_common.bash"
LASERCALD=$BUILD/lasercald
need "$LASERCALD"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
sed 's/^  plane_change: stations .*/  plane_change: operator/' "$ROOT/config/sim.yaml" >"$tmp/op.yaml"
cd "$tmp" || exit 1
grep -q '^  plane_change: operator$' op.yaml || { echo "FAIL - no plane_change line in config/sim.yaml"; exit 1; }

check "--resume nope: exit 2" expect_exit 2 nope.log "$LASERCALD" --calibrate --resume nope -o r.yaml --dataset ds
check "... says what is wrong and what to give" has "--resume nope: No such file or directory; give the directory of the interrupted run" nope.log
check "... does not send the user to --solve" hasnt "--solve" nope.log
check "--resume with a missing dataset root: exit 2" expect_exit 2 noroot.log "$LASERCALD" --calibrate --resume -o r.yaml --dataset missing-root

# stopped at the first plane change (stdin closed: the operator's answer is EOF)
check "stopped at the plane change: exit 1" expect_exit 1 stop.log "$LASERCALD" --calibrate -c op.yaml -o r.yaml --dataset ds </dev/null
cal=$(ls -d ds/*/ | head -n 1 | sed 's#/$##')
check "... points to --calibrate --resume DIR" has "finish the run with lasercald --calibrate --resume $cal -c op.yaml" stop.log
check "... not to --solve" hasnt "--solve" stop.log

# a newer --verify dataset beside it (its manifest says kind: verify)
mkdir ds/29991231T235959Z
sed 's/^kind: calibrate$/kind: verify/' "$cal/run.yaml" >ds/29991231T235959Z/run.yaml
cp "$cal/dataset.yaml" ds/29991231T235959Z/
check "the run's manifest says kind: calibrate" grep -q '^kind: calibrate$' "$cal/run.yaml"
check "--resume without DIR: takes the calibration run (stops again at the plane change)" \
	expect_exit 1 latest.log "$LASERCALD" --calibrate -c op.yaml --resume -o r.yaml --dataset ds </dev/null
check "... resuming $cal" has "resuming the run recorded in $cal" latest.log
check "... not refused as another plan" hasnt "recorded for another plan" latest.log
check "--resume VERIFY-DIR: exit 2" expect_exit 2 ver.log "$LASERCALD" --calibrate -c op.yaml --resume ds/29991231T235959Z -o r.yaml
check "... says it is a --verify run's dataset" has "this is the dataset of a --verify run" ver.log
check "... and left it untouched" cmp -s "$cal/dataset.yaml" ds/29991231T235959Z/dataset.yaml
finish
