#!/usr/bin/env bash
# A whole lasercald --calibrate with the camera behind the aravis driver and
# the arm behind the staubli driver: staubli-emu over loopback TCP, and
# lasercal-aravisfeed serving the simulated cell (the true scene at the pose
# the emulator's monitor port reports, gated so that the arm counts as
# settled only once that scene is the camera's current frame) as a GigE
# Vision camera on 127.0.0.1: every frame crosses GVCP/GVSP between two
# processes. A short plan (3 planes x 3 orientations x (start + 3
# directions x 1 step) = 36 poses, the emulator 20 times faster than real).
# Asserted: exit 0, a converged result, 36 samples, the positioning error on
# every plane below 0.2 mm and the same as the in-process simulated cell's
# run of the same plan (the arm's error is keyed on the plan pose in both;
# only the image noise differs: within 0.01 mm, differences of up to
# 0.0055 mm were seen between noise realizations); the emulator's log shows
# the moves and the laser off at the end; every frame was taken after a
# software trigger and came whole. Then one frame each in the feeder's Mono10
# and Mono12 (lasercald --capture): 16-bit images, largest value 1023, 4095.
source "$(dirname "$0")/aravis_common.bash"
aravis_need lasercald lasercal-aravisfeed staubli-emu
aravis_isolate "$0" "$@"
LASERCALD=$BUILD/lasercald
FEED=$BUILD/lasercal-aravisfeed
EMU=$BUILD/staubli-emu
tmp=$(mktemp -d "${TMPDIR:-/tmp}/lasercal-aravis.XXXXXX")
emu_pid= feed_pid=
stop() {
	local p
	for p in $feed_pid $emu_pid; do kill "$p" 2>/dev/null && wait "$p" 2>/dev/null; done
	feed_pid= emu_pid=
}
trap 'stop; [ -n "${KEEP:-}" ] || rm -rf "$tmp"' EXIT
[ -n "${KEEP:-}" ] && echo "keeping $tmp"
cd "$tmp" || exit 1
source "$ROOT/tests/e2e/calibrate_common.bash" # pos_errs
SERIAL=LC$$
ID=Aravis-Fake-$SERIAL
t0=$(date +%s.%N)
secs() { awk -v a="$1" -v b="$(date +%s.%N)" 'BEGIN { printf "%.1f", b - a }'; }

# the plan: 36 poses
short() { sed -e 's/^  steps: 3$/  steps: 1/' "$@"; }
short "$ROOT/config/sim.yaml" >ref.yaml
grep -q '^  steps: 1$' ref.yaml || { echo "FAIL - config/sim.yaml's plan changed: steps: 3 not found"; exit 1; }
# the in-process reference: the sim camera and the sim robot
t=$(date +%s.%N)
"$LASERCALD" --calibrate -c ref.yaml -o ref.result.yaml --dataset ref-ds >ref.log 2>&1 </dev/null
check "in-process reference run of the 36-pose plan converges ($(secs "$t") s)" test $? -eq 0

"$EMU" --tcp 127.0.0.1:0 --monitor-pty "$tmp/monitor.pty" --monitor-gate --reach 920 --settle 0.05 \
	--time-scale 20 --log emu.log >emu.out 2>&1 &
emu_pid=$!
for ((i = 0; i < 200; i++)); do
	grep -q '^monitor pty ' emu.out && grep -q '^listening ' emu.out && break
	sleep 0.05
done
port=$(sed -n 's/^listening .*:\([0-9]*\)$/\1/p' emu.out)
[ -n "$port" ] || { echo "FAIL - staubli-emu did not start"; cat emu.out; exit 1; }

# lasercald's config: the camera over GigE Vision, the arm over TCP
{
	sed '/^camera:/,$d' ref.yaml
	printf 'camera:\n  driver: aravis\n  options:\n    device: %s\n    size: [640, 480]\n' "$ID"
	printf '    pixel_format: Mono8\n    trigger: software\n    timeout: 5\n    retries: 3\n\n'
	printf 'robot:\n  driver: staubli\n  options:\n    transport: tcp\n    host: 127.0.0.1\n    port: %s\n\n' "$port"
	sed -n '/^plan:/,$p' ref.yaml
} >run.yaml
# the world the feeder renders: lasercald's config with the reference's sim
# camera, which keeps the arm's positioning error the sim robot gave it there
{
	sed '/^camera:/,$d' run.yaml
	sed -n '/^camera:/,/^robot:/p' ref.yaml | sed '$d' | sed 's/^    seed: 1$/    seed: 1\n    hand_noise_mm: 0.02\n    hand_noise_deg: 0.005/'
	sed -n '/^robot:/,$p' run.yaml
} >world.yaml
grep -q 'hand_noise_mm: 0.02' world.yaml && grep -q '^  driver: sim$' world.yaml ||
	{ echo "FAIL - the world config was not made"; exit 1; }
"$LASERCALD" --check-config -c run.yaml >cc.out 2>&1
check "lasercald's config passes --check-config" has 'run.yaml: ok' cc.out

"$FEED" serve --world world.yaml --monitor "$tmp/monitor.pty" --serial "$SERIAL" --ready feed.ready >feed.log 2>&1 &
feed_pid=$!
for ((i = 0; i < 200; i++)); do
	[ -e feed.ready ] && break
	kill -0 $feed_pid 2>/dev/null || break
	sleep 0.05
done
check "the feeder serves the cell as $ID" wait_listed "$ID" || { cat feed.log; exit 1; }

t=$(date +%s.%N)
"$LASERCALD" --calibrate -c run.yaml -o result.yaml --dataset ds >run.log 2>&1 </dev/null
rc=$?
run_s=$(secs "$t")
check "lasercald --calibrate with the aravis camera and the staubli arm: exit 0 ($run_s s)" test $rc -eq 0 ||
	tail -n 15 run.log | sed 's/^/     | /'
check "a converged result" grep -q '^ *converged: true' result.yaml
samples=$(grep -c '^  - plane:' ds/*/dataset.yaml 2>/dev/null || echo 0)
check "36 samples recorded ($samples)" test "$samples" -eq 36
"$FEED" score result.yaml world.yaml >score.out 2>&1
check "the result scored against the world's true cell" test $? -eq 0
paste <(pos_errs score.out) <(pos_errs ref.log) | awk '{ printf "     plane %s: %.4f mm over GigE Vision, %.4f mm in process\n", $1, $2, $4 }'
check "positioning error < 0.2 mm on every plane" bash -c \
	"pos_errs() { awk '/^  plane [0-9]+: mean/ { print \$4 }' \"\$1\"; }; pos_errs score.out | awk '{ n++; if (\$1 >= 0.2) bad++ } END { exit !(n == 3 && !bad) }'"
check "the same positioning error as the in-process simulated cell (0.01 mm)" bash -c \
	"paste <(awk '/^  plane [0-9]+: mean/ { print \$4 }' score.out) <(awk '/^  plane [0-9]+: mean/ { print \$4 }' ref.log) | awk 'NF == 2 { n++; d = \$1 - \$2; if (d < 0) d = -d; if (d > 0.01) bad++ } END { exit !(n == 3 && !bad) }'"
moves=$(grep -c 'move [0-9]* accepted' emu.log)
check "the emulator's log shows the moves ($moves accepted)" test "$moves" -ge 36
check "the laser was off at the end" test "$(grep 'DOUT 0 =' emu.log | tail -n 1 | sed 's/.*= //;s/ .*//')" = 0
check "no frame came incomplete or late over the loopback" bash -c "! grep -Eq 'incomplete|unusable|exposed .* before the arm settled' run.log"
# the feeder's Mono10 and Mono12 (formats Aravis's simulator lacks): 16-bit frames over GVSP
for pf in Mono10 Mono12; do
	sed "s/^    pixel_format: Mono8$/    pixel_format: $pf/" run.yaml >$pf.yaml
	"$LASERCALD" --capture -c $pf.yaml -o $pf.png >$pf.out 2>&1
	max=$([ $pf = Mono10 ] && echo 1023 || echo 4095)
	check "--capture in $pf from the feeder: a 16-bit frame, largest value $max" bash -c \
		"[ $? -eq 0 ] && grep -q '^camera: aravis: $pf, software trigger' $pf.out && grep -q '^frame: 640x480, 16-bit, largest value $max' $pf.out"
done
stop
sed -n 's/^lasercal-aravisfeed: \([0-9]* frames served.*\)/     feeder: \1/p' feed.log
echo "     whole test $(secs "$t0") s (lasercald --calibrate $run_s s)"

echo
[ $fails -eq 0 ] && echo "all aravis calibration checks passed" || echo "$fails aravis calibration checks failed"
[ $fails -eq 0 ]
