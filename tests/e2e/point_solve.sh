#!/usr/bin/env bash
# A point-laser dataset (laser: point, one spot per sample; issue 20) end to
# end: lasercal-synth writes one from the paper's point-laser cell, lasercald
# --solve calibrates it (exit 0) into a result with laser: point and the ray,
# the camera position within 4 sigma + 0.5 mm of the truth; a point dataset
# whose samples have only images has its spots detected in them (end to end
# in point_calibrate.sh), and an empty image is refused naming the file.
set -u
BUILD=${BUILD:-build}
LASERCALD=$BUILD/lasercald
SYNTH=$BUILD/lasercal-synth
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fails=0
check() { # description, condition...
	local what=$1; shift
	if "$@"; then echo "ok   - $what"; else echo "FAIL - $what"; fails=$((fails + 1)); fi
}
expect_exit() { # want, log, cmd...
	local want=$1 log=$2; shift 2
	"$@" >"$log" 2>&1
	local rc=$?
	[ "$rc" -eq "$want" ] || { echo "     exit $rc, wanted $want; output:"; sed 's/^/     | /' "$log" | tail -20; return 1; }
}
# refined camera position within 4 sigma + 0.5 mm of truth.yaml's, per axis
near_truth() { # log truth.yaml
	local truth
	truth=$(grep -A3 '^camera_in_base:' "$2" | sed -n 's/^  t: \[\(.*\)\]/\1/p' | tr -d ',')
	awk -v truth="$truth" 'BEGIN { split(truth, t, " ") }
		/^ *camera t[xyz] \[mm\]/ { i++; e = $5 - t[i]; if (e < 0) e = -e
			printf "     camera %s: %s, truth %s, sigma %s\n", $2, $5, t[i], $6
			if (!(e < 4 * $6 + 0.5)) bad++ }
		END { exit !(i == 3 && !bad) }' "$1"
}

seed=${LC_SEED:-3}
echo "seed $seed (LC_SEED)"
"$SYNTH" --cell paper-sim-point --out "$tmp/pt" --seed "$seed" --noise 0.1,0.1,0.005 >"$tmp/synth.log" 2>&1 ||
	{ echo "FAIL - lasercal-synth"; cat "$tmp/synth.log"; exit 1; }
check "the dataset says laser: point" grep -q '^laser: point$' "$tmp/pt/dataset.yaml"
check "each sample has its spot" test "$(grep -c '^    spot: \[' "$tmp/pt/dataset.yaml")" -eq 90

check "point solve converges (exit 0)" expect_exit 0 "$tmp/solve.log" "$LASERCALD" --solve "$tmp/pt" -o "$tmp/r.yaml" --no-report
check "result says laser: point" grep -q '^laser: point$' "$tmp/r.yaml"
has_ray() { grep -A2 '^laser_in_hand:' "$1" | grep -q '^  direction: \['; }
check "result gives the ray" has_ray "$tmp/r.yaml"
check "summary names the laser point" grep -q 'laser point x' "$tmp/solve.log"
check "camera position near the truth" near_truth "$tmp/solve.log" "$tmp/pt/truth.yaml"

# images only, no spot: the spot is looked for in the image, and an empty
# one is a data error naming the sample and the file
mkdir -p "$tmp/img"
: >"$tmp/img/a.png"
sed -e 's/^    spot: \[.*\]$/    image: a.png/' "$tmp/pt/dataset.yaml" >"$tmp/img/dataset.yaml"
check "point dataset with an empty image: exit 4" expect_exit 4 "$tmp/img.log" "$LASERCALD" --solve "$tmp/img" -o "$tmp/i.yaml"
check "  naming the sample and the file" grep -q "sample 0: .*img/a.png: empty file" "$tmp/img.log"

[ "$fails" -eq 0 ] && echo "point_solve: all passed" || echo "point_solve: $fails failed"
exit $((fails != 0))
