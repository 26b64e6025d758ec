/* Unit tests of the closed form (src/solver/closed_form.cpp), the plumb line
 * (src/solver/plumb_line.cpp) and the C API around them (src/solver/shim.cpp),
 * on synthetic data from src/sim/synth.c, through include/lasercal/solver.h only.
 * Noisy cases use fixed seeds derived from one base seed, printed; LC_SEED=N
 * replays with another. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "lasercal/model.h"
#include "lasercal/solver.h"
#include "lasercal/synth.h"

#include "test_util.h"

static uint64_t base_seed = 20261213;

/* ------------------------------------------------------------ data --- */

/* Changes the plan before the stripes are observed (may drop samples). */
typedef void (*plan_edit)(lc_sample *s, size_t *n);

typedef struct dataset {
	lc_cell truth;
	lc_synth_set set;
} dataset;

static void dataset_make(const char *cell, int keep_distortion, double step_mm,
			 const lc_synth_noise *noise, uint64_t seed, plan_edit edit, dataset *d)
{
	assert_int_equal(lc_synth_cell(cell, &d->truth), 0);
	if (!keep_distortion) {
		lc_camera *k = &d->truth.camera;
		k->k1 = k->k2 = k->p1 = k->p2 = 0;
	}
	lc_plan_shape po;
	lc_plan_shape_default(&po);
	po.step_mm = step_mm;
	lc_diag diag = { "" };
	if (lc_synth_plan(&d->truth, &po, &d->set, &diag) < 0)
		fail_msg("lc_synth_plan: %s", diag.msg);
	if (edit)
		edit(d->set.samples, &d->set.n);
	lc_synth_noise none = { 0, 0, 0 };
	if (lc_synth_observe(&d->truth, &d->set, LC_SYNTH_POINTS_PER_STRIPE, noise ? noise : &none, seed,
			     &diag) < 0)
		fail_msg("lc_synth_observe: %s", diag.msg);
}

static lc_solver *solver_for(const dataset *d, int estimate_distortion)
{
	lc_solver_options opt;
	lc_solver_options_default(&opt);
	opt.image_width = d->truth.camera.width;
	opt.image_height = d->truth.camera.height;
	opt.estimate_distortion = estimate_distortion;
	lc_solver *s = lc_solver_create(&opt);
	assert_non_null(s);
	for (size_t i = 0; i < d->set.n; i++) {
		int rc = lc_solver_add_sample(s, &d->set.samples[i]);
		if (rc < 0)
			fail_msg("add_sample %zu: %s", i, lc_solver_error(s));
	}
	return s;
}

/* ---------------------------------------------------- comparisons --- */

static double rel3(const double a[3], const double b[3])
{
	double d = 0, n = 0;
	for (int i = 0; i < 3; i++) {
		d += (a[i] - b[i]) * (a[i] - b[i]);
		n += b[i] * b[i];
	}
	return sqrt(d / n);
}

static double frobenius_diff(const double A[9], const double B[9])
{
	double d = 0;
	for (int i = 0; i < 9; i++)
		d += (A[i] - B[i]) * (A[i] - B[i]);
	return sqrt(d);
}

/* Errors of an estimate against the truth; relative unless named _px/_mm. */
typedef struct errors {
	double fu, fv, pp, pp_px, t, t_mm, R, laser, plane, plane_mm;
} errors;

static errors compare(const lc_cell *est, const lc_cell *truth)
{
	const lc_camera *e = &est->camera, *t = &truth->camera;
	errors x;
	x.fu = fabs(e->fu / t->fu - 1);
	x.fv = fabs(e->fv / t->fv - 1);
	x.pp_px = hypot(e->u0 - t->u0, e->v0 - t->v0);
	x.pp = fmax(fabs(e->u0 / t->u0 - 1), fabs(e->v0 / t->v0 - 1));
	x.t = rel3(est->camera_in_base.t, truth->camera_in_base.t);
	double d[3];
	for (int i = 0; i < 3; i++)
		d[i] = est->camera_in_base.t[i] - truth->camera_in_base.t[i];
	x.t_mm = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
	x.R = frobenius_diff(est->camera_in_base.R, truth->camera_in_base.R);
	x.laser = rel3(est->laser_a, truth->laser_a);
	x.plane = x.plane_mm = 0;
	for (int p = 0; p < truth->n_planes; p++) {
		x.plane = fmax(x.plane, rel3(est->plane_a[p], truth->plane_a[p]));
		x.plane_mm = fmax(x.plane_mm, rel3(est->plane_a[p], truth->plane_a[p]) *
						      sqrt(truth->plane_a[p][0] * truth->plane_a[p][0] +
							   truth->plane_a[p][1] * truth->plane_a[p][1] +
							   truth->plane_a[p][2] * truth->plane_a[p][2]));
	}
	return x;
}

/* ----------------------------------------------------- accuracy --- */

typedef struct accuracy_case {
	const char *cell;
	int keep_distortion;   /* 0: the cell's distortion set to 0 */
	double step_mm;
	lc_synth_noise noise;
	int constrained;
	int plumb;             /* opt.estimate_distortion: plumb line before the closed form */
	errors tol;            /* fu fv pp (pp_px unused) t (t_mm unused) R laser plane, and
				* plane_mm instead of plane when > 0 (a plane through the
				* base origin has no relative error) */
	double k1_tol;         /* |k1 - true k1|, when plumb */
	uint64_t seed_offset;
} accuracy_case;

static void test_accuracy(void **state)
{
	const accuracy_case *c = *state;
	uint64_t seed = base_seed + c->seed_offset;
	dataset d;
	dataset_make(c->cell, c->keep_distortion, c->step_mm, &c->noise, seed, NULL, &d);
	lc_solver *s = solver_for(&d, c->plumb);
	lc_cell est;
	int rc = lc_solver_closed_form(s, c->constrained, &est);
	if (rc < 0)
		fail_msg("closed form: %s (%d)", lc_solver_error(s), rc);
	errors e = compare(&est, &d.truth);
	printf("    %s %s, noise %g px %g mm %g deg, %g mm steps, seed %llu\n", c->cell,
	       c->constrained ? "constrained" : "full", c->noise.image_px, c->noise.hand_mm,
	       c->noise.hand_deg, c->step_mm, (unsigned long long)seed);
	printf("    fu %.3f (rel %.2e) fv %.3f (rel %.2e) skew %.4f pp (%.2f, %.2f) off %.3g px\n",
	       est.camera.fu, e.fu, est.camera.fv, e.fv, est.camera.skew, est.camera.u0,
	       est.camera.v0, e.pp_px);
	printf("    t_BC off %.3g mm (rel %.2e), R_BC Frobenius %.2e, laser_a rel %.2e, planes rel <= %.2e (<= %.3g mm)",
	       e.t_mm, e.t, e.R, e.laser, e.plane, e.plane_mm);
	if (c->plumb)
		printf(", k1 %.4f k2 %.4f (true %.4f %.4f)", est.camera.k1, est.camera.k2,
		       d.truth.camera.k1, d.truth.camera.k2);
	printf("\n");

	assert_int_equal(est.camera.width, d.truth.camera.width);
	assert_int_equal(est.camera.height, d.truth.camera.height);
	assert_int_equal(est.n_planes, d.truth.n_planes);
	assert_true(lc_rot_orthonormality_error(est.camera_in_base.R) < 1e-9);
	assert_true(e.fu <= c->tol.fu);
	assert_true(e.fv <= c->tol.fv);
	assert_true(e.pp <= c->tol.pp);
	assert_true(e.t <= c->tol.t);
	assert_true(e.R <= c->tol.R);
	assert_true(e.laser <= c->tol.laser);
	if (c->tol.plane_mm > 0)
		assert_true(e.plane_mm <= c->tol.plane_mm);
	else
		assert_true(e.plane <= c->tol.plane);
	if (c->constrained) {
		/* principal point at the image centre, fu = fv, no skew: by construction */
		assert_true(fabs(est.camera.u0 - 0.5 * d.truth.camera.width) < 1e-9);
		assert_true(fabs(est.camera.v0 - 0.5 * d.truth.camera.height) < 1e-9);
		assert_true(fabs(est.camera.fu - est.camera.fv) < 1e-9 * est.camera.fu);
		assert_true(fabs(est.camera.skew) < 1e-12);
	}
	if (c->plumb)
		assert_true(fabs(est.camera.k1 - d.truth.camera.k1) <= c->k1_tol);
	assert_true(est.camera.p1 == 0 && est.camera.p2 == 0);
	lc_solver_free(s);
	lc_synth_free(&d.set);
}

#define EXACT { 1e-6, 1e-6, 1e-6, 0, 1e-6, 0, 1e-6, 1e-6, 1e-6, 0 }
#define HARD_NOISE { 0.1, 0.02, 0.005 }

static const accuracy_case acc_sim_full = { "paper-sim", 0, 20, { 0, 0, 0 }, 0, 0, EXACT, 0, 0 };
/* paper-sim has fu = fv, no skew and the principal point at the centre: the
 * constrained model is exact there too. */
static const accuracy_case acc_sim_constrained = { "paper-sim", 0, 20, { 0, 0, 0 }, 1, 0, EXACT, 0, 0 };
/* The plumb line finds no curvature in straight stripes: still exact. */
static const accuracy_case acc_sim_plumb = { "paper-sim", 0, 20, { 0, 0, 0 }, 0, 1, EXACT, 1e-6, 0 };
static const accuracy_case acc_real_full = { "paper-real", 0, 20, { 0, 0, 0 }, 0, 0, EXACT, 0, 0 };
/* Strong distortion (k1 0.51, k2 0.29, p1 p2 ~0.04 about a principal point
 * 100 px off centre): plumb line about the image centre, then the closed form.
 * Measured: full fu 3.2 %, pp 35 px, t_BC 2.4 mm; constrained fu 3.4 %,
 * t_BC 33 mm. */
static const accuracy_case acc_real_plumb_full = {
	"paper-real", 1, 20, { 0, 0, 0 }, 0, 1, { 0.08, 0.08, 0.15, 0, 0.03, 0, 0.1, 0.03, 0.05, 0 }, 0.3, 0
};
static const accuracy_case acc_real_plumb_constrained = {
	"paper-real", 1, 20, { 0, 0, 0 }, 1, 1, { 0.08, 0.08, 0.25, 0, 0.08, 0, 0.3, 0.15, 0.3, 0 }, 0.3, 0
};
/* The hard case: plane poses 10-17 deg apart, 12 mm steps, low noise. The
 * constrained model cannot represent this camera's skew and off-centre
 * principal point, so a few % in fu and tens of mm in t_BC is what it can do.
 * Worst of 100 seeds: constrained fu 1.1 %, t_BC 27 mm; full fu 0.7 %,
 * pp 24 px, t_BC 4.4 mm; constrained + plumb line fu 3.9 %, t_BC 34 mm. */
static const accuracy_case acc_hard_constrained = {
	"paper-real", 0, 12, HARD_NOISE, 1, 0, { 0.05, 0.05, 0.25, 0, 0.08, 0, 0.3, 0.15, 0.3, 0 }, 0, 1
};
static const accuracy_case acc_hard_full = {
	"paper-real", 0, 12, HARD_NOISE, 0, 0, { 0.02, 0.02, 0.1, 0, 0.01, 0, 0.05, 0.02, 0.06, 0 }, 0, 1
};
static const accuracy_case acc_hard_plumb_constrained = {
	"paper-real", 1, 12, HARD_NOISE, 1, 1, { 0.08, 0.08, 0.25, 0, 0.08, 0, 0.3, 0.15, 0.3, 0 }, 0.3, 2
};

/* The paper's noise (Section IV-A: 1 px, 1 mm, 0.05 deg), 20 mm steps: no
 * refusal and a usable start. Worst of 100 seeds: full fu 12 %, pp 144 px,
 * t_BC 66 mm, planes 67 mm; constrained fu 1.5 %, t_BC 8 mm, planes 69 mm (a
 * small tilt of a plane moves its foot point a far from the stripes). */
#define PAPER_NOISE { 1, 1, 0.05 }
static const accuracy_case acc_paper_noise_full = {
	"paper-sim", 0, 20, PAPER_NOISE, 0, 0, { 0.25, 0.25, 1.0, 0, 0.2, 0, 0.3, 0.25, 0, 120 }, 0, 3
};
static const accuracy_case acc_paper_noise_constrained = {
	"paper-sim", 0, 20, PAPER_NOISE, 1, 0, { 0.05, 0.05, 1e-9, 0, 0.04, 0, 0.1, 0.2, 0, 120 }, 0, 3
};

/* ------------------------------------------------------ refusals --- */

static void drop_where(lc_sample *s, size_t *n, int (*drop)(const lc_sample *))
{
	size_t k = 0;
	for (size_t i = 0; i < *n; i++)
		if (!drop(&s[i]))
			s[k++] = s[i];
	*n = k;
}

static int not_plane0(const lc_sample *x) { return x->plane != 0; }
static int group0_direction2(const lc_sample *x) { return x->group == 0 && x->direction == 2; }
static int group4_start(const lc_sample *x) { return x->group == 4 && x->direction < 0; }

static int plane2(const lc_sample *x) { return x->plane == 2; }
static int plane1_not_group3(const lc_sample *x) { return x->plane == 1 && x->group != 3; }

static void one_plane(lc_sample *s, size_t *n) { drop_where(s, n, not_plane0); }
static void two_planes(lc_sample *s, size_t *n) { drop_where(s, n, plane2); }
static void one_group_on_plane1(lc_sample *s, size_t *n) { drop_where(s, n, plane1_not_group3); }

/* Group 5 (plane 1) is also used on plane 2 (by renumbering group 6). */
static void group_on_two_planes(lc_sample *s, size_t *n)
{
	for (size_t i = 0; i < *n; i++)
		if (s[i].group == 6)
			s[i].group = 5;
}
static void two_directions(lc_sample *s, size_t *n) { drop_where(s, n, group0_direction2); }
static int direction2(const lc_sample *x) { return x->direction == 2; }
static void two_directions_everywhere(lc_sample *s, size_t *n) { drop_where(s, n, direction2); }
static void no_start(lc_sample *s, size_t *n) { drop_where(s, n, group4_start); }

/* Every group of a plane repeats the poses of the plane's first group (same
 * rotation), shifted by 5 mm per group along that group's first direction:
 * all stripes on the plane are parallel in 3D. */
static void one_rotation_per_plane(lc_sample *s, size_t *n)
{
	for (size_t i = 0; i < *n; i++) {
		const lc_sample *first = NULL, *twin = NULL, *step1 = NULL;
		for (size_t j = 0; j < *n && !first; j++)
			if (s[j].plane == s[i].plane)
				first = &s[j];
		int m = s[i].group - first->group;
		if (m == 0)
			continue;
		for (size_t j = 0; j < *n; j++) {
			if (s[j].group != first->group)
				continue;
			if (s[j].direction == s[i].direction && s[j].step == s[i].step)
				twin = &s[j];
			if (s[j].direction == 0 && s[j].step == 1)
				step1 = &s[j];
		}
		assert_non_null(twin);
		assert_non_null(step1);
		double k[3], len = 0;
		for (int a = 0; a < 3; a++) {
			k[a] = step1->hand.t[a] - first->hand.t[a];
			len += k[a] * k[a];
		}
		memcpy(s[i].hand.R, twin->hand.R, sizeof s[i].hand.R);
		for (int a = 0; a < 3; a++)
			s[i].hand.t[a] = twin->hand.t[a] + 5.0 * m * k[a] / sqrt(len);
	}
}

/* Group 7's first step along direction 1 does not move. */
static void zero_step(lc_sample *s, size_t *n)
{
	const lc_sample *start = NULL;
	for (size_t i = 0; i < *n; i++)
		if (s[i].group == 7 && s[i].direction < 0)
			start = &s[i];
	assert_non_null(start);
	for (size_t i = 0; i < *n; i++)
		if (s[i].group == 7 && s[i].direction == 1 && s[i].step == 1)
			memcpy(s[i].hand.t, start->hand.t, sizeof s[i].hand.t);
}

typedef struct refusal_case {
	plan_edit edit;
	const char *says[3];  /* substrings of the message; NULL-terminated */
	int code;             /* 0 = LC_EDEGENERATE */
} refusal_case;

static const refusal_case ref_one_plane = { .edit = one_plane, .says = { "one plane pose only" } };
static const refusal_case ref_parallel = { .edit = one_rotation_per_plane,
					   .says = { "all stripes parallel", "plane 0" } };
/* With every group's translations along two directions no group can serve
 * the start; the message says what would fix it. */
static const refusal_case ref_directions = {
	.edit = two_directions_everywhere,
	.says = { "fewer than three independent translation directions", "group 0", "record poses moved along a third" }
};
static const refusal_case ref_group_twice = { .edit = group_on_two_planes,
					      .says = { "group 5 appears on planes 1 and 2" },
					      .code = LC_EINVAL };

/* Each refusal noise-free and at the hard case's noise: the checks must not
 * depend on exact data. */
static void test_refusal(void **state)
{
	const refusal_case *c = *state;
	const lc_synth_noise levels[2] = { { 0, 0, 0 }, HARD_NOISE };
	for (int l = 0; l < 2; l++) {
		dataset d;
		dataset_make("paper-sim", 0, 20, &levels[l], base_seed + 10, c->edit, &d);
		lc_solver *s = solver_for(&d, 0);
		for (int constrained = 0; constrained < 2; constrained++) {
			lc_cell est;
			int rc = lc_solver_closed_form(s, constrained, &est);
			printf("    %s, noise %g px: %d \"%s\"\n", constrained ? "constrained" : "full",
			       levels[l].image_px, rc, lc_solver_error(s));
			assert_int_equal(rc, c->code ? c->code : LC_EDEGENERATE);
			for (int i = 0; i < 3 && c->says[i]; i++)
				if (!strstr(lc_solver_error(s), c->says[i]))
					fail_msg("message lacks \"%s\"", c->says[i]);
		}
		lc_solver_free(s);
		lc_synth_free(&d.set);
	}
}

/* Groups or planes the start cannot use are left out of it (issue 15): the
 * closed form does without them, exactly on noise-free data, and at the hard
 * case's noise still gives a start. A plane left with one group is fitted
 * from the laser planes afterwards (lc_solver_closed_form completes it). */
typedef struct left_out_case {
	plan_edit edit;
	int full_refuses;      /* the full variant then has under 8 groups */
} left_out_case;
static const left_out_case lo_directions = { two_directions, 0 };  /* group 0: two directions */
static const left_out_case lo_zero = { zero_step, 0 };             /* group 7: a step that does not move */
static const left_out_case lo_no_start = { no_start, 0 };          /* group 4: no start pose */
static const left_out_case lo_one_group = { one_group_on_plane1, 1 };  /* plane 1: group 3 only */

static void test_left_out(void **state)
{
	const left_out_case *c = *state;
	const lc_synth_noise levels[2] = { { 0, 0, 0 }, HARD_NOISE };
	for (int l = 0; l < 2; l++) {
		dataset d;
		dataset_make("paper-sim", 0, 20, &levels[l], base_seed + 10, c->edit, &d);
		lc_solver *s = solver_for(&d, 0);
		for (int constrained = 0; constrained < 2; constrained++) {
			lc_cell est;
			int rc = lc_solver_closed_form(s, constrained, &est);
			printf("    %s, noise %g px: %d \"%s\"\n", constrained ? "constrained" : "full", levels[l].image_px, rc,
			       lc_solver_error(s));
			if (c->full_refuses && !constrained) {
				assert_int_equal(rc, LC_EDEGENERATE);
				assert_non_null(strstr(lc_solver_error(s), "needs 8"));
				continue;
			}
			assert_int_equal(rc, 0);
			assert_int_equal(est.n_planes, 3);
			errors e = compare(&est, &d.truth);
			printf("      fu rel %.2e, t_BC %.2e mm, R_BC %.2e, laser rel %.2e, planes rel %.2e\n", e.fu, e.t_mm, e.R,
			       e.laser, e.plane);
			if (l == 0)
				assert_true(e.fu < 1e-6 && e.t < 1e-6 && e.R < 1e-6 && e.laser < 1e-6 && e.plane < 1e-6);
		}
		lc_solver_free(s);
		lc_synth_free(&d.set);
	}
}

/* Two planes x three groups give six vanishing directions: too few for the
 * full closed form (8 unknowns), enough for the constrained one (4), which is
 * exact on paper-sim's camera. */
static void test_two_planes(void **state)
{
	(void)state;
	dataset d;
	dataset_make("paper-sim", 0, 20, NULL, base_seed, two_planes, &d);
	lc_solver *s = solver_for(&d, 0);
	lc_cell est;
	int rc = lc_solver_closed_form(s, 0, &est);
	printf("    full: %d \"%s\"\n", rc, lc_solver_error(s));
	assert_int_equal(rc, LC_EDEGENERATE);
	assert_non_null(strstr(lc_solver_error(s), "needs 8"));
	rc = lc_solver_closed_form(s, 1, &est);
	if (rc < 0)
		fail_msg("constrained: %s", lc_solver_error(s));
	d.truth.n_planes = 2;
	errors e = compare(&est, &d.truth);
	printf("    constrained: fu rel %.2e, t_BC %.2e mm, R_BC %.2e, laser rel %.2e, planes rel %.2e\n",
	       e.fu, e.t_mm, e.R, e.laser, e.plane);
	assert_int_equal(est.n_planes, 2);
	assert_true(e.fu < 1e-6 && e.t < 1e-6 && e.R < 1e-6 && e.laser < 1e-6 && e.plane < 1e-6);
	lc_solver_free(s);
	lc_synth_free(&d.set);
}

/* --------------------------------------------------- the C API --- */

static void test_add_sample_validation(void **state)
{
	(void)state;
	lc_solver *s = lc_solver_create(NULL);
	assert_non_null(s);
	double R[9] = { 1, 0, 0, 0, 1, 0, 0, 0, 1 }, t[3] = { 1, 2, 3 }, uv[6] = { 1, 2, 3, 4, 5, 6 };
	lc_sample good = { .plane = 0, .group = 0, .direction = -1, .step = 0, .points = uv, .n_points = 3 };
	memcpy(good.hand.R, R, sizeof R);
	memcpy(good.hand.t, t, sizeof t);
	assert_int_equal(lc_solver_add_sample(s, &good), 0);

	static const struct {
		const char *desc, *says;
	} cases[] = {
		{ "NaN in hand_t", "non-finite" },     { "infinite stripe point", "not finite" },
		{ "non-orthonormal hand_R", "rotation" }, { "reflection as hand_R", "rotation" },
		{ "plane 16", "plane 16" },            { "negative plane", "plane -1" },
		{ "one point", "at least 2" },         { "NULL points", "NULL" },
	};
	for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
		lc_sample x = good;
		double uv2[6];
		memcpy(uv2, uv, sizeof uv);
		x.points = uv2;
		switch (i) {
		case 0: x.hand.t[1] = NAN; break;
		case 1: uv2[3] = INFINITY; break;
		case 2: x.hand.R[1] = 1e-3; break;
		case 3: x.hand.R[8] = -1; break;
		case 4: x.plane = LC_MAX_PLANES; break;
		case 5: x.plane = -1; break;
		case 6: x.n_points = 1; break;
		case 7: x.points = NULL; break;
		}
		int rc = lc_solver_add_sample(s, &x);
		printf("    %s: %d \"%s\"\n", cases[i].desc, rc, lc_solver_error(s));
		assert_int_equal(rc, LC_EINVAL);
		assert_non_null(strstr(lc_solver_error(s), cases[i].says));
	}
	assert_int_equal(lc_solver_add_sample(s, NULL), LC_EINVAL);
	assert_int_equal(lc_solver_add_sample(NULL, &good), LC_EINVAL);

	/* one sample is far from enough: refused, not crashed */
	lc_cell out;
	assert_int_equal(lc_solver_closed_form(s, 0, &out), LC_EDEGENERATE);
	printf("    one sample: \"%s\"\n", lc_solver_error(s));
	lc_solver_free(s);

	s = lc_solver_create(NULL);
	assert_int_equal(lc_solver_closed_form(s, 0, &out), LC_EINVAL);
	assert_int_equal(lc_solver_closed_form(s, 0, NULL), LC_EINVAL);
	assert_int_equal(lc_solver_closed_form(NULL, 0, &out), LC_EINVAL);
	assert_non_null(lc_solver_error(NULL));
	lc_solver_free(s);
	lc_solver_free(NULL);
}

static void test_options_default(void **state)
{
	(void)state;
	lc_solver_options o;
	memset(&o, 0x5a, sizeof o);
	lc_solver_options_default(&o);
	assert_int_equal(o.max_iterations, 100);
	assert_int_equal(o.estimate_distortion, 1);
	assert_int_equal(o.compute_covariance, 1);
	assert_int_equal(o.threads, 1);
	assert_int_equal(o.closed_form_only, 0);
	assert_int_equal(o.full_closed_form_only, 0);
	assert_int_equal(o.verbose, 0);
	assert_int_equal(o.image_width, 0);
	/* issue 15: the hand noise estimated, the samples tested, by default */
	assert_int_equal(o.estimate_hand_sigma, 1);
	assert_int_equal(o.reject_outliers, 1);
	assert_true(o.max_reject_fraction == 0.2);
}

int main(void)
{
	base_seed = seed_from_env(base_seed);
	printf("test_closed_form: base seed %llu (LC_SEED=N to replay another)\n",
	       (unsigned long long)base_seed);
	const struct CMUnitTest tests[] = {
		CASE("full: paper-sim, noise-free, no distortion: all parameters to 1e-6", test_accuracy,
		     (void *)&acc_sim_full),
		CASE("constrained: paper-sim (its camera fits the constraints): all to 1e-6", test_accuracy,
		     (void *)&acc_sim_constrained),
		CASE("full + plumb line: paper-sim, straight stripes: still 1e-6, k1 ~ 0", test_accuracy,
		     (void *)&acc_sim_plumb),
		CASE("full: paper-real with distortion 0, noise-free: all to 1e-6", test_accuracy,
		     (void *)&acc_real_full),
		CASE("full + plumb line: paper-real, noise-free, k1 0.51: lands near", test_accuracy,
		     (void *)&acc_real_plumb_full),
		CASE("constrained + plumb line: paper-real, noise-free, k1 0.51: lands near", test_accuracy,
		     (void *)&acc_real_plumb_constrained),
		CASE("constrained: hard case (paper-real, 0.1 px 0.02 mm 0.005 deg, 12 mm steps)",
		     test_accuracy, (void *)&acc_hard_constrained),
		CASE("full: the same hard case", test_accuracy, (void *)&acc_hard_full),
		CASE("constrained + plumb line: the hard case with distortion", test_accuracy,
		     (void *)&acc_hard_plumb_constrained),
		CASE("full: paper-sim at the paper's noise (1 px, 1 mm, 0.05 deg)", test_accuracy,
		     (void *)&acc_paper_noise_full),
		CASE("constrained: paper-sim at the paper's noise", test_accuracy,
		     (void *)&acc_paper_noise_constrained),
		CASE("refuses: one plane pose only", test_refusal, (void *)&ref_one_plane),
		CASE("refuses: all stripes parallel (groups of a plane share one rotation)", test_refusal,
		     (void *)&ref_parallel),
		CASE("refuses: fewer than three independent translation directions in every group", test_refusal,
		     (void *)&ref_directions),
		CASE("leaves out of the start: a group with two translation directions", test_left_out,
		     (void *)&lo_directions),
		CASE("leaves out of the start: nothing, a zero-length step is a pose like any", test_left_out,
		     (void *)&lo_zero),
		CASE("leaves out of the start: nothing, a missing start pose is not needed", test_left_out,
		     (void *)&lo_no_start),
		CASE("leaves out of the start: a plane with one group (fitted from the laser planes)", test_left_out,
		     (void *)&lo_one_group),
		CASE("refuses (EINVAL): a group on two planes", test_refusal, (void *)&ref_group_twice),
		CASE("two planes: full refuses, constrained recovers paper-sim exactly", test_two_planes, NULL),
		CASE("add_sample validates its input; closed form without data", test_add_sample_validation,
		     NULL),
		CASE("lc_solver_options_default", test_options_default, NULL),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
