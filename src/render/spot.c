/* A point laser's spot in the renderer's laser layer (see include/lasercal/render.h). */
#include "lasercal/render.h"

#include <math.h>

void lc_canvas_spot(lc_canvas *cv, double x, double y, double sx, double sy, double angle_deg, double amplitude)
{
	if (!(sx > 0) || !(sy > 0))
		return;
	double a = angle_deg * M_PI / 180, c = cos(a), s = sin(a);
	double ix = 1 / (sx * sx), iy = 1 / (sy * sy);
	/* the inverse covariance R diag(ix, iy) R^T */
	double p = c * c * ix + s * s * iy, q = s * s * ix + c * c * iy, r = c * s * (ix - iy);
	double R = 7 * fmax(sx, sy); /* exp(-24.5): below any quantisation */
	int x0 = (int)fmax(0, floor(x - R)), x1 = (int)fmin(cv->width - 1, ceil(x + R));
	int y0 = (int)fmax(0, floor(y - R)), y1 = (int)fmin(cv->height - 1, ceil(y + R));
	for (int py = y0; py <= y1; py++)
		for (int px = x0; px <= x1; px++) {
			double dx = px - x, dy = py - y;
			cv->laser[(size_t)py * cv->width + px] +=
				(float)(amplitude * exp(-0.5 * (p * dx * dx + 2 * r * dx * dy + q * dy * dy)));
		}
}
