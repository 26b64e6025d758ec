/* Synthetic cells and stripe observations with exact ground truth (paper
 * Section IV-A). The poses come from the planner (src/plan/design.c), the
 * stripes' geometry from the cell model (src/cell/), so that the generator,
 * the planner and the solver share one definition of the cell; this file
 * adds the noise and keeps the truth. */
#include "lasercal/synth.h"

#include "lasercal/dataset.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#define DEG (M_PI / 180.0)

const char *const lc_synth_cell_names[] = { "paper-sim", "paper-real", NULL };

/* -------------------------------------------------------------- cells --- */

static void set_cell_common(lc_cell *c, const double zyx[3], const double t[3], const double la[3],
			    int n_planes, const double (*planes)[3])
{
	lc_rot_from_zyx_deg(zyx, c->camera_in_base.R);
	memcpy(c->camera_in_base.t, t, sizeof c->camera_in_base.t);
	memcpy(c->laser_a, la, sizeof c->laser_a);
	c->n_planes = n_planes;
	for (int p = 0; p < n_planes; p++)
		memcpy(c->plane_a[p], planes[p], sizeof c->plane_a[p]);
}

int lc_synth_cell(const char *name, lc_cell *truth)
{
	if (!name || !truth)
		return LC_EINVAL;
	memset(truth, 0, sizeof *truth);
	if (strcmp(name, "paper-sim") == 0) {
		static const double zyx[3] = { -90, -10, -170 }, t[3] = { 510, 151, 430 };
		static const double la[3] = { 8.73, 17.48, 43.65 };
		static const double planes[3][3] = { { 48.68, 31.47, -153.81 },
						     { 152.41, 138.34, -163.92 },
						     { -4.0, 8.40, 29.80 } };
		lc_camera *k = &truth->camera;
		k->width = 640;
		k->height = 480;
		k->fu = k->fv = 1000;
		k->u0 = 320;
		k->v0 = 240;
		set_cell_common(truth, zyx, t, la, 3, planes);
		return 0;
	}
	if (strcmp(name, "paper-real") == 0) {
		/* Table I, Test 2 (the paper's 210-sample optimum), taken as the truth.
		 * The geometry is used unchanged: all three planes are 200-400 mm in
		 * front of the camera and the distortion stays monotonic over the
		 * whole 1280x1024 image (checked in tests/unit/test_synth.c). The paper
		 * imaged 640x480 with the principal point at (228, 198), 92 px left of
		 * and 42 px above the centre; the 1280x1024 image keeps that offset. */
		static const double zyx[3] = { 152.73, -21.41, -152.88 };
		static const double t[3] = { 841.62, 136.90, -8.68 };
		static const double la[3] = { -3.37, 13.87, 41.75 };
		static const double planes[3][3] = { { -0.61, -3.84, -182.44 },
						     { 10.45, -45.10, -231.95 },
						     { 46.81, 31.64, -325.02 } };
		lc_camera *k = &truth->camera;
		k->width = 1280;
		k->height = 1024;
		k->fu = 1277.02;
		k->fv = 1284.02;
		k->skew = -0.0287;
		k->u0 = 640 - 92;
		k->v0 = 512 - 42;
		k->k1 = 0.5104;
		k->k2 = 0.2931;
		k->p1 = -0.0352;
		k->p2 = -0.0431;
		set_cell_common(truth, zyx, t, la, 3, planes);
		return 0;
	}
	return LC_EINVAL;
}

/* --------------------------------------------------------------- plan --- */

void lc_synth_free(lc_synth_set *set)
{
	if (!set)
		return;
	for (size_t i = 0; set->samples && i < set->n; i++)
		free(set->samples[i].points);
	free(set->samples);
	free(set->truth);
	memset(set, 0, sizeof *set);
}

int lc_synth_from_poses(const lc_sample *poses, size_t n, lc_synth_set *out, lc_diag *diag)
{
	memset(out, 0, sizeof *out);
	lc_sample *s = malloc((n ? n : 1) * sizeof *s);
	lc_rigid *t = malloc((n ? n : 1) * sizeof *t);
	if (!s || !t) {
		free(s);
		free(t);
		return lc_fail(diag, LC_ENOMEM, "out of memory for %zu samples", n);
	}
	for (size_t i = 0; i < n; i++) {
		s[i] = poses[i];
		s[i].points = NULL; /* the observation is made here */
		s[i].n_points = 0;
		s[i].has_points = 0;
		s[i].image = s[i].background = NULL;
		t[i] = poses[i].hand;
	}
	out->samples = s;
	out->truth = t;
	out->n = n;
	return 0;
}

int lc_synth_plan(const lc_cell *truth, const lc_plan_shape *shape, lc_synth_set *out, lc_diag *diag)
{
	memset(out, 0, sizeof *out);
	lc_plan plan = { 0 };
	LC_TRY(lc_plan_design(truth, shape, &plan, diag));
	int rc = lc_synth_from_poses(plan.poses, plan.n, out, diag);
	lc_plan_free(&plan);
	return rc;
}

/* ------------------------------------------------------------ observe --- */

static void rot_x(double a, double R[9])
{
	double c = cos(a), s = sin(a), T[9] = { 1, 0, 0, 0, c, -s, 0, s, c };
	memcpy(R, T, sizeof T);
}

static void rot_y(double a, double R[9])
{
	double c = cos(a), s = sin(a), T[9] = { c, 0, s, 0, 1, 0, -s, 0, c };
	memcpy(R, T, sizeof T);
}

static void rot_z(double a, double R[9])
{
	double c = cos(a), s = sin(a), T[9] = { c, -s, 0, s, c, 0, 0, 0, 1 };
	memcpy(R, T, sizeof T);
}

int lc_synth_observe(const lc_cell *truth, lc_synth_set *set, int points_per_stripe, const lc_synth_noise *noise,
		     uint64_t seed, lc_diag *diag)
{
	static const lc_synth_noise none = { 0, 0, 0 };
	if (!noise)
		noise = &none;
	if (points_per_stripe < 1 || points_per_stripe > 100000)
		return lc_fail(diag, LC_EINVAL, "points per stripe %d: must be 1..100000",
			       points_per_stripe);
	if (!(noise->image_px >= 0) || !(noise->hand_mm >= 0) || !(noise->hand_deg >= 0))
		return lc_fail(diag, LC_EINVAL, "noise sigmas must be >= 0");
	lc_rng rng;
	lc_rng_seed(&rng, seed);
	const int L = points_per_stripe;
	for (size_t i = 0; i < set->n; i++) {
		lc_sample *x = &set->samples[i];
		lc_rigid *tr = &set->truth[i];
		if (x->plane < 0 || x->plane >= truth->n_planes)
			return lc_fail(diag, LC_EINVAL, "sample %zu: plane %d not in the cell", i, x->plane);
		/* Draw all six pose errors even at zero sigma, so that a seed gives
		 * the same error directions at every noise level. */
		double e[6];
		for (int j = 0; j < 6; j++)
			e[j] = lc_rng_gauss(&rng);
		double Rx[9], Ry[9], Rz[9], dR[9];
		rot_x(e[3] * noise->hand_deg * DEG, Rx);
		rot_y(e[4] * noise->hand_deg * DEG, Ry);
		rot_z(e[5] * noise->hand_deg * DEG, Rz);
		lc_mat3_mul(Rx, Ry, dR);
		lc_mat3_mul(dR, Rz, dR);
		lc_mat3_mul(x->hand.R, dR, tr->R);
		for (int j = 0; j < 3; j++)
			tr->t[j] = x->hand.t[j] + e[j] * noise->hand_mm;

		double *uv = malloc(sizeof *uv * 2 * (size_t)L);
		if (!uv)
			return lc_fail(diag, LC_ENOMEM, "out of memory");
		int rc = lc_stripe_image_points(truth, x->plane, tr->R, tr->t, LC_VIEW_MARGIN_PX, L, uv);
		if (rc < 0) {
			free(uv);
			if (rc == LC_EDEGENERATE)
				return lc_fail(diag, rc, "sample %zu: the stripe is not in view", i);
			return lc_fail(diag, rc, "sample %zu: projection failed inside the view", i);
		}
		for (int j = 0; j < 2 * L; j++)
			uv[j] += noise->image_px * lc_rng_gauss(&rng);
		free(x->points);
		x->points = uv;
		x->n_points = (size_t)L;
		x->has_points = 1;
	}
	return 0;
}

int lc_synth_write_dataset(const char *dir, const lc_cell *cell, const lc_sample *s, size_t n, lc_diag *diag)
{
	lc_dataset_writer *w;
	LC_TRY(lc_dataset_writer_open(dir, cell->camera.width, cell->camera.height, &w, diag));
	int rc = 0;
	for (size_t i = 0; i < n && rc == 0; i++)
		rc = lc_dataset_writer_append(w, &s[i], diag);
	int rc2 = lc_dataset_writer_close(w);
	if (rc == 0 && rc2 < 0)
		rc = lc_fail(diag, rc2, "%s/dataset.yaml: closing failed", dir);
	return rc;
}
