#!/usr/bin/env bash
# The control socket and the state directory against hostile or careless
# input (issue 14 items 4, 5, 6, 11), on the simulated cell:
#  - lines with a NUL byte are one bad line each: ER, nothing acted on;
#  - 40 silent connections do not lock anyone out: status, calibrate and
#    abort are answered during a run; silent clients are closed after
#    service.idle_timeout_s;
#  - lasercalctl prints a refusal of the connection ("ER too many clients")
#    instead of "no reply";
#  - status.elapsed_s advances while the arm settles (no progress report then);
#  - results/current.yaml pointing at a FIFO or a too large file blocks nothing:
#    refused at start-up and at `result` / `verify` time, status answered;
#  - a group/world-writable state directory is warned about.
# Every wait is a bounded loop of short sleeps.
set -u
# svc_test_setup, check, ctl, jfield, state_is, wait_state, start_service, stop_service
. tests/e2e/service_common.bash
svc_test_setup
holders=() fake_pid=
cleanup_extra() {
	[ -n "$fake_pid" ] && kill "$fake_pid" 2>/dev/null
	local p
	for p in "${holders[@]}"; do kill "$p" 2>/dev/null; done
}
# the service's open sockets: the listening one plus one per client
client_fds() { find "/proc/$svc_pid/fd" -lname 'socket:*' 2>/dev/null | wc -l; }

# A slow arm (each pose settles 1 s) so that a run lasts while we look at it.
sed -e 's/^    motion_time: false.*/    motion_time: true/' -e 's/^    settle_s: 0.0/    settle_s: 1.0/' \
	"$ROOT/config/sim.yaml" >slow.yaml
check "the slow config differs from the built-in one" bash -c "grep -q '^    settle_s: 1.0' slow.yaml"

# ---- 1. a world-writable state directory: warned, with the fix ----
mkdir -p "$STATE" && chmod 0777 "$STATE"
check "service starts on a 0777 state directory" start_service svc1.log -c slow.yaml
check "0777 state dir: warned, naming the path, the mode and the fix" \
	grep -q "state directory $STATE is mode 0777: writable by every user.*chmod go-w $STATE" svc1.log
chmod 0750 "$STATE"

# ---- 2. NUL bytes: each such line one ER, nothing started ----
printf 'status\0junk\n\0status\nhelp\0 x\ncalibrate\0junk\n' | ctl --raw >nul.out 2>&1
check "4 lines with a NUL: 4 replies" test "$(wc -l <nul.out)" -eq 4
check "... all ER (NUL byte)" test "$(grep -c '^ER malformed command (NUL byte)' nul.out)" -eq 4
sleep 0.3
check "... and no run started" state_is idle
check "... nor logged" bash -c "! grep -q 'calibration started' svc1.log"
check "... no dataset recorded" test -z "$(ls -A "$STATE/datasets")"

# ---- 3. 40 silent connections: status, calibrate, abort still answered ----
# Each holder is lasercalctl --raw reading a FIFO nobody writes to: it holds
# its connection open and sends nothing.
mkfifo hold
exec 3<>hold
for ((k = 0; k < 40; k++)); do
	"$CTL_BIN" --socket "$SOCK" --raw <hold >/dev/null 2>&1 3>&- &
	holders+=($!)
done
for ((i = 0; i < 100; i++)); do [ "$(client_fds)" -ge 33 ] && break; sleep 0.05; done
check "40 silent clients: the service holds its 32 slots" test "$(client_fds)" -eq 33
check "with 32 silent clients: status answered" bash -c "'$CTL_BIN' --socket '$SOCK' status >/dev/null"
check "with 32 silent clients: calibrate answered" bash -c "'$CTL_BIN' --socket '$SOCK' calibrate >/dev/null"
check "the run goes on" state_is running
check "status during the run, clients full: answered" bash -c "'$CTL_BIN' --socket '$SOCK' --json status | grep -q '\"state\":\"running\"'"
check "the log says why a silent client was dropped" grep -q 'closing the one silent for' svc1.log

# ---- 4. status.elapsed_s advances while the arm settles ----
# Each pose reports "moving", then settles 1 s without a report: two looks
# 0.4 s apart within one report must differ by about that.
pairs=0 stuck=0
for ((i = 0; i < 12 && pairs < 3; i++)); do
	a=$(ctl --json status); sleep 0.4; b=$(ctl --json status)
	[ "$(jfield state <<<"$a")" = running ] && [ "$(jfield pose <<<"$a")" != null ] || continue
	if [ "$(jfield pose <<<"$a")" = "$(jfield pose <<<"$b")" ] && [ "$(jfield phase <<<"$a")" = "$(jfield phase <<<"$b")" ]; then
		pairs=$((pairs + 1))
		awk -v x="$(jfield elapsed_s <<<"$a")" -v y="$(jfield elapsed_s <<<"$b")" 'BEGIN { exit !(y - x >= 0.3) }' ||
			{ stuck=$((stuck + 1)); echo "     elapsed_s $(jfield elapsed_s <<<"$a") -> $(jfield elapsed_s <<<"$b") within one report"; }
	fi
done
check "elapsed_s looked at within one progress report ($pairs times)" test $pairs -ge 1
check "elapsed_s advanced every time" test $stuck -eq 0

ctl --json abort >abort.json
check "abort with the clients full: exit 0, outcome aborted" grep -q '"outcome":"aborted"' abort.json
check "idle after the abort" state_is idle

# ---- 5. idle clients are closed after service.idle_timeout_s ----
sed -i 's/^output:/service:\n  idle_timeout_s: 1\n\noutput:/' slow.yaml
kill -HUP "$svc_pid"
for ((i = 0; i < 50; i++)); do grep -q 'configuration reloaded' svc1.log && break; sleep 0.1; done
check "idle_timeout_s: 1 reloaded" grep -q 'configuration reloaded' svc1.log
for ((i = 0; i < 60; i++)); do [ "$(client_fds)" -le 1 ] && break; sleep 0.1; done
check "silent clients closed after the idle timeout (sockets left: $(client_fds))" test "$(client_fds)" -le 1
check "the log says so" grep -q 'silent for 1 s (service.idle_timeout_s) closed' svc1.log
# a client that keeps talking is not idle
(for k in 1 2 3 4 5; do echo status; sleep 0.5; done) | ctl --raw >talk.out 2>&1
check "a client sending every 0.5 s for 2.5 s: kept, 5 replies" test "$(grep -c '^OK {"state"' talk.out)" -eq 5
exec 3>&-
for p in "${holders[@]}"; do wait "$p" 2>/dev/null; done
holders=()
stop_service
check "SIGTERM: exit 0" test "$exit_rc" -eq 0

# ---- 6. results/current.yaml is a FIFO, or huge ----
mkfifo "$STATE/results/fifo.yaml"
ln -sfn fifo.yaml "$STATE/results/current.yaml"
check "service starts with current.yaml -> a FIFO" start_service svc2.log -c slow.yaml
check "... says it is a FIFO" grep -q "current.yaml: $STATE/results/fifo.yaml: cannot read: is a FIFO (result files must be regular files); no current result" svc2.log
check "... status answered, no current result" bash -c "'$CTL_BIN' --socket '$SOCK' --json status | grep -q '\"last_result\":null'"
check "... result: ER no result" bash -c "'$CTL_BIN' --socket '$SOCK' result 2>&1 | grep -q 'no result yet'"
stop_service
# A real result (a solved one of the result parser's seeds), then swapped under the service.
res=$STATE/results/20200101T000000Z.yaml
cp "$ROOT/tests/fuzz/corpus/result/solved.yaml" "$res"
ln -sfn "$(basename "$res")" "$STATE/results/current.yaml"
check "service starts with a current result" start_service svc3.log -c slow.yaml
check "... result answered" bash -c "'$CTL_BIN' --socket '$SOCK' result | grep -q '^fit: converged'"
mv "$res" "$res.real"
mkfifo "$res"
check "current result swapped for a FIFO: result answers ER at once" \
	bash -c "'$CTL_BIN' --socket '$SOCK' --timeout 5 result 2>&1 | grep -q 'is a FIFO'"
check "... verify answers ER at once, nothing started" \
	bash -c "'$CTL_BIN' --socket '$SOCK' --timeout 5 verify 2>&1 | grep -q 'is a FIFO' && '$CTL_BIN' --socket '$SOCK' --json status | grep -q '\"state\":\"idle\"'"
rm -f "$res"
truncate -s 2M "$res"
check "current result swapped for a 2 MB file: result answers ER (1 MiB limit)" \
	bash -c "'$CTL_BIN' --socket '$SOCK' --timeout 5 result 2>&1 | grep -q 'over the limit of 1048576 bytes for result files'"
mv -f "$res.real" "$res"
check "... and the real one back: result answered" bash -c "'$CTL_BIN' --socket '$SOCK' result | grep -q '^fit: converged'"
stop_service

# ---- 7. lasercalctl shows why a connection was turned away ----
# A stand-in service that answers like a full one: "ER too many clients",
# then closes, before or after the command arrives.
if command -v python3 >/dev/null 2>&1; then
	python3 -c '
import socket, sys
s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM); s.bind(sys.argv[1]); s.listen(4)
for k in range(2):
    c, _ = s.accept(); c.sendall(b"ER too many clients\n"); c.close()
' "$tmp/full" &
	fake_pid=$!
	for ((i = 0; i < 100; i++)); do [ -S "$tmp/full" ] && break; sleep 0.05; done
	"$CTL_BIN" --socket "$tmp/full" abort >full.out 2>&1; rc=$?
	check "turned away: exit 3" test $rc -eq 3
	check "turned away: the reason printed, not 'no reply'" grep -q 'turned the connection away: too many clients' full.out
	"$CTL_BIN" --socket "$tmp/full" status >full2.out 2>&1; rc=$?
	check "turned away again (status): exit 3, reason printed" bash -c "[ $rc -eq 3 ] && grep -q 'too many clients' full2.out"
	wait "$fake_pid" 2>/dev/null; fake_pid=
else
	echo "skip - lasercalctl against a full service (no python3)"
fi

checks_done
