# The VM test (issue 6): lasercald's v4l2 camera driver and serial robot link
# against the real kernel paths (vivid, 8250 UART) in a Debian kernel under
# QEMU. `make check-vm` runs tests/e2e/vm_v4l2.sh, which `make test` also runs
# (skipping only when QEMU or the tools are missing); here a missing tool or
# kernel is a failure. The kernel is fetched once into VM_CACHE.
DEPS_PKGS += qemu-system-x86 busybox-static kmod cpio xz-utils

VM_CACHE ?= $(BUILD)/vm/cache

.PHONY: check-vm
check-vm: $(BUILD)/lasercald $(BUILD)/staubli-emu $(BUILD)/lasercal-v4l2feed
	@LASERCAL_VM=require LASERCAL_VM_CACHE=$(abspath $(VM_CACHE)) BUILD=$(BUILD) bash tests/e2e/vm_v4l2.sh
