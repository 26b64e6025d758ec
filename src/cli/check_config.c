/* lasercald --check-config [-c FILE]: load and validate a configuration,
 * check that its drivers are compiled in and accept their options, and open
 * nothing (no device, no link, no motion). Prints "FILE: ok" and exits 0, or
 * the error with FILE:LINE and the key, exit 2. */
#include <stdio.h>
#include <string.h>
#include <unistd.h>

#include "lasercal/common.h"
#include "lasercal/config.h"

static const char check_usage[] =
	"usage: lasercald --check-config [-c FILE]\n"
	"  without -c: " LC_CONFIG_DEFAULT_PATH " if it exists, else the built-in simulated cell\n";

int lc_cmd_check_config(int argc, char **argv)
{
	const char *path = NULL;
	for (int i = 1; i < argc; i++) {
		if (!strcmp(argv[i], "-c") || !strcmp(argv[i], "--config")) {
			if (i + 1 >= argc) {
				fprintf(stderr, "lasercald --check-config: %s needs a file\n%s", argv[i],
					check_usage);
				return LC_EXIT_USAGE;
			}
			path = argv[++i];
		} else if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) {
			fputs(check_usage, stdout);
			return LC_EXIT_OK;
		} else {
			fprintf(stderr, "lasercald --check-config: unexpected argument '%s'\n%s", argv[i],
				check_usage);
			return LC_EXIT_USAGE;
		}
	}
	/* First line: which configuration, and why that one. */
	if (path)
		printf("lasercald: configuration %s (-c)\n", path);
	else if (access(LC_CONFIG_DEFAULT_PATH, F_OK) == 0)
		printf("lasercald: configuration %s (no -c)\n", LC_CONFIG_DEFAULT_PATH);
	else
		printf("lasercald: configuration: the built-in simulated cell (no -c, no %s)\n",
		       LC_CONFIG_DEFAULT_PATH);
	fflush(stdout);
	lc_config cfg;
	lc_diag diag = { { 0 } };
	int rc = lc_config_load_default(path, &cfg, &diag);
	if (rc < 0) {
		fprintf(stderr, "lasercald: %s\n", diag.msg);
		return LC_EXIT_USAGE;
	}
	int unchecked = 0;
	rc = lc_config_check_drivers(&cfg, &unchecked, &diag);
	if (rc < 0) {
		fprintf(stderr, "lasercald: %s\n", diag.msg);
		lc_config_free(&cfg);
		return LC_EXIT_USAGE;
	}
	const lc_plan_config *p = &cfg.plan;
	long poses = (long)cfg.nominal.n_planes * p->groups * (1 + (long)p->directions * p->steps);
	printf("camera: %s%s, robot: %s%s; %d plane%s (%s), %ld poses planned\n", cfg.camera.name,
	       unchecked & 1 ? " (options not checked: driver cannot check without opening)" : "",
	       cfg.robot.name,
	       unchecked & 2 ? " (options not checked: driver cannot check without opening)" : "",
	       cfg.nominal.n_planes, cfg.nominal.n_planes == 1 ? "" : "s",
	       cfg.plane_change == LC_PLANE_CHANGE_STATIONS ? "stations" : "changed by the operator",
	       poses);
	printf("%s: ok\n", cfg.path);
	lc_config_free(&cfg);
	return LC_EXIT_OK;
}
