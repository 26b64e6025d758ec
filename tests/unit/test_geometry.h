/* Geometry checks shared by the plan and synth tests, independent of the
 * planner's and the generator's own visible-segment code: they use only the
 * cell model's stripe line and camera. Header-only; include after
 * lasercal/model.h. */
#ifndef LASERCAL_TEST_GEOMETRY_H
#define LASERCAL_TEST_GEOMETRY_H

#include <math.h>

#include "lasercal/model.h"

/* Distance (px, in the undistorted image) of pixel uv from the projected
 * stripe of hand pose (R, t): the undistorted ray must lie in the plane
 * through the camera centre and the 3D stripe line. Independent of the
 * generator's own visible-segment code. */
static inline double px_off_stripe(const lc_cell *c, int plane, const double R[9], const double t[3],
				   const double uv[2])
{
	double P0[3], D[3], A[3], B[3], m[3], xu[2];
	if (lc_stripe_line_base(c, plane, R, t, P0, D) < 0)
		return INFINITY;
	const lc_rigid *T = &c->camera_in_base;
	double d[3] = { P0[0] - T->t[0], P0[1] - T->t[1], P0[2] - T->t[2] };
	lc_mat3_apply_t(T->R, d, A);
	lc_mat3_apply_t(T->R, D, B);
	lc_vec3_cross(A, B, m);
	lc_camera_undistort(&c->camera, uv[0], uv[1], xu);
	return fabs(m[0] * xu[0] + m[1] * xu[1] + m[2]) / hypot(m[0], m[1]) * c->camera.fu;
}

/* Where the optical axis meets plane p, mm in front of the camera (< 0: behind). */
static inline double axis_depth(const lc_cell *c, int p)
{
	double n[3], d;
	lc_plane_from_a(c->plane_a[p], n, &d);
	const double *R = c->camera_in_base.R, *t = c->camera_in_base.t;
	double ax[3] = { R[2], R[5], R[8] };
	return (d - lc_vec3_dot(n, t)) / lc_vec3_dot(n, ax);
}

/* Working plane p moved 300 mm behind the camera, perpendicular to its axis:
 * a plane no plan can see. */
static inline void plane_behind_camera(lc_cell *c, int p)
{
	const double *R = c->camera_in_base.R, *t = c->camera_in_base.t;
	double ax[3] = { R[2], R[5], R[8] }, Q[3];
	for (int i = 0; i < 3; i++)
		Q[i] = t[i] - 300 * ax[i];
	double k = lc_vec3_dot(ax, Q);
	for (int i = 0; i < 3; i++)
		c->plane_a[p][i] = k * ax[i];
}

#endif
