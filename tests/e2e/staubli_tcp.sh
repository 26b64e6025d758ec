#!/usr/bin/env bash
# The staubli driver against staubli-emu over loopback TCP, every fault of
# issue 5 (see staubli_common.bash).
TRANSPORT=tcp
source "$(dirname "$0")/staubli_common.bash"
