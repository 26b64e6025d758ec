#!/usr/bin/env bash
# The camera model end to end (issue 18 part 1): lasercald --solve
# --camera-model opencv on the paper-real cell writes camera.model: opencv
# and OpenCV/ROS files that are exact; the paper model's files state their
# fidelity and warn; the ROS file loads with Debian's
# python3-camera-calibration-parsers (ROS's own parser) with the calibrated
# coefficients, bit for bit. Skipped (77) without the parser.
source "$(dirname "$0")/cli_common.bash"
LASERCALD=$BUILD/lasercald
SYNTH=$BUILD/lasercal-synth
need "$LASERCALD" "$SYNTH"
PY=/usr/bin/python3
if ! "$PY" -c 'import camera_calibration_parsers, yaml' 2>/dev/null; then
	echo "skip: python3-camera-calibration-parsers (and python3-yaml) not installed"
	exit 77
fi
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

"$SYNTH" --cell paper-real --out "$tmp/ds" --seed 7 --noise 0.1,0,0 --points 30 >"$tmp/synth.log" 2>&1 ||
	{ echo "FAIL - lasercal-synth"; cat "$tmp/synth.log"; exit 1; }

check "--camera-model brown: usage error naming the choices" expect_exit 2 "$tmp/bad.log" \
	"$LASERCALD" --solve "$tmp/ds" -o "$tmp/x.yaml" --camera-model brown
check "  the message" has "expected paper or opencv" "$tmp/bad.log"

check "--camera-model opencv converges" expect_exit 0 "$tmp/cv.log" \
	"$LASERCALD" --solve "$tmp/ds" -o "$tmp/cv.yaml" --camera-model opencv
check "  result camera.model opencv with k3" bash -c "grep -q '^  model: opencv' '$tmp/cv.yaml' && grep -q '^  k3: ' '$tmp/cv.yaml'"
check "  summary names the model" has "camera model: opencv" "$tmp/cv.log"
check "  no fidelity warning" hasnt "warning" "$tmp/cv.log"
check "  OpenCV file says exact" has "the file is exact" "$tmp/cv.opencv.yaml"

check "paper model converges" expect_exit 0 "$tmp/paper.log" "$LASERCALD" --solve "$tmp/ds" -o "$tmp/paper.yaml"
check "  warns that the OpenCV file is off, suggesting the opencv model" has "--camera-model opencv" "$tmp/paper.log"
check "  the files say so too" bash -c "grep -q WARNING '$tmp/paper.opencv.yaml' && grep -q WARNING '$tmp/paper.camera_info.yaml'"
check "  result camera.model paper" grep -q '^  model: paper' "$tmp/paper.yaml"

# The configuration's solver.camera_model: checked by --check-config.
cp "$ROOT/config/sim.yaml" "$tmp/cfg.yaml"
# under the config's own solver: section if it has one, else a new one
if grep -q '^solver:' "$tmp/cfg.yaml"; then
	sed -i 's/^solver:.*/solver:\n  camera_model: brown/' "$tmp/cfg.yaml"
else
	printf 'solver:\n  camera_model: brown\n' >>"$tmp/cfg.yaml"
fi
check "solver.camera_model: brown refused (exit 2)" expect_exit 2 "$tmp/cfg.log" "$LASERCALD" --check-config -c "$tmp/cfg.yaml"
check "  naming the key and the choices" has "key 'solver.camera_model': 'brown' is not a camera model (paper or opencv)" "$tmp/cfg.log"
sed -i 's/camera_model: brown/camera_model: opencv/' "$tmp/cfg.yaml"
check "solver.camera_model: opencv accepted" expect_exit 0 "$tmp/cfg.log" "$LASERCALD" --check-config -c "$tmp/cfg.yaml"

# ROS's parser: the camera_info of each against the result / the OpenCV file.
cat >"$tmp/ros.py" <<'PYEOF'
import re, sys, yaml
from camera_calibration_parsers import readCalibration

def opencv_file(path):
    # cv::FileStorage's YAML 1.0 with !!opencv-matrix tags: read the numbers
    text = open(path).read().split("\n", 1)[1].replace("!!opencv-matrix", "")
    return yaml.safe_load(text)

fails = 0
def check(what, ok):
    global fails
    print(("ok   - " if ok else "FAIL - ") + what)
    fails += 0 if ok else 1

for stem in sys.argv[1:]:
    name, ci = readCalibration(stem + ".camera_info.yaml")
    res = yaml.safe_load(open(stem + ".yaml"))
    cam = res["camera"]
    cvf = opencv_file(stem + ".opencv.yaml")
    check(f"{stem}: camera_info parses (camera_name {name})", ci is not None)
    check(f"{stem}: size", (ci.width, ci.height) == tuple(cam["image_size"]))
    check(f"{stem}: K = [fu 0 u0; 0 fv v0; 0 0 1] of the result, bit for bit",
          list(ci.K) == [cam["fu"], 0.0, cam["u0"], 0.0, cam["fv"], cam["v0"], 0.0, 0.0, 1.0])
    check(f"{stem}: the same model and coefficients as the OpenCV file",
          ci.distortion_model == cvf["distortion_model"] and list(ci.D) == cvf["distortion_coefficients"]["data"])
    if cam["model"] == "opencv":
        check(f"{stem}: D is the calibrated k1 k2 p1 p2 k3, bit for bit",
              ci.distortion_model == "plumb_bob" and
              list(ci.D) == [cam["k1"], cam["k2"], cam["p1"], cam["p2"], cam["k3"]])
    else:
        check(f"{stem}: the stated fidelity is above 0.05 px and named",
              cvf["fidelity_max_px"] > 0.05 and "WARNING" in open(stem + ".camera_info.yaml").read())
sys.exit(1 if fails else 0)
PYEOF
if "$PY" "$tmp/ros.py" "$tmp/cv" "$tmp/paper" >"$tmp/ros.log" 2>&1; then
	cat "$tmp/ros.log"
else
	sed 's/^/     | /' "$tmp/ros.log"
	echo "FAIL - camera_calibration_parsers checks"
	fails=$((fails + 1))
fi
finish
