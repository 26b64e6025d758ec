#!/bin/bash
# Run the libFuzzer targets built by mk/fuzz.mk, one after the other.
#   tests/fuzz/run.sh [--replay] FUZZ_DIR SECONDS NAME...
# --replay (make fuzz-smoke): first run every input of tests/fuzz/corpus/NAME
# and tests/fuzz/regressions/NAME once. Then each target fuzzes for SECONDS
# from its seeds (plus what earlier runs found in FUZZ_DIR/corpus/NAME, where
# new inputs go; crashes go to FUZZ_DIR/crashes/NAME). Prints one line per
# target and exits 1 if any target crashed, leaked or broke an invariant.
set -u
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
replay=0
[ "${1:-}" = --replay ] && { replay=1; shift; }
[ $# -ge 3 ] || { echo "usage: $0 [--replay] FUZZ_DIR SECONDS NAME..." >&2; exit 2; }
dir=$1 secs=$2
shift 2
case $dir in /*) ;; *) dir=$ROOT/$dir ;; esac
# the file-reading targets write their input to a scratch file: tmpfs if there is one
[ -z "${TMPDIR:-}" ] && [ -d /dev/shm ] && [ -w /dev/shm ] && export TMPDIR=/dev/shm
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=0}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
failed=0
summary=$dir/summary.txt
printf '%-8s %10s %12s %8s %8s %7s\n' target seconds executions exec/s corpus crashes | tee "$summary"
for name in "$@"; do
	bin=$dir/fuzz_$name
	seeds=$ROOT/tests/fuzz/corpus/$name
	regr=$ROOT/tests/fuzz/regressions/$name
	work=$dir/corpus/$name
	crashes=$dir/crashes/$name
	log=$dir/log/$name.log
	mkdir -p "$work" "$crashes" "$dir/log"
	opts=(-timeout=10 -rss_limit_mb=2048 -print_final_stats=1 "-artifact_prefix=$crashes/")
	[ -f "$ROOT/tests/fuzz/$name.dict" ] && opts+=("-dict=$ROOT/tests/fuzz/$name.dict")
	ro=()
	for d in "$seeds" "$regr"; do [ -d "$d" ] && ro+=("$d"); done
	if [ $replay = 1 ]; then
		# every seed and regression input once
		if ! "$bin" "${opts[@]}" -runs=0 "${ro[@]}" >"$log.replay" 2>&1; then
			echo "fuzz_$name: replay of ${ro[*]} FAILED (log $log.replay):" >&2
			tail -n 30 "$log.replay" >&2
			failed=1
			continue
		fi
	fi
	before=$(find "$crashes" -type f | wc -l)
	"$bin" "${opts[@]}" -max_total_time="$secs" "$work" "${ro[@]}" >"$log" 2>&1
	rc=$?
	after=$(find "$crashes" -type f | wc -l)
	stat() { sed -n "s/^stat::$1: *//p" "$log" | tail -n 1; }
	execs=$(stat number_of_executed_units)
	rate=$(stat average_exec_per_sec)
	printf '%-8s %10s %12s %8s %8s %7s\n' "$name" "$secs" "${execs:-?}" "${rate:-?}" \
		"$(find "$work" -type f | wc -l)" "$((after - before))" | tee -a "$summary"
	if [ $rc != 0 ] || [ "$after" != "$before" ]; then
		echo "fuzz_$name: exit $rc, new files in $crashes (log $log):" >&2
		grep -E 'ERROR|SUMMARY|invariant|fuzz_|Test unit written' "$log" | head -n 20 >&2
		failed=1
	fi
done
exit $failed
