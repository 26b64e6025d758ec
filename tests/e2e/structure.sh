#!/usr/bin/env bash
# The core knows nothing of simulation (issue 13, item 1): outside the
# simulated world itself (src/sim/, the sim drivers drivers/*/sim.c and the
# world's header include/lasercal/sim_world.h), no file under src/, drivers/
# or include/ includes a sim header, calls the world (lc_sim_*, LC_SIM_*),
# uses the old scene interface, or tests a driver's name for "sim". The run
# loop, the CLI and the generic driver tables meet the simulated cell only
# through the generic driver hub (lasercal/driver.h). The checker is also
# shown to fail: on a copy of the tree with each kind of mention planted.
set -u
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
cd "$ROOT"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fails=0
check() {
	local what=$1; shift
	if "$@"; then echo "ok   - $what"; else echo "FAIL - $what"; fails=$((fails + 1)); fi
}

# mentions DIR: "file:line: text" of every mention of the simulated world
# under DIR/{src,drivers,include} outside the world's own files.
mentions() {
	(cd "$1" && grep -rnE \
		-e '#[[:space:]]*include[[:space:]]*[<"]lasercal/sim(_world)?\.h[>"]' \
		-e '\blc_sim_[a-z_]*' -e '\bLC_SIM_[A-Z_]*' \
		-e '\blc_scene_state\b' -e '(->|\.)scene[[:space:]]*\(' \
		-e '"sim"' \
		--include='*.c' --include='*.h' --include='*.cpp' --include='*.hpp' \
		src drivers include 2>/dev/null) |
		grep -vE '^(src/sim/[^:]*|drivers/[^/]+/sim\.c|include/lasercal/sim_world\.h):'
}

found=$(mentions "$ROOT")
check "no file outside the simulated world mentions it" test -z "$found"
[ -n "$found" ] && printf '%s\n' "$found" | sed 's/^/     | /'

# The checker finds what it is there to find: each kind planted in a copy.
mkdir -p "$tmp/tree"
cp -r src drivers include "$tmp/tree/"
mentions "$tmp/tree" >"$tmp/before"
plant() { # file, line to append: whether the checker sees one more mention
	local f=$1 line=$2
	cp "$ROOT/$f" "$tmp/tree/$f"
	printf '%s\n' "$line" >>"$tmp/tree/$f"
	local got
	got=$(mentions "$tmp/tree")
	cp "$ROOT/$f" "$tmp/tree/$f"
	[ "$got" != "$(cat "$tmp/before")" ]
}
export -f plant mentions
export ROOT tmp
check "a sim header included by the run loop is found" \
	plant src/run/run.c '#include "lasercal/sim_world.h"'
check "the old sim.h included by the CLI is found" \
	plant src/cli/calibrate.c '#include "lasercal/sim.h"'
check "a call into the world from the run loop is found" \
	plant src/run/run.c 'static void f(void *h) { lc_sim_world_find(h); }'
check "a driver-name test for \"sim\" is found" \
	plant src/run/run.c 'static int g(const char *n) { return !strcmp(n, "sim"); }'
check "a scene op in the generic driver table is found" \
	plant include/lasercal/driver.h 'void (*scene)(void *state, const lc_scene_state *scene);'
check "a world constant in another driver is found" \
	plant drivers/camera/files.c 'static const char *w = LC_SIM_WORLD_NAME;'
check "the sim drivers and src/sim/ themselves may use the world" \
	bash -c "! plant drivers/robot/sim.c 'static void f(void) { lc_sim_world_find(0); }' &&
		! plant src/sim/world.c '/* \"sim\" */'"

[ $fails -eq 0 ] && echo "structure: all checks passed"
exit $((fails > 0))
