#!/usr/bin/env bash
# The staubli driver against staubli-emu over a pty through libserialport, with
# the LD_PRELOAD shim of tests/shim/pty_shim.c; every fault of issue 5 (see
# staubli_common.bash).
TRANSPORT=pty
source "$(dirname "$0")/staubli_common.bash"
