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
if command -v groff >/dev/null 2>&1; then
	for m in man/lasercalctl.1 man/lasercald.8; do
		check "$m formats without warnings" bash -c "groff -man -Tutf8 -ww -z $m 2>&1 | (! grep -q .)"
	done
fi
[ $fails -eq 0 ] && echo "all checks passed" || echo "$fails check(s) failed"
[ $fails -eq 0 ]
