# Helpers of the service e2e scripts that drive `lasercald -n` with
# lasercalctl (sourced, not run by itself: no .sh suffix). The helpers expect
# LASERCALD, CTL_BIN, SOCK and STATE set (svc_test_setup sets them); they set
# svc_pid. Every wait is a bounded loop of short sleeps.

# svc_test_setup [TOOL...]: how every service script starts (run from the
# source tree): BUILD made absolute, ROOT, LASERCALD, CTL_BIN; exit 77 when
# one of them or build/TOOL is missing; a new temporary directory $tmp as the
# working directory (kept with KEEP=1) with SOCK and STATE in it; fails=0.
# On exit the service (svc_pid) is killed, then cleanup_extra runs if the
# script defines it.
svc_test_setup() {
	BUILD=${BUILD:-build}
	ROOT=$(pwd)
	case $BUILD in /*) ;; *) BUILD=$ROOT/$BUILD ;; esac
	LASERCALD=$BUILD/lasercald
	CTL_BIN=$BUILD/lasercalctl
	local b
	for b in "$LASERCALD" "$CTL_BIN" "${@/#/$BUILD/}"; do
		[ -x "$b" ] || { echo "missing $b"; exit 77; }
	done
	tmp=$(mktemp -d)
	svc_pid=
	trap svc_test_cleanup EXIT
	[ -n "${KEEP:-}" ] && echo "keeping $tmp"
	cd "$tmp" || exit 1
	fails=0
	SOCK=$tmp/ctl
	STATE=$tmp/state
}
svc_test_cleanup() {
	[ -n "$svc_pid" ] && kill -KILL "$svc_pid" 2>/dev/null
	declare -F cleanup_extra >/dev/null && cleanup_extra
	[ -n "${KEEP:-}" ] || rm -rf "$tmp"
}
check() {
	local what=$1; shift
	if "$@"; then echo "ok   - $what"; else echo "FAIL - $what"; fails=$((fails + 1)); fi
}
# the last lines of a script: the count, and its exit status
checks_done() {
	[ $fails -eq 0 ] && echo "all checks passed" || echo "$fails check(s) failed"
	[ $fails -eq 0 ]
}
ctl() { "$CTL_BIN" --socket "$SOCK" "$@"; }
# A member of a flat JSON object on stdin (numbers, null, true/false, strings).
jfield() { sed -n "s/.*\"$1\":\(\"[^\"]*\"\|[^,}]*\).*/\1/p" | head -n 1 | tr -d '"'; }
state_is() { [ "$(ctl --json status | jfield state)" = "$1" ]; }
wait_state() { # state, max tenths of a second
	local i
	for ((i = 0; i < $2; i++)); do
		state_is "$1" && return 0
		sleep 0.1
	done
	echo "     still not $1 after $2 tenths: $(ctl --json status)"
	return 1
}
start_service() { # log, lasercald args...
	local log=$1; shift
	"$LASERCALD" -n --socket "$SOCK" --state-dir "$STATE" "$@" >"$log" 2>&1 &
	svc_pid=$!
	local i
	for ((i = 0; i < 100; i++)); do
		[ -S "$SOCK" ] && ctl status >/dev/null 2>&1 && return 0
		kill -0 "$svc_pid" 2>/dev/null || break
		sleep 0.05
	done
	echo "     service did not come up:"; sed 's/^/     | /' "$log"
	return 1
}
stop_service() { # SIGTERM, then wait up to 10 s; sets exit_rc
	exit_rc=
	[ -n "$svc_pid" ] || return 0
	kill -TERM "$svc_pid" 2>/dev/null
	local i
	for ((i = 0; i < 100; i++)); do
		kill -0 "$svc_pid" 2>/dev/null || break
		sleep 0.1
	done
	wait "$svc_pid" 2>/dev/null
	exit_rc=$?
	svc_pid=
}
# samples DIR: the samples in DIR/dataset.yaml (0 without one)
samples() { grep -c '^  - plane:' "$1/dataset.yaml" 2>/dev/null || echo 0; }
