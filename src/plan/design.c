/* The motion design (include/lasercal/plan.h): the paper-shaped poses of a
 * plan on the nominal cell, every stripe in view. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "lasercal/plan.h"

#define DEG (M_PI / 180.0)

/* Shape constants: why these values is explained at lc_plan_design. */
#define PLAN_TILT_DEG 18.0     /* laser plane tilt away from the working-plane normal */
#define PLAN_HEIGHT_MM 160.0   /* flange offset from the aim point along the normal */
#define PLAN_MIN_SPAN 0.40     /* visible chord / image diagonal */

void lc_plan_shape_default(lc_plan_shape *shape)
{
	memset(shape, 0, sizeof *shape);
	shape->groups = 3;
	shape->directions = 3;
	shape->steps = 3;
	shape->step_mm = 20;
}

/* The rotation taking the hand-frame pair (nE, fE) onto the base pair (nB, fB);
 * both pairs orthonormal. */
static void rot_from_frames(const double nE[3], const double fE[3], const double nB[3],
			    const double fB[3], double R[9])
{
	double gE[3], gB[3];
	lc_vec3_cross(nE, fE, gE);
	lc_vec3_cross(nB, fB, gB);
	/* R = [nB fB gB] [nE fE gE]^T */
	for (int i = 0; i < 3; i++)
		for (int j = 0; j < 3; j++)
			R[3 * i + j] = nB[i] * nE[j] + fB[i] * fE[j] + gB[i] * gE[j];
}

static int check_shape(const lc_cell *cell, const lc_plan_shape *sh, lc_diag *diag)
{
	if (cell->n_planes < 1 || cell->n_planes > LC_MAX_PLANES)
		return lc_fail(diag, LC_EINVAL, "cell has %d planes (1..%d)", cell->n_planes, LC_MAX_PLANES);
	if (sh->groups < 1 || sh->groups > 64)
		return lc_fail(diag, LC_EINVAL, "groups %d: must be 1..64", sh->groups);
	if (sh->directions < 1 || sh->directions > 3)
		return lc_fail(diag, LC_EINVAL, "directions %d: must be 1..3 (independent translations)",
			       sh->directions);
	if (sh->steps < 1 || sh->steps > 1000)
		return lc_fail(diag, LC_EINVAL, "steps %d: must be 1..1000", sh->steps);
	if (!(sh->step_mm > 0) || !isfinite(sh->step_mm))
		return lc_fail(diag, LC_EINVAL, "step_mm %g: must be > 0", sh->step_mm);
	double tilt = (sh->tilt_deg != 0 ? sh->tilt_deg : PLAN_TILT_DEG) * DEG;
	if (!isfinite(tilt) || fabs(tilt) >= 80 * DEG || !isfinite(sh->azimuth_deg))
		return lc_fail(diag, LC_EINVAL, "tilt %g deg / azimuth %g deg: tilt must be under 80 deg",
			       sh->tilt_deg, sh->azimuth_deg);
	return 0;
}

/* Every stripe of pose x in view and long enough to be useful. */
static int check_in_view(const lc_cell *cell, const lc_sample *x, int m, double diagonal, lc_diag *diag)
{
	double lp[3], ld[3], sr[2], chord;
	if (cell->laser == LC_LASER_POINT) { /* a point laser: its spot in view */
		if (lc_spot_image_point(cell, x->plane, x->hand.R, x->hand.t, LC_VIEW_MARGIN_PX, sr) < 0)
			return lc_fail(diag, LC_EDEGENERATE, "plane %d group %d direction %d step %d: the spot is not in view; "
				       "use a shorter plan.step_mm (or step_mm: auto) or fewer plan.steps",
				       x->plane, m, x->direction, x->step);
		return 0;
	}
	int rc = lc_stripe_visible_segment(cell, x->plane, x->hand.R, x->hand.t, LC_VIEW_MARGIN_PX, lp, ld, sr,
					   &chord);
	if (rc < 0)
		return lc_fail(diag, LC_EDEGENERATE, "plane %d group %d direction %d step %d: the stripe is not in view; "
			       "use a shorter plan.step_mm (or step_mm: auto) or fewer plan.steps",
			       x->plane, m, x->direction, x->step);
	if (chord < PLAN_MIN_SPAN * diagonal)
		return lc_fail(diag, LC_EDEGENERATE,
			       "plane %d group %d direction %d step %d: visible stripe %.0f px, under %.0f%% of the image diagonal (%.0f px); use a shorter plan.step_mm (or step_mm: auto) or fewer plan.steps",
			       x->plane, m, x->direction, x->step, chord, 100 * PLAN_MIN_SPAN, diagonal);
	return 0;
}

/* A point laser's cell without a laser plane (a configuration's gives only
 * the ray): the design turns the hand about the plane through the ray that
 * faces the ray's foot p (normal p / |p|, offset |p|), or with the ray
 * through the flange origin a plane through it. -1 for a zero direction. */
static int ray_plane(const lc_cell *cell, double n[3], double *d)
{
	double dir[3] = { cell->laser_dir[0], cell->laser_dir[1], cell->laser_dir[2] };
	if (lc_vec3_normalize(dir) < 0)
		return -1;
	memcpy(n, cell->laser_point, 3 * sizeof *n);
	double k = lc_vec3_dot(n, dir);
	for (int i = 0; i < 3; i++)
		n[i] -= k * dir[i];
	*d = lc_vec3_norm(n);
	if (lc_vec3_normalize(n) == 0)
		return 0;
	double x[3] = { fabs(dir[0]) < 0.9 ? 1 : 0, fabs(dir[0]) < 0.9 ? 0 : 1, 0 };
	lc_vec3_cross(dir, x, n);
	*d = 0;
	return lc_vec3_normalize(n);
}

/*
 * The paper's motion shape (Section III-A, Fig. 3), laid out so that every
 * stripe is useful:
 * - aim at P, where the camera's optical axis meets plane p, so the start
 *   stripe runs through the middle of the view;
 * - group m's laser plane normal is e_m cos(tilt) + s n sin(tilt), with e_m in
 *   the working plane at angle (m + 1/2) 180/M from the camera's x axis
 *   (projected) and s n the working-plane normal towards the camera: the
 *   groups' stripes cross at 180/M deg, and the tilt makes a move along the
 *   normal shift the stripe too;
 * - the hand's x axis (where the laser module points, projected into the laser
 *   plane) points down at the working plane; the flange sits PLAN_HEIGHT_MM
 *   out from P on the camera side, shifted along the laser normal so that the
 *   laser plane passes through P;
 * - directions (u_m + e_m)/sqrt2, (u_m - e_m)/sqrt2, (s n - e_m)/sqrt2 (u_m
 *   the stripe direction): independent, none parallel to the laser plane; a
 *   step shifts the stripe by +0.71, -0.71 and -0.48 step_mm across itself,
 *   so the stripes spread on both sides of the centre.
 */
int lc_plan_design(const lc_cell *cell, const lc_plan_shape *shape_in, lc_plan *plan, lc_diag *diag)
{
	lc_plan_shape opt;
	if (shape_in)
		opt = *shape_in;
	else
		lc_plan_shape_default(&opt);
	LC_TRY(check_shape(cell, &opt, diag));

	double nE[3], sE;
	if (cell->laser == LC_LASER_POINT && lc_plane_from_a(cell->laser_a, nE, &sE) < 0 &&
	    ray_plane(cell, nE, &sE) < 0)
		return lc_fail(diag, LC_EINVAL, "laser ray direction is zero");
	else if (cell->laser != LC_LASER_POINT && lc_plane_from_a(cell->laser_a, nE, &sE) < 0)
		return lc_fail(diag, LC_EINVAL, "laser plane vector a is zero");
	/* The module's emission direction in the hand frame: the hand x axis
	 * projected into the laser plane (y when x is nearly normal to it). */
	double fE[3] = { 1, 0, 0 };
	if (cell->laser == LC_LASER_POINT) /* a point laser points along its ray */
		memcpy(fE, cell->laser_dir, sizeof fE);
	for (int tries = 0; tries < 2; tries++) {
		double k = lc_vec3_dot(fE, nE);
		for (int i = 0; i < 3; i++)
			fE[i] -= k * nE[i];
		if (lc_vec3_norm(fE) > 0.3)
			break;
		fE[0] = 0;
		fE[1] = 1;
		fE[2] = 0;
	}
	lc_vec3_normalize(fE);

	const lc_camera *cam = &cell->camera;
	const double *Rc = cell->camera_in_base.R, *c = cell->camera_in_base.t;
	double axis[3] = { Rc[2], Rc[5], Rc[8] }, camx[3] = { Rc[0], Rc[3], Rc[6] };
	double diagonal = hypot(cam->width, cam->height);
	int per_group = 1 + opt.directions * opt.steps;
	size_t n = (size_t)cell->n_planes * opt.groups * per_group;
	lc_sample *s = calloc(n, sizeof *s);
	if (!s)
		return lc_fail(diag, LC_ENOMEM, "out of memory for %zu poses", n);
	size_t idx = 0;
	double tilt = (opt.tilt_deg != 0 ? opt.tilt_deg : PLAN_TILT_DEG) * DEG;
	int rc = 0;

	for (int p = 0; p < cell->n_planes && rc == 0; p++) {
		double n_p[3], d_p;
		if (lc_plane_from_a(cell->plane_a[p], n_p, &d_p) < 0) {
			rc = lc_fail(diag, LC_EINVAL, "plane %d: vector a is zero", p);
			break;
		}
		/* side of the camera: sn = the normal pointing towards it */
		double side = lc_vec3_dot(n_p, c) - d_p, sn[3];
		double sg = side >= 0 ? 1 : -1;
		for (int i = 0; i < 3; i++)
			sn[i] = sg * n_p[i];
		double den = lc_vec3_dot(n_p, axis);
		double depth = fabs(den) > 1e-9 ? (d_p - lc_vec3_dot(n_p, c)) / den : -1;
		if (!(depth > 0) || fabs(den) < 0.2) {
			rc = lc_fail(diag, LC_EDEGENERATE,
				     "plane %d is not in view: the optical axis %s; check the nominal cell.camera "
				     "(zyx_deg, t) and cell.working_planes[%d]: the camera must look at every "
				     "plane pose", p,
				     depth > 0 ? "grazes it (over 78 deg incidence)"
					       : "does not meet it in front of the camera", p);
			break;
		}
		double P[3];
		for (int i = 0; i < 3; i++)
			P[i] = c[i] + depth * axis[i];
		/* in-plane basis: e0 = camera x projected, e0p = n x e0 */
		double e0[3], e0p[3], k = lc_vec3_dot(camx, n_p);
		for (int i = 0; i < 3; i++)
			e0[i] = camx[i] - k * n_p[i];
		if (lc_vec3_normalize(e0) < 0) {
			rc = lc_fail(diag, LC_EINTERNAL, "plane %d: no in-plane basis", p);
			break;
		}
		lc_vec3_cross(n_p, e0, e0p);

		for (int m = 0; m < opt.groups && rc == 0; m++) {
			double th = (m + 0.5) * M_PI / opt.groups + opt.azimuth_deg * DEG;
			double e[3], u[3], nL[3], w[3], R[9], t0[3];
			for (int i = 0; i < 3; i++) {
				e[i] = cos(th) * e0[i] + sin(th) * e0p[i];
				nL[i] = cos(tilt) * e[i] + sin(tilt) * sn[i];
			}
			lc_vec3_cross(n_p, e, u);
			/* emission direction: -sn projected into the laser plane */
			double kk = -lc_vec3_dot(sn, nL);
			for (int i = 0; i < 3; i++)
				w[i] = -sn[i] - kk * nL[i];
			lc_vec3_normalize(w);
			rot_from_frames(nE, fE, nL, w, R);
			/* flange: n_L . (P - t) = sE puts the laser plane through P */
			double beta = -sE - PLAN_HEIGHT_MM * sin(tilt);
			for (int i = 0; i < 3; i++)
				t0[i] = P[i] + PLAN_HEIGHT_MM * sn[i] + beta * nL[i];
			if (cell->laser == LC_LASER_POINT) { /* the ray's start spot at P */
				double Rp[3], D[3];
				lc_mat3_apply(R, cell->laser_point, Rp);
				lc_mat3_apply(R, cell->laser_dir, D);
				double along = -lc_vec3_dot(sn, D);
				double lambda = along > 0.2 ? PLAN_HEIGHT_MM / along : PLAN_HEIGHT_MM;
				for (int i = 0; i < 3; i++)
					t0[i] = P[i] - lambda * D[i] - Rp[i];
			}

			double dirs[3][3];
			static const double default_dirs[3][2] = { { 45, 0 }, { -45, 0 }, { -90, 45 } };
			for (int j = 0; j < 3; j++) {
				const double *ae = opt.custom_directions ? opt.dir_deg[j] : default_dirs[j];
				double az = ae[0] * DEG, el = ae[1] * DEG;
				for (int i = 0; i < 3; i++)
					dirs[j][i] = cos(el) * (cos(az) * u[i] + sin(az) * e[i]) + sin(el) * sn[i];
			}
			for (int j = -1; j < opt.directions && rc == 0; j++) {
				for (int kstep = (j < 0 ? 0 : 1); kstep <= (j < 0 ? 0 : opt.steps) && rc == 0; kstep++) {
					lc_sample *x = &s[idx++];
					x->plane = p;
					x->group = p * opt.groups + m;
					x->direction = j;
					x->step = kstep;
					memcpy(x->hand.R, R, sizeof R);
					for (int i = 0; i < 3; i++)
						x->hand.t[i] = t0[i] + (j < 0 ? 0 : kstep * opt.step_mm * dirs[j][i]);
					rc = check_in_view(cell, x, m, diagonal, diag);
				}
			}
		}
	}
	if (rc < 0) {
		free(s);
		return rc;
	}
	lc_plan_free(plan);
	plan->poses = s;
	plan->n = n;
	plan->n_planes = cell->n_planes;
	plan->step_mm = opt.step_mm;
	return 0;
}
