/* The stripe in view (include/lasercal/model.h): which part of a stripe the
 * camera sees, and its noise-free image. The planner designs poses with it,
 * the prediction and the simulation make stripes with it. */
#include <float.h>
#include <math.h>
#include <string.h>

#include "lasercal/common.h"
#include "lasercal/model.h"

/* Visible-segment search: samples over +-SEARCH_RANGE * (camera-to-line
 * distance), i.e. viewing angles up to ~87 deg off the line's foot point. */
#define SEARCH_SAMPLES 4001
#define SEARCH_RANGE 20.0
/* Samples visited first (lc_stripe_visible_segment). */
#define COARSE 8
/* Image arc length is tabulated at this many points to space the stripe's points. */
#define ARC_SAMPLES LC_STRIPE_ARC_SAMPLES

/* What inside_image needs of the camera, once per stripe: the image rectangle
 * less the margin, and a bound on |x_u| of its points (below). */
typedef struct view_box {
	const lc_cell *cell;
	double margin;
	double xu_max2; /* squared bound on |x_u| of any pixel inside the box */
} view_box;

/* Every pixel inside the box has distorted normalised coordinates |x_d| <= r
 * (the pixel-to-x_d map is affine, so r is the largest of the box's corners),
 * and eq. (1) moves x_d by at most r (|k1| r^2 + |k2| r^4) + 4 (|p1| + |p2|)
 * r^2. A point whose x_u lies beyond that cannot project into the box: it is
 * rejected without the Newton iterations of lc_camera_distort, which for
 * points far out of view are most of the cost of a visible-segment search
 * (and so of planning and plan optimisation). The answer is unchanged. */
static void view_box_init(view_box *b, const lc_cell *cell, double margin)
{
	const lc_camera *k = &cell->camera;
	b->cell = cell;
	b->margin = margin;
	double r2 = 0;
	for (int c = 0; c < 4; c++) {
		double u = c & 1 ? k->width - 1 - margin : margin, v = c & 2 ? k->height - 1 - margin : margin;
		double yd = (v - k->v0) / k->fv, xd = (u - k->u0) / k->fu - k->skew * yd;
		if (xd * xd + yd * yd > r2)
			r2 = xd * xd + yd * yd;
	}
	double r = sqrt(r2);
	double bound = r + r * (fabs(k->k1) * r2 + fabs(k->k2) * r2 * r2) + 4 * (fabs(k->p1) + fabs(k->p2)) * r2;
	bound = 1.01 * bound + 1e-9; /* rounding */
	b->xu_max2 = isfinite(bound) ? bound * bound : INFINITY;
}

static int inside_image(const view_box *b, const double p[3], double uv[2])
{
	const lc_cell *cell = b->cell;
	const lc_camera *k = &cell->camera;
	const lc_rigid *T = &cell->camera_in_base;
	double d[3] = { p[0] - T->t[0], p[1] - T->t[1], p[2] - T->t[2] }, pC[3];
	lc_mat3_apply_t(T->R, d, pC);
	if (!(pC[2] > 1e-9))
		return 0;
	if (pC[0] * pC[0] + pC[1] * pC[1] > b->xu_max2 * pC[2] * pC[2])
		return 0; /* x_u out of reach of every pixel in the box */
	if (lc_project_base_point(cell, p, uv) < 0)
		return 0;
	const double margin = b->margin;
	return uv[0] >= margin && uv[0] <= k->width - 1 - margin && uv[1] >= margin &&
	       uv[1] <= k->height - 1 - margin;
}

static void line_at(const double point[3], const double dir[3], double s, double x[3])
{
	for (int i = 0; i < 3; i++)
		x[i] = point[i] + s * dir[i];
}

/* In the cone {z > 0, |x_u| <= bound} of view_box (camera frame), where
 * inside_image can say yes. */
static int in_cone(const view_box *b, const double A[3], const double B[3], double s)
{
	double z = A[2] + s * B[2], x = A[0] + s * B[0], y = A[1] + s * B[1];
	return z > 1e-9 && x * x + y * y <= b->xu_max2 * z * z;
}

/* The parameters s of the base-frame line point + s dir inside that cone: a
 * convex set, so one interval [*s0, *s1] (maybe unbounded); 0 when empty.
 * Its ends are the roots of the cone's quadratic and the z = 0 crossing; the
 * pieces between them are tested at their middles. */
static int cone_interval(const view_box *b, const double point[3], const double dir[3], double *s0,
			 double *s1)
{
	const lc_rigid *T = &b->cell->camera_in_base;
	double d[3] = { point[0] - T->t[0], point[1] - T->t[1], point[2] - T->t[2] }, A[3], B[3];
	lc_mat3_apply_t(T->R, d, A);
	lc_mat3_apply_t(T->R, dir, B);
	const double k = b->xu_max2;
	/* f(s) = qa s^2 + 2 qh s + qc <= 0 */
	double qa = B[0] * B[0] + B[1] * B[1] - k * B[2] * B[2];
	double qh = A[0] * B[0] + A[1] * B[1] - k * A[2] * B[2];
	double qc = A[0] * A[0] + A[1] * A[1] - k * A[2] * A[2];
	double bp[3];
	int n = 0;
	if (fabs(qa) > 1e-12 * (fabs(qh) + fabs(qc) + 1e-300)) {
		double disc = qh * qh - qa * qc;
		if (disc >= 0) {
			double r = sqrt(disc);
			bp[n++] = (-qh - r) / qa;
			bp[n++] = (-qh + r) / qa;
		}
	} else if (qh != 0) {
		bp[n++] = -qc / (2 * qh);
	}
	if (B[2] != 0)
		bp[n++] = -A[2] / B[2];
	for (int a = 0; a < n; a++) /* sort (at most 3) */
		for (int c = a + 1; c < n; c++)
			if (bp[c] < bp[a]) {
				double t = bp[a];
				bp[a] = bp[c];
				bp[c] = t;
			}
	int found = 0;
	for (int piece = 0; piece <= n; piece++) {
		double lo = piece == 0 ? -INFINITY : bp[piece - 1], hi = piece == n ? INFINITY : bp[piece];
		double probe;
		if (n == 0)
			probe = 0;
		else if (piece == 0)
			probe = hi - (1 + fabs(hi));
		else if (piece == n)
			probe = lo + (1 + fabs(lo));
		else
			probe = 0.5 * (lo + hi);
		if (!in_cone(b, A, B, probe))
			continue;
		if (!found)
			*s0 = lo;
		*s1 = hi;
		found = 1;
	}
	return found;
}

/* How far inside the box a projected point is, px (negative outside); NAN
 * when the point does not project. */
static double box_depth(const view_box *b, const double x[3])
{
	double uv[2];
	const lc_cell *cell = b->cell;
	const lc_rigid *T = &cell->camera_in_base;
	double d[3] = { x[0] - T->t[0], x[1] - T->t[1], x[2] - T->t[2] }, pC[3];
	lc_mat3_apply_t(T->R, d, pC);
	if (!(pC[2] > 1e-9) || pC[0] * pC[0] + pC[1] * pC[1] > b->xu_max2 * pC[2] * pC[2] ||
	    lc_project_base_point(cell, x, uv) < 0)
		return NAN;
	const lc_camera *k = &cell->camera;
	return fmin(fmin(uv[0] - b->margin, k->width - 1 - b->margin - uv[0]),
		    fmin(uv[1] - b->margin, k->height - 1 - b->margin - uv[1]));
}

/* Between s_in (inside) and s_out (outside): the last inside parameter, the
 * double next to the edge (bisection to the end). A few Illinois steps on
 * box_depth first shrink the bracket: the bisection then ends at the same
 * pair of neighbouring doubles in far fewer projections. */
static double refine_edge(const view_box *box, const double point[3], const double dir[3], double s_in,
			  double s_out)
{
	double x[3], uv[2];
	line_at(point, dir, s_in, x);
	double g_in = box_depth(box, x);
	line_at(point, dir, s_out, x);
	double g_out = box_depth(box, x);
	int side = 0;
	for (int it = 0; it < 12 && isfinite(g_in) && isfinite(g_out) && g_in >= 0 && g_out < 0; it++) {
		double s = s_out - g_out * (s_out - s_in) / (g_out - g_in);
		if (!(s > fmin(s_in, s_out) && s < fmax(s_in, s_out)))
			break;
		line_at(point, dir, s, x);
		double g = box_depth(box, x);
		if (!isfinite(g))
			break;
		/* g >= 0 exactly when inside_image says inside (same comparisons) */
		if (g >= 0) {
			s_in = s, g_in = g;
			if (side == 1)
				g_out *= 0.5; /* Illinois: the stale end's weight halved */
			side = 1;
		} else {
			s_out = s, g_out = g < 0 ? g : -0.0;
			if (side == -1)
				g_in *= 0.5;
			side = -1;
		}
		if (fabs(s_out - s_in) <= 4 * DBL_EPSILON * fmax(fabs(s_in), fabs(s_out)))
			break;
	}
	for (int it = 0; it < 80 && s_in != s_out; it++) {
		double s = 0.5 * (s_in + s_out);
		if (s == s_in || s == s_out)
			break;
		line_at(point, dir, s, x);
		if (inside_image(box, x, uv))
			s_in = s;
		else
			s_out = s;
	}
	return s_in;
}

/* Whether the line's point at s is inside the box (uv its pixel). */
static int sample_inside(const view_box *b, const double point[3], const double dir[3], double s, double uv[2])
{
	double x[3];
	line_at(point, dir, s, x);
	return inside_image(b, x, uv);
}

/* The run of inside samples [first, end - 1] has ended: keep it when its
 * image chord (first to last sample) is the longest so far, with its edges
 * refined between the samples (the range's own ends are not refined). */
static void close_run(const view_box *b, const double point[3], const double dir[3], double lo, double step,
		      int first, int end, const double uv_first[2], const double uv_last[2], double *best,
		      double best_s[2])
{
	double ch = hypot(uv_last[0] - uv_first[0], uv_last[1] - uv_first[1]);
	if (!(ch > *best))
		return;
	*best = ch;
	best_s[0] = first > 0 ? refine_edge(b, point, dir, lo + first * step, lo + (first - 1) * step) : lo;
	best_s[1] = end < SEARCH_SAMPLES ? refine_edge(b, point, dir, lo + (end - 1) * step, lo + end * step)
					 : lo + (end - 1) * step;
}

int lc_stripe_visible_segment(const lc_cell *cell, int plane, const double hand_R[9],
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
	double s_foot = lc_vec3_dot(cp, dir), foot[3], off[3];
	line_at(point, dir, s_foot, foot);
	for (int i = 0; i < 3; i++)
		off[i] = c[i] - foot[i];
	double dist = lc_vec3_norm(off);
	if (!(dist > 1e-9))
		return LC_EDEGENERATE; /* the line runs through the camera centre */
	view_box box;
	view_box_init(&box, cell, margin_px);
	double lo = s_foot - SEARCH_RANGE * dist, step = 2 * SEARCH_RANGE * dist / (SEARCH_SAMPLES - 1);

	/* Only the samples in the cone of view_box can be inside the image: the
	 * others are skipped (2 samples of slack for rounding), as inside_image
	 * would reject each of them. */
	double c0 = 0, c1 = 0;
	if (!cone_interval(&box, point, dir, &c0, &c1))
		return LC_EDEGENERATE;
	int i_lo = 0, i_hi = SEARCH_SAMPLES - 1;
	if (c0 > lo)
		i_lo = (c0 - lo) / step - 2 > i_hi ? i_hi + 1 : (int)fmax(0, floor((c0 - lo) / step) - 2);
	if (c1 < lo + i_hi * step)
		i_hi = (c1 - lo) / step + 2 < 0 ? -1 : (int)fmin(i_hi, ceil((c1 - lo) / step) + 2);

	/* Runs of inside samples, ranked by their image chord. The samples are
	 * visited COARSE apart; where two neighbours differ, the samples between
	 * are visited one by one to find the first that changes. A run (or gap)
	 * shorter than COARSE samples is missed; every other edge is the one the
	 * full scan finds. */
	double best = -1, best_s[2] = { 0, 0 };
	double uv[2] = { 0, 0 }, run_uv0[2] = { 0, 0 }, last_uv[2] = { 0, 0 };
	int i = i_lo, run_start = -1;
	int in = i <= i_hi && sample_inside(&box, point, dir, lo + i * step, uv);
	if (in) {
		run_start = i;
		memcpy(run_uv0, uv, sizeof uv);
		memcpy(last_uv, uv, sizeof uv);
	}
	while (i <= i_hi) {
		int j = i + COARSE <= i_hi ? i + COARSE : i_hi + 1;
		double uvj[2] = { 0, 0 };
		int in_j = j <= i_hi && sample_inside(&box, point, dir, lo + j * step, uvj);
		if (in_j == in) {
			if (in)
				memcpy(last_uv, uvj, sizeof uvj);
			i = j;
			continue;
		}
		/* the first sample in (i, j] whose state differs */
		int k;
		for (k = i + 1; k < j; k++) {
			if (sample_inside(&box, point, dir, lo + k * step, uv) != in)
				break;
			if (in)
				memcpy(last_uv, uv, sizeof uv);
		}
		if (k == j)
			memcpy(uv, uvj, sizeof uv);
		if (in) {
			close_run(&box, point, dir, lo, step, run_start, k, run_uv0, last_uv, &best, best_s);
			run_start = -1;
		} else {
			run_start = k;
			memcpy(run_uv0, uv, sizeof uv);
			memcpy(last_uv, uv, sizeof uv);
		}
		in = !in;
		i = k;
	}
	if (in) /* a run reaching the end of the range */
		close_run(&box, point, dir, lo, step, run_start, i_hi + 1, run_uv0, last_uv, &best, best_s);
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

int lc_stripe_segment_points(const lc_cell *cell, const double point[3], const double dir[3],
			     const double sr[2], int n, int arc_samples, double *uv)
{
	if (n < 1 || arc_samples < 2 || arc_samples > ARC_SAMPLES)
		return LC_EINVAL;
	const int na = arc_samples;
	/* the image arc length along [sr0, sr1], tabulated */
	double len[ARC_SAMPLES], prev[2] = { 0, 0 };
	for (int i = 0; i < na; i++) {
		double x[3], p[2];
		line_at(point, dir, sr[0] + (sr[1] - sr[0]) * i / (na - 1), x);
		if (lc_project_base_point(cell, x, p) < 0)
			return LC_EINTERNAL;
		len[i] = i ? len[i - 1] + hypot(p[0] - prev[0], p[1] - prev[1]) : 0;
		memcpy(prev, p, sizeof p);
	}
	int seg = 0;
	for (int j = 0; j < n; j++) {
		double s;
		if (n == 1) {
			s = 0.5 * (sr[0] + sr[1]);
		} else {
			double target = len[na - 1] * j / (n - 1);
			while (seg < na - 2 && len[seg + 1] < target)
				seg++;
			double span = len[seg + 1] - len[seg];
			double f = span > 0 ? (target - len[seg]) / span : 0;
			if (f < 0)
				f = 0;
			if (f > 1)
				f = 1;
			s = sr[0] + (sr[1] - sr[0]) * (seg + f) / (na - 1);
		}
		double X[3];
		line_at(point, dir, s, X);
		if (lc_project_base_point(cell, X, &uv[2 * j]) < 0)
			return LC_EINTERNAL;
	}
	return 0;
}

int lc_stripe_image_points(const lc_cell *cell, int plane, const double hand_R[9],
			   const double hand_t[3], double margin_px, int n, double *uv)
{
	double point[3], dir[3], sr[2];
	if (n < 1)
		return LC_EINVAL;
	int rc = lc_stripe_visible_segment(cell, plane, hand_R, hand_t, margin_px, point, dir, sr, NULL);
	if (rc < 0)
		return rc == LC_EINVAL ? rc : LC_EDEGENERATE;
	return lc_stripe_segment_points(cell, point, dir, sr, n, ARC_SAMPLES, uv);
}
