#!/usr/bin/env bash
# lasercald --solve end to end: a synthetic dataset calibrates (exit 0, result
# written atomically, previous kept as .prev); bad and degenerate datasets are
# refused with a message naming the problem and exit 4; usage errors exit 2.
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

seed=${LC_SEED:-7}
echo "seed $seed (LC_SEED)"
"$SYNTH" --cell paper-sim --out "$tmp/good" --seed "$seed" --noise 0.2,0.02,0.005 >"$tmp/synth.log" 2>&1 ||
	{ echo "FAIL - lasercal-synth"; cat "$tmp/synth.log"; exit 1; }

check "solve converges (exit 0)" expect_exit 0 "$tmp/solve1.log" "$LASERCALD" --solve "$tmp/good" -o "$tmp/r.yaml"
check "summary printed" grep -q "fu" "$tmp/solve1.log"
check "result file has the contract's version key" grep -q '^lasercal_result: 1' "$tmp/r.yaml"
check "result says converged" grep -Eq '^ *converged: true' "$tmp/r.yaml"
check "second solve keeps the previous result as .prev" expect_exit 0 "$tmp/solve2.log" "$LASERCALD" --solve "$tmp/good" -o "$tmp/r.yaml"
check ".prev exists" test -s "$tmp/r.yaml.prev"
check "no temporary file left" bash -c "! ls '$tmp'/r.yaml.tmp* 2>/dev/null | grep -q ."

check "--paper-start: converges from the paper's closed form" expect_exit 0 "$tmp/paper.log" "$LASERCALD" --solve "$tmp/good" -o "$tmp/p.yaml" --paper-start --no-report
check "--paper-start: the summary names the start" grep -q 'start "full"' "$tmp/paper.log"
check "report files next to the result" bash -c "ls '$tmp'/r.opencv.yaml '$tmp'/r.camera_info.yaml '$tmp'/r.pose.txt '$tmp'/r.residuals.png >/dev/null"

# A degenerate dataset: keep only plane 0 (one plane pose).
mkdir -p "$tmp/oneplane"
awk '/^samples:/ {print; ins=1; next}
     ins && /^  - / {keep = 0}
     ins && /^  - plane: 0$/ {keep = 1}
     !ins || keep {print}' "$tmp/good/dataset.yaml" >"$tmp/oneplane/dataset.yaml"
check "one plane pose only: exit 4" expect_exit 4 "$tmp/one.log" "$LASERCALD" --solve "$tmp/oneplane" -o "$tmp/one.yaml"
check "one plane pose only: message says so" grep -qi "plane" "$tmp/one.log"
check "one plane pose only: no result written" test ! -e "$tmp/one.yaml"

mkdir -p "$tmp/broken"
sed '0,/hand_t:/s/hand_t: \[[^]]*\]/hand_t: [1, 2]/' "$tmp/good/dataset.yaml" >"$tmp/broken/dataset.yaml"
check "bad hand_t length: exit 4" expect_exit 4 "$tmp/broken.log" "$LASERCALD" --solve "$tmp/broken"
check "bad hand_t length: message names sample 0 and hand_t" grep -q "sample 0.*hand_t\|hand_t.*sample 0" "$tmp/broken.log"

check "missing dataset dir: exit 4" expect_exit 4 "$tmp/missing.log" "$LASERCALD" --solve "$tmp/nope"
check "missing dataset dir: message names it" grep -q "$tmp/nope" "$tmp/missing.log"
check "no DIR: usage, exit 2" expect_exit 2 "$tmp/usage.log" "$LASERCALD" --solve
check "unknown option: exit 2" expect_exit 2 "$tmp/usage2.log" "$LASERCALD" --solve --bogus "$tmp/good"

[ $fails -eq 0 ] && echo "all checks passed" || echo "$fails check(s) failed"
[ $fails -eq 0 ]
