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
rm -f "$root.log"
[ $fails -eq 0 ] && echo "all checks passed" || echo "$fails check(s) failed"
[ $fails -eq 0 ]
