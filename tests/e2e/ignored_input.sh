#!/usr/bin/env bash
# Issue 17 item 9: no input silently ignored, no empty or doubled words.
#  - lasercald --solve DIR --pixel-sigma PX alone (the paper's estimator does
#    not weight: the result said pixel_sigma: .nan) is refused, exit 2; with
#    --robust it is used (fit.pixel_sigma: PX, source given);
#  - --solve DIR --redetect on a dataset without images is refused naming the
#    sample, exit 2;
#  - lasercal-synth --out over a non-empty directory is refused (exit 2)
#    unless --force; an empty one is fine;
#  - lasercalctl --json with the service unreachable prints a JSON error
#    object on stdout (it printed nothing), exit 3;
#  - after a camera error the run summary says "no dataset written" (it said
#    "dataset " with an empty name);
#  - lasercalctl says "verify: pass: ..." and "state: paused" (not "pass
#    (pass: ...", "paused (paused)"), against a stand-in service.
# ~4 s.
set -u
source "$(dirname "$0")/cli_common.bash"
LASERCALD=$BUILD/lasercald
SYNTH=$BUILD/lasercal-synth
CTL=$BUILD/lasercalctl
need "$LASERCALD" "$SYNTH" "$CTL"
tmp=$(mktemp -d)
srv=
trap '[ -n "$srv" ] && kill "$srv" 2>/dev/null; rm -rf "$tmp"' EXIT
cd "$tmp" || exit 1

"$SYNTH" --cell paper-sim --out d --seed 5 --groups 2 --steps 2 --noise 0.3,0,0 >synth.log 2>&1 ||
	{ echo "FAIL - lasercal-synth"; cat synth.log; exit 1; }

# --pixel-sigma alone
check "lasercald --solve DIR --pixel-sigma 0.5: exit 2" expect_exit 2 ps.log "$LASERCALD" --solve d --pixel-sigma 0.5 -o ps.yaml --no-report
check "... says why and what to do" has "only the weighted estimators use it (--hand-sigma MM,DEG or --robust)" ps.log
check "... no result written" test ! -e ps.yaml
check "--pixel-sigma 0.5 --robust: used (exit 0)" expect_exit 0 psr.log "$LASERCALD" --solve d --pixel-sigma 0.5 --robust -o psr.yaml --no-report
check "... fit.pixel_sigma: 0.5, given" bash -c "grep -q '^  pixel_sigma: 0.5$' psr.yaml && grep -q '^  pixel_sigma_source: given$' psr.yaml"

# --redetect without images
check "lasercald --solve DIR --redetect (no images): exit 2" expect_exit 2 rd.log "$LASERCALD" --solve d --redetect -o rd.yaml --no-report
check "... naming the sample" has "d/dataset.yaml: --redetect: sample 0 has no image to detect in" rd.log

# lasercal-synth --out over an existing directory
check "lasercal-synth --out NONEMPTY: exit 2" expect_exit 2 again.log "$SYNTH" --cell paper-sim --out d --seed 6
check "... saying so and how to go on" has "--out 'd': the directory is not empty (give an empty or new one, or --force" again.log
check "... the dataset left as it was (seed 5)" grep -q 'seed: 5' d/synth.yaml
check "... with --force: written (exit 0)" expect_exit 0 force.log "$SYNTH" --cell paper-sim --out d --seed 6 --groups 2 --steps 2 --force
check "... (seed 6 now)" grep -q 'seed: 6' d/synth.yaml
mkdir empty
check "lasercal-synth --out EMPTY-DIR: fine (exit 0)" expect_exit 0 empty.log "$SYNTH" --cell paper-sim --out empty --seed 7 --groups 2 --steps 2

# lasercalctl --json, service unreachable
"$CTL" --socket "$tmp/none" --json status >json.out 2>json.err
rc=$?
check "lasercalctl --json status, no service: exit 3" test $rc -eq 3
check "... a JSON error object on stdout" grep -Eq '^\{"error":"cannot reach the service at [^"]*/none: [^"]+"\}$' json.out
check "... the reason on stderr too" has "cannot reach the service at $tmp/none" json.err

# the run summary after a camera error
awk '/^camera:/ { print "camera:\n  driver: files\n  options:\n    dir: /nonexistent/frames\n"; skip = 1; next }
	skip && /^robot:/ { skip = 0 } !skip { print }' "$ROOT/config/sim.yaml" >cam.yaml
check "--calibrate with a camera that cannot open: exit 3" expect_exit 3 cam.log "$LASERCALD" --calibrate -c cam.yaml -o r.yaml --dataset ds
check "... the summary says no dataset was written" grep -Eq '^run: 0 of 90 poses recorded, 0 skipped, [0-9.]+ s; no dataset written$' cam.log
check "... no empty dataset name" bash -c "! grep -Eq 'dataset \$' cam.log"

# lasercalctl's readable output, against a stand-in service answering one line
serve() { # socket, reply line
	rm -f "$1"
	perl -MIO::Socket::UNIX -e '
		my $s = IO::Socket::UNIX->new(Local => $ARGV[0], Listen => 1) or die "listen: $!";
		my $c = $s->accept or die; my $l = <$c>; print $c "$ARGV[1]\n"; close $c;' "$1" "$2" &
	srv=$!
	for _ in $(seq 100); do [ -S "$1" ] && return 0; sleep 0.05; done
	return 1
}
serve "$tmp/s1" 'OK {"state":"paused","phase":"paused","pose":30,"poses":90,"plane":1,"elapsed_s":12.5,"paused_plane":2,"last_result":""}'
"$CTL" --socket "$tmp/s1" status >paused.out 2>&1
wait "$srv"; srv=
check "lasercalctl status while paused: 'state: paused', once" grep -qx 'state: paused' paused.out ||
	sed 's/^/     | /' paused.out
serve "$tmp/s2" 'OK {"state":"running","phase":"moving","pose":3,"poses":90,"plane":0,"elapsed_s":1.5,"last_result":""}'
"$CTL" --socket "$tmp/s2" status >running.out 2>&1
wait "$srv"; srv=
check "... while moving: 'state: running (moving)'" grep -qx 'state: running (moving)' running.out
serve "$tmp/s3" 'OK {"outcome":"pass","verdict":"pass: RMS residual 0.120 px (limit 1.000)","rms_px":0.12,"max_px":0.3,"rms_mm":0.01,"max_mm":0.02,"points":900,"recorded":6,"poses":6,"drift_px":1,"drift_mm":0.5,"result":"r.yaml","dataset":"v"}'
"$CTL" --socket "$tmp/s3" verify >verify.out 2>&1
wait "$srv"; srv=
check "lasercalctl verify: 'verify: pass: RMS ...', pass said once" grep -qx 'verify: pass: RMS residual 0.120 px (limit 1.000)' verify.out ||
	sed 's/^/     | /' verify.out

finish
