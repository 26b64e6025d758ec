#!/usr/bin/env bash
# lasercald --calibrate with a single-point laser (issue 20) on the simulated
# point cell (config/sim-point.yaml, a shorter plan: 3 planes x 2 groups x 2
# steps, 42 poses, one of them without its spot: skipped): exit 0, a result with laser: point and the ray, the camera
# position within 4 sigma + 0.5 mm of the truth; the dataset has laser: point,
# a spot, an image and a laser-off frame per sample; --solve replays it to the
# same numbers, from the recorded spots and from the frames alone (spots
# detected). Then the config's point keys: --check-config and --plan accept
# them, and malformed ones exit 2 naming file:line and the key.
set -u
. "$(dirname "$0")/cli_common.bash"
LASERCALD=$BUILD/lasercald
need "$LASERCALD"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cd "$tmp" || exit 1

# pose 5's spot hidden (as if occluded): retried, then skipped
sed -e 's/^  groups: 3$/  groups: 2/' -e 's/^  steps: 3$/  steps: 2/' \
	-e 's/^    cell: paper-sim-point$/&\n    no_stripe_poses: [5]/' "$ROOT/config/sim-point.yaml" >pt.yaml
grep -q '^  groups: 2$' pt.yaml && grep -q '^  steps: 2$' pt.yaml && grep -q '^    no_stripe_poses: \[5\]$' pt.yaml ||
	{ echo "FAIL - config/sim-point.yaml changed: groups: 3 / steps: 3 / cell: paper-sim-point not found"; exit 1; }

# |error| < 4 sigma + 0.5 mm for each of the summary's camera t rows
# ("camera tx [mm] closed refined sigma true error")
near_truth() {
	awk '/^ *camera t[xyz] \[mm\]/ { i++; e = $8 < 0 ? -$8 : $8
			printf "     camera %s: error %s mm, sigma %s mm\n", $2, $8, $6
			if (!(e < 4 * $6 + 0.5)) bad++ }
		END { exit !(i == 3 && !bad) }' "$1"
}
cam_t() { grep -A3 '^camera_in_base:' "$1" | sed -n 's/^  t: \[\(.*\)\]/\1/p' | tr -d ','; }
same_t() { # result_a result_b: camera t within 0.001 mm per axis
	paste <(cam_t "$1" | tr ' ' '\n') <(cam_t "$2" | tr ' ' '\n') |
		awk 'NF == 2 { n++; d = $1 - $2; if (d < 0) d = -d; if (d > 0.001) bad++ } END { exit !(n == 3 && !bad) }' ||
		{ echo "     camera t $(cam_t "$1") against $(cam_t "$2")"; return 1; }
}
has_ray() { grep -A2 '^laser_in_hand:' "$1" | grep -q '^  direction: \['; }

check "point --calibrate converges (exit 0)" expect_exit 0 run.log "$LASERCALD" --calibrate -c pt.yaml -o r.yaml \
	--dataset ds --no-report
check "  41 of 42 poses recorded, the hidden one skipped" has "run: 41 of 42 poses recorded, 1 skipped" run.log
check "  visited again after the arm left it" grep -q '^lasercald: warning: pose 5 (.*): no spot in its frame, found after the arm had left' run.log
check "  then skipped after its retries" grep -q '^lasercald: warning: pose 5 (.*): no spot after 3 captures; pose skipped$' run.log
check "  result says laser: point" grep -q '^laser: point$' r.yaml
check "  result gives the ray" has_ray r.yaml
check "  camera position near the truth" near_truth run.log
grep '^camera position error' run.log | sed 's/^/     /'
ds=$(ls -d ds/*/ | head -n 1)
check "  dataset says laser: point" grep -q '^laser: point$' "$ds/dataset.yaml"
check "  a spot per sample" test "$(grep -c '^    spot: \[[-0-9.e]*, [-0-9.e]*\]$' "$ds/dataset.yaml")" -eq 41
check "  an image and a laser-off frame per sample" test "$(grep -c '^    image: ' "$ds/dataset.yaml")" -eq 41 -a \
	"$(grep -c '^    background: ' "$ds/dataset.yaml")" -eq 41
check "  the frames are there" test -s "$ds/frames/000041.pgm" -a -s "$ds/frames/000041_off.pgm"

# --solve with the run's estimator (config solver: hand_sigma 0.02 mm, 0.005 deg)
check "replay of the recorded spots converges" expect_exit 0 replay.log "$LASERCALD" --solve "$ds" -o replay.yaml \
	--hand-sigma 0.02,0.005 --no-report
check "  the run's camera position" same_t r.yaml replay.yaml
mkdir -p nospot && ln -s "$(cd "$ds" && pwd)/frames" nospot/frames
grep -v '^    spot:\|^    point_sigma:' "$ds/dataset.yaml" >nospot/dataset.yaml
check "frames without spots: detected, converges" expect_exit 0 nospot.log "$LASERCALD" --solve nospot -o nospot.yaml \
	--hand-sigma 0.02,0.005 --no-report
check "  all 41 samples used" has '41 samples, 41 points' nospot.log
check "  the run's camera position" same_t r.yaml nospot.yaml
mkdir -p cancel && ln -s "$(cd "$ds" && pwd)/frames" cancel/frames
sed 's/^    background: "\(frames\/[0-9]*\)_off\.pgm"$/    background: "\1.pgm"/' nospot/dataset.yaml >cancel/dataset.yaml
check "a laser-off frame equal to its image: no spot, exit 4" expect_exit 4 cancel.log "$LASERCALD" --solve cancel \
	-o cancel.yaml --no-report
check "  saying so" has "none of the 41 samples has a spot" cancel.log

# the config's point keys
check "--check-config: ok" expect_exit 0 cc.log "$LASERCALD" --check-config -c pt.yaml
check "  says a point laser" has "a point laser" cc.log
check "--plan: exit 0, every spot in view" expect_exit 0 plan.log "$LASERCALD" --plan -c pt.yaml
check "  no Cramer-Rao figures claimed" has "predicted uncertainty: none for a point laser" plan.log
bad() { # name, sed script, text the error must have
	sed "$2" pt.yaml >"bad-$1.yaml"
	check "$1: exit 2" expect_exit 2 "bad-$1.log" "$LASERCALD" --check-config -c "bad-$1.yaml"
	check "  names file:line and the key" has "bad-$1.yaml:" "bad-$1.log"
	check "  says: $3" has "$3" "bad-$1.log"
}
bad laser-kind 's/^  laser: point$/  laser: dot/' "key 'cell.laser': 'dot', expected line or point"
bad plane-for-ray 's/^    point: \[.*\]$/    a: [10.0, -18.0, 60.0]/' "key 'cell.laser_in_hand.a': a point laser"
bad no-direction '/^    direction: \[0.97/d' "cell.laser_in_hand.direction"
bad zero-direction 's/^    direction: \[0.97.*\]$/    direction: [0, 0, 0]/' \
	"key 'cell.laser_in_hand.direction': the vector is zero"
bad ray-for-line 's/^  laser: point$/  laser: line/' "a ray {point, direction} is a point laser's"
bad optimise 's/^plan:$/plan:\n  optimise: true/' "key 'plan.optimise': not with a point laser"
bad sim-line-cell 's/^    cell: paper-sim-point$/    cell: paper-sim/' "'paper-sim' has a line laser, but cell.laser is point"
finish
