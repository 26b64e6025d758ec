#!/usr/bin/env bash
# Hostile input cannot exhaust the machine (issue 14, the input items), with
# the issue's reproductions (DS = lasercal-synth --cell paper-sim --seed 7):
# every case runs under an address-space cap (ulimit -v) far below what the
# unbounded code took (3.1 GB for image_size [20000, 20000], 2.17 GB for a
# file of key: value lines, all memory for /dev/zero) and must end with its
# exit code and a message naming the limit, the file and the line.
#   - image_size: capped like configs; must agree with the frames (--redetect)
#     and the points; absolute image paths refused
#   - YAML: depth behind a quote in a plain scalar, node count, file size,
#     a second document, aliases
#   - FIFOs and endless files as -c, dataset.yaml and the --detect image
#   - -o a directory: refused (exit 2) before --solve or --calibrate runs
#   - exit codes: no stripe anywhere (also background == image) and one empty
#     sample are 4, a result that cannot be written is 4 as with --calibrate
#   - a sample that cannot be appended leaves no frame behind
set -u
BUILD=${BUILD:-build}
BUILD=$(cd "$BUILD" && pwd)
LASERCALD=$BUILD/lasercald
SYNTH=$BUILD/lasercal-synth
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
tmp=$(mktemp -d)
writers=()
trap 'for p in "${writers[@]}"; do kill "$p" 2>/dev/null; done; rm -rf "$tmp"' EXIT
cd "$tmp" || exit 1
fails=0
check() { # description, condition...
	local what=$1; shift
	if "$@"; then echo "ok   - $what"; else echo "FAIL - $what"; fails=$((fails + 1)); fi
}
CAP_KB=700000 # lasercald itself maps ~250 MB of libraries and thread stacks
# ASan reserves terabytes of shadow address space, so under it (check-san) no
# cap can apply: the cases still check exit codes and messages, `make test`
# their memory.
if ldd "$LASERCALD" 2>/dev/null | grep -q libasan; then CAP_KB=unlimited; fi
# capped LOG WANT_EXIT WANT_TEXT cmd...: under the cap, exit WANT_EXIT and a message with WANT_TEXT
capped() {
	local log=$1 want=$2 text=$3; shift 3
	(ulimit -v $CAP_KB; exec "$@") >"$log" 2>&1
	local rc=$?
	[ "$rc" -eq "$want" ] && grep -qF -- "$text" "$log" && return 0
	echo "     exit $rc (wanted $want), output (wanted \"$text\"):"
	sed 's/^/     | /' "$log" | tail -8
	return 1
}

"$SYNTH" --cell paper-sim --out DS --seed 7 >synth.log 2>&1 || { echo "FAIL - lasercal-synth"; cat synth.log; exit 1; }
copy_ds() { rm -rf "$1"; cp -r DS "$1"; }

# --- image_size
copy_ds huge
sed -i 's/^image_size: .*/image_size: [20000, 20000]/' huge/dataset.yaml
check "image_size [20000, 20000]: refused (exit 4), naming the limit" \
	capped huge.log 4 "huge/dataset.yaml:3: key 'image_size': 20000 x 20000 is over the limit (32768 per side" \
	"$LASERCALD" --solve huge -o huge.yaml
copy_ds small
sed -i 's/^image_size: .*/image_size: [64, 48]/' small/dataset.yaml
check "image_size [64, 48] for points of 640x480 frames: refused (exit 4)" \
	capped small.log 4 "sample 0: point 0 (194.785, 476) lies outside the image (image_size 64 x 48)" \
	"$LASERCALD" --solve small -o small.yaml
check "... and no result written" test ! -e small.yaml

# A recorded dataset with frames: a short run on the simulated cell (24 poses).
sed -e 's/^  groups: 3$/  groups: 2/' -e 's/^  steps: 3$/  steps: 1/' "$ROOT/config/sim.yaml" >sim24.yaml
grep -q '^  steps: 1$' sim24.yaml || { echo "FAIL - could not shorten the plan"; exit 1; }
"$LASERCALD" --calibrate -c sim24.yaml -o cal.yaml --dataset runs -q --no-report >cal.log 2>&1
rec=$(ls -d runs/*/ 2>/dev/null | head -n 1)
[ -n "$rec" ] && [ -s "$rec/dataset.yaml" ] && [ -s "$rec/frames/000000.pgm" ] ||
	{ echo "FAIL - no recorded dataset"; cat cal.log; exit 1; }
frames_ds() { # NAME: the recording (frames linked), points removed, image_size $2
	rm -rf "$1"; cp -al "$rec" "$1"; rm "$1/dataset.yaml"; cp "$rec/dataset.yaml" "$1/dataset.yaml"
	sed -i -e '/^    points:/d' -e '/^    point_sigma:/d' -e "s/^image_size: .*/image_size: [$2]/" "$1/dataset.yaml"
}
frames_ds wrongsize "700, 500"
check "--redetect with image_size [700, 500] for 640x480 frames: refused (exit 4), naming sample and file" \
	capped wrongsize.log 4 "sample 0: $PWD/wrongsize/frames/000000.pgm is 640 x 480, but the dataset's image_size is 700 x 500" \
	"$LASERCALD" --solve "$PWD/wrongsize" --redetect -o wrongsize.yaml --no-report
frames_ds rightsize "640, 480"
check "--redetect with the frames' image_size: converges" \
	capped rightsize.log 0 "result written" "$LASERCALD" --solve rightsize --redetect -o rightsize.yaml --no-report
frames_ds absolute "640, 480"
sed -i "0,/^    image: /s|^    image: .*|    image: \"$PWD/rightsize/frames/000000.pgm\"|" absolute/dataset.yaml
check "an absolute image path: refused (exit 4), naming sample and key" \
	capped absolute.log 4 "sample 0: key 'image': '$PWD/rightsize/frames/000000.pgm' is an absolute path" \
	"$LASERCALD" --solve absolute --redetect -o absolute.yaml

# --- exit codes: no stripe anywhere, one empty sample, the result not writable
frames_ds sameframe "640, 480"
sed -i -e '/^    background:/d' -e 's|^    image: \(.*\)|&\n    background: \1|' sameframe/dataset.yaml
grep -q '^    background: "frames/000000.pgm"' sameframe/dataset.yaml || echo "     (sameframe: no background line made)"
check "background equal to image everywhere: no stripe, exit 4 (was 1)" \
	capped sameframe.log 4 "none of the 24 samples has a stripe" \
	"$LASERCALD" --solve sameframe --redetect -o sameframe.yaml --no-report
copy_ds allempty
sed -i 's/^    points: .*/    points: []/' allempty/dataset.yaml
check "every sample without points: exit 4 (was 1)" \
	capped allempty.log 4 "none of the 90 samples has a stripe" "$LASERCALD" --solve allempty -o allempty.yaml
copy_ds oneempty
sed -i '0,/^    points: /s/^    points: .*/    points: []/' oneempty/dataset.yaml
# a missing start pose is no longer fatal (issue 15: any recorded pose is the
# group's reference): the one empty sample is left out and the cell solved
check "one sample without points (its group loses the start pose): solved without it, exit 0" \
	capped oneempty.log 0 "result written to oneempty.yaml" "$LASERCALD" --solve oneempty -o oneempty.yaml
# a run cut short inside a group (a disk-full run's 41 samples): the last
# group has one stripe; the solver says what is missing, never crashes
copy_ds cut41
awk '/^samples:/ { s = 1 } s && /^  - / { n++ } n <= 41 { print }' DS/dataset.yaml >cut41/dataset.yaml
check "41 samples, the last group cut to one stripe: exit 4 naming the poses to record" \
	capped cut41.log 4 "record another hand orientation" "$LASERCALD" --solve cut41 -o cut41.yaml --no-report
"$LASERCALD" --solve DS -o prev.yaml -q --no-report >prev.log 2>&1
cp prev.yaml prev.copy
# A result that cannot be written: files limited to 1 KiB (SIGXFSZ ignored: EFBIG)
check "a result that cannot be written: exit 4 (was 1), as --calibrate's disk-full case" \
	capped fsize.log 4 "prev.yaml: writing prev.yaml.tmp failed: File too large" \
	bash -c "trap '' XFSZ; ulimit -f 1; exec '$LASERCALD' --solve DS -o prev.yaml -q --no-report"
check "... the previous result unchanged, no temporary left" bash -c 'cmp -s prev.yaml prev.copy && [ ! -e prev.yaml.tmp ]'

# --- -o a directory
mkdir d2 && echo x >d2/keep.txt
check "--solve -o DIRECTORY: refused (exit 2) before the solve" \
	capped d2.log 2 "-o d2: is a directory; the result is a file" "$LASERCALD" --solve DS -o d2
check "... the directory untouched (not renamed to d2.prev)" bash -c '[ -d d2 ] && [ "$(cat d2/keep.txt)" = x ] && [ ! -e d2.prev ]'
check "--calibrate -o DIRECTORY: refused (exit 2) before the robot moves" \
	capped d2cal.log 2 "-o d2: is a directory" "$LASERCALD" --calibrate -c sim24.yaml -o d2 --dataset runs-d2
check "... nothing recorded" bash -c '[ ! -e runs-d2 ] && ! grep -q recording d2cal.log && [ ! -e d2.prev ]'
check "--calibrate -o in a missing directory: refused (exit 2) before the robot moves" \
	capped nodir.log 2 "-o nodir/r.yaml: directory nodir: No such file or directory" \
	"$LASERCALD" --calibrate -c sim24.yaml -o nodir/r.yaml --dataset runs-nodir

# --- YAML bounds
{ printf 'c: a '"'"'\nx: '; head -c 100000 /dev/zero | tr '\0' '['; head -c 100000 /dev/zero | tr '\0' ']'; echo; } >quote.yaml
check "config: 100000 '[' behind a quote in a plain scalar: refused at depth 64 (exit 2)" \
	capped quote.log 2 "quote.yaml:2: not accepted: lists and mappings nested deeper than 64" \
	"$LASERCALD" --check-config -c quote.yaml
mkdir -p quoteds && cp quote.yaml quoteds/dataset.yaml
check "dataset: the same: refused (exit 4)" \
	capped quoteds.log 4 "dataset.yaml:2: not accepted: lists and mappings nested deeper than 64" \
	"$LASERCALD" --solve quoteds
awk 'BEGIN { for (i = 0; i < 60000; i++) printf "k%d: value\n", i }' >lines.yaml
check "config of 60000 key: value lines: refused at the node limit (exit 2)" \
	capped lines.log 2 "not accepted: more than 100000 YAML nodes (the limit for configuration files)" \
	"$LASERCALD" --check-config -c lines.yaml
truncate -s 200M sparse.yaml
check "config of 200 MB: refused by its size (exit 2)" \
	capped sparse.log 2 "sparse.yaml: 209715200 bytes, over the limit of 1048576 bytes for configuration files" \
	"$LASERCALD" --check-config -c sparse.yaml
mkdir -p sparseds && truncate -s 200M sparseds/dataset.yaml
check "dataset.yaml of 200 MB: refused by its size (exit 4)" \
	capped sparseds.log 4 "over the limit of 67108864 bytes for dataset files" "$LASERCALD" --solve sparseds
copy_ds twodoc
printf -- '---\nlasercal_dataset: 1\n' >>twodoc/dataset.yaml
check "a second YAML document in dataset.yaml: refused (exit 4), naming the line" \
	capped twodoc.log 4 "twodoc/dataset.yaml:$(grep -n '^---$' twodoc/dataset.yaml | cut -d: -f1): not accepted: a second YAML document" \
	"$LASERCALD" --solve twodoc
copy_ds alias
sed -i '0,/^  - plane: 0$/s/^  - plane: 0$/  - \&s0\n    plane: 0/' alias/dataset.yaml
echo '  - *s0' >>alias/dataset.yaml
check "a sample reused through an alias: refused with a message for people (exit 4)" \
	capped alias.log 4 "not accepted: alias '*s0': lasercal files do not use YAML anchors and aliases" \
	"$LASERCALD" --solve alias
check "... not the internal tag message" bash -c '! grep -q "used twice" alias.log'

# --- FIFOs and endless files (a writer waits on each FIFO so that a reader
# that blocked in open() would get input and end instead of hanging the test)
fifo_with_writer() {
	mkfifo "$1"
	(printf 'lasercal_config: 1\n' >"$1") 2>/dev/null &
	writers+=($!)
}
fifo_with_writer cfg.fifo
check "-c FIFO: refused without blocking (exit 2)" \
	capped cfgfifo.log 2 "cfg.fifo: cannot read: is a FIFO (configuration files must be regular files)" \
	"$LASERCALD" --check-config -c cfg.fifo
check "-c /dev/zero: refused (exit 2)" \
	capped cfgzero.log 2 "/dev/zero: cannot read: is a character device" "$LASERCALD" --check-config -c /dev/zero
mkdir -p dsfifo dszero && ln -s /dev/zero dszero/dataset.yaml
fifo_with_writer dsfifo/dataset.yaml
check "dataset.yaml a FIFO: refused without blocking (exit 4)" \
	capped dsfifo.log 4 "dsfifo/dataset.yaml: cannot read: is a FIFO (dataset files must be regular files)" \
	"$LASERCALD" --solve dsfifo
check "dataset.yaml -> /dev/zero: refused (exit 4)" \
	capped dszero.log 4 "dszero/dataset.yaml: cannot read: is a character device" "$LASERCALD" --solve dszero
fifo_with_writer img.fifo
check "--detect FIFO: refused without blocking (exit 4)" \
	capped imgfifo.log 4 "img.fifo: cannot read: is a FIFO (image files must be regular files)" \
	"$LASERCALD" --detect img.fifo
check "--detect /dev/zero: refused (exit 4)" \
	capped imgzero.log 4 "/dev/zero: cannot read: is a character device" "$LASERCALD" --detect /dev/zero

# --- a sample that cannot be appended: its frame removed. Files limited to
# 301 KiB: every frame (640x480 PGM, 300 KiB) fits, dataset.yaml (~14 KiB a
# sample) outgrows it after ~21 of the 24 samples.
rm -rf runs-fsize
bash -c "trap '' XFSZ; ulimit -f 301; exec '$LASERCALD' --calibrate -c sim24.yaml -o fsize.yaml --dataset runs-fsize -q --no-report" \
	>fsize-run.log 2>&1
rc=$?
fsds=$(ls -d runs-fsize/*/ 2>/dev/null | head -n 1)
check "append past the file limit: the run fails with exit 4" test $rc -eq 4
check "... naming dataset.yaml" grep -q "dataset.yaml: write failed: File too large" fsize-run.log
nsamples=$(grep -c '^  - plane:' "$fsds/dataset.yaml" 2>/dev/null || echo 0)
nframes=$(ls "$fsds/frames" 2>/dev/null | grep -c -v '_off')
noff=$(ls "$fsds/frames" 2>/dev/null | grep -c '_off')
echo "     $nsamples samples recorded, $nframes frames and $noff laser-off frames on disk"
check "... no frame without its sample" \
	bash -c "[ $nsamples -gt 0 ] && [ $nsamples -lt 24 ] && [ $nframes -eq $nsamples ] && { [ $noff -eq 0 ] || [ $noff -eq $nsamples ]; }"

[ $fails -eq 0 ] && echo "all checks passed" || echo "$fails check(s) failed"
[ $fails -eq 0 ]
