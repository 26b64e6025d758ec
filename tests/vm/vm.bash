# The VM machinery of tests/e2e/vm_v4l2.sh and `make check-vm` (sourced, not
# run: no .sh suffix). A Debian 12 kernel booted under QEMU (TCG: /dev/kvm is
# not usable on these machines) with the kernel's vivid driver loaded, from a
# busybox initramfs that holds our binaries and their shared libraries.
#
#   vm_need_tools             why not, on stdout, when QEMU or the tools are missing (exit 1)
#   vm_kernel CACHE           fetch the kernel once (apt-get download) into CACHE;
#                             sets VM_KVER, VM_VMLINUX, VM_MODROOT
#   vm_initramfs OUT DIR      OUT: newc cpio of busybox, the vivid module chain, the
#                             executables listed in DIR/bin.list (ldd-copied) and DIR/*
#                             as /test/* (the guest's /init runs /test/run)
#   vm_boot INITRAMFS LOG WATCHDOG_S QEMU_ARGS...
#                             boot; the guest's exit status in VM_RC (from isa-debug-exit),
#                             the console in LOG; VM_RC=124 when the watchdog fired
set -u

VM_MODULES="rc-core cec mc videodev videobuf2-common videobuf2-v4l2 videobuf2-memops
	videobuf2-vmalloc videobuf2-dma-contig v4l2-dv-timings v4l2-tpg vivid"
VM_HERE=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)

vm_need_tools() {
	local t
	for t in qemu-system-x86_64 cpio depmod xz dpkg-deb; do
		command -v "$t" >/dev/null 2>&1 || { echo "$t not installed (make deps)"; return 1; }
	done
	[ -x /bin/busybox ] && ! ldd /bin/busybox >/dev/null 2>&1 ||
		{ echo "no static /bin/busybox (package busybox-static; make deps)"; return 1; }
	return 0
}

# Debian's current linux-image-<ver>-amd64, unpacked, depmod'ed, with the
# uncompressed vmlinux cut out of vmlinuz (PVH boot: ~2.5 s faster under TCG).
vm_kernel() {
	local cache=$1 ver deb
	mkdir -p "$cache" || return 1
	if [ -s "$cache/kernel.version" ]; then
		VM_KVER=$(cat "$cache/kernel.version")
	else
		ver=$(apt-cache depends linux-image-amd64 2>/dev/null |
			sed -n 's/^ *Depends: linux-image-\([0-9].*-amd64\)$/\1/p' | head -n 1)
		[ -n "$ver" ] || { echo "apt-cache knows no linux-image-amd64 (apt-get update?)"; return 1; }
		rm -rf "$cache/root" "$cache"/linux-image-*.deb
		(cd "$cache" && apt-get download "linux-image-$ver" >download.log 2>&1) ||
			{ echo "apt-get download linux-image-$ver failed: $(tail -n 1 "$cache/download.log")"; return 1; }
		deb=$(ls "$cache"/linux-image-"$ver"_*.deb 2>/dev/null | head -n 1)
		[ -n "$deb" ] || { echo "no .deb after apt-get download linux-image-$ver"; return 1; }
		dpkg-deb -x "$deb" "$cache/root" && depmod -b "$cache/root" "$ver" || return 1
		rm -f "$deb"
		echo "$ver" >"$cache/kernel.version"
		VM_KVER=$ver
	fi
	VM_VMLINUX=$cache/vmlinux
	VM_MODROOT=$cache/root
	if [ ! -s "$VM_VMLINUX" ]; then
		# vmlinuz = setup + decompressor + an XZ stream of the ELF vmlinux
		local z=$cache/root/boot/vmlinuz-$VM_KVER off
		off=$(LC_ALL=C grep -obUaP '\xfd7zXZ\x00' "$z" | head -n 1 | cut -d: -f1)
		[ -n "$off" ] && tail -c +$((off + 1)) "$z" | xz -dc --single-stream >"$VM_VMLINUX.tmp" 2>/dev/null
		if head -c 4 "$VM_VMLINUX.tmp" 2>/dev/null | grep -q ELF; then
			mv "$VM_VMLINUX.tmp" "$VM_VMLINUX"
		else
			echo "no ELF vmlinux in $z: booting the bzImage"
			rm -f "$VM_VMLINUX.tmp"
			cp "$z" "$VM_VMLINUX"
		fi
	fi
	[ -s "$VM_VMLINUX" ] || { echo "$VM_VMLINUX missing (rm -r $cache to fetch again)"; return 1; }
	return 0
}

# copy an executable and every shared library it needs, at the same paths
vm_copy_elf() {
	local root=$1 f=$2 dest=${3:-$2} lib
	mkdir -p "$root$(dirname "$dest")"
	cp -L "$f" "$root$dest" || return 1
	for lib in $(ldd "$f" 2>/dev/null | sed -n 's/.*=> \(\/[^ ]*\).*/\1/p; s/^[[:space:]]*\(\/[^ ]*\) (.*/\1/p'); do
		[ -e "$root$lib" ] && continue
		mkdir -p "$root$(dirname "$lib")"
		cp -L "$lib" "$root$lib" || return 1
	done
}

vm_initramfs() {
	local out=$1 dir=$2 stage m p
	stage=$(mktemp -d) || return 1
	mkdir -p "$stage"/{bin,sbin,dev,proc,sys,tmp,run,lib/vivid,test,usr/bin,usr/lib}
	cp /bin/busybox "$stage/bin/busybox"
	for m in $VM_MODULES; do
		p=$(find "$VM_MODROOT/lib/modules/$VM_KVER" -name "$m.ko*" | head -n 1)
		[ -n "$p" ] || { echo "module $m not in linux-image-$VM_KVER"; rm -rf "$stage"; return 1; }
		case $p in
		*.ko) cp "$p" "$stage/lib/vivid/$m.ko" ;;
		*.ko.xz) xz -dc "$p" >"$stage/lib/vivid/$m.ko" ;;
		*) echo "module $p: unknown compression"; rm -rf "$stage"; return 1 ;;
		esac
	done
	echo "$VM_MODULES" >"$stage/lib/vivid/order"
	cp "$VM_HERE/guest-init" "$stage/init"
	chmod 755 "$stage/init"
	if [ -e "$dir/bin.list" ]; then
		while read -r p; do
			[ -n "$p" ] || continue
			vm_copy_elf "$stage" "$p" "/usr/bin/$(basename "$p")" || { rm -rf "$stage"; return 1; }
			# debug info only makes the initramfs (and its unpacking under TCG) bigger
			strip --strip-debug "$stage/usr/bin/$(basename "$p")" 2>/dev/null
		done <"$dir/bin.list"
	fi
	cp -r "$dir"/. "$stage/test/"
	(cd "$stage" && find . | cpio -o -H newc --quiet >"$out") || { rm -rf "$stage"; return 1; }
	rm -rf "$stage"
}

# vm_boot INITRAMFS LOG WATCHDOG_S [QEMU ARGS...]. The guest writes its exit
# status N to port 0xf4 (isa-debug-exit): QEMU exits 2N+1.
vm_boot() {
	local initrd=$1 log=$2 watchdog=$3 qrc
	shift 3
	qemu-system-x86_64 -accel tcg -m 1536 -smp 1 -nodefaults -no-user-config -display none \
		-no-reboot -device isa-debug-exit,iobase=0xf4,iosize=0x04 \
		-kernel "$VM_VMLINUX" -initrd "$initrd" \
		-append "console=ttyS0 quiet loglevel=3 panic=-1 mitigations=off ${VM_APPEND:-}" \
		-serial "file:$log" "$@" </dev/null &
	local qpid=$! t=0
	VM_QEMU_PID=$qpid
	while kill -0 $qpid 2>/dev/null; do
		if [ $t -ge $((watchdog * 10)) ]; then
			echo "watchdog: the guest did not finish within ${watchdog} s (hung?); killing QEMU" | tee -a "$log"
			kill $qpid
			wait $qpid 2>/dev/null
			VM_RC=124
			return 0
		fi
		sleep 0.1
		t=$((t + 1))
	done
	wait $qpid
	qrc=$?
	# the serial console ends lines with \r\n
	sed -i 's/\r$//' "$log"
	if [ $((qrc % 2)) -eq 1 ]; then
		VM_RC=$(((qrc - 1) / 2))
	else
		echo "QEMU exited $qrc without the guest's status (kernel panic or QEMU error?)" | tee -a "$log"
		VM_RC=125
	fi
	return 0
}
