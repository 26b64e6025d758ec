#!/usr/bin/env bash
# Issue 17 item 1: what can be checked before the robot's first move is.
#  - lasercald --calibrate -o /some/missing/dir/r.yaml: exit 2 at once (it
#    failed with exit 4 after all 90 poses), nothing moved, no dataset;
#  - a dataset root that cannot be made (below a regular file): exit 2,
#    naming it and --dataset / dataset_dir;
#  - no laser stripe at the first pose (the laser off or not seen): the run
#    stops after that one move, exit 3, saying what to check;
#  - the room for the run's frames is in faults.sh (a small tmpfs).
# ~3 s.
set -u
source "$(dirname "$0")/cli_common.bash"
LASERCALD=$BUILD/lasercald
CONFIG=$ROOT/config/sim.yaml
need "$LASERCALD"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cd "$tmp" || exit 1

check "--calibrate -o /some/missing/dir/r.yaml: exit 2" \
	expect_exit 2 out.log "$LASERCALD" --calibrate -o /some/missing/dir/r.yaml --dataset ds
check "... names the path" has "/some/missing/dir" out.log
check "... before any motion (no pose moved to)" hasnt "pose 1 of" out.log
check "... no dataset recorded" bash -c "[ -z \"\$(ls ds 2>/dev/null)\" ]"

: >plain
check "--calibrate --dataset plain/sub (below a file): exit 2" \
	expect_exit 2 root.log "$LASERCALD" --calibrate -o r.yaml --dataset plain/sub
check "... names the root and the way out" bash -c "grep -q 'dataset root plain/sub' root.log && grep -q -- '--dataset ROOT' root.log"
check "... no result" test ! -e r.yaml

awk '{ print } /^    bits: 8$/ { print "    no_stripe_poses: [0]" }' "$CONFIG" >nolaser.yaml
check "no stripe at the first pose: exit 3" \
	expect_exit 3 nolaser.log "$LASERCALD" --calibrate -c nolaser.yaml -o nl.yaml --dataset nl-ds
check "... says to check the laser, after one move" \
	has "pose 0 (plane 0), the first of this run: no laser stripe in 3 captures: check that the laser is powered" nolaser.log
check "... no result" test ! -e nl.yaml
finish
