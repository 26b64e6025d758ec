# Shared body of tests/e2e/staubli_tcp.sh and staubli_pty.sh (sourced, not
# run by itself: no .sh suffix). The staubli driver, through
# lasercal-robotctl, against build/staubli-emu over $TRANSPORT (tcp | pty),
# one scenario per fault of issue 5; each starts its own emulator and asserts
# on the driver's exit code and messages and on the emulator's log.
set -u
BUILD=${BUILD:-build}
EMU=$BUILD/staubli-emu
CTL=$BUILD/lasercal-robotctl
for b in "$EMU" "$CTL"; do
	[ -x "$b" ] || { echo "missing $b (make $b)"; exit 77; }
done
tmp=$(mktemp -d)
emu_pid=
cleanup() {
	[ -n "$emu_pid" ] && kill "$emu_pid" 2>/dev/null && wait "$emu_pid" 2>/dev/null
	rm -rf "$tmp"
}
trap cleanup EXIT
fails=0
check() { # description, command...
	local what=$1; shift
	if "$@"; then echo "ok   - $what"; else echo "FAIL - $what"; fails=$((fails + 1)); fi
}
# number of lines of FILE matching the extended regex
count() { grep -Ec -- "$1" "$2" 2>/dev/null || true; }
has() { grep -Eq -- "$1" "$2"; }
hasnt() { ! grep -Eq -- "$1" "$2"; }
eq() { [ "$1" = "$2" ] || { echo "     got '$1', wanted '$2'"; return 1; }; }

PRELOAD=
if [ "$TRANSPORT" = pty ]; then
	SHIM=$BUILD/tests/pty_shim.so
	if [ ! -e "$SHIM" ] || [ tests/shim/pty_shim.c -nt "$SHIM" ]; then
		mkdir -p "$BUILD/tests"
		command -v cc >/dev/null || { echo "no C compiler for the pty shim"; exit 77; }
		cc -shared -fPIC -O2 -Wall -Wextra -Werror -o "$SHIM" tests/shim/pty_shim.c -ldl ||
			{ echo "FAIL - building the pty shim"; exit 1; }
	fi
	PRELOAD=$SHIM
fi

# wait_for REGEX FILE [PID]: poll until FILE has a matching line; fails when
# PID (default: the emulator) exits first or after 10 s.
wait_for() {
	local re=$1 f=$2 pid=${3:-$emu_pid} i
	for ((i = 0; i < 200; i++)); do
		grep -Eq -- "$re" "$f" 2>/dev/null && return 0
		kill -0 "$pid" 2>/dev/null || { grep -Eq -- "$re" "$f" 2>/dev/null; return; }
		sleep 0.05
	done
	echo "     timed out waiting for '$re' in $f"
	return 1
}

# start_emu NAME [EMU ARGS...]: emulator with its log in $tmp/NAME.log and the
# driver options in $tmp/NAME.yaml (plus $EXTRA_YAML).
start_emu() {
	local name=$1; shift
	stop_emu
	E=$tmp/$name
	if [ "$TRANSPORT" = tcp ]; then
		"$EMU" --tcp 127.0.0.1:0 --settle 0.02 --log "$E.log" "$@" >"$E.out" 2>&1 &
		emu_pid=$!
		wait_for '^listening ' "$E.out" || { cat "$E.out"; return 1; }
		printf 'transport: tcp\nhost: 127.0.0.1\nport: %s\n' \
			"$(sed -n 's/^listening .*:\([0-9]*\)$/\1/p' "$E.out")" >"$E.yaml"
	else
		"$EMU" --pty --settle 0.02 --log "$E.log" "$@" >"$E.out" 2>&1 &
		emu_pid=$!
		wait_for '^pty ' "$E.out" || { cat "$E.out"; return 1; }
		printf 'transport: serial\ndevice: %s\nbaud: 115200\nparity: none\nstopbits: 1\nflow: none\n' \
			"$(sed -n 's/^pty //p' "$E.out")" >"$E.yaml"
	fi
	[ -n "${EXTRA_YAML:-}" ] && printf '%s\n' "$EXTRA_YAML" >>"$E.yaml"
	return 0
}
stop_emu() {
	if [ -n "$emu_pid" ]; then
		kill "$emu_pid" 2>/dev/null
		wait "$emu_pid" 2>/dev/null
	fi
	emu_pid=
}
# ctl TAG ARGS...: the driver; stdout $E.TAG.out, stderr $E.TAG.err, exit in $rc
ctl() {
	local tag=$1; shift
	LD_PRELOAD=$PRELOAD "$CTL" -c "$E.yaml" "$@" >"$E.$tag.out" 2>"$E.$tag.err"
	rc=$?
}
show() { # on failure, what happened
	echo "     --- driver stderr"; tail -n 12 "$E.$1.err" | sed 's/^/     | /'
	echo "     --- emulator log"; tail -n 12 "$E.log" | sed 's/^/     | /'
}
expect_rc() { eq "$rc" "$1" || { show "$2"; return 1; }; }

RUN=(run 3 400,0,300,180,0,0@250 20,0,0)
ACCEPTED='move [0-9]+ accepted'
STATS='staubli .*: link: '

echo "transport $TRANSPORT"

# ---- baseline
start_emu base
ctl a "${RUN[@]}"
check "baseline: 3 poses, exit 0" expect_rc 0 a
check "baseline: last pose read back exactly" has '^pose 2 440.000 0.000 300.000 180.0000 0.0000 0.0000$' "$E.a.out"
check "baseline: 3 moves acted on" eq "$(count "$ACCEPTED" "$E.log")" 3
check "baseline: laser switched per pose" eq "$(count 'DOUT 0 = 1' "$E.log")" 3
check "baseline: no retries" has "$STATS.* 0 retries" "$E.a.err"

# ---- lost replies
start_emu drop --drop MOVL:2
ctl a "${RUN[@]}"
check "lost MOVL reply: run completes" expect_rc 0 a
check "lost MOVL reply: emulator dropped it" has 'fault: dropped reply' "$E.log"
check "lost MOVL reply: retry answered from cache" has 'retry \$[0-9]+ MOVL answered from cache' "$E.log"
check "lost MOVL reply: acted on once (3 moves for 3 poses)" eq "$(count "$ACCEPTED" "$E.log")" 3
check "lost MOVL reply: driver retried once" has "$STATS.* 1 retries" "$E.a.err"

start_emu dropwait --drop WAIT:1
ctl a --settle-timeout 0.5 "${RUN[@]}"
check "lost WAIT reply (timeout = arg + 1 s): run completes" expect_rc 0 a
check "lost WAIT reply: retry answered from cache" has 'retry \$[0-9]+ WAIT answered from cache' "$E.log"
check "lost WAIT reply: 3 moves" eq "$(count "$ACCEPTED" "$E.log")" 3

start_emu delay --delay POSE:1:1.5
ctl a "${RUN[@]}"
check "reply late by 1.5 s: run completes" expect_rc 0 a
check "reply late by 1.5 s: retried, answered from cache" has 'retry \$[0-9]+ POSE answered from cache' "$E.log"
check "reply late by 1.5 s: one retry" has "$STATS.* 1 retries" "$E.a.err"

start_emu delayshort --delay POSE:1:0.3
ctl a "${RUN[@]}"
check "reply late by 0.3 s: within the 1 s timeout, no retry" has "$STATS.* 0 retries" "$E.a.err"

# ---- corrupted bytes
start_emu corrupt --corrupt MOVL:1
ctl a "${RUN[@]}"
check "corrupted reply byte: run completes" expect_rc 0 a
check "corrupted reply byte: driver saw a bad checksum" has "$STATS.* 1 bad checksums" "$E.a.err"
check "corrupted reply byte: retry answered from cache" has 'retry \$[0-9]+ MOVL answered from cache' "$E.log"
check "corrupted reply byte: acted on once" eq "$(count "$ACCEPTED" "$E.log")" 3

start_emu corruptreq --corrupt-request MOVL:2
ctl a "${RUN[@]}"
check "corrupted request: run completes" expect_rc 0 a
check "corrupted request: emulator answered \$0 ER 10 CKSUM, not acted on" has 'tx \$0 ER 10 CKSUM' "$E.log"
check "corrupted request: driver retried" has 'controller saw a bad checksum' "$E.a.err"
check "corrupted request: 3 moves" eq "$(count "$ACCEPTED" "$E.log")" 3

# ---- garbage, overlong lines, stale and wrong sequence numbers
start_emu garbage --garbage POSE:1
ctl a "${RUN[@]}"
check "garbage + overlong + stale + bad line: run completes" expect_rc 0 a
check "garbage: overlong line discarded" has "$STATS.* [1-9][0-9]* overlong lines" "$E.a.err"
check "garbage: bytes before \$ dropped" has "$STATS.* [1-9][0-9]* bytes dropped" "$E.a.err"
check "garbage: stale reply ignored" has "$STATS.* [1-9][0-9]* stale replies" "$E.a.err"
check "garbage: poses still exact" has '^pose 2 440.000 0.000 300.000' "$E.a.out"

start_emu wrongseq --wrong-seq POSE:2
ctl a "${RUN[@]}"
check "wrong seq in a reply: run completes" expect_rc 0 a
check "wrong seq: ignored as stale, timed out, retried" has "$STATS.* 1 retries, 1 timeouts.* [1-9][0-9]* stale replies" "$E.a.err"
check "wrong seq: retry answered from cache" has 'retry \$[0-9]+ POSE answered from cache' "$E.log"

# ---- numbers the driver must never send
start_emu nan
for bad in nan,0,300,180,0,0 400,inf,300,180,0,0 400,0,300,-inf,0,0 1e7,0,300,180,0,0 \
	400,0,300,180,nan,0 400,0,300,180,0,0@5000 400,0,300,180,0,0@nan; do
	ctl "n$bad" move "$bad"
	check "move $bad: refused (exit 2)" expect_rc 2 "n$bad"
done
check "bad numbers: no MOVL ever reached the emulator" eq "$(count 'MOVL' "$E.log")" 0

# ---- numbers the controller sends that the driver must refuse
start_emu badnum --bad-number POSE:1:nan --bad-number POSE:2:inf --bad-number POSE:3:1e5 \
	--bad-number POSE:4:99999.000 --bad-number POSE:5:0x10
for k in 1 2 3 4 5; do
	ctl "b$k" pose
	check "POSE reply with a bad x (#$k): refused as data error (exit 4)" expect_rc 4 "b$k"
done
check "bad POSE numbers: messages say why" has 'not a number' "$E.b1.err"
check "bad POSE numbers: out of range named" has 'outside' "$E.b4.err"
check "bad POSE numbers: STOP and laser off after each" eq "$(count 'STOP received' "$E.log")" 5

# ---- E-stop mid-run
start_emu estop --estop 2
ctl a --record "$E.rec" run 4 400,0,300,180,0,0@250 20,0,0
check "E-stop during move 2: run stops (exit 3)" expect_rc 3 a
check "E-stop: driver names it" has 'ESTOP \(emergency stop\)' "$E.a.err"
check "E-stop: poses before it kept" eq "$(wc -l <"$E.rec")" 1
check "E-stop: STOP sent after the E-stop" bash -c "sed -n '/E-STOP engaged/,\$p' '$E.log' | grep -q 'STOP received'"
check "E-stop: laser off last" eq "$(grep 'DOUT 0 =' "$E.log" | tail -n 1 | sed 's/.*= //;s/ .*//')" 0

# ---- disconnects
SILENT=
[ "$TRANSPORT" = pty ] && SILENT=:5
start_emu discmove --disconnect MOVL:2$SILENT
ctl a --record "$E.rec" "${RUN[@]}"
check "link lost at a MOVL: clean stop (exit 3)" expect_rc 3 a
check "link lost at a MOVL: reconnected, STOP, laser off" has 'lost during motion: reconnected, arm stopped, laser off' "$E.a.err"
check "link lost at a MOVL: STOP reached the emulator after the fault" bash -c "sed -n '/fault: /,\$p' '$E.log' | grep -q 'STOP received'"
check "link lost at a MOVL: the lost MOVL was never resent" eq "$(count "$ACCEPTED" "$E.log")" 1
check "link lost at a MOVL: pose before it kept" eq "$(wc -l <"$E.rec")" 1
[ "$TRANSPORT" = tcp ] && check "link lost at a MOVL: second connection" eq "$(count 'client connected' "$E.log")" 2

start_emu discidle --disconnect POSE:2$SILENT
ctl a "${RUN[@]}"
check "link lost at a POSE (arm at rest): reconnect, run completes" expect_rc 0 a
check "link lost at a POSE: one reconnect" has "$STATS.* 1 reconnects" "$E.a.err"
check "link lost at a POSE: all 3 poses" has '^pose 2 440.000' "$E.a.out"

EXTRA_YAML='timeouts: {reconnect: 1.0}'
start_emu gone
LD_PRELOAD=$PRELOAD "$CTL" -c "$E.yaml" --record "$E.rec" run 200 300,-200,300,180,0,0@250 2,2,0 \
	>"$E.a.out" 2>"$E.a.err" &
ctl_pid=$!
wait_for 'move 3 accepted' "$E.log" && stop_emu
wait "$ctl_pid"
rc=$?
check "controller gone mid-run: clean stop (exit 3)" expect_rc 3 a
check "controller gone: reconnect given up, said so" has 'no reconnect within 1.0 s|could not stop the arm' "$E.a.err"
check "controller gone: poses so far kept" test "$(wc -l <"$E.rec")" -ge 1
EXTRA_YAML=

# ---- SIGTERM mid-run
start_emu term
LD_PRELOAD=$PRELOAD "$CTL" -c "$E.yaml" --record "$E.rec" run 200 300,-200,300,180,0,0@250 2,2,0 \
	>"$E.a.out" 2>"$E.a.err" &
ctl_pid=$!
wait_for 'move 3 accepted' "$E.log" && kill -TERM "$ctl_pid"
wait "$ctl_pid"
rc=$?
check "SIGTERM: run stops (exit 1)" expect_rc 1 a
check "SIGTERM: STOP received" has 'STOP received' "$E.log"
check "SIGTERM: laser off last" eq "$(grep 'DOUT 0 =' "$E.log" | tail -n 1 | sed 's/.*= //;s/ .*//')" 0
check "SIGTERM: poses so far kept" test "$(wc -l <"$E.rec")" -ge 1

# ---- controller refusals through the driver
start_emu refuse --box 0,-600,0,900,600,900
ctl r1 move 850,0,900,180,0,0
check "out of reach: refused (exit 2, UNREACHABLE)" bash -c "[ $rc = 2 ] && grep -q UNREACHABLE '$E.r1.err'"
ctl r2 move -100,0,300,180,0,0
check "outside the workspace box: refused (WORKSPACE)" bash -c "[ $rc = 2 ] && grep -q WORKSPACE '$E.r2.err'"
ctl r3 move 400,300,300,180,0,0@5 wait 0.2
check "not settled in time: WAIT ER 30 -> timeout (exit 3)" bash -c "[ $rc = 3 ] && grep -q TIMEOUT '$E.r3.err'"
for f in "unreachable 1:UNREACHABLE:2" "busy 1:BUSY:3" "motion-error 1:MOTIONERR:3"; do
	IFS=: read -r opt word want <<<"$f"
	start_emu "f${opt%% *}" --${opt%% *} ${opt#* }
	ctl a move 400,0,300,180,0,0@250 wait 2
	check "fault $opt: $word, exit $want" bash -c "[ $rc = $want ] && grep -q $word '$E.a.err'"
done
for f in "nopower:arm power is off" "local:not in remote mode" "estop-now:emergency stop engaged" \
	"proto 2:speaks protocol 2"; do
	IFS=: read -r opt msg <<<"$f"
	start_emu "o${opt%% *}" --$opt
	ctl a pose
	check "controller --$opt: open refused (exit 3, '$msg')" bash -c "[ $rc = 3 ] && grep -q '$msg' '$E.a.err'"
done

# ---- the emulator's side of the protocol, raw (every error code)
start_emu raw
X=$(printf 'X%.0s' $(seq 1 120))
MV='MOVL 400.000 0.000 300.000 180.0000 0.0000 0.0000 100.000'
ctl raw raw send 1 'HELO 2' send 2 'FOO' bytes '$3 STAT*00000\r' bytes "junk\$$X\\r" \
	send 4 "MOVL nan 0 300 180 0 0 100" send 5 "MOVL 1e3 0 300 180 0 0 100" send 6 "$MV" send 6 "$MV" \
	send 7 'WAIT 0.001' send 8 'MOVL 1200 0 300 180 0 0 100' send 9 'DOUT 64 1' send 10 'STAT x' \
	send 0 'STAT' send 11 'STOP' send 12 'HELO 1'
R=$E.raw.out
check "raw: HELO 2 -> ER 12 BADARG" has '^< \$1 ER 12 BADARG\*' "$R"
check "raw: unknown command -> ER 13 UNKNOWN" has '^< \$2 ER 13 UNKNOWN\*' "$R"
check "raw: bad checksum -> \$0 ER 10 CKSUM" has '^< \$0 ER 10 CKSUM\*' "$R"
check "raw: overlong line after junk -> \$0 ER 11 SYNTAX" has '^< \$0 ER 11 SYNTAX\*' "$R"
check "raw: MOVL nan -> ER 12" has '^< \$4 ER 12 BADARG' "$R"
check "raw: MOVL 1e3 (exponent) -> ER 12" has '^< \$5 ER 12 BADARG' "$R"
check "raw: MOVL -> OK <move-id>, repeated seq answered identically" eq "$(count '^< \$6 OK 1\*' "$R")" 2
check "raw: repeated seq not acted on" eq "$(count "$ACCEPTED" "$E.log")" 1
check "raw: WAIT too short -> ER 30 TIMEOUT" has '^< \$7 ER 30 TIMEOUT' "$R"
check "raw: beyond 670 mm -> ER 23 UNREACHABLE" has '^< \$8 ER 23 UNREACHABLE' "$R"
check "raw: DOUT 64 -> ER 12" has '^< \$9 ER 12 BADARG' "$R"
check "raw: STAT with an argument -> ER 12" has '^< \$10 ER 12 BADARG' "$R"
check "raw: seq 0 request -> \$0 ER 11 SYNTAX" eq "$(count '^< \$0 ER 11 SYNTAX' "$R")" 2
check "raw: STOP -> OK" has '^< \$11 OK\*' "$R"
check "raw: HELO 1 -> OK 1 <version> <arm>" has '^< \$12 OK 1 emu-[^ ]+ TX60\*' "$R"
args=()
for k in $(seq 1 9); do args+=(send $((20 + k)) "MOVL $((300 + k * 10)).000 0.000 300.000 180.0000 0.0000 0.0000 10.000"); done
ctl busy raw "${args[@]}"
check "raw: a 9th queued move -> ER 40 BUSY" has '^< \$29 ER 40 BUSY' "$E.busy.out"
for f in "nopower:20 NOPOWER" "local:22 NOTREMOTE" "estop-now:21 ESTOP"; do
	IFS=: read -r opt code <<<"$f"
	start_emu "raw$opt" --$opt
	ctl a raw send 1 "$MV" send 2 'WAIT 1'
	check "raw: MOVL with --$opt -> ER $code" has "^< \\\$1 ER $code\\*" "$E.a.out"
done
start_emu rawme --motion-error 1
ctl a raw wait 2 send 1 "$MV" send 2 'WAIT 5'
check "raw: WAIT after a failed move -> ER 31 MOTIONERR" has '^< \$2 ER 31 MOTIONERR' "$E.a.out"

stop_emu
echo
[ $fails -eq 0 ] && echo "all staubli $TRANSPORT checks passed" || echo "$fails staubli $TRANSPORT checks failed"
[ $fails -eq 0 ]
