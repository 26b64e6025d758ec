# Helpers shared by the e2e scripts of the command lines (check_config.sh,
# options_order.sh, plan_refusals.sh, help_options.sh, ignored_input.sh,
# robotctl_cli.sh, staubli_emu_cli.sh); sourced, not run (no .sh suffix).
# Sets ROOT and BUILD (absolute), counts failures in $fails; finish() ends
# the script with the summary line and the exit status.
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
BUILD=${BUILD:-build}
case $BUILD in /*) ;; *) BUILD=$ROOT/$BUILD ;; esac
fails=0
check() { # description, command...
	local what=$1; shift
	if "$@"; then echo "ok   - $what"; else echo "FAIL - $what"; fails=$((fails + 1)); fi
}
expect_exit() { # want, log, cmd...: the command's output into log, its exit status want
	local want=$1 log=$2; shift 2
	"$@" >"$log" 2>&1
	local rc=$?
	[ "$rc" -eq "$want" ] || { echo "     exit $rc, wanted $want; output:"; sed 's/^/     | /' "$log" | tail -20; return 1; }
}
has() { # text, file: the file has the text (fixed string)
	grep -qF -- "$1" "$2" || { echo "     '$1' not in $2:"; sed 's/^/     | /' "$2" | tail -5; return 1; }
}
hasnt() { ! grep -qF -- "$1" "$2" || { echo "     '$1' in $2"; return 1; }; }
need() { # the binaries a script runs: skipped (77) when one is not built
	local b
	for b in "$@"; do [ -x "$b" ] || { echo "missing $b"; exit 77; }; done
}
finish() {
	[ $fails -eq 0 ] && echo "all checks passed" || echo "$fails check(s) failed"
	[ $fails -eq 0 ]
	exit
}
