#!/usr/bin/env bash
# The aravis camera driver against Aravis's GigE Vision camera simulator,
# arv-fake-gv-camera-0.8 on 127.0.0.1, in a network namespace of its own
# (tests/e2e/aravis_common.bash): real GVCP and GVSP between two processes.
#   - --check-config checks every option without a camera, and the example
#     GigE Vision camera of config/lasercald.yaml; a bad option is exit 2
#     naming FILE:LINE;
#   - the camera found by serial number (lasercald --capture: PNG, size,
#     format, timing), device ID and IP address (lasercal-aravisfeed check);
#     an unknown one is exit 3 listing the cameras that answered;
#   - exposure, gain, frame rate, packet size and delay and a GenICam feature
#     set, read back by the driver and, independently, by arv-tool-0.8; a
#     higher gain saturates the test pattern (the settings reach the sensor,
#     and the pattern check can fail); an out-of-range value, a feature the
#     camera lacks, a missing BlackLevel are exit 2 naming the line;
#   - formats: Mono8 and Mono16 byte for byte the camera's test pattern for
#     their frame id, RGB8 and BayerRG8 delivered (as luma), Mono10 refused;
#   - software trigger: fresh frames, ids in order; free running: after
#     idling, a frame made after the request; hardware trigger with no pulse:
#     exit 3 saying so;
#   - GVSP packet loss at 1, 3 and 6 per cent: every frame delivered is whole
#     (the test pattern), incomplete ones are counted and retriggered, the
#     driver asks for resends (the 0.8.26 simulator never resends), none
#     with packet_resend off; with retries 0 a capture fails naming the camera;
#   - the camera killed in the middle of a lasercald --calibrate: exit 3,
#     "the camera is gone", naming it.
source "$(dirname "$0")/aravis_common.bash"
aravis_need lasercald lasercal-aravisfeed
LASERCALD=$BUILD/lasercald
FEED=$BUILD/lasercal-aravisfeed
SERIAL=LC${LC_ARAVIS_SERIAL:-$$}
ID=Aravis-Fake-$SERIAL
cam_pid=
stop_cam() { [ -n "$cam_pid" ] && kill "$cam_pid" 2>/dev/null && wait "$cam_pid" 2>/dev/null; cam_pid=; }
start_cam() { # arv-fake-gv-camera-0.8 options...
	stop_cam
	arv-fake-gv-camera-0.8 -i 127.0.0.1 -s "$SERIAL" "$@" >cam.log 2>&1 &
	cam_pid=$!
	wait_listed "$ID"
}

# The camera killed in the middle of a lasercald --calibrate (its own
# namespace, run beside the rest: most of it is Aravis waiting out the GVCP
# retries of a camera that no longer answers, ~2.5 s per command).
kill_part() {
	start_cam || return 1
	camera_yaml kill.yaml "device: $ID" "size: [640, 480]" "timeout: 0.5"
	# the arm takes its time (moves at the plan's speed, 1 s settling), so the
	# camera dies between the run's pre-flight frame and the first pose's
	sed -i -e 's/^  groups: 3$/  groups: 2/' -e 's/^  steps: 3$/  steps: 1/' -e 's/^  capture_retries: 2$/  capture_retries: 0/' \
		-e 's/^    motion_time: false /    motion_time: true /' -e 's/^    settle_s: 0.0/    settle_s: 1.0/' kill.yaml
	grep -q '^    motion_time: true' kill.yaml || { echo "kill.yaml: the sim robot's motion_time not set"; return 1; }
	"$LASERCALD" --calibrate -c kill.yaml -o kill.result.yaml --dataset kill-ds >kill.out 2>&1 </dev/null &
	local run_pid=$! i rc
	for ((i = 0; i < 200; i++)); do
		# the dataset directory is made after the pre-flight checks, before the first move
		compgen -G 'kill-ds/*/' >/dev/null && break
		sleep 0.05
	done
	kill -KILL "$cam_pid"
	wait "$cam_pid" 2>/dev/null
	cam_pid=
	wait $run_pid
	rc=$?
	grep -m1 'the camera is gone' kill.out | sed 's/^/     /'
	check "camera killed mid-run: lasercald --calibrate stops with exit 3" test $rc -eq 3
	check "... saying the camera is gone, naming it" has "aravis camera '$ID' \(Aravis Fake, serial $SERIAL, 127.0.0.1\): the camera is gone" kill.out
	check "... and no result" test ! -e kill.result.yaml
}
if [ "${1:-}" = --kill-part ]; then
	ip link set lo up && cd "$2" && kill_part
	exit $fails
fi

aravis_isolate "$0" "$@"
tmp=$(mktemp -d "${TMPDIR:-/tmp}/lasercal-aravis.XXXXXX")
kill_bg=
trap 'stop_cam; [ -n "$kill_bg" ] && kill $kill_bg 2>/dev/null; [ -n "${KEEP:-}" ] || rm -rf "$tmp"' EXIT
[ -n "${KEEP:-}" ] && echo "keeping $tmp"
cd "$tmp" || exit 1
mkdir kill
if [ -n "${LC_ARAVIS_NETNS:-}" ]; then
	LC_ARAVIS_SERIAL=$$ unshare -n bash "$ROOT/tests/e2e/aravis_camera.sh" --kill-part "$tmp/kill" >kill.log 2>&1 &
	kill_bg=$!
fi
# the settings the test pattern is drawn with: scale 1
PLAIN=("pixel_format: Mono8" "exposure_us: 10000" "gain: 0")

# ---- options, without a camera
camera_yaml all.yaml "device: $ID" "size: [640, 480]" "offset: [0, 0]" "pixel_format: Mono12" \
	"exposure_us: 800" "gain: 1.5" "black_level: 2" "frame_rate: 20" "trigger: hardware" "trigger_source: Line1" \
	"packet_size: auto" "packet_delay_ns: 1000" "packet_resend: true" "packet_timeout_ms: 5" \
	"frame_retention_ms: 40" "buffers: 6" "timeout: 1.5" "retries: 4" "latency: 0.01" "features:" \
	"  TriggerActivation: RisingEdge" "  ReverseX: false"
"$LASERCALD" --check-config -c all.yaml >cc.out 2>&1
check "--check-config: every option accepted with no camera there" has "all.yaml: ok" cc.out
# config/lasercald.yaml's commented GigE Vision camera, in place of its v4l2 one
awk '/^#camera:$/ { on = 1 } on && /^$/ { on = 0 } on { sub(/^#/, ""); print }' "$ROOT/config/lasercald.yaml" >gige-cam.yaml
awk -v cam=gige-cam.yaml '/^camera:/ { while ((getline l < cam) > 0) print l; print ""; skip = 1; next }
	skip && /^[a-z#]/ { skip = 0 } !skip { print }' "$ROOT/config/lasercald.yaml" >gige.yaml
"$LASERCALD" --check-config -c gige.yaml >gige.out 2>&1
check "config/lasercald.yaml's GigE Vision camera (commented) passes --check-config" bash -c \
	"grep -q '^  driver: aravis' gige.yaml && grep -q '^camera: aravis' gige.out && grep -q 'gige.yaml: ok' gige.out"
camera_yaml bad.yaml "device: $ID" "trigger_source: Line1"
"$LASERCALD" --check-config -c bad.yaml >bad.out 2>&1
check "--check-config: trigger_source without trigger: hardware is exit 2 naming the line" \
	bash -c "[ $? -eq 2 ] && grep -q \"bad.yaml:$(grep -n trigger_source bad.yaml | cut -d: -f1): key 'camera.options.trigger_source' needs trigger: hardware\" bad.out"

start_cam || exit 1
# ---- finding the camera
camera_yaml serial.yaml "device: $SERIAL" "size: [640, 480]" "${PLAIN[@]}"
"$LASERCALD" --capture -c serial.yaml -o frame.png --detect >cap.out 2>cap.err
rc=$?
check "--capture by serial number: exit 0, a PNG written" test $rc -eq 0 -a -s frame.png
check "--capture: the camera, its format and trigger" has "^camera: aravis: Mono8, software trigger, camera '$SERIAL' \(Aravis Fake, serial $SERIAL, 127.0.0.1\)" cap.out
check "--capture: size, depth and timing" bash -c "grep -q '^frame: 640x480, 8-bit, largest value 255' cap.out && grep -q '^timing: exposure began' cap.out && grep -q '^image: frame.png' cap.out"
check "--capture --detect: the detector's lines (no stripe in a test pattern)" has "^# no stripe found" cap.out
camera_yaml nope.yaml "device: NOPE-1"
"$LASERCALD" --capture -c nope.yaml -o nope.png >nope.out 2>&1
rc=$?
check "an unknown camera: exit 3 listing the cameras that answered" \
	bash -c "[ $rc -eq 3 ] && grep -q \"aravis camera 'NOPE-1' (nope.yaml:[0-9]*): not found; cameras seen: $ID (serial $SERIAL, 127.0.0.1)\" nope.out"

# ---- settings, read back; by IP address
camera_yaml set.yaml "device: 127.0.0.1" "size: [640, 480]" "${PLAIN[@]}" "frame_rate: 40" "packet_size: 8192" \
	"packet_delay_ns: 500" "features:" "  TestRegister: 42"
"$FEED" check -c set.yaml --frames 12 --ramp --show TestRegister >set.out 2>&1
rc=$?
cat set.out | grep -E '^(ok|FAIL|stats|rate|setting)' | sed 's/^/     /'
check "by IP address: 12 software-triggered frames, fresh, in order, each the test pattern" test $rc -eq 0
check "the driver read back exposure 10000 us, gain 0, 40 fps, packets of 8192 bytes, 500 ns apart" bash -c \
	"grep -q '^setting exposure_us = 10000$' set.out && grep -q '^setting gain = 0$' set.out && grep -q '^setting frame_rate = 40$' set.out && grep -q '^setting packet_size = 8192$' set.out && grep -q '^setting packet_delay_ns = 500$' set.out"
check "... and the feature TestRegister = 42" has '^setting TestRegister = 42$' set.out
arv-tool-0.8 -n "$ID" control ExposureTimeAbs GainRaw AcquisitionFrameRate GevSCPSPacketSize TestRegister >tool.out 2>&1
check "arv-tool-0.8 reads the same values from the camera" bash -c \
	"grep -q '^ExposureTimeAbs = 10000' tool.out && grep -q '^GainRaw = 0' tool.out && grep -q '^AcquisitionFrameRate = 40' tool.out && grep -q '^GevSCPSPacketSize = 8192' tool.out && grep -q '^TestRegister = 42' tool.out"
camera_yaml gain.yaml "device: $ID" "size: [640, 480]" "exposure_us: 10000" "gain: 3"
"$FEED" check -c gain.yaml --frames 2 --ramp >gain.out 2>&1
check "gain 3 saturates the pattern (the setting reaches the sensor; the check can fail)" \
	bash -c "[ $? -eq 1 ] && grep -q '^FAIL - 0 of 2 frames are the camera' gain.out"
# open errors the camera itself gives: one process for all of them
camera_yaml range.yaml "device: $ID" "gain: 50"
camera_yaml black.yaml "device: $ID" "black_level: 4"
camera_yaml m10.yaml "device: $ID" "pixel_format: Mono10"
camera_yaml nofeat.yaml "device: $ID" "features:" "  Shutter: 3"
"$FEED" check --try range.yaml black.yaml m10.yaml nofeat.yaml >try.out 2>&1
check "gain 50 (GainRaw is 0..10): exit 2 naming the camera and the line" has \
	"^try range.yaml: exit 2: aravis camera '$ID' \(Aravis Fake, serial $SERIAL, 127.0.0.1\): gain 50 refused \(range.yaml:[0-9]+\)" try.out
check "black_level on a camera without BlackLevel: exit 2 naming the line" has \
	'^try black.yaml: exit 2: .*black_level 4 refused \(black.yaml:[0-9]+\)' try.out
check "Mono10 on a camera without it: exit 2" has '^try m10.yaml: exit 2: .*pixel format Mono10 refused \(m10.yaml:[0-9]+\)' try.out
check "a feature the camera lacks: exit 2" has '^try nofeat.yaml: exit 2: .*no feature Shutter \(nofeat.yaml:[0-9]+\)' try.out

# ---- formats
camera_yaml m16.yaml "device: $ID" "size: [640, 480]" "pixel_format: Mono16" "exposure_us: 10000" "gain: 0"
"$FEED" check -c m16.yaml --frames 3 --ramp >m16.out 2>&1
check "Mono16: 16-bit frames, each the test pattern" bash -c "[ $? -eq 0 ] && grep -q '^format: Mono16 640x480' m16.out"
for pf in RGB8 BayerRG8; do
	camera_yaml $pf.yaml "device: $ID" "size: [320, 240]" "pixel_format: $pf"
	"$FEED" check -c $pf.yaml --frames 3 >$pf.out 2>&1
	check "$pf: delivered as its luma, 320x240" bash -c "[ $? -eq 0 ] && grep -q '^format: $pf 320x240' $pf.out"
done

# ---- free running, hardware trigger
camera_yaml free.yaml "device: $ID" "size: [320, 240]" "${PLAIN[@]}" "trigger: free_running" "frame_rate: 50"
"$FEED" check -c free.yaml --frames 10 --ramp --idle 0.5 >free.out 2>&1
rc=$?
grep -E '^(fresh|FAIL)' free.out | sed 's/^/     /'
check "free running: fresh frames, the pattern, a frame made after the request after idling" test $rc -eq 0
camera_yaml hw.yaml "device: $ID" "size: [320, 240]" "trigger: hardware" "timeout: 0.5"
"$LASERCALD" --capture -c hw.yaml -o h.png >hw.out 2>&1
check "hardware trigger on Line0 with no pulse: exit 3 saying so" \
	bash -c "[ $? -eq 3 ] && grep -q 'no frame within .* s: no trigger pulse? (hardware trigger on Line0; timeout)' hw.out"

# ---- packet loss
LOSSY=("device: $ID" "size: [320, 240]" "${PLAIN[@]}" "packet_size: 4096" "frame_retention_ms: 20"
	"packet_timeout_ms: 5" "retries: 60")
total_incomplete=0
for permille in 10 30 60; do
	start_cam -r $permille || exit 1
	camera_yaml loss.yaml "${LOSSY[@]}"
	"$FEED" check -c loss.yaml --frames 8 --ramp >loss$permille.out 2>&1
	rc=$?
	st=$(grep '^stats:' loss$permille.out)
	echo "     $((permille / 10)) % loss: $st"
	inc=$(sed -n 's/.* incomplete \([0-9]*\) .*/\1/p' <<<"$st")
	ret=$(sed -n 's/.* retriggers \([0-9]*\) .*/\1/p' <<<"$st")
	req=$(sed -n 's/.* resend_requests \([0-9]*\) .*/\1/p' <<<"$st")
	total_incomplete=$((total_incomplete + ${inc:-0}))
	check "$((permille / 10)) % GVSP loss: 8 whole frames (the pattern byte for byte)" test $rc -eq 0
	check "$((permille / 10)) % GVSP loss: every incomplete frame retriggered ($inc)" test "${inc:-x}" = "${ret:-y}"
	if [ $permille -eq 60 ]; then
		check "6 % loss: incomplete frames seen and counted ($inc)" test "${inc:-0}" -gt 0
		check "6 % loss: the driver asked for resends ($req)" test "${req:-0}" -gt 0
		camera_yaml noresend.yaml "${LOSSY[@]}" "packet_resend: false"
		"$FEED" check -c noresend.yaml --frames 4 --ramp >noresend.out 2>&1
		check "6 % loss, packet_resend false: whole frames, no resend asked" \
			bash -c "[ $? -eq 0 ] && grep -q ' resend_requests 0 ' noresend.out"
		camera_yaml noretry.yaml "device: $ID" "size: [320, 240]" "packet_size: 4096" "frame_retention_ms: 20" "retries: 0"
		"$FEED" check -c noretry.yaml --frames 20 >noretry.out 2>&1
		check "6 % loss, retries 0: a capture fails naming the camera (exit 3)" bash -c \
			"[ $? -eq 3 ] && grep -q \"^capture: aravis camera '$ID' (Aravis Fake, serial $SERIAL, 127.0.0.1): 1 unusable frames in a row\" noretry.out"
	fi
done
check "incomplete frames were counted over the loss ratios ($total_incomplete)" test $total_incomplete -gt 0

# ---- the camera killed in the middle of a run (beside the rest, or now)
stop_cam
if [ -n "$kill_bg" ]; then
	wait $kill_bg
	kill_bg=
	cat kill.log
	fails=$((fails + $(grep -c '^FAIL' kill.log)))
else
	(cd kill && kill_part)
	fails=$((fails + $?))
fi

echo
[ $fails -eq 0 ] && echo "all aravis camera checks passed" || echo "$fails aravis camera checks failed"
[ $fails -eq 0 ]
