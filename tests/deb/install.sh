#!/usr/bin/env bash
# The Debian package installed into a scratch root, used, removed and purged,
# without touching this machine: the scratch root is an overlay of this
# machine's own root (so the package's dependencies are there, as on a cell
# PC) in a private mount namespace; its writes land in a temporary directory.
#
#  1. dpkg -i: the files where Debian puts them, the conffile registered, the
#     maintainer scripts' work done (user and group lasercal, /var/lib/lasercal
#     0750), the units installed but neither enabled nor started.
#  2. A real systemd booted as PID 1 of a private PID namespace in that root
#     starts the hardened lasercald.service (Type=notify) with the robot on
#     staubli-emu over TCP: the control socket answers a member of group
#     lasercal, a calibration runs to a converged result in the state
#     directory, `systemctl stop` ends it cleanly; systemd-analyze security
#     rates the loaded unit.
#  3. dpkg -r keeps the edited conffile, dpkg -P removes it.
#
# Needs root, unshare and overlayfs; skips (77) saying why without them.
# DEB=path/to/lasercal_<version>_<arch>.deb (make check-deb sets it).
set -u
ROOT=$(pwd)
DEB=${DEB:-}
skip() { echo "skip: $*"; exit 77; }
[ -n "$DEB" ] && [ -s "$DEB" ] || { echo "no package: DEB=$DEB (make deb)"; exit 1; }
[ "$(id -u)" = 0 ] || skip "installing into a scratch root needs root (mount namespace, overlayfs)"
command -v unshare >/dev/null || skip "no unshare"
grep -qw overlay /proc/filesystems || modprobe overlay 2>/dev/null || skip "no overlayfs"

if [ "${1:-}" != --inside ]; then
	tmp=$(mktemp -d /tmp/lasercal-deb.XXXXXX)
	trap 'umount -l "$tmp/root" 2>/dev/null; [ -n "${KEEP:-}" ] || rm -rf "$tmp"' EXIT
	[ -n "${KEEP:-}" ] && echo "keeping $tmp"
	unshare --mount --propagation private bash "$0" --inside "$tmp"
	exit $?
fi

# ---- inside the private mount namespace ----
tmp=$2
M=$tmp/root
mkdir -p "$tmp/upper" "$tmp/work" "$M"
mount -t overlay overlay -o "lowerdir=/,upperdir=$tmp/upper,workdir=$tmp/work" "$M" || skip "cannot mount an overlay of /"
mount -t proc proc "$M/proc"
mount --rbind /sys "$M/sys"
mount --rbind /dev "$M/dev"
mount -t tmpfs tmpfs "$M/run"
mount -t tmpfs tmpfs "$M/tmp"
in_root() { chroot "$M" "$@"; }

fails=0
check() {
	local what=$1; shift
	if "$@"; then echo "ok   - $what"; else echo "FAIL - $what"; fails=$((fails + 1)); return 1; fi
}
version=$(awk -F'[()]' 'NR == 1 { print $2 }' "$ROOT/debian/changelog")
cp "$DEB" "$M/tmp/lasercal.deb"
in_root dpkg-query -W lasercal >/dev/null 2>&1 && { echo "lasercal is installed on this machine already"; exit 1; }

# ---- 1. install ----
in_root dpkg -i /tmp/lasercal.deb >"$tmp/install.log" 2>&1
check "dpkg -i succeeds (maintainer scripts included)" test $? -eq 0 || sed 's/^/     | /' "$tmp/install.log"
check "dpkg says: install ok installed, version $version" \
	bash -c "[ \"\$(chroot '$M' dpkg-query -W -f='\${Status} \${Version}' lasercal)\" = 'install ok installed $version' ]"
for f in /usr/sbin/lasercald /usr/bin/lasercalctl /usr/bin/staubli-emu /usr/bin/lasercal-robotctl /usr/bin/lasercal-synth; do
	check "$f is installed and executable" test -x "$M$f"
done
for f in /etc/lasercal/lasercald.yaml /lib/systemd/system/lasercald.service /lib/systemd/system/lasercald-verify.service \
	/lib/systemd/system/lasercald-verify.timer /usr/lib/sysusers.d/lasercal.conf /usr/lib/tmpfiles.d/lasercal.conf \
	/usr/share/man/man8/lasercald.8.gz /usr/share/man/man5/lasercald.yaml.5.gz /usr/share/man/man1/lasercalctl.1.gz \
	/usr/share/man/man1/staubli-emu.1.gz /usr/share/man/man1/lasercal-robotctl.1.gz /usr/share/man/man1/lasercal-synth.1.gz \
	/usr/share/doc/lasercal/copyright /usr/share/doc/lasercal/changelog.gz; do
	check "$f is installed" test -s "$M$f"
done
check "the installed lasercald is version $version" bash -c "chroot '$M' lasercald --version | grep -qx 'lasercald $version'"
check "every file of the package is under /usr, /lib or /etc" \
	bash -c "chroot '$M' dpkg -L lasercal | grep -v -e '^/usr' -e '^/lib' -e '^/etc' -e '^/\\.$' | (! grep .)"
check "/etc/lasercal/lasercald.yaml is a conffile" \
	bash -c "chroot '$M' dpkg-query -W -f='\${Conffiles}' lasercal | grep -q '^ /etc/lasercal/lasercald.yaml '"
check "the unit starts the packaged lasercald" grep -q '^ExecStart=/usr/sbin/lasercald -n ' "$M/lib/systemd/system/lasercald.service"
check "postinst made the system user lasercal (home /var/lib/lasercal, no login)" \
	bash -c "chroot '$M' getent passwd lasercal | grep -q ':/var/lib/lasercal:/usr/sbin/nologin$'"
check "postinst made the group lasercal" bash -c "chroot '$M' getent group lasercal >/dev/null"
check "postinst made /var/lib/lasercal 0750 lasercal:lasercal" \
	bash -c "[ \"\$(chroot '$M' stat -c '%U:%G %a' /var/lib/lasercal)\" = 'lasercal:lasercal 750' ]"
check "the service is not enabled" bash -c "! ls '$M'/etc/systemd/system/*.wants/lasercald.service 2>/dev/null | grep -q ."
check "the verify timer is not enabled" bash -c "! ls '$M'/etc/systemd/system/*.wants/lasercald-verify.timer 2>/dev/null | grep -q ."

# ---- 2. the hardened unit under a real systemd ----
sd_pid=
emu_pid=
if [ -x /lib/systemd/systemd ]; then
	# the cell: the built-in simulated camera, the robot on staubli-emu over
	# loopback TCP, a short plan (3 planes x 2 orientations x (1 + 3 x 2))
	# (not under /tmp: systemd-tmpfiles empties it when systemd boots)
	mkdir -p "$M/srv/lasercal-test"
	emu_log=$M/srv/lasercal-test/emu.log
	in_root staubli-emu --tcp 127.0.0.1:0 --reach 920 --settle 0.02 --time-scale 20 --log /srv/lasercal-test/emu.log \
		>"$M/srv/lasercal-test/emu.out" 2>&1 &
	emu_pid=$!
	for ((i = 0; i < 200; i++)); do grep -q '^listening ' "$M/srv/lasercal-test/emu.out" && break; sleep 0.05; done
	port=$(sed -n 's/^listening .*:\([0-9]*\)$/\1/p' "$M/srv/lasercal-test/emu.out")
	check "staubli-emu (the packaged one) listens" test -n "$port"
	sed -e '/^robot:/,/^$/c\
robot:\
  driver: staubli\
  options:\
    transport: tcp\
    host: 127.0.0.1\
    port: '"$port"'\
' -e 's/^  groups: 3$/  groups: 2/' -e 's/^  steps: 3$/  steps: 2/' "$ROOT/config/sim.yaml" >"$M/etc/lasercal/lasercald.yaml"
	# its own PID namespace (systemd must be PID 1) and mount namespace, with
	# a /proc of that PID namespace; pivot_root, not chroot, into the scratch
	# root: the kernel refuses user namespaces (PrivateUsers=) to a chrooted
	# process
	unshare --pid --fork --mount bash -c "mount -t proc proc '$M/proc' && cd '$M' && mkdir -p .oldroot &&
		pivot_root . .oldroot && exec chroot . sh -c 'umount -l /.oldroot; exec /lib/systemd/systemd --system --log-target=kmsg'" \
		</dev/null >"$tmp/systemd.log" 2>&1 &
	unshare_pid=$!
	for ((i = 0; i < 100; i++)); do sd_pid=$(pgrep -P "$unshare_pid" | head -n 1); [ -n "$sd_pid" ] && break; sleep 0.05; done
	sd() { nsenter -t "$sd_pid" -m -p -r -w "$@"; }
	booted=
	for ((i = 0; i < 900; i++)); do
		st=$(sd systemctl is-system-running 2>/dev/null)
		case $st in running | degraded) booted=1; break ;; esac
		sleep 0.1
	done
	check "systemd booted in the scratch root ($st)" test -n "$booted" ||
		sd systemctl list-jobs --no-pager 2>&1 | sed 's/^/     | /' | head -n 20
	if [ -n "$booted" ]; then
		sd systemctl start lasercald.service
		check "systemctl start lasercald.service: active (READY=1 received)" \
			bash -c "[ \"\$(nsenter -t $sd_pid -m -p -r -w systemctl is-active lasercald.service)\" = active ]" ||
			sd systemctl status --no-pager -l lasercald.service 2>&1 | sed 's/^/     | /' | head -n 30
		# an operator: a user in group lasercal (not root) on the control socket
		sd useradd -M -N -G lasercal -s /usr/sbin/nologin lcoperator 2>/dev/null
		op() { sd setpriv --reuid=lcoperator --regid=lasercal --init-groups lasercalctl "$@"; }
		check "an operator in group lasercal gets the status over /run/lasercal/control" \
			bash -c "$(declare -f sd op); sd_pid=$sd_pid; op --json status | grep -q '\"state\":\"idle\"'"
		op calibrate >"$tmp/calibrate.out" 2>&1
		check "the operator starts a calibration" test $? -eq 0 || sed 's/^/     | /' "$tmp/calibrate.out"
		for ((i = 0; i < 1200 && fails == 0; i++)); do
			op --json status 2>/dev/null | grep -q '"state":"idle"' && break
			sleep 0.1
		done
		check "the calibration ends in a converged result in /var/lib/lasercal/results" \
			bash -c "grep -q '^  converged: true' '$M/var/lib/lasercal/results/current.yaml'"
		check "the robot was driven over TCP (moves and laser at the emulator)" \
			bash -c "grep -q 'move 42 ' '$emu_log' && grep -q 'DOUT 0 = 1' '$emu_log'"
		check "the service wrote its state as user lasercal" \
			bash -c "[ \"\$(chroot '$M' stat -c %U /var/lib/lasercal/results)\" = lasercal ]"
		sd systemd-analyze security lasercald.service >"$tmp/security.txt" 2>&1
		score=$(sed -n 's/.*Overall exposure level for lasercald.service: \([0-9.]*\).*/\1/p' "$tmp/security.txt")
		echo "# systemd-analyze security of the running unit: ${score:-?}"
		check "the loaded unit's exposure is 2.0 or lower" awk -v s="${score:-99}" 'BEGIN { exit !(s <= 2.0) }'
		sd systemctl stop lasercald.service
		check "systemctl stop: inactive, not failed" \
			bash -c "[ \"\$(nsenter -t $sd_pid -m -p -r -w systemctl is-active lasercald.service)\" = inactive ]"
		sd journalctl -u lasercald.service --no-pager >"$tmp/journal.txt" 2>&1
		check "the service logged no warning under the hardened unit" bash -c "! grep -q 'lasercald: warning' '$tmp/journal.txt'"
		if [ "$fails" -gt 0 ]; then sed 's/^/     journal | /' "$tmp/journal.txt" | tail -n 30; fi
	fi
	[ -n "$sd_pid" ] && kill -KILL "$sd_pid" 2>/dev/null
	wait "$unshare_pid" 2>/dev/null
	[ -n "$emu_pid" ] && kill "$emu_pid" 2>/dev/null
	wait 2>/dev/null
else
	echo "# no /lib/systemd/systemd: the unit is not started"
fi

# ---- 3. remove and purge ----
echo "# edited by the integrator" >>"$M/etc/lasercal/lasercald.yaml"
in_root dpkg -r lasercal >"$tmp/remove.log" 2>&1
check "dpkg -r succeeds" test $? -eq 0 || sed 's/^/     | /' "$tmp/remove.log"
check "dpkg -r removes the programs" test ! -e "$M/usr/sbin/lasercald"
check "dpkg -r keeps the edited conffile" grep -q 'edited by the integrator' "$M/etc/lasercal/lasercald.yaml"
in_root dpkg -P lasercal >"$tmp/purge.log" 2>&1
check "dpkg -P succeeds" test $? -eq 0 || sed 's/^/     | /' "$tmp/purge.log"
check "dpkg -P removes the conffile" test ! -e "$M/etc/lasercal/lasercald.yaml"
check "dpkg forgets the package" bash -c "! chroot '$M' dpkg-query -W lasercal >/dev/null 2>&1 ||
	[ \"\$(chroot '$M' dpkg-query -W -f='\${Status}' lasercal)\" = 'unknown ok not-installed' ]"
check "the state directory (datasets, results) survives the purge" test -d "$M/var/lib/lasercal"
[ $fails -eq 0 ] && echo "all checks passed" || echo "$fails check(s) failed"
[ $fails -eq 0 ]
