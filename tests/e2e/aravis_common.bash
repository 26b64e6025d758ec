# Shared by the aravis e2e tests (aravis_camera.sh, aravis_calibrate.sh);
# sourced, not run (no .sh suffix).
#
# A GigE Vision camera answers on UDP port 3956 of its address, and Aravis's
# fake camera also holds 255.255.255.255:3956 for discovery: one per network
# namespace. Each test therefore runs in a network namespace of its own
# (unshare -n: its own loopback, brought up here), so that runs of the suite
# side by side on one machine do not meet; where namespaces are not allowed,
# runs on this machine take turns (flock).
set -u
BUILD=${BUILD:-build}
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
case $BUILD in /*) ;; *) BUILD=$ROOT/$BUILD ;; esac

aravis_need() { # skips (77) naming what is missing
	command -v arv-fake-gv-camera-0.8 >/dev/null ||
		{ echo "arv-fake-gv-camera-0.8 not installed (package aravis-tools; make deps)"; exit 77; }
	command -v arv-tool-0.8 >/dev/null ||
		{ echo "arv-tool-0.8 not installed (package aravis-tools-cli; make deps)"; exit 77; }
	local b
	for b in "$@"; do
		[ -x "$BUILD/$b" ] || { echo "missing $BUILD/$b (libaravis-dev at build time: make deps, then make)"; exit 77; }
	done
}

# aravis_isolate SCRIPT ARGS...: re-run SCRIPT in a network namespace of its
# own (returns only inside it, or when falling back to the lock).
aravis_isolate() {
	local script=$1
	shift
	if [ -z "${LC_ARAVIS_NETNS:-}" ] && command -v ip >/dev/null && unshare -n true 2>/dev/null; then
		LC_ARAVIS_NETNS=1 exec unshare -n bash "$script" "$@"
	fi
	if [ -n "${LC_ARAVIS_NETNS:-}" ]; then
		ip link set lo up || { echo "FAIL - cannot bring up the namespace's loopback"; exit 1; }
		echo "network namespace of its own (loopback only)"
	else
		echo "no network namespace (unshare -n not allowed): taking turns with other runs (flock)"
		exec 9>"${TMPDIR:-/tmp}/lasercal-aravis-e2e.lock"
		flock 9
	fi
}

fails=0
check() { # description, command...
	local what=$1; shift
	if "$@"; then echo "ok   - $what"; else echo "FAIL - $what"; fails=$((fails + 1)); fi
}
has() { grep -Eq -- "$1" "$2" || { echo "     '$1' not in $2:"; tail -n 5 "$2" | sed 's/^/     | /'; return 1; }; }

# wait_listed ID: until arv-tool-0.8 lists the camera (10 s at most)
wait_listed() {
	local i
	for ((i = 0; i < 50; i++)); do
		arv-tool-0.8 2>/dev/null | grep -q "^$1 " && return 0
		sleep 0.2
	done
	echo "     $1 never appeared in arv-tool-0.8's list"
	return 1
}

# camera_yaml OUT OPTION-LINES...: config/sim.yaml with the camera section an
# aravis camera with these options (indented by 4 here)
camera_yaml() {
	local out=$1
	shift
	{
		sed '/^camera:/,$d' "$ROOT/config/sim.yaml"
		printf 'camera:\n  driver: aravis\n  options:\n'
		printf '    %s\n' "$@"
		printf '\n'
		sed -n '/^robot:/,$p' "$ROOT/config/sim.yaml"
	} >"$out"
}
