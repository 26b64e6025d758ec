#!/usr/bin/env bash
# Issue 17 item 8: lasercal-robotctl checks its options and every command
# before it connects (an unknown command was sent to the robot's driver after
# connecting: "invalid argument: " with an empty reason, then STOP), names
# itself in its log lines (they said "lasercald:") and counts the moves it
# made (it said "0 poses" after a move). It opens the driver through the
# registry (--driver). ~2 s.
set -u
source "$(dirname "$0")/cli_common.bash"
EMU=$BUILD/staubli-emu
CTL=$BUILD/lasercal-robotctl
need "$EMU" "$CTL"
tmp=$(mktemp -d)
emu_pid=
trap '[ -n "$emu_pid" ] && kill "$emu_pid" 2>/dev/null; rm -rf "$tmp"' EXIT
cd "$tmp" || exit 1

"$EMU" --tcp 127.0.0.1:0 --settle 0.01 --time-scale 50 --log emu.log >emu.out 2>&1 &
emu_pid=$!
for _ in $(seq 200); do grep -q '^listening ' emu.out && break; sleep 0.05; done
printf 'transport: tcp\nhost: 127.0.0.1\nport: %s\n' "$(sed -n 's/^listening .*:\([0-9]*\)$/\1/p' emu.out)" >opts.yaml

check "lasercal-robotctl --help: exit 0" expect_exit 0 help.log "$CTL" --help
check "... lists the commands" has "move X,Y,Z,RX,RY,RZ[@MM_S]" help.log

check "an unknown command: refused, exit 2" expect_exit 2 unknown.log "$CTL" -c opts.yaml pose frobnicate
check "... with the reason" has "lasercal-robotctl: unknown command 'frobnicate' (move, wait, pose, laser, stop, sleep, run, raw); nothing was sent" unknown.log
check "... no empty 'invalid argument: '" hasnt "invalid argument: " unknown.log
check "... before connecting: the emulator saw no client" hasnt "client connected" emu.log
check "... and no STOP" hasnt "STOP received" emu.log
check "laser maybe: refused before connecting (exit 2)" expect_exit 2 laser.log "$CTL" -c opts.yaml laser maybe
check "... (laser needs on or off)" has "laser needs on or off, got 'maybe'" laser.log
check "move without a pose: refused (exit 2)" expect_exit 2 move.log "$CTL" -c opts.yaml move
check "raw with an unknown item: refused before sending (exit 2)" expect_exit 2 raw.log "$CTL" -c opts.yaml raw send 1 HELO 1 frob
check "... still no client at the emulator" hasnt "client connected" emu.log
printf 'host: 127.0.0.1\nkeepalvie: true\n' >typo.yaml
check "a misspelt option: refused before connecting (exit 2)" expect_exit 2 typo.log "$CTL" -c typo.yaml pose
check "... naming typo.yaml:2" has "typo.yaml:2: staubli options: unknown key 'keepalvie'" typo.log

check "move and wait: exit 0" expect_exit 0 ok.log "$CTL" -c opts.yaml move 400,0,300,180,0,0@200 wait
check "... counts the move" has "lasercal-robotctl: 1 move, 0 poses read in" ok.log
check "... its log lines name lasercal-robotctl" grep -q '^lasercal-robotctl: info: staubli tcp 127.0.0.1:[0-9]*: link: ' ok.log
check "... none names lasercald" hasnt "lasercald:" ok.log
check "move, wait, pose: 1 move, 1 pose read" bash -c "'$CTL' -c opts.yaml move 410,0,300,180,0,0@200 wait pose 2>&1 | grep -qF '1 move, 1 pose read'"

printf '{}\n' >sim.yaml
check "--driver sim: the simulated robot through the registry (exit 0)" \
	expect_exit 0 sim.log "$CTL" -c sim.yaml --driver sim move 400,0,300,180,0,0 wait pose
check "... reads back the pose it was sent" has "pose 400.000 0.000 300.000 180.0000 0.0000 0.0000" sim.log
check "--driver nosuch: exit 2, naming the drivers compiled in" expect_exit 2 nosuch.log "$CTL" -c sim.yaml --driver nosuch pose
check "... (sim, staubli)" has "no robot driver 'nosuch' (compiled in: sim, staubli)" nosuch.log

finish
