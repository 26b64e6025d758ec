#!/usr/bin/env bash
# Runs the cmocka unit tests given as arguments and every tests/e2e/*.sh, and
# prints one closing line: "N passed, N failed, N skipped". Exit 77 = skipped
# (hardware or tool missing). Logs go to $BUILD/test-logs/.
# LASERCAL_SKIP_TESTS="name ..." leaves those tests out (they count as
# skipped, with the reason in LASERCAL_SKIP_WHY): check-san uses it for the
# long runs whose code the rest of the suite already covers.
set -u
BUILD=${BUILD:-build}
logs="$BUILD/test-logs"
mkdir -p "$logs"
pass=0 fail=0 skip=0 failed=()
run_one() {
	local name=$1; shift
	local log="$logs/$name.log" start end rc
	case " ${LASERCAL_SKIP_TESTS:-} " in
	*" $name "*) skip=$((skip + 1)); printf 'SKIP  %-40s %6ss  (%s)\n' "$name" 0 "${LASERCAL_SKIP_WHY:-LASERCAL_SKIP_TESTS}"
	   return ;;
	esac
	mkdir -p "$(dirname "$log")"
	start=$(date +%s.%N)
	"$@" >"$log" 2>&1
	rc=$?
	end=$(date +%s.%N)
	local secs
	secs=$(awk -v a="$start" -v b="$end" 'BEGIN{printf "%.1f", b-a}')
	case $rc in
	0) pass=$((pass + 1)); printf 'PASS  %-40s %6ss\n' "$name" "$secs" ;;
	77) skip=$((skip + 1)); printf 'SKIP  %-40s %6ss  (%s)\n' "$name" "$secs" "$(tail -n 1 "$log")" ;;
	*) fail=$((fail + 1)); failed+=("$name"); printf 'FAIL  %-40s %6ss  (exit %d, log %s)\n' "$name" "$secs" "$rc" "$log"
	   tail -n 25 "$log" | sed 's/^/      | /' ;;
	esac
}
for t in "$@"; do
	run_one "$(basename "$t")" "$t"
done
for t in tests/e2e/*.sh; do
	[ -e "$t" ] || continue
	run_one "e2e/$(basename "$t" .sh)" env BUILD="$BUILD" bash "$t"
done
echo
[ $fail -gt 0 ] && echo "failed: ${failed[*]}"
echo "$pass passed, $fail failed, $skip skipped"
[ $fail -eq 0 ]
