/* lasercal-synth: write a synthetic dataset with exact ground truth.
 *
 *   lasercal-synth --cell paper-sim|paper-real --out DIR [--seed N]
 *                  [--noise PX,MM,DEG] [--groups M --directions N --steps K
 *                  --step-mm S --points L]
 *
 * DIR/dataset.yaml  the dataset (doc/formats.md "Dataset directory, version 1"),
 *                   hand poses as commanded, stripe points from the true poses
 * DIR/truth.yaml    the true cell in the result-file format
 * DIR/synth.yaml    how it was made (cell, seed, noise, plan) and every
 *                   sample's true hand pose, for replaying and for studies of
 *                   the hand-pose error
 */
#include <errno.h>
#include <getopt.h>
#include <dirent.h>
#include <inttypes.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "lasercal/common.h"
#include "lasercal/dataset.h"
#include "lasercal/result.h"
#include "lasercal/solver.h"
#include "lasercal/synth.h"
#include "lasercal/yaml_util.h"

static const char *prog = "lasercal-synth";

static void usage(FILE *f)
{
	fprintf(f,
		"usage: %s --cell NAME --out DIR [options]\n"
		"  --cell NAME          paper-sim | paper-real\n"
		"  --out DIR            writes DIR/dataset.yaml, DIR/truth.yaml, DIR/synth.yaml\n"
		"  --seed N             random seed (default: from the clock; printed)\n"
		"  --noise PX,MM,DEG    sigma of stripe points (px), hand position (mm per axis),\n"
		"                       hand orientation (deg per axis); default 0,0,0\n"
		"                       (the paper's Section IV-A noise is 1,1,0.05)\n"
		"  --groups M           hand orientations per plane (default 3)\n"
		"  --directions N       translation directions per orientation, 1..3 (default 3)\n"
		"  --steps K            steps per direction (default 3)\n"
		"  --step-mm S          step length, mm (default 20)\n"
		"  --points L           stripe points per image (default 60)\n"
		"  --force              write into DIR even when it is not empty (files of the\n"
		"                       same names are replaced, others left)\n"
		"  -h, --help\n",
		prog);
}

static int usage_error(const char *fmt, const char *arg)
{
	fprintf(stderr, "%s: ", prog);
	fprintf(stderr, fmt, arg);
	fprintf(stderr, "\n(%s --help for usage)\n", prog);
	return LC_EXIT_USAGE;
}

static int parse_int(const char *s, int *out)
{
	char *end;
	errno = 0;
	long v = strtol(s, &end, 10);
	if (errno || end == s || *end || v < -1000000000L || v > 1000000000L)
		return -1;
	*out = (int)v;
	return 0;
}

static int parse_double(const char *s, double *out)
{
	char *end;
	errno = 0;
	double v = strtod(s, &end);
	if (errno || end == s || *end)
		return -1;
	*out = v;
	return 0;
}

static int parse_noise(const char *s, lc_synth_noise *n)
{
	char *end;
	double v[3];
	const char *p = s;
	for (int i = 0; i < 3; i++) {
		errno = 0;
		v[i] = strtod(p, &end);
		if (errno || end == p || !(v[i] >= 0) || v[i] > 1e6)
			return -1;
		if (i < 2 && *end != ',')
			return -1;
		p = end + (i < 2);
	}
	if (*end)
		return -1;
	n->image_px = v[0];
	n->hand_mm = v[1];
	n->hand_deg = v[2];
	return 0;
}

static char *join(const char *dir, const char *name)
{
	size_t n = strlen(dir) + strlen(name) + 2;
	char *p = malloc(n);
	if (p)
		snprintf(p, n, "%s/%s", dir, name);
	return p;
}

static int write_truth(const char *dir, const lc_cell *cell, size_t n_samples, size_t n_points,
		       lc_diag *diag)
{
	/* The result format has a fit, sigma and closed_form: the truth is its
	 * own closed form, exact (sigma 0) and fits with 0 px. */
	lc_solution *sol = calloc(1, sizeof *sol);
	char *path = join(dir, "truth.yaml");
	if (!sol || !path) {
		free(sol);
		free(path);
		return lc_fail(diag, LC_ENOMEM, "out of memory");
	}
	sol->refined = *cell;
	sol->closed_form = *cell;
	sol->converged = 1;
	sol->samples = n_samples;
	sol->points = n_points;
	snprintf(sol->start, sizeof sol->start, "truth");
	int rc = lc_result_write(path, sol, 0, diag);
	free(sol);
	free(path);
	return rc;
}

static int write_meta(const char *dir, const char *cell_name, uint64_t seed,
		      const lc_synth_noise *noise, const lc_plan_shape *opt, int points_per_stripe,
		      const lc_synth_set *set, lc_diag *diag)
{
	char *path = join(dir, "synth.yaml");
	if (!path)
		return lc_fail(diag, LC_ENOMEM, "out of memory");
	FILE *f = fopen(path, "w");
	if (!f) {
		int rc = lc_fail(diag, LC_EIO, "%s: cannot create: %s", path, strerror(errno));
		free(path);
		return rc;
	}
	char b[LC_YAML_NUM_MAX];
	fprintf(f, "lasercal_synth: 1\ncell: ");
	lc_yaml_put_string(f, cell_name);
	fprintf(f, "\nseed: %" PRIu64 "\nnoise:\n", seed);
	fprintf(f, "  image_px: %s\n", lc_yaml_fmt_double(b, noise->image_px));
	fprintf(f, "  hand_mm: %s\n", lc_yaml_fmt_double(b, noise->hand_mm));
	fprintf(f, "  hand_deg: %s\n", lc_yaml_fmt_double(b, noise->hand_deg));
	fprintf(f, "plan:\n  groups: %d\n  directions: %d\n  steps: %d\n  step_mm: %s\n"
		   "  points_per_stripe: %d\n",
		opt->groups, opt->directions, opt->steps, lc_yaml_fmt_double(b, opt->step_mm),
		points_per_stripe);
	fputs("true_poses:   # per sample of dataset.yaml, in order: the pose the hand really had\n", f);
	for (size_t i = 0; i < set->n; i++) {
		fputs("  - R: ", f);
		lc_yaml_put_doubles(f, set->truth[i].R, 9);
		fputs("\n    t: ", f);
		lc_yaml_put_doubles(f, set->truth[i].t, 3);
		fputc('\n', f);
	}
	int bad = ferror(f);
	if (fclose(f) != 0 || bad) {
		int rc = lc_fail(diag, LC_EIO, "%s: write failed", path);
		free(path);
		return rc;
	}
	free(path);
	return 0;
}

int main(int argc, char **argv)
{
	enum { O_CELL = 256, O_OUT, O_SEED, O_NOISE, O_GROUPS, O_DIRS, O_STEPS, O_STEPMM, O_POINTS, O_FORCE };
	static const struct option longopts[] = {
		{ "cell", required_argument, NULL, O_CELL },
		{ "out", required_argument, NULL, O_OUT },
		{ "seed", required_argument, NULL, O_SEED },
		{ "noise", required_argument, NULL, O_NOISE },
		{ "groups", required_argument, NULL, O_GROUPS },
		{ "directions", required_argument, NULL, O_DIRS },
		{ "steps", required_argument, NULL, O_STEPS },
		{ "step-mm", required_argument, NULL, O_STEPMM },
		{ "points", required_argument, NULL, O_POINTS },
		{ "force", no_argument, NULL, O_FORCE },
		{ "help", no_argument, NULL, 'h' },
		{ NULL, 0, NULL, 0 },
	};
	const char *cell_name = NULL, *out = NULL;
	int force = 0;
	uint64_t seed = 0;
	int have_seed = 0;
	lc_synth_noise noise = { 0, 0, 0 };
	lc_plan_shape opt;
	lc_plan_shape_default(&opt);
	int points_per_stripe = LC_SYNTH_POINTS_PER_STRIPE;

	int c;
	opterr = 0;
	while ((c = getopt_long(argc, argv, ":h", longopts, NULL)) != -1) {
		switch (c) {
		case O_CELL: cell_name = optarg; break;
		case O_OUT: out = optarg; break;
		case O_FORCE: force = 1; break;
		case O_SEED: {
			char *end;
			errno = 0;
			if (optarg[0] == '-')
				return usage_error("--seed '%s': not a non-negative integer", optarg);
			seed = strtoull(optarg, &end, 0);
			if (errno || end == optarg || *end)
				return usage_error("--seed '%s': not a non-negative integer", optarg);
			have_seed = 1;
			break;
		}
		case O_NOISE:
			if (parse_noise(optarg, &noise) < 0)
				return usage_error("--noise '%s': want PX,MM,DEG, three numbers >= 0",
						   optarg);
			break;
		case O_GROUPS:
			if (parse_int(optarg, &opt.groups) < 0)
				return usage_error("--groups '%s': not an integer", optarg);
			break;
		case O_DIRS:
			if (parse_int(optarg, &opt.directions) < 0)
				return usage_error("--directions '%s': not an integer", optarg);
			break;
		case O_STEPS:
			if (parse_int(optarg, &opt.steps) < 0)
				return usage_error("--steps '%s': not an integer", optarg);
			break;
		case O_STEPMM:
			if (parse_double(optarg, &opt.step_mm) < 0)
				return usage_error("--step-mm '%s': not a number", optarg);
			break;
		case O_POINTS:
			if (parse_int(optarg, &points_per_stripe) < 0)
				return usage_error("--points '%s': not an integer", optarg);
			break;
		case 'h': usage(stdout); return LC_EXIT_OK;
		case ':':
			return usage_error("%s needs an argument", argv[optind - 1]);
		default:
			if (optopt) {
				char b[3] = { '-', (char)optopt, 0 };
				return usage_error("unknown option '%s'", b);
			}
			return usage_error("unknown option '%s'", argv[optind - 1]);
		}
	}
	if (optind < argc)
		return usage_error("unexpected argument '%s'", argv[optind]);
	if (!cell_name)
		return usage_error("%s", "--cell is required (paper-sim or paper-real)");
	if (!out || !*out)
		return usage_error("%s", "--out DIR is required");
	/* never mix a new dataset into an old one (stale frames, another truth) */
	DIR *dd = force ? NULL : opendir(out);
	if (dd) {
		const struct dirent *e;
		while ((e = readdir(dd)) && (!strcmp(e->d_name, ".") || !strcmp(e->d_name, "..")))
			;
		closedir(dd);
		if (e)
			return usage_error("--out '%s': the directory is not empty (give an empty or new "
					   "one, or --force to write into it)", out);
	}
	if (points_per_stripe < 1 || points_per_stripe > 100000) {
		char b[16];
		snprintf(b, sizeof b, "%d", points_per_stripe);
		return usage_error("--points %s: must be 1..100000", b);
	}

	lc_cell cell;
	if (lc_synth_cell(cell_name, &cell) < 0)
		return usage_error("--cell '%s': unknown (paper-sim or paper-real)", cell_name);
	if (!have_seed) {
		struct timespec ts;
		clock_gettime(CLOCK_REALTIME, &ts);
		seed = ((uint64_t)ts.tv_sec * 1000000007ULL) ^ (uint64_t)ts.tv_nsec ^
		       ((uint64_t)getpid() << 40);
	}
	printf("%s: cell %s, seed %" PRIu64 ", noise %g px, %g mm, %g deg\n", prog, cell_name, seed,
	       noise.image_px, noise.hand_mm, noise.hand_deg);
	fflush(stdout); /* the seed comes first, whatever fails later */

	lc_diag diag = { "" };
	lc_synth_set set;
	int rc = lc_synth_plan(&cell, &opt, &set, &diag);
	if (rc < 0) {
		/* the plan fails on the options (or a cell out of view): a usage error */
		fprintf(stderr, "%s: cannot plan: %s\n", prog, diag.msg);
		return rc == LC_EINVAL || rc == LC_EDEGENERATE ? LC_EXIT_USAGE : lc_exit_code(rc);
	}
	rc = lc_synth_observe(&cell, &set, points_per_stripe, &noise, seed, &diag);
	if (rc < 0) {
		fprintf(stderr, "%s: cannot observe: %s\n", prog, diag.msg);
		lc_synth_free(&set);
		return lc_exit_code(rc);
	}
	const size_t n = set.n;
	size_t points = 0;
	for (size_t i = 0; i < n; i++)
		points += set.samples[i].n_points;
	rc = lc_synth_write_dataset(out, &cell, set.samples, n, &diag);
	if (rc == 0)
		rc = write_truth(out, &cell, n, points, &diag);
	if (rc == 0)
		rc = write_meta(out, cell_name, seed, &noise, &opt, points_per_stripe, &set, &diag);
	lc_synth_free(&set);
	if (rc < 0) {
		fprintf(stderr, "%s: %s\n", prog, diag.msg);
		return lc_exit_code(rc);
	}
	printf("%s: wrote %s/dataset.yaml (%zu samples, %zu points), %s/truth.yaml, %s/synth.yaml\n",
	       prog, out, n, points, out, out);
	return LC_EXIT_OK;
}
