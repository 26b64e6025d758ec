# lasercal: plain make, no generator. `make deps` once on a fresh Debian 12,
# then `make -j2`, `make test`, `make bench`.
#
# Layout the rules rely on (add files, not rules):
#   src/*.c src/*/*.c drivers/*/*.c  -> build/liblasercal.a (C11)
#   src/solver/*.cpp                 -> the C++ shim, in the same library
#   src/main.c                       -> build/lasercald
#   tools/NAME.c or tools/NAME/*.c   -> build/NAME
#   tools/bench/bench_*.c|.cpp       -> build/bench/bench_*   (make bench runs them)
#   tests/unit/test_*.c              -> build/tests/test_*    (cmocka; make test runs them)
#   tests/e2e/*.sh                   -> run by make test against build/

BUILD   ?= build
CC      ?= gcc
CXX     ?= g++
OPT     ?= -O2
SAN     ?=
SANFLAGS := $(if $(SAN),-fsanitize=$(SAN) -fno-omit-frame-pointer,)
comma := ,
# C++ leaves out UBSan's alignment and pointer-overflow checks: on the
# inlined Eigen code they make up most of the instrumentation (closed_form.cpp
# compiled in 228 s and 3.4 GB with them, 148 s without, 55 s plain); ASan and
# the other UBSan checks stay, and C keeps all of them.
SANFLAGS_CXX := $(SANFLAGS) $(if $(findstring undefined,$(SAN)),-fno-sanitize=alignment$(comma)pointer-overflow,)

CPPFLAGS += -Iinclude -Isrc -D_GNU_SOURCE
CFLAGS   += -std=c11 $(OPT) -g -Wall -Wextra -Werror -Wshadow -Wno-unused-parameter $(SANFLAGS) -MMD -MP
CXXFLAGS += -std=c++17 $(OPT) -g -Wall -Wextra -Werror -Wno-unused-parameter $(SANFLAGS_CXX) -MMD -MP \
            -isystem /usr/include/eigen3 -isystem /usr/include/opencv4
LDFLAGS  += $(SANFLAGS)
LDLIBS   += -lceres -lglog -lgflags \
            -lopencv_calib3d -lopencv_imgproc -lopencv_core \
            -lyaml -lserialport -lpng -ljpeg -lpthread -lm
TEST_LDLIBS := -lcmocka

# Debian 12 packages; `make deps` installs the missing ones (idempotent).
# python3-camera-calibration-parsers (ROS's own camera_info parser) and
# python3-yaml: tests/e2e/camera_model.sh loads the ROS file with them.
DEPS_PKGS := build-essential pkg-config libceres-dev libeigen3-dev libgoogle-glog-dev libgflags-dev \
             libopencv-core-dev libopencv-imgproc-dev libopencv-calib3d-dev \
             libserialport-dev libyaml-dev libcmocka-dev libpng-dev libjpeg-dev \
             python3-camera-calibration-parsers python3-yaml

MAIN_SRC  := src/main.c
LIB_C     := $(filter-out $(MAIN_SRC),$(wildcard src/*.c src/*/*.c drivers/*/*.c))
LIB_CXX   := $(wildcard src/solver/*.cpp src/*/*.cpp drivers/*/*.cpp)
LIB_OBJ   := $(LIB_C:%.c=$(BUILD)/obj/%.o) $(sort $(LIB_CXX:%.cpp=$(BUILD)/obj/%.o))
LIB       := $(BUILD)/liblasercal.a

TOOL_SINGLE := $(basename $(notdir $(wildcard tools/*.c)))
TOOL_DIRS   := $(filter-out bench,$(notdir $(patsubst %/,%,$(dir $(wildcard tools/*/*.c)))))
TOOLS       := $(sort $(TOOL_SINGLE) $(TOOL_DIRS))
TOOL_BINS   := $(TOOLS:%=$(BUILD)/%)

BENCH_SRC  := $(wildcard tools/bench/bench_*.c tools/bench/bench_*.cpp)
BENCH_BINS := $(sort $(patsubst tools/bench/%,$(BUILD)/bench/%,$(basename $(BENCH_SRC))))

TEST_SRC  := $(wildcard tests/unit/test_*.c)
TEST_BINS := $(TEST_SRC:tests/unit/%.c=$(BUILD)/tests/%)

.PHONY: all deps test bench clean tools tests benches install check

# Keep object files of tests and tools (intermediate files to make).
.SECONDARY:
all: $(BUILD)/lasercald $(TOOL_BINS)

# Fragments with one job each (mk/vm.mk, mk/fuzz.mk, ...) add packages to
# DEPS_PKGS, their own targets, and the targets `make check` runs after `make
# test` to CHECK_TARGETS.
CHECK_TARGETS :=
-include $(sort $(wildcard mk/*.mk))

# After the fragments: they may take files out of these lists (mk/aravis.mk
# without libaravis).
tools: $(TOOL_BINS)
tests: $(TEST_BINS)
benches: $(BENCH_BINS)

deps:
	@missing=""; for p in $(DEPS_PKGS); do \
	  dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q 'install ok installed' || missing="$$missing $$p"; \
	done; \
	if [ -n "$$missing" ]; then \
	  echo "make deps: installing$$missing"; \
	  SUDO=$$( [ "$$(id -u)" = 0 ] || echo sudo ); \
	  $$SUDO apt-get update -qq && \
	  DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq --no-install-recommends $$missing; \
	else echo "make deps: all packages present"; fi

$(BUILD)/obj/%.o: %.c
	@mkdir -p $(dir $@)
	$(CC) $(CPPFLAGS) $(CFLAGS) -c $< -o $@

$(BUILD)/obj/%.o: %.cpp
	@mkdir -p $(dir $@)
	$(CXX) $(CPPFLAGS) $(CXXFLAGS) -c $< -o $@

# src/formats/config_builtin.c embeds config/sim.yaml with .incbin.
$(BUILD)/obj/src/formats/config_builtin.o: config/sim.yaml

$(LIB): $(LIB_OBJ)
	@mkdir -p $(dir $@)
	rm -f $@ && ar rcs $@ $^

$(BUILD)/lasercald: $(BUILD)/obj/src/main.o $(LIB)
	$(CXX) $(LDFLAGS) $^ $(LDLIBS) -o $@

# One link rule per tool (tools/NAME.c or tools/NAME/*.c) and per benchmark.
define link_rule
$(1): $(2) $$(LIB)
	@mkdir -p $$(dir $$@)
	$$(CXX) $$(LDFLAGS) $$^ $$(LDLIBS) -o $$@
endef
obj_of = $(patsubst %,$(BUILD)/obj/%.o,$(basename $(1)))
$(foreach t,$(TOOLS),$(eval $(call link_rule,$(BUILD)/$(t),$(call obj_of,$(wildcard tools/$(t).c tools/$(t)/*.c)))))
$(foreach b,$(BENCH_SRC),$(eval $(call link_rule,$(BUILD)/bench/$(basename $(notdir $(b))),$(call obj_of,$(b)))))

$(BUILD)/tests/%: $(BUILD)/obj/tests/unit/%.o $(LIB)
	@mkdir -p $(dir $@)
	$(CXX) $(LDFLAGS) $^ $(LDLIBS) $(TEST_LDLIBS) -o $@

# LD_PRELOAD shim that lets libserialport open a pty (tests only).
$(BUILD)/tests/pty_shim.so: tests/shim/pty_shim.c
	@mkdir -p $(dir $@)
	$(CC) -shared -fPIC -O2 -Wall -Wextra -Werror -o $@ $< -ldl

test: all $(TEST_BINS) $(BUILD)/tests/pty_shim.so
	@BUILD=$(BUILD) tests/run-tests.sh $(TEST_BINS)

# Everything CI runs: the test suite, then each fragment's check in turn
# (sequential: the suites time serial links and must not share the 2 cores).
check:
	$(MAKE) test
	@set -e; for t in $(CHECK_TARGETS); do echo "== make $$t"; $(MAKE) $$t; done

bench: all $(BENCH_BINS)
	@set -e; for b in $(BENCH_BINS); do echo "== $$b"; $$b; done

# make install [PREFIX=/usr/local] [DESTDIR=] [SYSCONFDIR=/etc] [UNITDIR=...]: the
# binaries, the example config (never overwriting an existing one), the unit
# with the installed path of lasercald, the man pages.
PREFIX     ?= /usr/local
SYSCONFDIR ?= /etc
UNITDIR    ?= $(if $(filter /usr,$(PREFIX)),/usr/lib/systemd/system,$(PREFIX)/lib/systemd/system)
MANDIR     ?= $(PREFIX)/share/man
# The user-facing tools that go to PREFIX/bin, each with a page in man/NAME.1.
INSTALL_TOOLS := lasercalctl staubli-emu lasercal-robotctl lasercal-synth
install: $(BUILD)/lasercald $(INSTALL_TOOLS:%=$(BUILD)/%)
	install -d $(DESTDIR)$(PREFIX)/sbin $(DESTDIR)$(PREFIX)/bin $(DESTDIR)$(SYSCONFDIR)/lasercal \
	  $(DESTDIR)$(UNITDIR) $(DESTDIR)$(MANDIR)/man1 $(DESTDIR)$(MANDIR)/man5 $(DESTDIR)$(MANDIR)/man8
	install -m 0755 $(BUILD)/lasercald $(DESTDIR)$(PREFIX)/sbin/lasercald
	install -m 0755 $(INSTALL_TOOLS:%=$(BUILD)/%) $(DESTDIR)$(PREFIX)/bin/
	@if [ -e $(DESTDIR)$(SYSCONFDIR)/lasercal/lasercald.yaml ]; then \
	  echo "keeping $(DESTDIR)$(SYSCONFDIR)/lasercal/lasercald.yaml"; \
	else install -m 0644 config/lasercald.yaml $(DESTDIR)$(SYSCONFDIR)/lasercal/lasercald.yaml; fi
	sed -e 's#/usr/sbin/lasercald#$(PREFIX)/sbin/lasercald#' -e 's#/etc/lasercal/#$(SYSCONFDIR)/lasercal/#' \
	  config/lasercald.service >$(DESTDIR)$(UNITDIR)/lasercald.service
	chmod 0644 $(DESTDIR)$(UNITDIR)/lasercald.service
	install -m 0644 $(INSTALL_TOOLS:%=man/%.1) $(DESTDIR)$(MANDIR)/man1/
	install -m 0644 man/lasercald.8 $(DESTDIR)$(MANDIR)/man8/lasercald.8
	install -m 0644 man/lasercald.yaml.5 $(DESTDIR)$(MANDIR)/man5/lasercald.yaml.5

clean:
	rm -rf $(BUILD)

-include $(shell find $(BUILD)/obj -name '*.d' 2>/dev/null)
