# Helpers shared by the e2e scripts that run whole calibrations
# (staubli_calibrate.sh, faults.sh); sourced, not run (no .sh suffix).

fails=0
check() { # description, command...
	local what=$1; shift
	if "$@"; then echo "ok   - $what"; else echo "FAIL - $what"; fails=$((fails + 1)); fi
}
# positioning error lines "  plane N: mean X mm, max Y mm" -> "N X"
pos_errs() { awk '/^  plane [0-9]+: mean/ { sub(":", "", $2); print $2, $4 }' "$1"; }
same_errors() { # log_a log_b: every plane within 0.01 mm
	paste <(pos_errs "$1") <(pos_errs "$2") |
		awk 'NF == 4 { n++; d = $2 - $4; if (d < 0) d = -d; if (d > 0.01) bad++ } END { exit !(n == 3 && !bad) }'
}
