#!/usr/bin/env bash
# The service with the real robot driver: `lasercald -n` on the simulated cell
# with the staubli driver over loopback TCP to build/staubli-emu. A
# calibration is aborted mid-run with `lasercalctl abort`: the emulator sees
# STOP after the last accepted move and the laser switched off (DOUT 0 = 0),
# the dataset recorded so far is on disk, the service is idle and reports the
# abort, and a second calibration on the same link runs to a converged result.
# Then a verify through the driver (6 moves, pass) and one aborted after its
# first move (STOP, laser off, the verify's client told, the result kept).
set -u
. tests/e2e/service_common.bash
svc_test_setup staubli-emu
EMU=$BUILD/staubli-emu
emu_pid=
cleanup_extra() { [ -n "$emu_pid" ] && kill "$emu_pid" 2>/dev/null; }
last_laser() { grep 'DOUT 0 =' "$1" | tail -n 1 | sed 's/.*= //;s/ .*//'; }

# The emulator: a TX60L-like reach, moves at 20x the commanded speed.
"$EMU" --tcp 127.0.0.1:0 --reach 920 --settle 0.02 --time-scale 20 --log emu.log >emu.out 2>&1 &
emu_pid=$!
for ((i = 0; i < 200; i++)); do
	grep -q '^listening ' emu.out && break
	sleep 0.05
done
port=$(sed -n 's/^listening .*:\([0-9]*\)$/\1/p' emu.out)
check "emulator listening" test -n "$port"
# config/sim.yaml with the staubli driver in place of the sim robot; the sim
# camera keeps the arm's positioning noise the sim robot would have given it.
sed -e '/^robot:/,/^$/c\
robot:\
  driver: staubli\
  options:\
    transport: tcp\
    host: 127.0.0.1\
    port: '"$port"'\
' -e 's/^    seed: 1$/&\n    hand_noise_mm: 0.02\n    hand_noise_deg: 0.005/' "$ROOT/config/sim.yaml" >cell.yaml
check "the config names the staubli driver on the emulator's port" \
	bash -c "grep -A5 '^robot:' cell.yaml | grep -q 'driver: staubli' && grep -q 'port: $port' cell.yaml"
check "the config is valid" bash -c "'$LASERCALD' --check-config -c cell.yaml >/dev/null"

check "service starts" start_service svc.log -c cell.yaml
check "calibrate starts" bash -c "'$CTL_BIN' --socket '$SOCK' calibrate >/dev/null"
for ((i = 0; i < 600; i++)); do
	grep -q 'move 20 accepted' emu.log 2>/dev/null && break
	sleep 0.05
done
check "the run is under way on the emulator (move 20 accepted)" grep -q 'move 20 accepted' emu.log
ctl --json status >running.json
check "status: running, progress over the link" \
	test "$(jfield state <running.json)" = running -a "$(jfield poses <running.json)" = 90
moves_before=$(grep -c 'move [0-9]* accepted' emu.log)
ctl --json abort >abort.json
rc=$?
sed 's/^/     | /' abort.json
check "abort: exit 0, outcome aborted" test $rc -eq 0 -a "$(jfield outcome <abort.json)" = aborted
last_move=$(grep -n 'move [0-9]* accepted' emu.log | tail -n 1 | cut -d: -f1)
stop_at=$(grep -n 'STOP received' emu.log | tail -n 1 | cut -d: -f1)
check "abort: the emulator saw STOP after the last accepted move" test -n "$stop_at" -a "${stop_at:-0}" -gt "${last_move:-0}"
check "abort: the laser is off (last DOUT 0 = 0)" test "$(last_laser emu.log)" = 0
# How many moves the abort overtakes depends on how fast this machine runs
# the service (the sanitizer build is ~10x slower); what must hold is that
# nothing moves once the abort has been answered.
moves_at_reply=$(grep -c 'move [0-9]* accepted' emu.log)
echo "     $((moves_at_reply - moves_before)) move(s) accepted between the request and the reply"
sleep 1
check "abort: no move accepted after the abort was answered" \
	test "$(grep -c 'move [0-9]* accepted' emu.log)" -eq "$moves_at_reply"
ds=$(jfield dataset <abort.json)
n=$(samples "$ds")
echo "     $n samples recorded before the abort in $ds"
check "abort: the dataset is on disk (the poses recorded so far, readable)" \
	bash -c "[ $n -ge 15 ] && [ $n -lt 90 ] && case '$ds' in '$STATE'/datasets/*) ;; *) exit 1 ;; esac"
check "abort: every sample's frame is on disk" \
	test "$(sed -n 's/^    image: "\{0,1\}\([^"]*\)"\{0,1\}$/\1/p' "$ds/dataset.yaml" | while read -r f; do [ -s "$ds/$f" ] && echo ok; done | wc -l)" -eq "$n"
ctl --json status >idle.json
check "abort: the service is idle, last run aborted" \
	test "$(jfield state <idle.json)" = idle -a "$(sed -n 's/.*"last_run":{"outcome":"\([a-z]*\)".*/\1/p' idle.json)" = aborted
check "abort: no current result" test "$(jfield last_result <idle.json)" = null

# ... and it can calibrate again over the same link
check "calibrate again starts" bash -c "'$CTL_BIN' --socket '$SOCK' calibrate >/dev/null"
wait_state idle 1200
ctl --json status >again.json
res=$(jfield last_result <again.json)
check "the second calibration converges over the emulator" \
	bash -c "[ -s '$res' ] && grep -q '\"last_run\":{\"outcome\":\"converged\"' again.json"
check "... recording all 90 poses" test "$(sed -n 's/.*"samples":\([0-9]*\).*/\1/p' again.json)" = 90
check "... and the laser off at the end" test "$(last_laser emu.log)" = 0

# a verify over the same link: the 6 poses go through the driver and pass
moves0=$(grep -c 'move [0-9]* accepted' emu.log)
ctl --json verify >verify.json
rc=$?
check "verify over the emulator passes (exit 0)" test $rc -eq 0 -a "$(jfield outcome <verify.json)" = pass ||
	sed 's/^/     | /' verify.json
check "... moving the arm to its 6 poses" test $(($(grep -c 'move [0-9]* accepted' emu.log) - moves0)) -eq 6
# and a verify aborted mid-way: STOP and laser off reach the arm, the
# verify's client gets the abort, the service is idle
moves0=$(grep -c 'move [0-9]* accepted' emu.log)
ctl --json verify >verify2.json 2>&1 &
vpid=$!
for ((i = 0; i < 400; i++)); do
	[ $(($(grep -c 'move [0-9]* accepted' emu.log) - moves0)) -ge 1 ] && break
	sleep 0.02
done
ctl --json abort >vabort.json
echo "     verify aborted after $(($(grep -c 'move [0-9]* accepted' emu.log) - moves0)) of 6 moves"
wait $vpid
rc=$?
check "abort during a verify: the verify's client gets exit 1, 'verify aborted'" \
	bash -c "[ $rc -eq 1 ] && grep -q 'verify aborted' verify2.json" || sed 's/^/     | /' verify2.json vabort.json
check "... STOP after the last move and the laser off" bash -c "
	[ \$(grep -n 'STOP received' emu.log | tail -n 1 | cut -d: -f1) -gt \$(grep -n 'move [0-9]* accepted' emu.log | tail -n 1 | cut -d: -f1) ] &&
	[ \"\$(grep 'DOUT 0 =' emu.log | tail -n 1 | sed 's/.*= //;s/ .*//')\" = 0 ]"
ctl --json status >vidle.json
check "... the service is idle, last_verify aborted, the result still current" \
	bash -c "[ \"\$(sed -n 's/.*\"last_verify\":{\"outcome\":\"\([a-z]*\)\".*/\1/p' vidle.json)\" = aborted ] &&
	grep -q '\"state\":\"idle\"' vidle.json && grep -q '\"last_result\":\"$res\"' vidle.json"

stop_service
check "SIGTERM: the service exits 0" test "$exit_rc" = 0
checks_done
