#!/usr/bin/env bash
# lasercald --capture through a camera that needs no hardware (issue 19 item 2:
# "any driver"; the aravis driver's --capture is in aravis_camera.sh and
# aravis_calibrate.sh): the files camera replays a rendered stripe (a PGM
# drawn here, the stripe's centre known at every column). One frame written
# as PNG with its size, format and timing on stdout; with --detect the stripe
# centres exactly as `lasercald --detect` prints them for the PNG written and
# for the source frame; the default output name; --detect before --capture
# (the command word's flag, not a second command); an -o that cannot be
# written refused before the camera is opened (exit 2); a camera that does
# not open is exit 3. Runs without libaravis. 1.5 s of CPU (a few s under load).
set -u
source "$(dirname "$0")/cli_common.bash"
LASERCALD=$BUILD/lasercald
need "$LASERCALD"
command -v perl >/dev/null || { echo "perl missing"; exit 77; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cd "$tmp" || exit 1

# 320x240 8-bit: background 20, a Gaussian stripe (sigma 1.5 px, peak 200)
# whose centre is at row 100 + x/8 in column x
mkdir frames
perl -e 'my ($w, $h) = (320, 240); print "P5\n$w $h\n255\n";
	for my $y (0 .. $h - 1) { for my $x (0 .. $w - 1) {
		my $c = 100 + $x / 8; print pack("C", int(20 + 200 * exp(-(($y - $c)**2) / (2 * 1.5**2)) + 0.5)); } }' \
	>frames/f000.pgm
# config/sim.yaml with the camera section a files camera with these options
files_yaml() { # out, dir
	{
		sed '/^camera:/,$d' "$ROOT/config/sim.yaml"
		printf 'camera:\n  driver: files\n  options:\n    dir: %s\n    loop: true\n\n' "$2"
		sed -n '/^robot:/,$p' "$ROOT/config/sim.yaml"
	} >"$1"
}
files_yaml cam.yaml frames
centres() { sed -n '/^# [0-9]* centres/,$p' "$1"; } # the detector's lines, without --detect's header

check "--capture -c FILE -o IMAGE --detect: exit 0" \
	expect_exit 0 cap.out "$LASERCALD" --capture -c cam.yaml -o frame.png --detect
check "... the camera named, the frame's size, depth and largest value" bash -c \
	"grep -q '^camera: files (opened in ' cap.out && grep -qx 'frame: 320x240, 8-bit, largest value 255, sequence 0' cap.out"
check "... the timing and the image written" bash -c "grep -q '^timing: exposure began .* ms after the request, the frame was here .* ms after it' cap.out && grep -qx 'image: frame.png' cap.out"
# the PNG signature, then IHDR with width 320 (0x140) and height 240 (0xf0)
check "... a 320x240 PNG" test "$(od -An -tx1 -N24 frame.png | tr -d ' \n')" = 89504e470d0a1a0a0000000d4948445200000140000000f0
"$LASERCALD" --detect frame.png >det-png.out 2>&1
"$LASERCALD" --detect frames/f000.pgm >det-pgm.out 2>&1
check "--detect: the stripe centres of --detect on the PNG written" cmp -s <(centres cap.out) <(centres det-png.out)
check "... and of --detect on the source frame" cmp -s <(centres cap.out) <(centres det-pgm.out)
# the centres are the drawn stripe's: every column, within 0.05 px of row 100 + u/8
check "... 320 centres, each within 0.05 px of the drawn stripe" bash -c "centres() { sed -n '/^# [0-9]* centres/,\$p' \"\$1\"; }
	centres cap.out | awk '!/^#/ { n++; d = \$2 - (100 + \$1 / 8); if (d < 0) d = -d; if (d > m) m = d }
		END { printf \"     %d centres, largest error %.4f px\n\", n, m; exit !(n == 320 && m < 0.05) }'"

check "lasercald -o IMAGE --detect --capture -c FILE: the same frame and centres" \
	expect_exit 0 cap2.out "$LASERCALD" -o frame2.png --detect --capture -c cam.yaml
check "... (the same lines but the timing)" cmp -s <(grep -v '^camera\|^timing\|^image' cap.out) \
	<(grep -v '^camera\|^timing\|^image' cap2.out)
mkdir here && cp cam.yaml here/ && ln -s "$tmp/frames" here/frames
check "without -o: lasercal-capture.png in the working directory" bash -c \
	"cd here && '$LASERCALD' --capture -c cam.yaml >def.out 2>&1 && grep -qx 'image: lasercal-capture.png' def.out && [ -s lasercal-capture.png ]"

# refusals: nothing opened for an output that cannot be written
files_yaml nodir.yaml no-such-dir
check "-o a directory: exit 2" expect_exit 2 odir.out "$LASERCALD" --capture -c cam.yaml -o .
check "... saying so, with a file name to give" has "-o .: is a directory; the image is a file (e.g. ./lasercal-capture.png)" odir.out
check "-o in a missing directory: exit 2 before the camera is opened" \
	expect_exit 2 omiss.out "$LASERCALD" --capture -c nodir.yaml -o no/such/frame.png
check "... naming the directory, not the camera" bash -c "grep -q 'directory no/such' omiss.out && ! grep -q 'camera' omiss.out"
check "a camera that does not open: exit 3 naming it" expect_exit 3 nocam.out "$LASERCALD" --capture -c nodir.yaml -o x.png
check "... (camera 'files': no-such-dir)" has "camera 'files': no-such-dir" nocam.out
check "... and no image" test ! -e x.png
check "an unknown option: exit 2 with the usage" expect_exit 2 bad.out "$LASERCALD" --capture --nosuch
check "... naming it" has "unknown option '--nosuch'" bad.out

finish
