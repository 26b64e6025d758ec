/* The 27 contract parameters of a cell as one vector (fu fv skew u0 v0 k1 k2
 * p1 p2, camera zyx deg, camera t, laser a, 3 plane a), its sigmas the same
 * way, for tests comparing estimates, truths and sigmas parameter by
 * parameter. */
#ifndef LASERCAL_TEST_CELL_PARAMS_H
#define LASERCAL_TEST_CELL_PARAMS_H

#include <math.h>
#include <string.h>

#include "lasercal/model.h"
#include "lasercal/solver.h"

#define N_PAR 27 /* 9 intrinsics, 3 angles, 3 t, 3 laser a, 3 x 3 plane a */

static const char *const par_names[N_PAR] = {
	"fu", "fv", "skew", "u0", "v0", "k1", "k2", "p1", "p2", "theta", "phi", "varphi", "tx", "ty", "tz",
	"laser ax", "laser ay", "laser az", "plane1 ax", "plane1 ay", "plane1 az", "plane2 ax", "plane2 ay",
	"plane2 az", "plane3 ax", "plane3 ay", "plane3 az",
};

static inline void cell_values(const lc_cell *c, double v[N_PAR])
{
	const lc_camera *k = &c->camera;
	double in[9] = { k->fu, k->fv, k->skew, k->u0, k->v0, k->k1, k->k2, k->p1, k->p2 };
	memcpy(v, in, sizeof in);
	lc_rot_to_zyx_deg(c->camera_in_base.R, v + 9);
	memcpy(v + 12, c->camera_in_base.t, 3 * sizeof(double));
	memcpy(v + 15, c->laser_a, 3 * sizeof(double));
	memcpy(v + 18, c->plane_a, 9 * sizeof(double));
}

static inline void sigma_values(const lc_cell_sigma *s, double v[N_PAR])
{
	double in[9] = { s->fu, s->fv, s->skew, s->u0, s->v0, s->k1, s->k2, s->p1, s->p2 };
	memcpy(v, in, sizeof in);
	memcpy(v + 9, s->camera_zyx_deg, 3 * sizeof(double));
	memcpy(v + 12, s->camera_t, 3 * sizeof(double));
	memcpy(v + 15, s->laser_a, 3 * sizeof(double));
	memcpy(v + 18, s->plane_a, 9 * sizeof(double));
}

/* a - b per parameter, angles wrapped to +-180 deg */
static inline void cell_diff(const lc_cell *a, const lc_cell *b, double d[N_PAR])
{
	double va[N_PAR], vb[N_PAR];
	cell_values(a, va);
	cell_values(b, vb);
	for (int i = 0; i < N_PAR; i++)
		d[i] = i >= 9 && i < 12 ? remainder(va[i] - vb[i], 360.0) : va[i] - vb[i];
}

#endif
