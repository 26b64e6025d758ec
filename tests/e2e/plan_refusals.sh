#!/usr/bin/env bash
# Issue 17 item 6: a refused plan says the way out. Every refusal of plan
# building (the view of the stripes, the step), the Cramer-Rao check and the
# safety envelope names the key to change and how, in lasercald --plan and in
# --calibrate (which refuses before anything moves); --check-config also
# shows its FILE:LINE (tests/e2e/check_config.sh). ~3 s.
set -u
source "$(dirname "$0")/cli_common.bash"
LASERCALD=$BUILD/lasercald
need "$LASERCALD"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cd "$tmp" || exit 1
SIM=$ROOT/config/sim.yaml
# refused NAME SED WAY-OUT: --plan on sim.yaml edited by SED exits 2 with WAY-OUT
refused() {
	local name=$1 edit=$2 way=$3
	sed "$edit" "$SIM" >"$name.yaml"
	cmp -s "$name.yaml" "$SIM" && { echo "     the edit '$edit' changed nothing"; return 1; }
	"$LASERCALD" --plan -c "$name.yaml" >"$name.log" 2>&1
	local rc=$?
	[ $rc -eq 2 ] || { echo "     exit $rc, wanted 2"; tail -3 "$name.log"; return 1; }
	grep -qF -- "$way" "$name.log" || { echo "     no '$way' in:"; sed 's/^/     | /' "$name.log" | tail -3; return 1; }
}
check "groups: 1 -> use plan.groups >= 2" refused g1 's/^  groups: 3/  groups: 1/' "use plan.groups >= 2"
check "directions: 1 -> use plan.directions: 3" refused d1 's/^  directions: 3/  directions: 1/' "use plan.directions: 3"
check "one working plane -> give at least 2 working-plane poses" \
	refused p1 '/a: \[150.0, 140.0, -170.0\]/d; /a: \[-2.0, 12.0, 35.0\]/d' "give at least 2 working-plane poses (cell.working_planes)"
check "a step too long for the view -> a shorter plan.step_mm" \
	refused step 's/^  step_mm: auto/  step_mm: 140/' "use a shorter plan.step_mm (or step_mm: auto) or fewer plan.steps"
check "the camera looking away -> check cell.camera and the planes" \
	refused away 's/zyx_deg: \[-89.0, -11.5, -171.0\]/zyx_deg: [-89.0, -11.5, 9.0]/' "check the nominal cell.camera (zyx_deg, t) and cell.working_planes[0]"
check "a pose above the box -> raise safety.box.max[2] above the pose's z" \
	refused box 's/^    max: \[850.0, 450.0, 700.0\]/    max: [850.0, 450.0, 250.0]/' "raise safety.box.max[2] above"
check "... with the other way out too" grep -qF "else put the working plane poses nearer the arm (cell.working_planes) or shorten plan.step_mm" box.log
check "a pose below the box -> lower safety.box.min[2]" \
	refused low 's/^    min: \[200.0, -300.0, 80.0\]/    min: [200.0, -300.0, 200.0]/' "lower safety.box.min[2] below"
check "beyond the reach -> check safety.reach" \
	refused reach 's/^    radius_mm: 920.0/    radius_mm: 600.0/' "check safety.reach against the arm's data sheet"
# the value named is that of the pose refused; raised well above it, the plan passes
z=$(sed -n 's/.*z = \([0-9.]*\) mm is outside the safety box.*/\1/p' box.log)
to=$(sed -n 's/.*raise safety\.box\.max\[2\] above \([0-9]*\), with room.*/\1/p' box.log)
check "... above $to: the refused z = $z rounded up" awk -v z="$z" -v to="$to" 'BEGIN { exit !(z != "" && to + 0 >= z + 0 && to - z < 1) }'
sed 's/^    max: \[850.0, 450.0, 700.0\]/    max: [850.0, 450.0, '"$((to + 40))"'.0]/' "$SIM" >raised.yaml
check "... and with it raised 40 mm above, the plan passes" bash -c "'$LASERCALD' --plan -c raised.yaml >raised.log 2>&1"

# --calibrate refuses before moving, with the same way out
"$LASERCALD" --calibrate -c g1.yaml -o r.yaml --dataset ds >cal.log 2>&1
rc=$?
check "--calibrate with groups: 1: exit 2" test $rc -eq 2
check "... the way out" grep -qF "use plan.groups >= 2" cal.log
check "... nothing recorded" test ! -e ds

finish
