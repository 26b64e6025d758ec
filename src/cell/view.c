/* The stripe in view (include/lasercal/model.h): which part of a stripe the
 * camera sees, and its noise-free image. The planner designs poses with it,
 * the prediction and the simulation make stripes with it. */
#include <math.h>
#include <string.h>

#include "lasercal/common.h"
#include "lasercal/model.h"

/* Visible-segment search: samples over +-SEARCH_RANGE * (camera-to-line
 * distance), i.e. viewing angles up to ~87 deg off the line's foot point. */
#define SEARCH_SAMPLES 4001
#define SEARCH_RANGE 20.0
/* Image arc length is tabulated at this many points to space the stripe's points. */
#define ARC_SAMPLES 512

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

int lc_stripe_image_points(const lc_cell *cell, int plane, const double hand_R[9],
			   const double hand_t[3], double margin_px, int n, double *uv)
{
	double point[3], dir[3], sr[2];
	if (n < 1)
		return LC_EINVAL;
	int rc = lc_stripe_visible_segment(cell, plane, hand_R, hand_t, margin_px, point, dir, sr, NULL);
	if (rc < 0)
		return rc == LC_EINVAL ? rc : LC_EDEGENERATE;
	/* the image arc length along [sr0, sr1], tabulated */
	double len[ARC_SAMPLES], prev[2] = { 0, 0 };
	for (int i = 0; i < ARC_SAMPLES; i++) {
		double x[3], p[2];
		line_at(point, dir, sr[0] + (sr[1] - sr[0]) * i / (ARC_SAMPLES - 1), x);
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
			double target = len[ARC_SAMPLES - 1] * j / (n - 1);
			while (seg < ARC_SAMPLES - 2 && len[seg + 1] < target)
				seg++;
			double span = len[seg + 1] - len[seg];
			double f = span > 0 ? (target - len[seg]) / span : 0;
			if (f < 0)
				f = 0;
			if (f > 1)
				f = 1;
			s = sr[0] + (sr[1] - sr[0]) * (seg + f) / (ARC_SAMPLES - 1);
		}
		double X[3];
		line_at(point, dir, s, X);
		if (lc_project_base_point(cell, X, &uv[2 * j]) < 0)
			return LC_EINTERNAL;
	}
	return 0;
}
