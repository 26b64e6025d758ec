#!/usr/bin/env bash
# Issue 21 item 3, accuracy per minute: --plan with plan.target_mm prints the
# plan and the plans of no more poses with fewer or more orientations or
# fewer steps (predicted worst positioning error, robot time, step), those
# that beat the target with their steps shortened to it, and builds the
# shortest that reaches the target; --check-config builds the same plan; an
# unreachable target is a configuration refused (exit 2) with the best
# reachable error and the way out. ~4 s.
set -u
source "$(dirname "$0")/cli_common.bash"
LASERCALD=$BUILD/lasercald
need "$LASERCALD"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cd "$tmp" || exit 1
sed 's/^plan:$/plan:\n  target_mm: 0.06/' "$ROOT/config/sim.yaml" >t.yaml
sed 's/^plan:$/plan:\n  target_mm: 0.001/' "$ROOT/config/sim.yaml" >far.yaml
grep -q '^  target_mm: 0.06$' t.yaml || { echo "FAIL - no plan: section in config/sim.yaml"; exit 1; }

check "--plan of the full plan: exit 0" expect_exit 0 full.log "$LASERCALD" --plan -c "$ROOT/config/sim.yaml"
check "--plan with plan.target_mm 0.06: exit 0" expect_exit 0 t.log "$LASERCALD" --plan -c t.yaml
check "... prints the accuracy per minute table" has "# accuracy per minute:" t.log
# rows: groups steps poses positioning_mm robot_s
rows() { awk '/^#  +[0-9]+ x [0-9] x [0-9]+ / { print $2, $6, $7, $8, $9, $11 }' "$1"; }
check "... nine rows: 3 and 2 groups by 3, 2 and 1 steps, 4 groups by 2 and 1, 5 by 1 (no more than 90 poses)" \
	test "$(rows t.log | wc -l)" -eq 9
full_pos=$(awk '/positioning error \(RMS over the image\)/ { v = $(NF - 1) + 0; if (v > w) w = v } END { print w }' full.log)
check "... its first row is the full plan, shortened from --plan's own worst-plane prediction" \
	awk -v p="$full_pos" '/^#  +3 x 3 x 3 +90 .*shortened to the target from/ {
		v = $0; sub(/.*from /, "", v); v += 0; ok = (v - p < 1e-4 && p - v < 1e-4) } END { exit !ok }' t.log
check "... every shortened row predicts 0.06 mm or better" \
	awk '/shortened to the target/ { n++; if ($8 > 0.06) bad = 1 } END { exit bad || !n }' t.log
# reaching the target is also the RMS over the planes (the row's $11) within the
# first row's profile scaled to it: about 0.06 x its RMS / its worst plane (the
# bound is the unshortened plan's ratio, the table shows the shortened one's)
bound=$(awk '/^#  +3 x 3 x 3 +90 .*shortened to the target from/ { v = $0; sub(/.*from /, "", v); print 0.06 * $11 / $8 }' t.log)
check "... every shortened row within the RMS bound ($bound mm)" \
	awk -v b="$bound" '/shortened to the target/ { n++; if ($11 > b * 1.01) bad = 1 } END { exit bad || !n }' t.log
chosen=$(sed -n 's/^# plan.target_mm 0.06: \([0-9]*\) groups x \([0-9]*\) steps, \([0-9]*\) poses, step [0-9.]* mm, predicting \([0-9.]*\) mm in \([0-9]*\) s$/\1 \2 \3 \4 \5/p' t.log)
echo "     chosen: ${chosen:-none} (groups steps poses mm s)"
read -r g k n mm s <<<"${chosen:-0 0 0 9 0}"
check "... the chosen plan predicts 0.06 mm or better" awk -v m="$mm" 'BEGIN { exit !(m <= 0.06) }'
check "... and no row that reaches 0.06 mm takes less robot time" \
	bash -c "$(declare -f rows); rows t.log | awk -v s=$s -v b=$bound '\$4 <= 0.06 && \$6 <= 0.99 * b && \$5 < s { bad = 1 } END { exit bad }'"
check "... fewer poses than the full plan's 90" test "$n" -lt 90
check "... the table printed is the chosen plan's: $n poses" \
	test "$(grep -cE '^ +[0-9]+ +[0-9]+ +[0-9]+ +-?[0-9]+ +[0-9]+ ' t.log)" -eq "$n"
check "--check-config builds the same plan" expect_exit 0 cc.log "$LASERCALD" --check-config -c t.yaml
check "... $n poses" has "plan: $n poses" cc.log
check "plan.target_mm 0.001: refused (exit 2)" expect_exit 2 far.log "$LASERCALD" --plan -c far.yaml
check "... naming the best reachable error and the way out" \
	grep -Eq "plan.target_mm 0.001: no plan of up to 5 groups x 3 steps and no more poses reaches it \(the best predicts 0\.0[0-9]+ mm with [0-9]+ poses, worst plane; reaching it is also an RMS over the planes of 0\.000[0-9] mm or better\); raise plan.groups or plan.steps" far.log
check "--calibrate refuses it too (exit 2), before anything moves" \
	expect_exit 2 far-cal.log "$LASERCALD" --calibrate -c far.yaml -o r.yaml --dataset ds
finish
