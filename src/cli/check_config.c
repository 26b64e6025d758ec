/* lasercald --check-config [-c FILE]: everything --calibrate checks before the
 * robot moves, with nothing opened (no device, no link, no motion): the
 * configuration, both drivers' options (their check_options, the transports'
 * keys included), the plan built as --calibrate builds it (lc_plan_build:
 * view, step, envelope, the Cramer-Rao degeneracy check) and every planned
 * pose against the safety envelope. The arm's current pose is not known
 * without a connection; --calibrate checks it when it connects. Prints
 * "FILE: ok" and exits 0, or the error with FILE:LINE, the key and the way
 * out, exit 2. */
#include <stdio.h>
#include <string.h>
#include <unistd.h>

#include "lasercal/common.h"
#include "lasercal/config.h"
#include "lasercal/plan.h"

static const char check_usage[] =
	"usage: lasercald --check-config [-c FILE]\n"
	"  without -c: " LC_CONFIG_DEFAULT_PATH " if it exists, else the built-in simulated cell\n"
	"  checks the configuration, the drivers' options, the plan and its safety envelope;\n"
	"  opens nothing, moves nothing (exit 0 ok, 2 refused)\n";

/* The config keys a plan refusal may name as the one to change, most
 * specific first where one is a prefix of another. */
static const char *const refusal_keys[] = {
	"safety.box.min", "safety.box.max", "safety.box", "safety.reach", "safety.max_speed_mm_s",
	"plan.groups", "plan.directions", "plan.steps", "plan.step_mm", "plan.speed_mm_s",
	"plan.optimise", "cell.working_planes", "cell.camera", "cell.laser_in_hand", NULL,
};

/* The node of a dotted key, or of its deepest ancestor present in the file
 * (a key left at its default is not in it); *shown says which. */
static yaml_node_t *key_node(lc_yaml_doc *d, const char *key, char *shown, size_t size)
{
	yaml_node_t *map = lc_yaml_root(d), *at = map;
	char part[64];
	shown[0] = 0;
	for (const char *p = key; *p;) {
		size_t n = strcspn(p, ".");
		snprintf(part, sizeof part, "%.*s", (int)n, p);
		yaml_node_t *k = lc_yaml_map_key(d, map, part), *v = lc_yaml_map_get(d, map, part);
		if (!k)
			break;
		size_t used = strlen(shown);
		snprintf(shown + used, size - used, "%s%s", used ? "." : "", part);
		at = k;
		map = v;
		p += n + (p[n] == '.');
	}
	return at;
}

/* "FILE:LINE: key 'K': plan refused: WHY", LINE that of the first key the
 * refusal names as the one to change, else of the plan section. */
static void report_plan_refusal(lc_config *cfg, const char *why)
{
	const char *first = NULL, *key = "plan";
	for (const char *const *k = refusal_keys; *k; k++) {
		const char *at = strstr(why, *k);
		if (at && (!first || at < first))
			first = at, key = *k;
	}
	char shown[96];
	yaml_node_t *n = key_node(&cfg->doc, key, shown, sizeof shown);
	fprintf(stderr, "lasercald: %s:%d: key '%s'%s%s%s: plan refused: %s\n", cfg->path,
		n ? lc_yaml_line(n) : 0, key, strcmp(shown, key) ? " (not set; the line of '" : "",
		strcmp(shown, key) ? (shown[0] ? shown : "the top level") : "",
		strcmp(shown, key) ? "')" : "", why);
}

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
	printf("camera: %s%s, robot: %s%s; %d plane%s (%s)%s\n", cfg.camera.name,
	       unchecked & 1 ? " (options not checked: driver cannot check without opening)" : "",
	       cfg.robot.name,
	       unchecked & 2 ? " (options not checked: driver cannot check without opening)" : "",
	       cfg.nominal.n_planes, cfg.nominal.n_planes == 1 ? "" : "s",
	       cfg.plane_change == LC_PLANE_CHANGE_STATIONS ? "stations" : "changed by the operator",
	       cfg.nominal.laser == LC_LASER_POINT ? "; a point laser" : "");
	fflush(stdout);
	/* The plan as --calibrate builds it, and its poses against the envelope
	 * (lc_plan_build checks them too; this is the check --calibrate repeats
	 * with the arm's current pose once connected). */
	lc_plan plan = { 0 };
	if ((rc = lc_plan_build(&cfg, &plan, &diag)) < 0 ||
	    (rc = lc_plan_check_safety(&cfg.safety, &plan, NULL, &diag)) < 0) {
		report_plan_refusal(&cfg, diag.msg);
		lc_plan_free(&plan);
		lc_config_free(&cfg);
		return LC_EXIT_USAGE;
	}
	printf("plan: %zu poses, step %.1f mm, %.0f mm/s%s; every pose inside the safety envelope "
	       "(the arm's current pose is checked when --calibrate connects)\n",
	       plan.n, plan.step_mm, plan.speed_mm_s, cfg.plan.optimise ? ", shape optimised" : "");
	printf("%s: ok\n", cfg.path);
	lc_plan_free(&plan);
	lc_config_free(&cfg);
	return LC_EXIT_OK;
}
