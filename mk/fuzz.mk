# Fuzzing (issue 9): libFuzzer targets tests/fuzz/fuzz_<name>.c, one per
# parser, built with clang into $(BUILD)/fuzz/ (objects of their own, apart
# from the gcc build).
#
#   make fuzz [FUZZ_SECONDS=60] [FUZZ_TARGETS="config image"]
#       each target for FUZZ_SECONDS, one after the other; prints executions,
#       exec/s, corpus size and crashes per target. New inputs go to
#       $(BUILD)/fuzz/corpus/<name>/, crashes to $(BUILD)/fuzz/crashes/<name>/.
#   make fuzz-smoke [FUZZ_SMOKE_SECONDS=15]
#       (in make check) replays tests/fuzz/corpus/<name>/ and
#       tests/fuzz/regressions/<name>/, then fuzzes each target briefly; fails
#       on any crash, leak, sanitizer report or broken invariant.
#
# A crash found becomes tests/fuzz/regressions/<name>/<what> (replayed here
# and, with the gcc build, by tests/unit/test_fuzz_replay.c in make test).

DEPS_PKGS += clang libclang-rt-14-dev
CHECK_TARGETS += fuzz-smoke

FUZZ_CC      ?= clang
FUZZ_CXX     ?= clang++
FUZZ_SECONDS ?= 60
FUZZ_SMOKE_SECONDS ?= 15
FUZZ_DIR     := $(BUILD)/fuzz
FUZZ_NAMES   := $(patsubst tests/fuzz/fuzz_%.c,%,$(wildcard tests/fuzz/fuzz_*.c))
FUZZ_TARGETS ?= $(FUZZ_NAMES)
FUZZ_BINS    := $(FUZZ_NAMES:%=$(FUZZ_DIR)/fuzz_%)

FUZZ_SAN    := -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer
# The library: every C source, instrumented; -Werror is left to the gcc build
# (a clang-only warning in someone's code must not stop the fuzzers).
FUZZ_CFLAGS := -std=c11 -O1 -g -Wall -Wextra -Wno-unused-parameter -Wno-unknown-warning-option \
               -Wno-unknown-pragmas $(FUZZ_SAN) \
               -fsanitize=fuzzer-no-link -MMD -MP
FUZZ_LIB_OBJ := $(LIB_C:%.c=$(FUZZ_DIR)/obj/%.o)
# The C++ parts (solver, OpenCV baseline, report export) come from the gcc
# build: the linker takes from them only what a target reaches.
FUZZ_CXX_OBJ := $(sort $(LIB_CXX:%.cpp=$(BUILD)/obj/%.o))

.PHONY: fuzz fuzz-smoke fuzz-build

fuzz-build: $(FUZZ_BINS)

$(FUZZ_DIR)/obj/%.o: %.c
	@mkdir -p $(dir $@)
	$(FUZZ_CC) $(CPPFLAGS) $(FUZZ_CFLAGS) -c $< -o $@

$(FUZZ_DIR)/obj/src/formats/config_builtin.o: config/sim.yaml

$(FUZZ_DIR)/liblasercal.a: $(FUZZ_LIB_OBJ) $(FUZZ_CXX_OBJ)
	rm -f $@ && ar rcs $@ $^

# The targets themselves with -Werror (the more specific pattern wins).
$(FUZZ_DIR)/obj/tests/fuzz/%.o: tests/fuzz/%.c
	@mkdir -p $(dir $@)
	$(FUZZ_CC) $(CPPFLAGS) $(FUZZ_CFLAGS) -Werror -c $< -o $@

$(FUZZ_DIR)/fuzz_%: $(FUZZ_DIR)/obj/tests/fuzz/fuzz_%.o $(FUZZ_DIR)/liblasercal.a
	$(FUZZ_CXX) $(FUZZ_SAN) -fsanitize=fuzzer $^ $(LDLIBS) -o $@

fuzz: $(FUZZ_TARGETS:%=$(FUZZ_DIR)/fuzz_%)
	@tests/fuzz/run.sh $(FUZZ_DIR) $(FUZZ_SECONDS) $(FUZZ_TARGETS)

fuzz-smoke: $(FUZZ_BINS)
	@tests/fuzz/run.sh --replay $(FUZZ_DIR) $(FUZZ_SMOKE_SECONDS) $(FUZZ_NAMES)

-include $(FUZZ_LIB_OBJ:.o=.d) $(FUZZ_NAMES:%=$(FUZZ_DIR)/obj/tests/fuzz/fuzz_%.d)
