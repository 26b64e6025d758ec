# Reliability (issue 9, parts 2-4): the test suite under ASan+UBSan, and
# valgrind memcheck of a simulated calibration and of a solve.
#
#   make check-san       builds into $(SAN_BUILD) with SAN=address,undefined and
#                        runs the suite there (unit tests and e2e scripts;
#                        the VM test and SAN_SKIP aside: `make test` ran them)
#   make check-valgrind  memcheck (--leak-check=full, --error-exitcode) of
#                        `lasercald --calibrate` on the simulated cell
#                        (config/sim.yaml with a shorter plan: 3 planes x 2
#                        orientations x (start + 3 directions x 2 steps) = 42
#                        poses; the full 90 take ~20 min under memcheck here)
#                        and of `lasercald --solve` on a synthetic dataset
#
# Both are in CHECK_TARGETS, so `make check` (what CI runs) runs them after
# `make test`. Suppressions (third-party noise only, each with its reason):
# tests/sanitizer/lsan.supp and tests/sanitizer/valgrind.supp.

DEPS_PKGS += valgrind

SAN_BUILD ?= $(BUILD)-san
SAN_SUPP  := $(CURDIR)/tests/sanitizer/lsan.supp
VG_SUPP   := $(CURDIR)/tests/sanitizer/valgrind.supp
VG_OUT    ?= $(BUILD)/valgrind

# With SAN set (any target: `make test SAN=address,undefined` too): the
# first UBSan finding aborts the process, so the test that ran it fails;
# ASan must not insist on being first in the library list, because the pty
# e2e tests LD_PRELOAD tests/shim/pty_shim.so; LSan reads our suppressions.
ifneq ($(SAN),)
export UBSAN_OPTIONS ?= halt_on_error=1:abort_on_error=1:print_stacktrace=1
export ASAN_OPTIONS  ?= verify_asan_link_order=0:detect_leaks=1:abort_on_error=1:strict_string_checks=1:detect_stack_use_after_return=1
export LSAN_OPTIONS  ?= suppressions=$(SAN_SUPP):print_suppressions=0
endif

.PHONY: check-san check-valgrind
CHECK_TARGETS += check-san check-valgrind

# Left out under the sanitizers: the long runs (predicted sigma against the
# spread over 40-150 solves, the solver's accuracy matrix, whole 90-pose
# calibrations in process, over a pty, and pipelined against judged at each
# pose (pipeline_dataset); 2-3 min each instrumented). The code they run is
# run under ASan/UBSan by the shorter tests (test_robust, test_closed_form,
# test_plan, test_run_detect (the pipelined run's revisits), e2e/solve_eiv, e2e/solve_spoilt, e2e/faults,
# e2e/service, e2e/verify, e2e/staubli_pty, e2e/staubli_tcp) and check-valgrind
# runs a 42-pose calibration; `make test` runs them in full. Tests that honour
# LASERCAL_SAN_QUICK=1 take fewer frames or trials here.
SAN_SKIP ?= test_fisher test_eiv test_refine test_solve_matrix e2e/staubli_calibrate e2e/calibrate_sim \
	e2e/pipeline_dataset

check-san:
	@start=$$(date +%s); \
	LASERCAL_VM=skip LASERCAL_SAN_QUICK=1 LASERCAL_SKIP_TESTS="$(SAN_SKIP)" \
	LASERCAL_SKIP_WHY="left out under the sanitizers: a long run, see mk/reliability.mk" \
	$(MAKE) --no-print-directory BUILD=$(SAN_BUILD) SAN=address,undefined test; rc=$$?; \
	echo "check-san: build and suite in $$(( $$(date +%s) - start )) s (BUILD=$(SAN_BUILD))"; exit $$rc

# One memcheck run: name, then the command. Prints the error and leak
# summary; fails on any error or definite/indirect/possible leak.
VALGRIND := valgrind --tool=memcheck --error-exitcode=99 --leak-check=full \
	--show-leak-kinds=definite,indirect,possible --errors-for-leak-kinds=definite,indirect,possible \
	--num-callers=30 --suppressions=$(VG_SUPP) $(VG_FLAGS)
# VG_FLAGS=--track-origins=yes to find where an uninitialised value came from
define vg_run
	@echo "== valgrind: $(1)"; start=$$(date +%s); \
	$(VALGRIND) --log-file=$(VG_OUT)/$(1).log $(2) >$(VG_OUT)/$(1).out 2>&1 </dev/null; rc=$$?; \
	secs=$$(( $$(date +%s) - start )); \
	grep -E 'ERROR SUMMARY|definitely lost|indirectly lost|possibly lost|still reachable|suppressed:' $(VG_OUT)/$(1).log | sed 's/^==[0-9]*== */   /'; \
	echo "   $(1): exit $$rc, $$secs s (log $(VG_OUT)/$(1).log)"; \
	[ $$rc -eq 0 ] || { tail -n 40 $(VG_OUT)/$(1).log; exit 1; }
endef

check-valgrind: $(BUILD)/lasercald $(BUILD)/lasercal-synth
	@command -v valgrind >/dev/null || { echo "check-valgrind: valgrind is not installed (make deps)"; exit 1; }
	@rm -rf $(VG_OUT) && mkdir -p $(VG_OUT)
	@sed -e 's/^  groups: 3$$/  groups: 2/' -e 's/^  steps: 3$$/  steps: 2/' config/sim.yaml >$(VG_OUT)/sim-42.yaml
	@grep -q '^  groups: 2$$' $(VG_OUT)/sim-42.yaml && grep -q '^  steps: 2$$' $(VG_OUT)/sim-42.yaml
	$(call vg_run,calibrate-sim,$(abspath $(BUILD))/lasercald --calibrate -c $(VG_OUT)/sim-42.yaml -o $(VG_OUT)/sim-result.yaml --dataset $(VG_OUT)/sim-ds -q)
	@$(BUILD)/lasercal-synth --cell paper-sim --out $(VG_OUT)/synth-ds --seed 7 --groups 2 --steps 2 --noise 0.3,0.05,0.01 >/dev/null
	$(call vg_run,solve-synth,$(abspath $(BUILD))/lasercald --solve $(VG_OUT)/synth-ds -o $(VG_OUT)/synth-result.yaml)
