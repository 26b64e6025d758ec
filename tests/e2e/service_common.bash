# Helpers of the service e2e scripts that drive `lasercald -n` with
# lasercalctl (sourced, not run by itself: no .sh suffix). Expects LASERCALD,
# CTL_BIN, SOCK and STATE set; sets svc_pid. Every wait is a bounded loop of
# short sleeps.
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
