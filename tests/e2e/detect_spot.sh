#!/usr/bin/env bash
# lasercald --detect --spot (issue 20 item 4) on spots that lasercal-render
# draws with exact ground truth: a grey 8-bit PNG, a 16-bit PGM, a green spot
# in an RGB PNG under white light with its laser-off frame, a spot whose core
# clips. Each prints one line "u v width strength" within a few hundredths of
# a pixel of the truth (the width within 5 %); a frame without a spot says
# "# no spot found" and two equal spots "# ambiguous:" (exit 0 both, as for
# stripes), --roi around one of them finds that one; --predict with --spot is a usage error (exit 2), an unreadable
# image a data error (exit 4). ~1 s.
set -u
source "$(dirname "$0")/cli_common.bash"
LASERCALD=$BUILD/lasercald
RENDER=$BUILD/lasercal-render
need "$LASERCALD" "$RENDER"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cd "$tmp" || exit 1

# spot_ok OUT U V SIGMA TOL: OUT's one result line is the spot at (U, V) within
# TOL px, its width within 5 % of SIGMA
spot_ok() {
	awk -v u="$2" -v v="$3" -v s="$4" -v tol="$5" '
		!/^#/ { n++; du = $1 - u; dv = $2 - v; e = sqrt(du * du + dv * dv); w = $3 }
		END { printf "     %d line(s), centre off by %.4f px, width %.3f (truth %.3f)\n", n, e, w, s
		      exit !(n == 1 && e < tol && w > 0.95 * s && w < 1.05 * s) }' "$1"
}

check "lasercal-render: a grey PNG, the truth printed" \
	expect_exit 0 r1.out "$RENDER" -o grey.png --spot 101.37,77.82,2.2,180 --noise 2 --gradient 0.05,-0.02 --seed 3
check "... the truth line" has "spot 101.370000 77.820000 2.200000 2.200000 0.000 180.000" r1.out
check "--detect --spot on it: exit 0" expect_exit 0 d1.out "$LASERCALD" --detect grey.png --spot
check "... one spot within 0.05 px, width within 5 %" spot_ok d1.out 101.37 77.82 2.2 0.05
check "... the column header" has "# u v width strength" d1.out

"$RENDER" -o deep.pgm --bits 16 --ambient 1000 --spot 40.6,200.25,3.5,3000,2.5,40 --noise 20 --seed 4 >/dev/null
check "--spot before the image, a 16-bit PGM, an elliptical spot" \
	expect_exit 0 d2.out "$LASERCALD" --detect --spot deep.pgm
check "... within 0.05 px, width the axes' geometric mean" spot_ok d2.out 40.6 200.25 "$(awk 'BEGIN { print sqrt(3.5 * 2.5) }')" 0.05
check "... the ellipse (3.5 x 2.5 px at 40 deg) in a comment" bash -c "grep -q '^# ellipse sigma 3\.[45][0-9]* x 2\.[45][0-9]* px, major axis at \(39\|40\)\.' d2.out"

"$RENDER" -o green.png --off green_off.png --laser-color green --ambient 120 --gradient 0.3,0.1 \
	--spot 250.4,60.9,2.5,200 --noise 2 --seed 5 >/dev/null
check "a green spot in RGB with --background and --laser-color: exit 0" \
	expect_exit 0 d3.out "$LASERCALD" --detect green.png --spot --background green_off.png --laser-color green
check "... within 0.05 px" spot_ok d3.out 250.4 60.9 2.5 0.05
check "... the laser colour said" has "# laser colour green" d3.out

"$RENDER" -o clipped.png --spot 160.25,120.6,3,700 --noise 2 --seed 6 >/dev/null
check "a clipped core: exit 0" expect_exit 0 d4.out "$LASERCALD" --detect clipped.png --spot
check "... fitted without the clipped pixels, within 0.05 px" spot_ok d4.out 160.25 120.6 3 0.05
check "... which it counts" bash -c "grep -q '^# 1 spot, .*([1-9][0-9]* clipped left out)' d4.out"

"$RENDER" -o none.png --spot 10,10,2,0 --noise 3 --seed 7 >/dev/null
check "no spot: exit 0" expect_exit 0 d5.out "$LASERCALD" --detect none.png --spot
check "... '# no spot found', no result line" bash -c "grep -q '^# no spot found' d5.out && ! grep -qv '^#' d5.out"

"$RENDER" -o two.png --spot 80.3,60.2,2,150 --spot 230.8,170.4,2,140 --noise 2 --seed 8 >/dev/null
check "two equal spots: exit 0" expect_exit 0 d6.out "$LASERCALD" --detect two.png --spot
check "... flagged '# ambiguous:', naming the other" has "# ambiguous: a second spot at (230.8, 170.4)" d6.out
check "... the brighter one reported" spot_ok d6.out 80.3 60.2 2 0.1
check "--roi around the other: exit 0" expect_exit 0 d7.out "$LASERCALD" --detect two.png --spot --roi 200,140,60,60
check "... that one, not ambiguous" bash -c "! grep -q '^# ambiguous' d7.out"
check "... within 0.05 px" spot_ok d7.out 230.8 170.4 2 0.05

check "--spot with --predict: exit 2" expect_exit 2 u1.out "$LASERCALD" --detect grey.png --spot --predict 0,0,10,10
check "... saying why" has "--predict is for a stripe" u1.out
check "an unreadable image: exit 4" expect_exit 4 u2.out "$LASERCALD" --detect no-such.png --spot
check "--help names --spot" bash -c "'$LASERCALD' --detect --help | grep -q -- '--spot'"

finish
