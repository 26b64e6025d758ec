# Industrial cameras through Aravis (issue 19): the camera driver
# drivers/camera/aravis*.c (only aravis_sys.c includes <arv.h>), the feeder
# tools/lasercal-aravisfeed/ (the simulated cell served as a GigE Vision
# camera), tests/unit/test_aravis.c and the e2e tests against
# arv-fake-gv-camera-0.8 (package aravis-tools; aravis-tools-cli has only
# arv-tool-0.8). Debian's aravis-0.8.pc names libusb-1.0 privately, so
# pkg-config needs libusb-1.0-0-dev too.
#
# Without libaravis at build time the driver, the feeder and the unit test
# are left out (the registry then lists aravis as not built) and the aravis
# tests skip naming the missing package; `make deps` installs it. The e2e
# tests give each fake camera a network namespace of its own with unshare -n
# and `ip link set lo up` (iproute2; without it they take turns with flock).
DEPS_PKGS += libaravis-dev aravis-tools-cli aravis-tools libusb-1.0-0-dev iproute2

ARAVIS_CFLAGS := $(shell pkg-config --cflags aravis-0.8 2>/dev/null)
ARAVIS_LIBS   := $(shell pkg-config --libs aravis-0.8 2>/dev/null)
ARAVIS_SRC    := $(wildcard drivers/camera/aravis*.c)

ifneq ($(ARAVIS_LIBS),)
# glib's headers for the one file that includes <arv.h>, here and in the
# fuzz build; the registry compiles the driver in.
$(BUILD)/obj/drivers/camera/aravis_sys.o $(BUILD)/fuzz/obj/drivers/camera/aravis_sys.o: CPPFLAGS += $(ARAVIS_CFLAGS)
$(BUILD)/obj/drivers/registry/registry.o $(BUILD)/fuzz/obj/drivers/registry/registry.o: CPPFLAGS += -DLC_HAVE_ARAVIS
$(BUILD)/obj/tools/bench/bench_capture.o: CPPFLAGS += -DLC_HAVE_ARAVIS
$(BUILD)/obj/tools/lasercal-aravisfeed/%.o: CPPFLAGS += $(ARAVIS_CFLAGS)
LDLIBS += $(ARAVIS_LIBS)
else
LIB_C      := $(filter-out $(ARAVIS_SRC),$(LIB_C))
LIB_OBJ    := $(filter-out $(ARAVIS_SRC:%.c=$(BUILD)/obj/%.o),$(LIB_OBJ))
TOOLS      := $(filter-out lasercal-aravisfeed,$(TOOLS))
TEST_BINS  := $(filter-out $(BUILD)/tests/test_aravis,$(TEST_BINS))
# `all` names every tool: say why this one is not there
$(BUILD)/lasercal-aravisfeed:
	@echo "lasercal-aravisfeed: not built: libaravis-dev is not installed (make deps)"
endif
