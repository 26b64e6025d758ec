#!/usr/bin/env bash
# config/lasercald.service is accepted by systemd-analyze verify (with
# ExecStart pointing at the built binary; man pages not installed here), and
# the man pages format without warnings. Skips (77) without systemd-analyze.
set -u
BUILD=${BUILD:-build}
ROOT=$(pwd)
case $BUILD in /*) ;; *) BUILD=$ROOT/$BUILD ;; esac
command -v systemd-analyze >/dev/null 2>&1 || { echo "no systemd-analyze"; exit 77; }
[ -x "$BUILD/lasercald" ] || { echo "missing $BUILD/lasercald"; exit 77; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fails=0
check() {
	local what=$1; shift
	if "$@"; then echo "ok   - $what"; else echo "FAIL - $what"; fails=$((fails + 1)); fi
}
sed "s#^ExecStart=/usr/sbin/lasercald #ExecStart=$BUILD/lasercald #" config/lasercald.service >"$tmp/lasercald.service"
check "the unit's ExecStart was rewritten for the test" grep -q "^ExecStart=$BUILD/lasercald -n" "$tmp/lasercald.service"
check "systemd-analyze verify accepts the unit" systemd-analyze verify --man=no "$tmp/lasercald.service"
check "Type=notify, DevicePolicy=closed, ProtectSystem=strict" \
	bash -c "grep -q '^Type=notify' config/lasercald.service && grep -q '^DevicePolicy=closed' config/lasercald.service && grep -q '^ProtectSystem=strict' config/lasercald.service"
# the daily verify example: the timer and the oneshot it starts (lasercalctl
# verify against the service's socket); systemd-analyze checks both and that
# the timer's Unit= exists
sed "s#^ExecStart=/usr/bin/lasercalctl #ExecStart=$BUILD/lasercalctl #" config/lasercald-verify.service \
	>"$tmp/lasercald-verify.service"
cp config/lasercald-verify.timer "$tmp/lasercald-verify.timer"
check "the verify service's ExecStart was rewritten for the test" \
	grep -q "^ExecStart=$BUILD/lasercalctl --socket /run/lasercal/control .*verify$" "$tmp/lasercald-verify.service"
check "systemd-analyze verify accepts the verify timer and service" \
	systemd-analyze verify --man=no "$tmp/lasercald-verify.timer" "$tmp/lasercald-verify.service"
check "the timer: daily, Persistent=true, starts lasercald-verify.service" bash -c "
	grep -q '^OnCalendar=daily' config/lasercald-verify.timer && grep -q '^Persistent=true' config/lasercald-verify.timer &&
	grep -q '^Unit=lasercald-verify.service' config/lasercald-verify.timer"
check "the verify service: oneshot, as user lasercal, needs the daemon running" bash -c "
	grep -q '^Type=oneshot' config/lasercald-verify.service && grep -q '^User=lasercal' config/lasercald-verify.service &&
	grep -q '^Requisite=lasercald.service' config/lasercald-verify.service"
check "OnCalendar=daily is a valid calendar spec" bash -c "systemd-analyze calendar daily >/dev/null"
check "the unit: user and group lasercal, state dir writable, runtime dir" bash -c "
	grep -q '^User=lasercal' config/lasercald.service && grep -q '^Group=lasercal' config/lasercald.service &&
	grep -q '^ReadWritePaths=/var/lib/lasercal' config/lasercald.service && grep -q '^RuntimeDirectory=lasercal' config/lasercald.service"
check "the unit allows only video, tty and USB (USB3 Vision cameras) devices" bash -c "
	grep '^DeviceAllow=' config/lasercald.service | grep -qv -e '=char-video4linux ' -e '=char-tty[A-Za-z]* ' -e '=char-usb_device ' && exit 1
	grep -q '^DeviceAllow=char-video4linux' config/lasercald.service"
# the hardening, as systemd rates it (0 best, 10 worst; issue 18 asks for 2.0
# or lower, systemd's "OK"); doc/packaging.md says why each remaining exposure stays
systemd-analyze security --offline=true "$tmp/lasercald.service" >"$tmp/security.txt" 2>&1
score=$(sed -n 's/.*Overall exposure level for lasercald.service: \([0-9.]*\).*/\1/p' "$tmp/security.txt")
echo "# systemd-analyze security --offline=true: ${score:-?}"
check "the unit's exposure is 2.0 or lower (systemd-analyze security)" awk -v s="${score:-99}" 'BEGIN { exit !(s <= 2.0) }'
if command -v groff >/dev/null 2>&1; then
	for m in man/lasercalctl.1 man/lasercald.8; do
		check "$m formats without warnings" bash -c "groff -man -Tutf8 -ww -z $m 2>&1 | (! grep -q .)"
	done
fi
[ $fails -eq 0 ] && echo "all checks passed" || echo "$fails check(s) failed"
[ $fails -eq 0 ]
