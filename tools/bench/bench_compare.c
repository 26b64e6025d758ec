/* Line laser versus single-point laser (issue 20, the paper's comparison,
 * Section IV): Fig. 5 (relative errors of the closed form and of the
 * refinement against the noise level), Fig. 6 (against the number of
 * samples at the paper's full noise, with the line / point error ratios
 * beside the paper's) and a Table II-style single run (a 210-sample point
 * laser solve with its sigmas, beside the line laser's on the same plan).
 *
 * Both lasers are solved by the same estimator, the paper's: eq. (26) with
 * the hand poses taken as exact (no hand-noise estimate, no errors-in-
 * variables model), every sample used (no rejection), no distortion
 * estimated in the simulations (the paper-sim cell has none). A trial the
 * solver refuses (an error code, or not converged) gives no error number: it
 * is counted, its reason tallied, and the means are over the others.
 *
 * Environment: LC_TRIALS (trials per row, default 100 as in the paper),
 * LC_SEED (base seed), LC_PART (fig5, fig6, table2 or all), LC_T2_LEVEL
 * (Table II's noise level, default 1), LC_ESTIMATOR (paper, default, or eiv:
 * see use_eiv). */
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "lasercal/calibrate.h"
#include "bench_median.h"
#include "lasercal/log.h"
#include "lasercal/plan.h"
#include "lasercal/solver.h"
#include "lasercal/synth.h"

enum { LINE, POINT, N_LASERS };
static const char *const laser_cell[N_LASERS] = { "paper-sim", "paper-sim-point" };
static const char *const laser_name[N_LASERS] = { "line", "point" };

static double now_s(void)
{
	struct timespec ts;
	clock_gettime(CLOCK_MONOTONIC, &ts);
	return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static uint64_t env_u64(const char *name, uint64_t def)
{
	const char *v = getenv(name);
	return v && *v ? strtoull(v, NULL, 0) : def;
}

/* The variable's value, or def when unset or empty. */
static const char *env_str(const char *name, const char *def)
{
	const char *v = getenv(name);
	return v && *v ? v : def;
}

static double norm3(const double a[3])
{
	return sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
}

/* ------------------------------------------------------------ errors --- */

/* The paper's relative errors (Section IV-A), percent: |dfu| / fu,
 * ||dT|| / ||T||, ||dR||_F / ||R||_F, and ||da|| / ||a|| averaged over the
 * planes. */
enum { E_FU, E_T, E_R, E_PLANE, N_ERR };

static void relative_errors(const lc_cell *est, const lc_cell *truth, double e[N_ERR])
{
	double dT[3], dR = 0;
	e[E_FU] = 100 * fabs(est->camera.fu - truth->camera.fu) / truth->camera.fu;
	for (int i = 0; i < 3; i++)
		dT[i] = est->camera_in_base.t[i] - truth->camera_in_base.t[i];
	e[E_T] = 100 * norm3(dT) / norm3(truth->camera_in_base.t);
	for (int i = 0; i < 9; i++)
		dR += pow(est->camera_in_base.R[i] - truth->camera_in_base.R[i], 2);
	e[E_R] = 100 * sqrt(dR) / sqrt(3.0);
	e[E_PLANE] = 0;
	for (int p = 0; p < truth->n_planes; p++) {
		double d[3];
		for (int i = 0; i < 3; i++)
			d[i] = est->plane_a[p][i] - truth->plane_a[p][i];
		e[E_PLANE] += 100 * norm3(d) / norm3(truth->plane_a[p]) / truth->n_planes;
	}
}

/* Refusal reasons of one row, by the message up to its first digit (the
 * numbers differ from trial to trial). */
#define MAX_REASONS 6
typedef struct reasons {
	char key[MAX_REASONS][72];
	int count[MAX_REASONS];
	int other;
} reasons;

static void reason_add(reasons *r, const char *msg)
{
	char key[72];
	size_t n = strcspn(msg && *msg ? msg : "(no message)", "0123456789");
	snprintf(key, sizeof key, "%.*s", (int)(n < sizeof key - 1 ? n : sizeof key - 1),
		 msg && *msg ? msg : "(no message)");
	for (int i = 0; i < MAX_REASONS; i++) {
		if (r->count[i] && strcmp(r->key[i], key) == 0) {
			r->count[i]++;
			return;
		}
		if (!r->count[i]) {
			snprintf(r->key[i], sizeof r->key[i], "%s", key);
			r->count[i] = 1;
			return;
		}
	}
	r->other++;
}

static void reasons_print(const reasons *r, const char *indent)
{
	for (int i = 0; i < MAX_REASONS && r->count[i]; i++)
		printf("%s%3d x %s...\n", indent, r->count[i], r->key[i]);
	if (r->other)
		printf("%s%3d x other reasons\n", indent, r->other);
}

/* One row of trials: sums for the means, values for the medians. */
typedef struct row_stats {
	int trials, setup_failed, cf_refused, refused, cf_n, rf_n;
	double cf_sum[N_ERR], rf_sum[N_ERR];
	double *cf_v[N_ERR], *rf_v[N_ERR]; /* trials each */
	reasons why;
	double seconds;
} row_stats;

static int row_init(row_stats *r, int trials)
{
	memset(r, 0, sizeof *r);
	r->trials = trials;
	for (int k = 0; k < N_ERR; k++) {
		r->cf_v[k] = calloc((size_t)trials, sizeof(double));
		r->rf_v[k] = calloc((size_t)trials, sizeof(double));
		if (!r->cf_v[k] || !r->rf_v[k])
			return -1;
	}
	return 0;
}

static void row_free(row_stats *r)
{
	for (int k = 0; k < N_ERR; k++)
		free(r->cf_v[k]), free(r->rf_v[k]);
}

static double row_mean(const row_stats *r, int refined, int k)
{
	int n = refined ? r->rf_n : r->cf_n;
	return n ? (refined ? r->rf_sum[k] : r->cf_sum[k]) / n : NAN;
}

static double row_median(row_stats *r, int refined, int k)
{
	return refined ? median(r->rf_v[k], r->rf_n) : median(r->cf_v[k], r->cf_n);
}

/* ------------------------------------------------------------ trials --- */

/* LC_ESTIMATOR=eiv: the errors-in-variables estimator for both lasers
 * instead, told the true noise (to see how much of the gap between the
 * lasers is the paper estimator's under hand-pose noise). */
static int use_eiv;

/* The comparison's estimator (see the top of the file). */
static void compare_options(const lc_cell *truth, int distortion, int covariance, const lc_synth_noise *noise,
			    lc_solver_options *o)
{
	lc_solver_options_default(o);
	o->image_width = truth->camera.width;
	o->image_height = truth->camera.height;
	o->laser = truth->laser;
	o->estimate_distortion = distortion;
	o->estimate_hand_sigma = 0;
	o->reject_outliers = 0;
	o->compute_covariance = covariance;
	if (use_eiv && noise->hand_mm > 0) {
		o->hand_sigma_mm = noise->hand_mm;
		o->hand_sigma_deg = noise->hand_deg;
		o->pixel_sigma = noise->image_px;
	}
}

/* The samples of `shape` on `truth` observed with `noise` in a new solver;
 * NULL (diag says why) when the data cannot be made. */
static lc_solver *make_solver(const lc_cell *truth, const lc_plan_shape *shape, const lc_synth_noise *noise,
			      uint64_t seed, const lc_solver_options *opt, size_t *n_samples, lc_diag *diag)
{
	lc_synth_set set;
	if (lc_synth_plan(truth, shape, &set, diag) < 0)
		return NULL;
	if (lc_synth_observe(truth, &set, LC_SYNTH_POINTS_PER_STRIPE, noise, seed, diag) < 0) {
		lc_synth_free(&set);
		return NULL;
	}
	lc_solver *s = lc_solver_create(opt);
	for (size_t i = 0; s && i < set.n; i++)
		if (lc_solver_add_sample(s, &set.samples[i]) < 0) {
			snprintf(diag->msg, sizeof diag->msg, "sample %zu: %s", i, lc_solver_error(s));
			lc_solver_free(s);
			s = NULL;
		}
	if (n_samples)
		*n_samples = set.n;
	lc_synth_free(&set);
	return s;
}

/* One trial into row r: the paper's full closed form and the solve. */
static void run_trial(const lc_cell *truth, const lc_plan_shape *shape, const lc_synth_noise *noise, uint64_t seed,
		      row_stats *r, size_t *n_samples)
{
	lc_solver_options opt;
	compare_options(truth, 0, 0, noise, &opt);
	lc_diag diag = { "" };
	const double t0 = now_s();
	lc_solver *s = make_solver(truth, shape, noise, seed, &opt, n_samples, &diag);
	if (!s) {
		r->setup_failed++;
		reason_add(&r->why, diag.msg);
		return;
	}
	double e[N_ERR];
	lc_cell cf;
	if (lc_solver_closed_form(s, 0, &cf) == 0) {
		relative_errors(&cf, truth, e);
		for (int k = 0; k < N_ERR; k++)
			r->cf_sum[k] += e[k], r->cf_v[k][r->cf_n] = e[k];
		r->cf_n++;
	} else {
		r->cf_refused++;
	}
	lc_solution *sol = calloc(1, sizeof *sol); /* large (the rejected list) */
	int rc = sol ? lc_solver_solve(s, sol) : LC_ENOMEM;
	if (rc == 0 && sol->converged) {
		relative_errors(&sol->refined, truth, e);
		for (int k = 0; k < N_ERR; k++)
			r->rf_sum[k] += e[k], r->rf_v[k][r->rf_n] = e[k];
		r->rf_n++;
	} else {
		r->refused++;
		reason_add(&r->why, *lc_solver_error(s) ? lc_solver_error(s) : sol ? sol->failure : "out of memory");
	}
	free(sol);
	lc_solver_free(s);
	r->seconds += now_s() - t0;
}

static int load_cell(const char *name, lc_cell *c)
{
	if (lc_synth_cell(name, c) < 0) {
		fprintf(stderr, "bench_compare: no cell %s\n", name);
		return -1;
	}
	return 0;
}

/* ------------------------------------------------------------ Fig. 5 --- */

static const int n_levels = 6; /* 0, 0.2, ..., 1 */

static void print_ratio(double line, double point)
{
	if (isfinite(line) && isfinite(point) && point > 0)
		printf(" %6.2f", line / point);
	else
		printf(" %6s", "-");
}

static int fig5(uint64_t seed0, int trials)
{
	row_stats rows[N_LASERS][6];
	lc_plan_shape shape;
	lc_plan_shape_default(&shape);
	printf("\n== Fig. 5: relative errors (%%, mean over the trials solved) against the noise level\n");
	printf("noise = level x (1 px, 1 mm, 0.05 deg); %d planes x %d orientations x (1 + %d x %d) poses = 90 samples, "
	       "step %.0f mm, %d points per stripe (line) or 1 spot (point), %d trials per level, seeds %llu + 1000 x level "
	       "index + trial (the same for both lasers)\n",
	       3, shape.groups, shape.directions, shape.steps, shape.step_mm, LC_SYNTH_POINTS_PER_STRIPE, trials,
	       (unsigned long long)(seed0 + 100000));
	for (int l = 0; l < N_LASERS; l++) {
		lc_cell truth;
		if (load_cell(laser_cell[l], &truth) < 0)
			return -1;
		printf("\n%s laser (%s)\n", laser_name[l], laser_cell[l]);
		printf("| level | closed form fu / T / R / plane | refined fu / T / R / plane | cf refused | solve refused | setup failed | s/trial |\n");
		printf("|---|---|---|---|---|---|---|\n");
		for (int lv = 0; lv < n_levels; lv++) {
			const double level = lv / 5.0;
			const lc_synth_noise noise = { level, level, 0.05 * level };
			row_stats *r = &rows[l][lv];
			if (row_init(r, trials) < 0)
				return -1;
			for (int t = 0; t < trials; t++)
				run_trial(&truth, &shape, &noise, seed0 + 100000 + 1000 * (uint64_t)lv + (uint64_t)t, r, NULL);
			printf("| %.1f | %.3g / %.3g / %.3g / %.3g | %.3g / %.3g / %.3g / %.3g | %d/%d | %d/%d | %d | %.2f |\n", level,
			       row_mean(r, 0, E_FU), row_mean(r, 0, E_T), row_mean(r, 0, E_R), row_mean(r, 0, E_PLANE),
			       row_mean(r, 1, E_FU), row_mean(r, 1, E_T), row_mean(r, 1, E_R), row_mean(r, 1, E_PLANE),
			       r->cf_refused, trials, r->refused, trials, r->setup_failed, r->seconds / trials);
			fflush(stdout);
		}
		for (int lv = 0; lv < n_levels; lv++)
			if (rows[l][lv].refused || rows[l][lv].setup_failed) {
				printf("  level %.1f refusals:\n", lv / 5.0);
				reasons_print(&rows[l][lv].why, "    ");
			}
	}
	printf("\nFig. 5, line / point ratio of the mean errors (< 1: the line laser is better; the paper: line better "
	       "everywhere except the refined plane poses)\n");
	printf("| level | closed form fu / T / R / plane | refined fu / T / R / plane |\n|---|---|---|\n");
	for (int lv = 1; lv < n_levels; lv++) {
		printf("| %.1f |", lv / 5.0);
		for (int refined = 0; refined < 2; refined++) {
			for (int k = 0; k < N_ERR; k++)
				print_ratio(row_mean(&rows[LINE][lv], refined, k), row_mean(&rows[POINT][lv], refined, k));
			printf(" |");
		}
		printf("\n");
	}
	printf("\nFig. 5, median errors (%%; the mean of a few far-off closed forms can dominate)\n");
	printf("| level | line cf fu / T | point cf fu / T | line refined fu / T | point refined fu / T |\n|---|---|---|---|---|\n");
	for (int lv = 1; lv < n_levels; lv++) {
		printf("| %.1f |", lv / 5.0);
		for (int refined = 0; refined < 2; refined++)
			for (int l = 0; l < N_LASERS; l++)
				printf(" %.3g / %.3g |", row_median(&rows[l][lv], refined, E_FU),
				       row_median(&rows[l][lv], refined, E_T));
		printf("\n");
	}
	for (int l = 0; l < N_LASERS; l++)
		for (int lv = 0; lv < n_levels; lv++)
			row_free(&rows[l][lv]);
	return 0;
}

/* ------------------------------------------------------------ Fig. 6 --- */

/* 21 to 49 hand poses per plane pose (Section IV-A): 3 to 7 hand
 * orientations of 7 poses each (a start and 2 steps along each of 3
 * directions), 63 to 147 samples over the 3 planes. The 2 steps are 30 mm so
 * that the translations span the 60 mm of Fig. 5's 3 x 20 mm. */
#define FIG6_SIZES 5
#define FIG6_STEPS 2
#define FIG6_STEP_MM 30.0

static int fig6(uint64_t seed0, int trials)
{
	static const double paper_ratio[2][2] = { { 1.0 / 3, 1.0 / 5 }, { 3.0 / 4, 3.0 / 5 } };
	row_stats rows[N_LASERS][FIG6_SIZES];
	size_t n_samples[FIG6_SIZES] = { 0 };
	const lc_synth_noise noise = { 1, 1, 0.05 };
	printf("\n== Fig. 6: relative errors (%%, mean over the trials solved) against the number of samples, noise "
	       "(1 px, 1 mm, 0.05 deg)\n");
	printf("3 planes x 3..7 orientations x (1 + 3 x %d) poses, step %.0f mm, %d trials per size, seeds %llu + 1000 x "
	       "size index + trial (the same for both lasers)\n",
	       FIG6_STEPS, FIG6_STEP_MM, trials, (unsigned long long)(seed0 + 200000));
	for (int l = 0; l < N_LASERS; l++) {
		lc_cell truth;
		if (load_cell(laser_cell[l], &truth) < 0)
			return -1;
		for (int g = 0; g < FIG6_SIZES; g++) {
			lc_plan_shape shape;
			lc_plan_shape_default(&shape);
			shape.groups = 3 + g;
			shape.steps = FIG6_STEPS;
			shape.step_mm = FIG6_STEP_MM;
			row_stats *r = &rows[l][g];
			if (row_init(r, trials) < 0)
				return -1;
			for (int t = 0; t < trials; t++)
				run_trial(&truth, &shape, &noise, seed0 + 200000 + 1000 * (uint64_t)g + (uint64_t)t, r,
					  &n_samples[g]);
		}
	}
	for (int refined = 0; refined < 2; refined++) {
		printf("\nFig. 6 %s: fu and T errors (%%), line / point ratios (the paper's: fu %.2f, T %.2f)\n",
		       refined ? "(right), refinement" : "(left), closed form", paper_ratio[refined][0],
		       paper_ratio[refined][1]);
		printf("| samples | line fu / T | point fu / T | ratio fu / T (mean) | ratio fu / T (median) | line refused | point refused |\n");
		printf("|---|---|---|---|---|---|---|\n");
		for (int g = 0; g < FIG6_SIZES; g++) {
			row_stats *a = &rows[LINE][g], *b = &rows[POINT][g];
			printf("| %zu | %.3g / %.3g | %.3g / %.3g |", n_samples[g], row_mean(a, refined, E_FU),
			       row_mean(a, refined, E_T), row_mean(b, refined, E_FU), row_mean(b, refined, E_T));
			print_ratio(row_mean(a, refined, E_FU), row_mean(b, refined, E_FU));
			printf(" /");
			print_ratio(row_mean(a, refined, E_T), row_mean(b, refined, E_T));
			printf(" |");
			print_ratio(row_median(a, refined, E_FU), row_median(b, refined, E_FU));
			printf(" /");
			print_ratio(row_median(a, refined, E_T), row_median(b, refined, E_T));
			printf(" |");
			for (int l = 0; l < N_LASERS; l++) {
				row_stats *r = &rows[l][g];
				int refused = refined ? r->refused : r->cf_refused;
				printf(" %d/%d", refused, trials);
				if (r->setup_failed)
					printf(" (+%d setup failed)", r->setup_failed);
				printf(" |");
			}
			printf("\n");
		}
	}
	printf("\nFig. 6 seconds per trial (data, closed form, solve):");
	for (int l = 0; l < N_LASERS; l++) {
		printf(" %s", laser_name[l]);
		for (int g = 0; g < FIG6_SIZES; g++)
			printf(" %.2f", rows[l][g].seconds / trials);
	}
	printf("\n");
	for (int l = 0; l < N_LASERS; l++)
		for (int g = 0; g < FIG6_SIZES; g++)
			if (rows[l][g].refused || rows[l][g].setup_failed) {
				printf("  %s, %zu samples, refusals:\n", laser_name[l], n_samples[g]);
				reasons_print(&rows[l][g].why, "    ");
			}
	for (int l = 0; l < N_LASERS; l++)
		for (int g = 0; g < FIG6_SIZES; g++)
			row_free(&rows[l][g]);
	return 0;
}

/* ---------------------------------------------------------- Table II --- */

/* The real-data cell (paper-real: Table I's Test 2 optimum taken as the
 * truth, 1280 x 1024, strong distortion) with its point laser
 * (paper-real-point) and, beside it, the line laser of the same cell: 3
 * planes x 7 orientations x 10 poses = 210 samples, as Tables I (Test 2) and
 * II; the paper's full simulation noise; distortion estimated. */
#define T2_SEEDS 10

typedef struct t2_run {
	lc_cell truth;
	lc_solution *sol;
	int rc;
	size_t samples;
	char why[256];
} t2_run;

/* One 3-vector row: truth, estimate and sigma of each laser (NULL: not a
 * parameter of that laser). */
static void t2_row3(const char *name, const char *unit, const double *tv[N_LASERS], const double *ev[N_LASERS],
		    const double *sv[N_LASERS])
{
	printf("| %s |", name);
	for (int l = 0; l < N_LASERS; l++) {
		if (!tv[l]) {
			printf(" - | - | - |");
			continue;
		}
		printf(" [%.2f, %.2f, %.2f] | [%.2f, %.2f, %.2f] | [%.3g, %.3g, %.3g] |", tv[l][0], tv[l][1], tv[l][2],
		       ev[l][0], ev[l][1], ev[l][2], sv[l][0], sv[l][1], sv[l][2]);
	}
	printf(" %s |\n", unit);
}

/* A cell field and its sigma for both lasers; `point_only`: 1 = a point
 * laser's parameter, -1 = a line laser's, 0 = both. */
#define T2_ROW3(name, unit, field, sigma_field, point_only)                                                  \
	do {                                                                                                  \
		const double *tv_[N_LASERS], *ev_[N_LASERS], *sv_[N_LASERS];                                    \
		for (int l_ = 0; l_ < N_LASERS; l_++) {                                                       \
			const int has_ = (point_only) == 0 || ((point_only) > 0) == (l_ == POINT);              \
			tv_[l_] = has_ ? run[l_].truth.field : NULL;                                             \
			ev_[l_] = run[l_].sol->refined.field;                                                     \
			sv_[l_] = run[l_].sol->sigma.sigma_field;                                                \
		}                                                                                             \
		t2_row3(name, unit, tv_, ev_, sv_);                                                           \
	} while (0)

static void t2_row2(const char *name, const char *unit, const t2_run run[N_LASERS], size_t off_a, size_t off_b)
{
	printf("| %s |", name);
	for (int l = 0; l < N_LASERS; l++) {
		const char *t = (const char *)&run[l].truth.camera, *e = (const char *)&run[l].sol->refined.camera,
			   *s = (const char *)&run[l].sol->sigma;
		double ta = *(const double *)(t + off_a), tb = *(const double *)(t + off_b);
		double ea = *(const double *)(e + off_a), eb = *(const double *)(e + off_b);
		/* lc_camera and lc_cell_sigma list fu fv skew u0 v0 k1 k2 p1 p2 alike */
		size_t so_a = off_a - offsetof(lc_camera, fu), so_b = off_b - offsetof(lc_camera, fu);
		double sa = *(const double *)(s + so_a), sb = *(const double *)(s + so_b);
		if (off_a == off_b)
			printf(" %.4g | %.4g | %.3g |", ta, ea, sa);
		else
			printf(" (%.4g, %.4g) | (%.4g, %.4g) | (%.3g, %.3g) |", ta, tb, ea, eb, sa, sb);
	}
	printf(" %s |\n", unit);
}

static int table2(uint64_t seed0, double level, const char *base)
{
	char cell[N_LASERS][32];
	snprintf(cell[LINE], sizeof cell[LINE], "%s", base);
	snprintf(cell[POINT], sizeof cell[POINT], "%s-point", base);
	const lc_synth_noise noise = { level, level, 0.05 * level };
	t2_run run[N_LASERS];
	lc_plan_shape shape;
	lc_plan_shape_default(&shape);
	shape.groups = 7;
	printf("\n== Table II-style run: %s (and %s's line laser beside it), 3 planes x %d orientations x (1 + %d x %d) "
	       "poses, step %.0f mm, noise %g x (1 px, 1 mm, 0.05 deg), distortion estimated, the paper's estimator, "
	       "from seed %llu (the same data noise for both)\n",
	       cell[POINT], cell[LINE], shape.groups, shape.directions, shape.steps, shape.step_mm, level,
	       (unsigned long long)(seed0 + 300000));
	/* The point laser's run first: at this noise its start can fail, and a
	 * refusal is no table; up to T2_SEEDS consecutive seeds are tried and how
	 * many were refused is printed. The line laser then gets the same seed. */
	uint64_t seed = seed0 + 300000;
	int point_refused = 0;
	for (int k = 0; k < 2; k++) {
		const int l = k == 0 ? POINT : LINE;
		t2_run *r = &run[l];
		memset(r, 0, sizeof *r);
		if (load_cell(cell[l], &r->truth) < 0)
			return -1;
		r->sol = calloc(1, sizeof *r->sol);
		if (!r->sol)
			return -1;
		for (;;) {
			lc_solver_options opt;
			compare_options(&r->truth, 1, 1, &noise, &opt);
			lc_diag diag = { "" };
			memset(r->sol, 0, sizeof *r->sol);
			lc_solver *s = make_solver(&r->truth, &shape, &noise, seed, &opt, &r->samples, &diag);
			if (!s) {
				printf("%s: no data: %s\n", cell[l], diag.msg);
				return -1;
			}
			r->rc = lc_solver_solve(s, r->sol);
			if (r->rc == 0 && !r->sol->converged)
				r->rc = LC_ENOCONV;
			snprintf(r->why, sizeof r->why, "%s", *lc_solver_error(s) ? lc_solver_error(s) : r->sol->failure);
			lc_solver_free(s);
			printf("%s: seed %llu, %zu samples, %s, start %s, spot/stripe RMS %.3g px, %.2f s%s%s\n", cell[l],
			       (unsigned long long)seed, r->samples, r->rc == 0 ? "converged" : "REFUSED", r->sol->start,
			       r->sol->rms_px, r->sol->seconds, r->rc ? ": " : "", r->rc ? r->why : "");
			if (r->rc == 0 || l == LINE || ++point_refused == T2_SEEDS)
				break;
			seed++;
		}
	}
	printf("point laser: %d of %d seeds refused before the one shown\n", point_refused,
	       point_refused + (run[POINT].rc == 0));
	if (run[POINT].rc != 0 || run[LINE].rc != 0) {
		printf("no Table II from %s: a run was refused\n", base);
		for (int l = 0; l < N_LASERS; l++)
			free(run[l].sol);
		return 1;
	}
	printf("\n| parameter | line truth | line estimate | line sigma | point truth | point estimate | point sigma | unit |\n");
	printf("|---|---|---|---|---|---|---|---|\n");
	t2_row2("(fu, fv)", "px", run, offsetof(lc_camera, fu), offsetof(lc_camera, fv));
	t2_row2("skew", "1", run, offsetof(lc_camera, skew), offsetof(lc_camera, skew));
	t2_row2("(u0, v0)", "px", run, offsetof(lc_camera, u0), offsetof(lc_camera, v0));
	t2_row2("(k1, k2)", "1", run, offsetof(lc_camera, k1), offsetof(lc_camera, k2));
	t2_row2("(p1, p2)", "1", run, offsetof(lc_camera, p1), offsetof(lc_camera, p2));
	{
		double zt[N_LASERS][3], ze[N_LASERS][3];
		const double *tv[N_LASERS], *ev[N_LASERS], *sv[N_LASERS];
		for (int l = 0; l < N_LASERS; l++) {
			lc_rot_to_zyx_deg(run[l].truth.camera_in_base.R, zt[l]);
			lc_rot_to_zyx_deg(run[l].sol->refined.camera_in_base.R, ze[l]);
			tv[l] = zt[l], ev[l] = ze[l], sv[l] = run[l].sol->sigma.camera_zyx_deg;
		}
		t2_row3("camera zyx", "deg", tv, ev, sv);
	}
	T2_ROW3("camera T", "mm", camera_in_base.t, camera_t, 0);
	T2_ROW3("laser plane a", "mm", laser_a, laser_a, -1);
	T2_ROW3("laser ray point", "mm", laser_point, laser_point, 1);
	T2_ROW3("laser ray direction", "1", laser_dir, laser_dir, 1);
	for (int p = 0; p < run[LINE].truth.n_planes; p++) {
		char name[32];
		snprintf(name, sizeof name, "plane a%d", p + 1);
		T2_ROW3(name, "mm", plane_a[p], plane_a[p], 0);
	}
	printf("| positioning error, mean over the planes |");
	for (int l = 0; l < N_LASERS; l++) {
		double sum = 0, pred = 0;
		for (int p = 0; p < run[l].truth.n_planes; p++) {
			double mean = NAN, max;
			lc_positioning_error(&run[l].sol->refined, &run[l].truth, p, &mean, &max);
			sum += mean / run[l].truth.n_planes;
			pred += run[l].sol->sigma.positioning_mm[p] / run[l].truth.n_planes;
		}
		printf(" | %.3g | %.3g (predicted) |", sum, pred);
	}
	printf(" mm |\n");
	printf("\nline / point sigma ratios (the paper's Table I Test 2 / Table II: fu 0.24, fv 0.21, T 0.34 / 0.39 / 0.44):"
	       " fu %.2f, fv %.2f, T %.2f / %.2f / %.2f\n",
	       run[LINE].sol->sigma.fu / run[POINT].sol->sigma.fu, run[LINE].sol->sigma.fv / run[POINT].sol->sigma.fv,
	       run[LINE].sol->sigma.camera_t[0] / run[POINT].sol->sigma.camera_t[0],
	       run[LINE].sol->sigma.camera_t[1] / run[POINT].sol->sigma.camera_t[1],
	       run[LINE].sol->sigma.camera_t[2] / run[POINT].sol->sigma.camera_t[2]);
	for (int l = 0; l < N_LASERS; l++)
		free(run[l].sol);
	return 0;
}

int main(void)
{
	lc_log_level = LC_LOG_ERR;
	const uint64_t seed = env_u64("LC_SEED", 20261218);
	const int trials = (int)env_u64("LC_TRIALS", 100);
	const double t2_level = atof(env_str("LC_T2_LEVEL", "1"));
	const char *part = env_str("LC_PART", "all");
	use_eiv = strcmp(env_str("LC_ESTIMATOR", "paper"), "eiv") == 0;
	if (trials < 1) {
		fprintf(stderr, "bench_compare: LC_TRIALS must be >= 1\n");
		return 2;
	}
	const int all = strcmp(part, "all") == 0;
	printf("bench_compare: line versus point laser (paper Section IV), seed %llu (LC_SEED), %d trials per row "
	       "(LC_TRIALS), part %s (LC_PART: fig5, fig6, table2, all), Table II noise level %g (LC_T2_LEVEL); estimator for both lasers: %s (LC_ESTIMATOR: paper, eiv)\n",
	       (unsigned long long)seed, trials, part, t2_level,
	       use_eiv ? "errors-in-variables, told the true noise" : "the paper's (eq. 26)");
	const double t0 = now_s();
	int rc = 0;
	if (rc == 0 && (all || strcmp(part, "fig5") == 0))
		rc = fig5(seed, trials);
	if (rc == 0 && (all || strcmp(part, "fig6") == 0))
		rc = fig6(seed, trials);
	if (rc == 0 && (all || strcmp(part, "table2") == 0))
		rc = table2(seed, t2_level, "paper-real");
	if (rc == 1) /* the point-laser variant of the real-data cell refused: the simulated cell's */
		rc = table2(seed, t2_level, "paper-sim");
	printf("\nbench_compare: %.0f s wall\n", now_s() - t0);
	return rc != 0 ? 1 : 0;
}
