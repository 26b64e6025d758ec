#!/usr/bin/env bash
# Issue 17 item 3: what the terminal shows during a run with plane changes,
# driven in a pty (script(1)); the operator presses Enter at each change.
# It showed "pose 0 of 90 plane 1 paused" after 30 poses, "working plane in
# pose 1" beside "put the working plane in pose 2 (of 3)", and "plane -1"
# while solving. Now: the poses done so far while paused, planes counted
# from 1 everywhere on the screen, no plane while solving. ~8 s.
set -u
source "$(dirname "$0")/cli_common.bash"
LASERCALD=$BUILD/lasercald
need "$LASERCALD"
command -v script >/dev/null || { echo "skip - no script(1)"; exit 77; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
sed 's/^  plane_change: stations .*/  plane_change: operator/' "$ROOT/config/sim.yaml" >"$tmp/op.yaml"
cd "$tmp" || exit 1
grep -q '^  plane_change: operator$' op.yaml || { echo "FAIL - no plane_change line in config/sim.yaml"; exit 1; }

# Enter for both plane changes, typed ahead (the pty keeps the lines)
printf '\n\n' | script -qfec "'$LASERCALD' --calibrate -c op.yaml -o r.yaml --dataset ds --no-report" screen.raw >/dev/null
rc=$?
# the screen as lines: each redraw (\r) a line, the erase-line escapes dropped
tr '\r' '\n' <screen.raw | sed 's/\x1b\[K//g' >screen.txt
check "the run with two plane changes in a pty: exit 0" test $rc -eq 0
check "paused after 30 poses says so, on the next plane" has "pose 30 of 90  plane 2 of 3  paused" screen.txt
check "paused after 60 poses" has "pose 60 of 90  plane 3 of 3  paused" screen.txt
check "the log line counts the plane as the prompt does" has "waiting for the operator to put the working plane in pose 2 of 3" screen.txt
check "the prompt" has "Plane change: put the working plane in pose 2 of 3, then press Enter" screen.txt
check "no 'pose 0 of 90' while paused" bash -c "! grep -q 'pose 0 of 90 .*paused' screen.txt"
check "the first plane is plane 1 of 3" has "pose 1 of 90  plane 1 of 3  moving" screen.txt
check "solving shows no plane" has "pose 90 of 90  solving" screen.txt
check "no progress line with 'plane -1' or 'plane 0'" bash -c "! grep -E '^pose ' screen.txt | grep -Eq 'plane (-1|0) '"
check "... and the result is written" test -s r.yaml
finish
