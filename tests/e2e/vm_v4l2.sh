#!/usr/bin/env bash
# The VM test (issue 6; also `make check-vm`): lasercald's v4l2 camera driver
# and its serial robot link against the real kernel paths, in a Debian kernel
# under QEMU (tests/vm/vm.bash) with the vivid driver's output looped to its
# capture device.
#   A: lasercal-v4l2feed writes stamped stripe frames to vivid's output; the
#      v4l2 driver captures them from the looped capture device; the frames
#      come back byte-identical, the detected centres lie on the rendered
#      ground truth, the fresh-frame logic returns only frames fed after the
#      capture was asked for; the capture rate and the dropped frames are
#      printed ("vm capture rate: ...").
#   B: a whole `lasercald --calibrate` in the guest: camera v4l2 (the
#      loopback), robot staubli over the guest's /dev/ttyS1 (8250 UART ->
#      host pty) to staubli-emu on the host. The feeder polls the emulator's
#      read-only monitor port (/dev/ttyS2) for the arm's pose and laser and
#      renders the true cell there. Asserted: exit 0, a converged result,
#      positioning error on every plane, the emulator's log shows the moves.
# Skips (77) only when QEMU, busybox-static, kmod or cpio are missing or the
# kernel package cannot be fetched; LASERCAL_VM=require (make check-vm) makes
# those failures; LASERCAL_VM=skip (the sanitizer run: the guest would get the
# instrumented binaries, and the host run already covered the VM) skips it.
# LC_SEED replays test A's random choices.
set -u
BUILD=${BUILD:-build}
ROOT=$(pwd)
case $BUILD in /*) ;; *) BUILD=$ROOT/$BUILD ;; esac
source "$ROOT/tests/vm/vm.bash"
skip() {
	if [ "${LASERCAL_VM:-}" = require ]; then echo "FAIL - VM test cannot run: $1"; exit 1; fi
	echo "$1"
	exit 77
}
[ "${LASERCAL_VM:-}" = skip ] && { echo "VM test skipped (LASERCAL_VM=skip)"; exit 77; }
why=$(vm_need_tools) || skip "$why"
for b in lasercald staubli-emu lasercal-v4l2feed; do
	[ -x "$BUILD/$b" ] || skip "missing $BUILD/$b (make BUILD=$BUILD)"
done
CACHE=${LASERCAL_VM_CACHE:-$BUILD/vm/cache}
vm_kernel "$CACHE" >"$BUILD/vm-kernel.log" 2>&1 || skip "no guest kernel: $(tail -n 1 "$BUILD/vm-kernel.log")"
tmp=$(mktemp -d "${TMPDIR:-/tmp}/lasercal-vm.XXXXXX")
emu_pid=
cleanup() {
	[ -n "$emu_pid" ] && kill "$emu_pid" 2>/dev/null && wait "$emu_pid" 2>/dev/null
	[ -n "${KEEP:-}" ] || rm -rf "$tmp"
}
trap cleanup EXIT
[ -n "${KEEP:-}" ] && echo "keeping $tmp"
fails=0
check() {
	local what=$1; shift
	if "$@"; then echo "ok   - $what"; else echo "FAIL - $what"; fails=$((fails + 1)); fi
}
t_start=$(date +%s.%N)
secs() { awk -v a="$1" -v b="$(date +%s.%N)" 'BEGIN { printf "%.1f", b - a }'; }

# ---- the guest
g=$tmp/guest
mkdir -p "$g"
printf '%s\n' "$BUILD/lasercald" "$BUILD/lasercal-v4l2feed" >"$g/bin.list"
cp "$ROOT/tests/vm/guest-run" "$g/run"
cp "$ROOT/tests/vm/lasercald-vm.yaml" "$g/"
# the world: lasercald's config with the camera section of world-camera.yaml
awk -v cam="$ROOT/tests/vm/world-camera.yaml" '
	/^camera:/ { while ((getline l < cam) > 0) if (l !~ /^#/) print l; skip = 1; next }
	skip && /^[a-z]/ { skip = 0 }
	!skip { print }' "$ROOT/tests/vm/lasercald-vm.yaml" >"$g/world-vm.yaml"
vm_initramfs "$tmp/initramfs.cpio" "$g" || { echo "FAIL - building the initramfs"; exit 1; }
echo "guest: kernel $VM_KVER, initramfs $(($(stat -c %s "$tmp/initramfs.cpio") / 1048576)) MB"
show() { sed 's/^/     | /' "$1" | tail -n "${2:-40}"; }

ONLY=${LASERCAL_VM_ONLY:-AB}   # for development: run only test A or B

# ---- test A
if [[ $ONLY == *A* ]]; then
SEED=${LC_SEED:-$(od -An -N4 -tu4 /dev/urandom | tr -d ' ')}
echo "test A: seed $SEED (LC_SEED=$SEED to replay)"
t=$(date +%s.%N)
VM_APPEND="lasercal.test=A lasercal.seed=$SEED" vm_boot "$tmp/initramfs.cpio" "$tmp/a.log" 600
grep -E '^(ok  |FAIL|vm capture rate|     )' "$tmp/a.log" | sed 's/^/  A: /'
check "A: capture + detect in the guest passed (guest exit $VM_RC, $(secs "$t") s)" test "$VM_RC" -eq 0 ||
	show "$tmp/a.log"
check "A: the guest ran every check" grep -q '^test A passed$' "$tmp/a.log"
fi

# ---- test B: staubli-emu on the host, two serial lines into the guest
if [[ $ONLY == *B* ]]; then
t=$(date +%s.%N)
"$BUILD/staubli-emu" --pty --pty-link "$tmp/robot.pty" --monitor-pty "$tmp/monitor.pty" --reach 920 \
	--settle 0.2 --time-scale 10 --monitor-gate --log "$tmp/b.emu.log" >"$tmp/b.emu.out" 2>&1 &
emu_pid=$!
for ((i = 0; i < 100; i++)); do
	grep -q '^monitor pty ' "$tmp/b.emu.out" && break
	sleep 0.05
done
VM_APPEND="lasercal.test=B" vm_boot "$tmp/initramfs.cpio" "$tmp/b.log" 1200 \
	-chardev serial,id=robot,path="$tmp/robot.pty" -serial chardev:robot \
	-chardev serial,id=monitor,path="$tmp/monitor.pty" -serial chardev:monitor
kill "$emu_pid" 2>/dev/null
wait "$emu_pid" 2>/dev/null
emu_pid=
grep -E '^(guest:|  plane|camera:|run:)' "$tmp/b.log" | sed 's/^/  B: /'
check "B: lasercald --calibrate in the guest exits 0 (guest exit $VM_RC, $(secs "$t") s)" test "$VM_RC" -eq 0 ||
	{ grep -aE 'warning|error' "$tmp/b.log" | head -n 20 | sed 's/^/     | /'; show "$tmp/b.log" 30; }
check "B: a converged result file" grep -q '^guest: result converged: true' "$tmp/b.log"
pos_ok() {
	awk '/^  plane [0-9]+: mean/ { n++; if ($4 + 0 >= lim) bad++ } END { exit !(n == 3 && !bad) }' lim="$1" "$tmp/b.log"
}
check "B: positioning error < 0.3 mm on every plane (against the world's true cell)" pos_ok 0.3
moves=$(grep -c 'move [0-9]* accepted' "$tmp/b.emu.log")
samples=$(sed -n 's/^guest: samples recorded: //p' "$tmp/b.log")
check "B: the emulator's log shows the moves ($moves accepted, $samples samples recorded)" \
	test "$moves" -ge "${samples:-1}" -a "${samples:-0}" -ge 20
check "B: the laser went on over the link and was off at the end" bash -c \
	"grep -q 'DOUT 0 = 1' '$tmp/b.emu.log' && [ \"\$(grep 'DOUT 0 =' '$tmp/b.emu.log' | tail -n 1 | sed 's/.*= //;s/ .*//')\" = 0 ]"
[ $fails -eq 0 ] || { echo "     emulator log:"; show "$tmp/b.emu.log" 15; }
fi

echo
echo "vm test wall time: $(secs "$t_start") s (kernel $VM_KVER, QEMU TCG, 1 vCPU)"
[ $fails -eq 0 ] && echo "all VM checks passed" || echo "$fails VM checks failed"
[ $fails -eq 0 ]
