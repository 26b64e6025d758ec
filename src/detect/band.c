/* The predicted band of the stripe detector (lc_stripe_opts.predict): the
 * distance of a point to the predicted centre curve, and the blocks of the
 * coarse stage the band covers. */
#include <math.h>

#include "detect/detect_internal.h"

double lc_stripe_band_distance(const double *uv, size_t n, double u, double v, int *beyond)
{
	double best = INFINITY;
	int out = 0;
	if (n == 1) {
		if (beyond)
			*beyond = 0;
		return hypot(u - uv[0], v - uv[1]);
	}
	for (size_t i = 0; i + 1 < n; i++) {
		double ax = uv[2 * i], ay = uv[2 * i + 1];
		double dx = uv[2 * i + 2] - ax, dy = uv[2 * i + 3] - ay, l2 = dx * dx + dy * dy;
		double t = l2 > 0 ? ((u - ax) * dx + (v - ay) * dy) / l2 : 0;
		int past = (i == 0 && t < 0) || (i + 2 == n && t > 1);
		double tc = t < 0 ? 0 : t > 1 ? 1 : t;
		double d = hypot(u - ax - tc * dx, v - ay - tc * dy);
		if (d < best) {
			best = d;
			out = past;
		}
	}
	if (beyond)
		*beyond = out;
	return best;
}

void lc_detect_band_mask(const double *uv, size_t n, double reach, double overshoot, int blk, int NX,
			 int NY, unsigned char *mask)
{
	double c0 = 0.5 * (blk - 1);
	for (size_t i = 0; i + 1 < n; i++) {
		double ax = uv[2 * i], ay = uv[2 * i + 1], bx = uv[2 * i + 2], by = uv[2 * i + 3];
		double dx = bx - ax, dy = by - ay, L = hypot(dx, dy);
		double ex = L > 0 ? dx / L : 1, ey = L > 0 ? dy / L : 0;
		/* the ends may be passed by `overshoot` on the first and last segment only */
		double s0 = i == 0 ? -overshoot : -reach, s1 = i + 2 == n ? L + overshoot : L + reach;
		double g = reach + overshoot;
		int X0 = (int)floor((fmin(ax, bx) - g - c0) / blk), X1 = (int)ceil((fmax(ax, bx) + g - c0) / blk);
		int Y0 = (int)floor((fmin(ay, by) - g - c0) / blk), Y1 = (int)ceil((fmax(ay, by) + g - c0) / blk);
		X0 = X0 < 0 ? 0 : X0;
		Y0 = Y0 < 0 ? 0 : Y0;
		X1 = X1 > NX - 1 ? NX - 1 : X1;
		Y1 = Y1 > NY - 1 ? NY - 1 : Y1;
		for (int Y = Y0; Y <= Y1; Y++)
			for (int X = X0; X <= X1; X++) {
				double px = blk * X + c0 - ax, py = blk * Y + c0 - ay;
				double s = px * ex + py * ey, d = fabs(px * ey - py * ex);
				if (s < s0 || s > s1)
					continue;
				/* beyond an inner joint: the distance to the joint */
				if (s < 0 && i > 0)
					d = hypot(px, py);
				else if (s > L && i + 2 < n)
					d = hypot(px - dx, py - dy);
				if (d <= reach)
					mask[(size_t)Y * NX + X] = 1;
			}
	}
}

void lc_detect_band_tangent(const double *uv, size_t n, double u, double v, double *tx, double *ty)
{
	double best = INFINITY;
	*tx = 1;
	*ty = 0;
	for (size_t i = 0; i + 1 < n; i++) {
		double ax = uv[2 * i], ay = uv[2 * i + 1];
		double dx = uv[2 * i + 2] - ax, dy = uv[2 * i + 3] - ay, l2 = dx * dx + dy * dy;
		if (!(l2 > 0))
			continue;
		double t = ((u - ax) * dx + (v - ay) * dy) / l2;
		t = t < 0 ? 0 : t > 1 ? 1 : t;
		double d = hypot(u - ax - t * dx, v - ay - t * dy);
		if (d < best) {
			best = d;
			double l = sqrt(l2);
			*tx = dx / l;
			*ty = dy / l;
		}
	}
}
