/* The built-in simulated cell: config/sim.yaml embedded at build time (the
 * Makefile makes this object depend on it), so `lasercald --calibrate` runs on
 * a fresh machine without any file installed. The compiler runs from the repo
 * root, which is where .incbin resolves the path. */
#include "lasercal/config.h"

__asm__(".pushsection .rodata\n"
	".global lc_config_builtin_yaml\n"
	".type lc_config_builtin_yaml, @object\n"
	"lc_config_builtin_yaml:\n"
	".incbin \"config/sim.yaml\"\n"
	".byte 0\n"
	".size lc_config_builtin_yaml, . - lc_config_builtin_yaml\n"
	".popsection\n");
