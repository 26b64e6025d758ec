/* Synthetic cells, motion plans and stripe observations with exact ground
 * truth (paper Section IV-A). Everything goes through src/cell/model.c so that the
 * generator and the solver share one definition of the cell. */
#include "lasercal/synth.h"

#include "lasercal/dataset.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#define DEG (M_PI / 180.0)

/* Plan shape constants: why these values is explained in lc_synth_plan. */
#define PLAN_TILT_DEG 18.0     /* laser plane tilt away from the working-plane normal */
#define PLAN_HEIGHT_MM 160.0   /* flange offset from the aim point along the normal */
#define PLAN_MIN_SPAN 0.40     /* visible chord / image diagonal */

/* Visible-segment search: samples over +-SEARCH_RANGE * (camera-to-line
 * distance), i.e. viewing angles up to ~87 deg off the line's foot point. */
#define SEARCH_SAMPLES 4001
#define SEARCH_RANGE 20.0
#define ARC_SAMPLES 512

const char *const lc_synth_cell_names[] = { "paper-sim", "paper-real", NULL };

/* ---------------------------------------------------------------- rng --- */

static uint64_t splitmix64(uint64_t *x)
{
	uint64_t z = (*x += 0x9e3779b97f4a7c15ULL);
	z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
	z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
	return z ^ (z >> 31);
}

static uint64_t rotl(uint64_t x, int k)
{
	return (x << k) | (x >> (64 - k));
}

void lc_rng_seed(lc_rng *r, uint64_t seed)
{
	uint64_t x = seed;
	for (int i = 0; i < 4; i++)
		r->s[i] = splitmix64(&x);
	r->has_spare = 0;
	r->spare = 0;
}

static uint64_t rng_next(lc_rng *r)
{
	uint64_t *s = r->s;
	uint64_t result = rotl(s[1] * 5, 7) * 9;
	uint64_t t = s[1] << 17;
	s[2] ^= s[0];
	s[3] ^= s[1];
	s[1] ^= s[2];
	s[0] ^= s[3];
	s[2] ^= t;
	s[3] = rotl(s[3], 45);
	return result;
}

double lc_rng_uniform(lc_rng *r)
{
	/* top 53 bits: every double in [0, 1) on a 2^-53 grid */
	return (double)(rng_next(r) >> 11) * 0x1.0p-53;
}

double lc_rng_gauss(lc_rng *r)
{
	if (r->has_spare) {
		r->has_spare = 0;
		return r->spare;
	}
	/* 1 - U is in (0, 1], so the log is finite */
	double u1 = 1.0 - lc_rng_uniform(r), u2 = lc_rng_uniform(r);
	double rad = sqrt(-2.0 * log(u1));
	r->spare = rad * sin(2 * M_PI * u2);
	r->has_spare = 1;
	return rad * cos(2 * M_PI * u2);
}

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

/* ------------------------------------------------------ small vectors --- */

static double dot3(const double a[3], const double b[3])
{
	return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

static void cross3(const double a[3], const double b[3], double c[3])
{
	double r[3] = { a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0] };
	memcpy(c, r, sizeof r);
}

static double norm3(const double a[3])
{
	return sqrt(dot3(a, a));
}

static int normalize3(double a[3])
{
	double n = norm3(a);
	if (!(n > 1e-12))
		return -1;
	for (int i = 0; i < 3; i++)
		a[i] /= n;
	return 0;
}

/* --------------------------------------------------- visible segment --- */

static int inside_image(const lc_cell *cell, const double p[3], double margin, double uv[2])
{
	const lc_camera *k = &cell->camera;
	if (lc_project_base_point(cell, p, uv) < 0)
		return 0;
	return uv[0] >= margin && uv[0] <= k->width - 1 - margin && uv[1] >= margin &&
	       uv[1] <= k->height - 1 - margin;
}

static void line_at(const double point[3], const double dir[3], double s, double x[3])
{
	for (int i = 0; i < 3; i++)
		x[i] = point[i] + s * dir[i];
}

/* Between s_in (inside) and s_out (outside): the last inside parameter. */
static double refine_edge(const lc_cell *cell, const double point[3], const double dir[3],
			  double margin, double s_in, double s_out)
{
	for (int it = 0; it < 80 && s_in != s_out; it++) {
		double s = 0.5 * (s_in + s_out), x[3], uv[2];
		if (s == s_in || s == s_out)
			break;
		line_at(point, dir, s, x);
		if (inside_image(cell, x, margin, uv))
			s_in = s;
		else
			s_out = s;
	}
	return s_in;
}

int lc_synth_visible_segment(const lc_cell *cell, int plane, const double hand_R[9],
			     const double hand_t[3], double margin_px, double point[3],
			     double dir[3], double s_range[2], double *chord_px)
{
	if (plane < 0 || plane >= cell->n_planes)
		return LC_EINVAL;
	if (lc_stripe_line_base(cell, plane, hand_R, hand_t, point, dir) < 0)
		return LC_EDEGENERATE;
	/* Sample around the foot of the perpendicular from the camera centre. */
	const double *c = cell->camera_in_base.t;
	double cp[3] = { c[0] - point[0], c[1] - point[1], c[2] - point[2] };
	double s_foot = dot3(cp, dir), foot[3], off[3];
	line_at(point, dir, s_foot, foot);
	for (int i = 0; i < 3; i++)
		off[i] = c[i] - foot[i];
	double dist = norm3(off);
	if (!(dist > 1e-9))
		return LC_EDEGENERATE; /* the line runs through the camera centre */
	double lo = s_foot - SEARCH_RANGE * dist, step = 2 * SEARCH_RANGE * dist / (SEARCH_SAMPLES - 1);

	double best = -1, best_s[2] = { 0, 0 };
	int run_start = -1;
	double run_uv0[2] = { 0, 0 }, prev_uv[2] = { 0, 0 };
	for (int i = 0; i <= SEARCH_SAMPLES; i++) {
		double x[3], uv[2] = { 0, 0 };
		int in = 0;
		if (i < SEARCH_SAMPLES) {
			line_at(point, dir, lo + i * step, x);
			in = inside_image(cell, x, margin_px, uv);
		}
		if (in && run_start < 0) {
			run_start = i;
			memcpy(run_uv0, uv, sizeof uv);
		}
		if (!in && run_start >= 0) {
			/* a run [run_start, i-1] ended; rank runs by their image chord */
			double ch = hypot(prev_uv[0] - run_uv0[0], prev_uv[1] - run_uv0[1]);
			if (ch > best) {
				best = ch;
				best_s[0] = run_start > 0 ? refine_edge(cell, point, dir, margin_px,
									lo + run_start * step,
									lo + (run_start - 1) * step)
							  : lo;
				best_s[1] = i < SEARCH_SAMPLES ? refine_edge(cell, point, dir, margin_px,
									     lo + (i - 1) * step,
									     lo + i * step)
							       : lo + (i - 1) * step;
			}
			run_start = -1;
		}
		if (in)
			memcpy(prev_uv, uv, sizeof uv);
	}
	if (best < 0)
		return LC_EDEGENERATE;
	double x0[3], x1[3], uv0[2], uv1[2];
	line_at(point, dir, best_s[0], x0);
	line_at(point, dir, best_s[1], x1);
	if (lc_project_base_point(cell, x0, uv0) < 0 || lc_project_base_point(cell, x1, uv1) < 0)
		return LC_EINTERNAL;
	s_range[0] = best_s[0];
	s_range[1] = best_s[1];
	if (chord_px)
		*chord_px = hypot(uv1[0] - uv0[0], uv1[1] - uv0[1]);
	return 0;
}

/* --------------------------------------------------------------- plan --- */

void lc_synth_plan_options_default(lc_synth_plan_options *opt)
{
	memset(opt, 0, sizeof *opt);
	opt->groups = 3;
	opt->directions = 3;
	opt->steps = 3;
	opt->step_mm = 20;
	opt->points_per_stripe = 60;
}

/* The rotation taking the hand-frame pair (nE, fE) onto the base pair (nB, fB);
 * both pairs orthonormal. */
static void rot_from_frames(const double nE[3], const double fE[3], const double nB[3],
			    const double fB[3], double R[9])
{
	double gE[3], gB[3];
	cross3(nE, fE, gE);
	cross3(nB, fB, gB);
	/* R = [nB fB gB] [nE fE gE]^T */
	for (int i = 0; i < 3; i++)
		for (int j = 0; j < 3; j++)
			R[3 * i + j] = nB[i] * nE[j] + fB[i] * fE[j] + gB[i] * gE[j];
}

void lc_synth_free(lc_synth_sample *samples, size_t n)
{
	if (!samples)
		return;
	for (size_t i = 0; i < n; i++)
		free(samples[i].uv);
	free(samples);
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
int lc_synth_plan(const lc_cell *truth, const lc_synth_plan_options *opt_in,
		  lc_synth_sample **out, size_t *n_out, lc_diag *diag)
{
	lc_synth_plan_options opt;
	if (opt_in)
		opt = *opt_in;
	else
		lc_synth_plan_options_default(&opt);
	*out = NULL;
	*n_out = 0;
	if (truth->n_planes < 1 || truth->n_planes > LC_MAX_PLANES)
		return lc_fail(diag, LC_EINVAL, "cell has %d planes (1..%d)", truth->n_planes,
			       LC_MAX_PLANES);
	if (opt.groups < 1 || opt.groups > 64)
		return lc_fail(diag, LC_EINVAL, "groups %d: must be 1..64", opt.groups);
	if (opt.directions < 1 || opt.directions > 3)
		return lc_fail(diag, LC_EINVAL,
			       "directions %d: must be 1..3 (independent translations)",
			       opt.directions);
	if (opt.steps < 1 || opt.steps > 1000)
		return lc_fail(diag, LC_EINVAL, "steps %d: must be 1..1000", opt.steps);
	if (!(opt.step_mm > 0) || !isfinite(opt.step_mm))
		return lc_fail(diag, LC_EINVAL, "step_mm %g: must be > 0", opt.step_mm);

	double nE[3], sE;
	if (lc_plane_from_a(truth->laser_a, nE, &sE) < 0)
		return lc_fail(diag, LC_EINVAL, "laser plane vector a is zero");
	/* The module's emission direction in the hand frame: the hand x axis
	 * projected into the laser plane (y when x is nearly normal to it). */
	double fE[3] = { 1, 0, 0 };
	for (int tries = 0; tries < 2; tries++) {
		double k = dot3(fE, nE);
		for (int i = 0; i < 3; i++)
			fE[i] -= k * nE[i];
		if (norm3(fE) > 0.3)
			break;
		fE[0] = 0;
		fE[1] = 1;
		fE[2] = 0;
	}
	normalize3(fE);

	const lc_camera *cam = &truth->camera;
	const double *Rc = truth->camera_in_base.R, *c = truth->camera_in_base.t;
	double axis[3] = { Rc[2], Rc[5], Rc[8] }, camx[3] = { Rc[0], Rc[3], Rc[6] };
	double diagonal = hypot(cam->width, cam->height);
	int per_group = 1 + opt.directions * opt.steps;
	size_t n = (size_t)truth->n_planes * opt.groups * per_group;
	lc_synth_sample *s = calloc(n, sizeof *s);
	if (!s)
		return lc_fail(diag, LC_ENOMEM, "out of memory for %zu samples", n);
	size_t idx = 0;
	double tilt = (opt.tilt_deg != 0 ? opt.tilt_deg : PLAN_TILT_DEG) * DEG;
	if (!isfinite(tilt) || fabs(tilt) >= 80 * DEG || !isfinite(opt.azimuth_deg)) {
		free(s);
		return lc_fail(diag, LC_EINVAL, "tilt %g deg / azimuth %g deg: tilt must be under 80 deg",
			       opt.tilt_deg, opt.azimuth_deg);
	}

	for (int p = 0; p < truth->n_planes; p++) {
		double n_p[3], d_p;
		if (lc_plane_from_a(truth->plane_a[p], n_p, &d_p) < 0) {
			lc_synth_free(s, n);
			return lc_fail(diag, LC_EINVAL, "plane %d: vector a is zero", p);
		}
		/* side of the camera: sn = the normal pointing towards it */
		double side = dot3(n_p, c) - d_p, sn[3];
		double sg = side >= 0 ? 1 : -1;
		for (int i = 0; i < 3; i++)
			sn[i] = sg * n_p[i];
		double den = dot3(n_p, axis);
		double depth = fabs(den) > 1e-9 ? (d_p - dot3(n_p, c)) / den : -1;
		if (!(depth > 0) || fabs(den) < 0.2) {
			lc_synth_free(s, n);
			return lc_fail(diag, LC_EDEGENERATE,
				       "plane %d is not in view: the optical axis %s; check the nominal "
				       "cell.camera (zyx_deg, t) and cell.working_planes[%d]: the camera "
				       "must look at every plane pose",
				       p, depth > 0 ? "grazes it (over 78 deg incidence)"
						    : "does not meet it in front of the camera", p);
		}
		double P[3];
		line_at(c, axis, depth, P);
		/* in-plane basis: e0 = camera x projected, e0p = n x e0 */
		double e0[3], e0p[3], k = dot3(camx, n_p);
		for (int i = 0; i < 3; i++)
			e0[i] = camx[i] - k * n_p[i];
		if (normalize3(e0) < 0) {
			lc_synth_free(s, n);
			return lc_fail(diag, LC_EINTERNAL, "plane %d: no in-plane basis", p);
		}
		cross3(n_p, e0, e0p);

		for (int m = 0; m < opt.groups; m++) {
			double th = (m + 0.5) * M_PI / opt.groups + opt.azimuth_deg * DEG;
			double e[3], u[3], nL[3], w[3], R[9], t0[3];
			for (int i = 0; i < 3; i++) {
				e[i] = cos(th) * e0[i] + sin(th) * e0p[i];
				nL[i] = cos(tilt) * e[i] + sin(tilt) * sn[i];
			}
			cross3(n_p, e, u);
			/* emission direction: -sn projected into the laser plane */
			double kk = -dot3(sn, nL);
			for (int i = 0; i < 3; i++)
				w[i] = -sn[i] - kk * nL[i];
			normalize3(w);
			rot_from_frames(nE, fE, nL, w, R);
			/* flange: n_L . (P - t) = sE puts the laser plane through P */
			double beta = -sE - PLAN_HEIGHT_MM * sin(tilt);
			for (int i = 0; i < 3; i++)
				t0[i] = P[i] + PLAN_HEIGHT_MM * sn[i] + beta * nL[i];

			double dirs[3][3];
			static const double default_dirs[3][2] = { { 45, 0 }, { -45, 0 }, { -90, 45 } };
			for (int j = 0; j < 3; j++) {
				const double *ae = opt.custom_directions ? opt.dir_deg[j] : default_dirs[j];
				double az = ae[0] * DEG, el = ae[1] * DEG;
				for (int i = 0; i < 3; i++)
					dirs[j][i] = cos(el) * (cos(az) * u[i] + sin(az) * e[i]) + sin(el) * sn[i];
			}
			for (int j = -1; j < opt.directions; j++) {
				for (int kstep = (j < 0 ? 0 : 1); kstep <= (j < 0 ? 0 : opt.steps); kstep++) {
					lc_synth_sample *x = &s[idx++];
					x->plane = p;
					x->group = p * opt.groups + m;
					x->direction = j;
					x->step = kstep;
					memcpy(x->hand_R, R, sizeof R);
					for (int i = 0; i < 3; i++)
						x->hand_t[i] = t0[i] + (j < 0 ? 0 : kstep * opt.step_mm * dirs[j][i]);
					memcpy(x->true_R, x->hand_R, sizeof R);
					memcpy(x->true_t, x->hand_t, sizeof x->hand_t);

					double lp[3], ld[3], sr[2], chord;
					int rc = lc_synth_visible_segment(truth, p, x->hand_R, x->hand_t,
									  LC_SYNTH_MARGIN_PX, lp, ld, sr,
									  &chord);
					if (rc < 0 || chord < PLAN_MIN_SPAN * diagonal) {
						lc_synth_free(s, n);
						if (rc < 0)
							return lc_fail(diag, LC_EDEGENERATE,
								       "plane %d group %d direction %d step %d: the stripe is not in view; "
								       "use a shorter plan.step_mm (or step_mm: auto) or fewer plan.steps",
								       p, m, j, kstep);
						return lc_fail(diag, LC_EDEGENERATE,
							       "plane %d group %d direction %d step %d: visible stripe %.0f px, under %.0f%% of the image diagonal (%.0f px); use a shorter plan.step_mm (or step_mm: auto) or fewer plan.steps",
							       p, m, j, kstep, chord, 100 * PLAN_MIN_SPAN,
							       diagonal);
					}
				}
			}
		}
	}
	*out = s;
	*n_out = n;
	return 0;
}

/* ------------------------------------------------------------ observe --- */

/* L parameters along [s0, s1] spaced evenly in image arc length. */
static int spread_points(const lc_cell *cell, const double point[3], const double dir[3],
			 const double sr[2], int L, double *s_out)
{
	double len[ARC_SAMPLES], prev[2] = { 0, 0 };
	for (int i = 0; i < ARC_SAMPLES; i++) {
		double x[3], uv[2];
		line_at(point, dir, sr[0] + (sr[1] - sr[0]) * i / (ARC_SAMPLES - 1), x);
		if (lc_project_base_point(cell, x, uv) < 0)
			return LC_EINTERNAL;
		len[i] = i ? len[i - 1] + hypot(uv[0] - prev[0], uv[1] - prev[1]) : 0;
		memcpy(prev, uv, sizeof uv);
	}
	if (L == 1) {
		s_out[0] = 0.5 * (sr[0] + sr[1]);
		return 0;
	}
	int seg = 0;
	for (int j = 0; j < L; j++) {
		double target = len[ARC_SAMPLES - 1] * j / (L - 1);
		while (seg < ARC_SAMPLES - 2 && len[seg + 1] < target)
			seg++;
		double span = len[seg + 1] - len[seg];
		double f = span > 0 ? (target - len[seg]) / span : 0;
		if (f < 0)
			f = 0;
		if (f > 1)
			f = 1;
		s_out[j] = sr[0] + (sr[1] - sr[0]) * (seg + f) / (ARC_SAMPLES - 1);
	}
	return 0;
}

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

int lc_synth_observe(const lc_cell *truth, lc_synth_sample *samples, size_t n,
		     int points_per_stripe, const lc_synth_noise *noise, uint64_t seed,
		     lc_diag *diag)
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
	int L = points_per_stripe;
	double *sv = malloc(sizeof *sv * (size_t)L);
	if (!sv)
		return lc_fail(diag, LC_ENOMEM, "out of memory");
	int rc = 0;
	for (size_t i = 0; i < n && rc == 0; i++) {
		lc_synth_sample *x = &samples[i];
		if (x->plane < 0 || x->plane >= truth->n_planes) {
			rc = lc_fail(diag, LC_EINVAL, "sample %zu: plane %d not in the cell", i, x->plane);
			break;
		}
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
		lc_mat3_mul(x->hand_R, dR, x->true_R);
		for (int j = 0; j < 3; j++)
			x->true_t[j] = x->hand_t[j] + e[j] * noise->hand_mm;

		double lp[3], ld[3], sr[2];
		rc = lc_synth_visible_segment(truth, x->plane, x->true_R, x->true_t,
					      LC_SYNTH_MARGIN_PX, lp, ld, sr, NULL);
		if (rc < 0) {
			rc = lc_fail(diag, LC_EDEGENERATE, "sample %zu: the stripe is not in view", i);
			break;
		}
		rc = spread_points(truth, lp, ld, sr, L, sv);
		if (rc < 0) {
			lc_fail(diag, rc, "sample %zu: projection failed inside the view", i);
			break;
		}
		double *uv = malloc(sizeof *uv * 2 * (size_t)L);
		if (!uv) {
			rc = lc_fail(diag, LC_ENOMEM, "out of memory");
			break;
		}
		free(x->uv);
		x->uv = uv;
		x->n_points = (size_t)L;
		for (int j = 0; j < L && rc == 0; j++) {
			double X[3];
			line_at(lp, ld, sv[j], X);
			if (lc_project_base_point(truth, X, &uv[2 * j]) < 0)
				rc = lc_fail(diag, LC_EINTERNAL, "sample %zu point %d: projection failed", i, j);
		}
		for (int j = 0; j < 2 * L; j++)
			uv[j] += noise->image_px * lc_rng_gauss(&rng);
	}
	free(sv);
	return rc;
}

void lc_synth_sample_input(const lc_synth_sample *s, lc_sample_in *in)
{
	lc_sample_in v = { .plane = s->plane, .group = s->group, .direction = s->direction, .step = s->step,
			   .hand_R = s->hand_R, .hand_t = s->hand_t, .uv = s->uv, .n_points = s->n_points };
	*in = v;
}

int lc_synth_write_dataset(const char *dir, const lc_cell *cell, const lc_synth_sample *s, size_t n,
			   lc_diag *diag)
{
	lc_dataset_writer *w;
	LC_TRY(lc_dataset_writer_open(dir, cell->camera.width, cell->camera.height, &w, diag));
	int rc = 0;
	for (size_t i = 0; i < n && rc == 0; i++) {
		lc_dataset_sample d;
		memset(&d, 0, sizeof d);
		d.plane = s[i].plane;
		d.group = s[i].group;
		d.direction = s[i].direction;
		d.step = s[i].step;
		memcpy(d.hand_R, s[i].hand_R, sizeof d.hand_R);
		memcpy(d.hand_t, s[i].hand_t, sizeof d.hand_t);
		d.points = s[i].uv;
		d.n_points = s[i].n_points;
		d.has_points = 1;
		rc = lc_dataset_writer_append(w, &d, diag);
	}
	int rc2 = lc_dataset_writer_close(w);
	if (rc == 0 && rc2 < 0)
		rc = lc_fail(diag, rc2, "%s/dataset.yaml: closing failed", dir);
	return rc;
}
