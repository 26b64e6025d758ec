#!/usr/bin/env bash
# Issue 17 item 5: staubli-emu's defaults fit the example configurations and
# its command line says what is wrong. Every pose of the plans of
# config/sim.yaml (the built-in cell) and config/lasercald.yaml is accepted by
# an emulator started without --reach (before: pose 11 "MOVL refused: 23
# UNREACHABLE" at the old default of 670 mm); a refusal by the arm, as
# lasercald reports it, names the pose index, the target and what to change;
# --tcp 127.0.0.1:99999, :abc and nohost are refused with a message (exit 2),
# --help exits 0. (tests/e2e/staubli_calibrate.sh runs --calibrate on the
# built-in cell against the emulator at its defaults.) ~3 s.
set -u
source "$(dirname "$0")/cli_common.bash"
LASERCALD=$BUILD/lasercald
EMU=$BUILD/staubli-emu
CTL=$BUILD/lasercal-robotctl
need "$LASERCALD" "$EMU" "$CTL"
tmp=$(mktemp -d)
emu_pid=
stop_emu() { [ -n "$emu_pid" ] && kill "$emu_pid" 2>/dev/null && wait "$emu_pid" 2>/dev/null; emu_pid=; }
trap 'stop_emu; rm -rf "$tmp"' EXIT
cd "$tmp" || exit 1
start_emu() { # name, emu args...
	local name=$1; shift
	stop_emu
	"$EMU" --tcp 127.0.0.1:0 --log "$name.emu.log" "$@" >"$name.emu.out" 2>&1 &
	emu_pid=$!
	for _ in $(seq 200); do grep -q '^listening ' "$name.emu.out" && break; sleep 0.05; done
	port=$(sed -n 's/^listening .*:\([0-9]*\)$/\1/p' "$name.emu.out")
	printf 'transport: tcp\nhost: 127.0.0.1\nport: %s\n' "$port" >"$name.opts.yaml"
}

# the command line
check "staubli-emu --help: exit 0" expect_exit 0 help.log "$EMU" --help
check "... the usage, with the defaults" has "--reach 920 (default" help.log
for spec in 127.0.0.1:99999 127.0.0.1:abc :abc nohost; do
	check "staubli-emu --tcp $spec: exit 2" expect_exit 2 "tcp-$spec.log" "$EMU" --tcp "$spec"
	check "... with a message naming it" has "staubli-emu: --tcp '$spec':" "tcp-$spec.log"
done
check "... 99999: the port range" has "port '99999' is not a number 0..65535" tcp-127.0.0.1:99999.log
check "... nohost: what is expected" has "expected HOST:PORT" tcp-nohost.log
check "staubli-emu --tcp nohost:5653: exit 2, the host named" expect_exit 2 tcp-nohost-port.log "$EMU" --tcp nohost:5653
check "... (host 'nohost')" has "host 'nohost'" tcp-nohost-port.log
check "staubli-emu --reach abc: exit 2" expect_exit 2 reach.log "$EMU" --tcp 127.0.0.1:0 --reach abc
check "... (a number is needed)" has "--reach needs a number" reach.log
check "staubli-emu --bogus: exit 2" expect_exit 2 bogus.log "$EMU" --bogus
check "... (unknown option '--bogus')" has "unknown option '--bogus'" bogus.log

# every pose of both example plans, at the emulator's defaults (fast clock)
for cfg in sim lasercald; do
	"$LASERCALD" --plan -c "$ROOT/config/$cfg.yaml" >"$cfg.plan" 2>&1
	mapfile -t cmds < <(awk '!/^#/ && NF == 11 { printf "move\n%s,%s,%s,%s,%s,%s@100\nwait\n", $6, $7, $8, $9, $10, $11 }' "$cfg.plan")
	n=$(grep -c '^ *[0-9]' "$cfg.plan")
	start_emu "$cfg" --settle 0.001 --time-scale 200
	check "config/$cfg.yaml: the emulator's default reach is 920 mm" has "reach 920 mm" "$cfg.emu.log"
	check "config/$cfg.yaml: all $n poses of its plan reached (exit 0)" \
		expect_exit 0 "$cfg.ctl.log" "$CTL" -c "$cfg.opts.yaml" "${cmds[@]}"
	check "... $n moves accepted by the emulator" test "$(grep -c 'move [0-9]* accepted' "$cfg.emu.log")" -eq "$n"
	check "... none refused" bash -c "! grep -q 'refused' '$cfg.emu.log'"
	check "... lasercal-robotctl counts them ($n moves)" has "lasercal-robotctl: $n moves, 0 poses read" "$cfg.ctl.log"
done

# a pose the arm cannot reach, as lasercald reports it: the pose, the target, the way out
start_emu short --reach 600 --settle 0.001 --time-scale 200
awk -v port="$port" '
	/^robot:/ { print "robot:\n  driver: staubli\n  options:\n    host: 127.0.0.1\n    port: " port; skip = 1; next }
	skip && /^$/ { skip = 0 }
	skip { next }
	{ print }' "$ROOT/config/sim.yaml" >short.yaml
check "an unreachable pose: --calibrate refused (exit 2)" \
	expect_exit 2 short.log "$LASERCALD" --calibrate -c short.yaml -o r.yaml --dataset ds
check "... naming the pose index" grep -Eq 'robot: move to pose 0 \(plane 0, group [0-9]+, direction -?[0-9]+, step [0-9]+\)' short.log
check "... the target" grep -Eq 'MOVL to -?[0-9.]+,-?[0-9.]+,-?[0-9.]+,-?[0-9.]+,-?[0-9.]+,-?[0-9.]+ refused: 23 UNREACHABLE' short.log
check "... and what to change" has "set safety.reach to the arm's real reach" short.log

finish
