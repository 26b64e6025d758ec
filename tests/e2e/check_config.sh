#!/usr/bin/env bash
# lasercald --check-config checks what --calibrate checks before the robot
# moves, opening nothing: every key of both drivers (the staubli driver and
# its transport included), the plan as --calibrate builds it (with the
# Cramer-Rao degeneracy check) and every planned pose against the safety
# envelope. Each refusal names FILE:LINE of the key to change, says how (the
# way out) and exits 2; --calibrate and --plan refuse the same configurations.
# The example configurations pass. Cheap: no calibration runs (~2 s).
set -u
source "$(dirname "$0")/cli_common.bash"
LASERCALD=$BUILD/lasercald
need "$LASERCALD"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cd "$tmp" || exit 1
# line FILE REGEX: the number of the first line of FILE matching REGEX
line() { grep -n -m1 -E -- "$2" "$1" | cut -d: -f1; }

SIM=$ROOT/config/sim.yaml
check "config/sim.yaml: ok (exit 0)" expect_exit 0 sim.log "$LASERCALD" --check-config -c "$SIM"
check "... the plan checked: 90 poses inside the envelope" has "plan: 90 poses" sim.log
check "... ends with FILE: ok" has "$SIM: ok" sim.log
check "config/lasercald.yaml (the example real cell): ok (exit 0)" \
	expect_exit 0 real.log "$LASERCALD" --check-config -c "$ROOT/config/lasercald.yaml"
# the example of lasercald.yaml(5), as printed there
perl -0777 -ne 'print $1 if /^\.SH EXAMPLE\n.*?^\.nf\n\.ft CW\n(.*?)^\.ft\n/ms' "$ROOT/man/lasercald.yaml.5" |
	sed 's/\\-/-/g; s/\\(:a/a/g' >man-example.yaml
check "the example of lasercald.yaml(5): ok (exit 0)" expect_exit 0 man.log "$LASERCALD" --check-config -c man-example.yaml

# The simulated cell with the staubli driver and the given options lines.
staubli_cfg() { # out, option lines...
	local out=$1; shift
	{
		sed -n '1,/^robot:/p' "$SIM"
		printf '  driver: staubli\n  options:\n'
		printf '    %s\n' "$@"
		printf '\n'
		sed -n '/^plan:/,$p' "$SIM"
	} >"$out"
}
staubli_cfg good.yaml "transport: tcp" "host: 127.0.0.1" "port: 5653" "keepalive: true"
check "staubli options: ok, nothing connects (exit 0)" expect_exit 0 good.log "$LASERCALD" --check-config -c good.yaml

# 1. a misspelt staubli key
staubli_cfg typo.yaml "transport: tcp" "host: 127.0.0.1" "keepalvie: true"
check "misspelt staubli key: refused (exit 2)" expect_exit 2 typo.log "$LASERCALD" --check-config -c typo.yaml
check "... naming typo.yaml:LINE and the key" has "typo.yaml:$(line typo.yaml keepalvie): staubli options: unknown key 'keepalvie'" typo.log
check "... listing the keys it knows" has "(transport, host, port, keepalive," typo.log
check "--calibrate refuses it too (exit 2), before connecting" \
	expect_exit 2 typo-cal.log "$LASERCALD" --calibrate -c typo.yaml --dataset ds -o r.yaml
check "... with the same message" has "typo.yaml:$(line typo.yaml keepalvie): staubli options: unknown key 'keepalvie'" typo-cal.log

staubli_cfg port.yaml "host: 127.0.0.1" "port: 70000"
check "staubli port: 70000: refused (exit 2)" expect_exit 2 port.log "$LASERCALD" --check-config -c port.yaml
check "... naming port.yaml:LINE, the key and the range" has "port.yaml:$(line port.yaml 'port: 70000'): staubli: key 'port': 70000 is outside [1, 65535]" port.log
staubli_cfg serial.yaml "transport: serial" "baud: 115200"
check "transport serial without a device: refused (exit 2)" expect_exit 2 serial.log "$LASERCALD" --check-config -c serial.yaml
check "... saying what to add" has "transport serial needs 'device'" serial.log

# the pose order: design is accepted, anything else refused at its line
sed 's/^plan:$/plan:\n  order: design/' "$SIM" >order-design.yaml
check "plan.order: design: ok (exit 0)" expect_exit 0 order-design.log "$LASERCALD" --check-config -c order-design.yaml
sed 's/^plan:$/plan:\n  order: fastest/' "$SIM" >order-bad.yaml
check "plan.order: fastest: refused (exit 2)" expect_exit 2 order-bad.log "$LASERCALD" --check-config -c order-bad.yaml
check "... naming order-bad.yaml:LINE and the orders there are" \
	has "order-bad.yaml:$(line order-bad.yaml 'order: fastest'): key 'plan.order': 'fastest' is not an order (travel or design)" order-bad.log

# 2. a plan that leaves the safety box (the planned poses reach z ~ 300 mm)
sed 's/^    max: \[850.0, 450.0, 700.0\]/    max: [850.0, 450.0, 250.0]/' "$SIM" >box.yaml
check "plan outside the safety box: refused (exit 2)" expect_exit 2 box.log "$LASERCALD" --check-config -c box.yaml
check "... at box.yaml:LINE of safety.box.max" has "box.yaml:$(line box.yaml '^    max: \[850.0, 450.0, 250.0\]'): key 'safety.box.max': plan refused:" box.log
check "... naming the pose and the limit" grep -Eq 'pose [0-9]+ \(plane .*z = [0-9.]+ mm is outside the safety box' box.log
check "... with the way out" grep -Eq 'raise safety\.box\.max\[2\] above [0-9]+' box.log
check "--plan refuses it (exit 2) with the same way out" expect_exit 2 box-plan.log "$LASERCALD" --plan -c box.yaml
check "... (--plan)" grep -Eq 'raise safety\.box\.max\[2\] above [0-9]+' box-plan.log
sed 's/^    radius_mm: 920.0/    radius_mm: 600.0/' "$SIM" >reach.yaml
check "plan beyond the reach: refused (exit 2) at safety.reach" expect_exit 2 reach.log "$LASERCALD" --check-config -c reach.yaml
check "... at reach.yaml:LINE of safety.reach" has "reach.yaml:$(line reach.yaml '^  reach:'): key 'safety.reach': plan refused:" reach.log

# 3. groups: 1 (one hand orientation per plane cannot determine the cell)
sed 's/^  groups: 3/  groups: 1/' "$SIM" >g1.yaml
check "groups: 1: refused (exit 2)" expect_exit 2 g1.log "$LASERCALD" --check-config -c g1.yaml
check "... at g1.yaml:LINE of plan.groups" has "g1.yaml:$(line g1.yaml '^  groups: 1'): key 'plan.groups': plan refused:" g1.log
check "... the Cramer-Rao check's reason" has "the plan cannot determine the cell" g1.log
check "... and the way out" has "use plan.groups >= 2" g1.log
check "--plan gives the same way out (exit 2)" expect_exit 2 g1-plan.log "$LASERCALD" --plan -c g1.yaml
check "... (--plan)" has "use plan.groups >= 2" g1-plan.log
sed 's/^  directions: 3/  directions: 2/' "$SIM" >d2.yaml
check "directions: 2: refused (exit 2)" expect_exit 2 d2.log "$LASERCALD" --check-config -c d2.yaml
check "... at plan.directions with the way out" has "d2.yaml:$(line d2.yaml '^  directions: 2'): key 'plan.directions'" d2.log
check "... (use plan.directions: 3)" has "use plan.directions: 3" d2.log
finish
