#!/usr/bin/env bash
# Issue 17 item 4: options in any order around the command word, as getopt
# users expect: "lasercald -c FILE --plan" and "lasercald -c FILE -n" work
# (they said "unknown command '-c'"); an option's value is never taken for the
# command word; no command or two commands are refused (exit 2) saying so.
# Cheap: a plan, a service started and stopped (~2 s).
set -u
source "$(dirname "$0")/cli_common.bash"
LASERCALD=$BUILD/lasercald
need "$LASERCALD"
tmp=$(mktemp -d)
svc=
cleanup() {
	[ -n "$svc" ] && kill "$svc" 2>/dev/null && wait "$svc" 2>/dev/null
	rm -rf "$tmp"
}
trap cleanup EXIT
cd "$tmp" || exit 1
FILE=$ROOT/config/sim.yaml

check "lasercald -c FILE --plan: exit 0" expect_exit 0 plan.log "$LASERCALD" -c "$FILE" --plan
check "... uses FILE" has "lasercald: using configuration $FILE" plan.log
check "... prints the plan" has "# 90 poses, 3 plane poses" plan.log
"$LASERCALD" --plan -c "$FILE" >plan-usual.log 2>&1
check "... the same output as lasercald --plan -c FILE" cmp -s plan.log plan-usual.log
check "lasercald --optimise -c FILE --plan --help: the command's own help" \
	expect_exit 0 plan-help.log "$LASERCALD" --optimise -c "$FILE" --plan --help
check "... (usage: lasercald --plan)" has "usage: lasercald --plan" plan-help.log

# lasercald -c FILE -n: the service starts, answers on its socket, stops on SIGTERM
"$LASERCALD" -c "$FILE" -n --socket "$tmp/control" --state-dir "$tmp/state" >svc.log 2>&1 &
svc=$!
for _ in $(seq 100); do grep -q 'service ready' svc.log && break; kill -0 "$svc" 2>/dev/null || break; sleep 0.1; done
check "lasercald -c FILE -n: the service is ready" has "service ready: control socket $tmp/control" svc.log
check "... on its socket" test -S "$tmp/control"
kill -TERM "$svc"
wait "$svc"
rc=$?
svc=
check "... and stops on SIGTERM (exit 0)" test "$rc" -eq 0

# a value that spells a command word stays a value
mkdir -- -n
check "lasercald --check-config -c -n: '-n' is the file, not the service" \
	expect_exit 2 val.log "$LASERCALD" --check-config -c -n
check "... (the directory -n is not a configuration file)" grep -q "^lasercald: -n" val.log

check "lasercald -c FILE (no command): exit 2" expect_exit 2 none.log "$LASERCALD" -c "$FILE"
check "... saying which commands there are" has "no command in '-c ...': give one of --calibrate" none.log
check "lasercald --plan --calibrate: exit 2" expect_exit 2 two.log "$LASERCALD" --plan --calibrate
check "... two commands named" has "two commands given, '--plan' and '--calibrate'" two.log
check "lasercald -c FILE --help: the usage on stdout, exit 0" expect_exit 0 help.log "$LASERCALD" -c "$FILE" --help
check "... (usage: lasercald COMMAND)" has "usage: lasercald COMMAND" help.log

finish
