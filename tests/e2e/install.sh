#!/usr/bin/env bash
# make install into a temporary root: the expected tree, the unit pointing at
# the installed lasercald, and an existing /etc config left alone.
set -u
BUILD=${BUILD:-build}
root=$(mktemp -d)
trap 'rm -rf "$root"' EXIT
fails=0
check() {
	local what=$1; shift
	if "$@"; then echo "ok   - $what"; else echo "FAIL - $what"; fails=$((fails + 1)); fi
}
make -s install BUILD="$BUILD" DESTDIR="$root" PREFIX=/usr >"$root.log" 2>&1 ||
	{ echo "FAIL - make install"; cat "$root.log"; rm -f "$root.log"; exit 1; }
for f in usr/sbin/lasercald usr/bin/lasercalctl etc/lasercal/lasercald.yaml \
	usr/lib/systemd/system/lasercald.service usr/share/man/man1/lasercalctl.1 usr/share/man/man8/lasercald.8 \
	usr/share/man/man5/lasercald.yaml.5; do
	check "installed $f" test -s "$root/$f"
done
check "binaries executable" test -x "$root/usr/sbin/lasercald" -a -x "$root/usr/bin/lasercalctl"
check "installed lasercald runs" bash -c "'$root/usr/sbin/lasercald' --version | grep -q '^lasercald '"
check "unit starts the installed path" grep -q '^ExecStart=/usr/sbin/lasercald -n -c /etc/lasercal/lasercald.yaml' \
	"$root/usr/lib/systemd/system/lasercald.service"
check "config is the example real cell" cmp -s config/lasercald.yaml "$root/etc/lasercal/lasercald.yaml"
echo "# edited by the integrator" >>"$root/etc/lasercal/lasercald.yaml"
make -s install BUILD="$BUILD" DESTDIR="$root" PREFIX=/usr >"$root.log" 2>&1
check "second install succeeds" test $? -eq 0
check "an existing config is not overwritten" grep -q 'edited by the integrator' "$root/etc/lasercal/lasercald.yaml"
make -s install BUILD="$BUILD" DESTDIR="$root/local" >"$root.log" 2>&1
check "default PREFIX /usr/local" test -x "$root/local/usr/local/sbin/lasercald"
check "unit under PREFIX/lib/systemd/system names /usr/local/sbin" \
	grep -q '^ExecStart=/usr/local/sbin/lasercald ' "$root/local/usr/local/lib/systemd/system/lasercald.service"
# the dedicated user, its state directory and the verify timer (mk/service.mk)
for f in usr/lib/sysusers.d/lasercal.conf usr/lib/tmpfiles.d/lasercal.conf \
	usr/lib/systemd/system/lasercald-verify.service usr/lib/systemd/system/lasercald-verify.timer; do
	check "installed $f" test -s "$root/$f"
done
check "the verify service runs the installed lasercalctl verify" \
	grep -q '^ExecStart=/usr/bin/lasercalctl --socket /run/lasercal/control .*verify$' \
	"$root/usr/lib/systemd/system/lasercald-verify.service"
check "the timer is daily and persistent" bash -c "grep -q '^OnCalendar=daily' '$root/usr/lib/systemd/system/lasercald-verify.timer' &&
	grep -q '^Persistent=true' '$root/usr/lib/systemd/system/lasercald-verify.timer'"
check "the timer is not enabled (no timers.target.wants link)" \
	bash -c "! find '$root' -path '*timers.target.wants*' | grep -q ."
check "the unit runs as the user the sysusers entry creates" bash -c "grep -q '^User=lasercal' '$root/usr/lib/systemd/system/lasercald.service' &&
	grep -q '^u lasercal -:lasercal .* /var/lib/lasercal ' '$root/usr/lib/sysusers.d/lasercal.conf'"
check "PREFIX=/usr/local puts the sysusers entry under /usr/local/lib" \
	test -s "$root/local/usr/local/lib/sysusers.d/lasercal.conf"
check "PREFIX=/usr/local: the verify service names /usr/local/bin/lasercalctl" \
	grep -q '^ExecStart=/usr/local/bin/lasercalctl ' "$root/local/usr/local/lib/systemd/system/lasercald-verify.service"
if command -v systemd-sysusers >/dev/null 2>&1 && command -v systemd-tmpfiles >/dev/null 2>&1; then
	# applied to the installed tree itself (its own /etc/passwd): the user and
	# group exist and own the state directory
	mkdir -p "$root/var/lib"
	: >"$root/etc/passwd"
	: >"$root/etc/group"
	systemd-sysusers --root="$root" >"$root.log" 2>&1
	check "systemd-sysusers --root creates user and group lasercal" bash -c "
		grep -q '^lasercal:x:[0-9]*:[0-9]*:.*:/var/lib/lasercal:/usr/sbin/nologin$' '$root/etc/passwd' &&
		grep -q '^lasercal:x:[0-9]*:' '$root/etc/group'"
	systemd-tmpfiles --root="$root" --create >>"$root.log" 2>&1
	uid=$(awk -F: '$1 == "lasercal" { print $3 }' "$root/etc/passwd")
	check "systemd-tmpfiles --root makes /var/lib/lasercal 0750, owned by lasercal" \
		bash -c "[ \"\$(stat -c '%u %a' '$root/var/lib/lasercal')\" = '$uid 750' ]"
else
	echo "# no systemd-sysusers / systemd-tmpfiles: the user is not created in the test root"
fi
rm -f "$root.log"
[ $fails -eq 0 ] && echo "all checks passed" || echo "$fails check(s) failed"
[ $fails -eq 0 ]
