#!/usr/bin/env bash
# Issue 17 item 11: lasercald --solve DIR --truth FILE on a synthetic dataset
# (lasercal-synth writes DIR/truth.yaml) prints the true values, the errors
# and the positioning error per plane, as --calibrate does on the simulated
# cell; the truth is the file's (an edited truth changes the errors); a
# missing truth file is refused before the solve, exit 2. ~5 s.
set -u
source "$(dirname "$0")/cli_common.bash"
LASERCALD=$BUILD/lasercald
SYNTH=$BUILD/lasercal-synth
need "$LASERCALD" "$SYNTH"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cd "$tmp" || exit 1
"$SYNTH" --cell paper-sim --out d --seed 5 --groups 2 --steps 2 --noise 0.3,0,0 >synth.log 2>&1 ||
	{ echo "FAIL - lasercal-synth"; cat synth.log; exit 1; }

check "--solve d --truth d/truth.yaml: exit 0" expect_exit 0 t.log "$LASERCALD" --solve d --truth d/truth.yaml -o r.yaml --no-report
check "... the true and error columns" has "parameter                closed form       refined         sigma          true         error" t.log
check "... camera, rotation and laser errors" grep -Eq '^camera position error [0-9.]+ mm, rotation error [0-9.e-]+ deg, laser plane error' t.log
check "... the positioning error on each of the 3 planes" \
	bash -c "grep -q 'positioning error of back-projected points (estimated vs true cell):' t.log && [ \$(grep -Ec '^  plane [0-2]: mean [0-9.]+ mm, max [0-9.]+ mm' t.log) -eq 3 ]"
# fu's error is refined - true: with the truth's fu 1000 -> 1010 it moves by -10
fu_err() { awk '$1 == "fu" { print $NF }' "$1"; }
sed '0,/^  fu: 1000.0$/s//  fu: 1010.0/' d/truth.yaml >edited.yaml
check "an edited truth: exit 0" expect_exit 0 e.log "$LASERCALD" --solve d --truth edited.yaml -o r2.yaml --no-report
check "... fu's error is 10 px less (the truth is the file's)" \
	awk -v a="$(fu_err t.log)" -v b="$(fu_err e.log)" 'BEGIN { d = a - b - 10; exit !(d < 1e-6 && d > -1e-6) }'
# the positioning error is small for this noise (0.3 px, 42 stripes)
check "... positioning errors under 1 mm" awk '/^  plane [0-2]: mean/ { if ($4 + 0 >= 1) bad = 1 } END { exit bad }' t.log

check "--truth nope.yaml: exit 2" expect_exit 2 n.log "$LASERCALD" --solve d --truth nope.yaml -o r3.yaml --no-report
check "... says which file and what to give" has "--truth nope.yaml: nope.yaml: cannot open" n.log
check "... no solve ran, no result" bash -c "! grep -q 'fit:' n.log && [ ! -e r3.yaml ]"
finish
