/* Where a cell says the stripe of a pose appears (lasercal/stripe.h): the
 * line where the laser plane of the hand pose meets the working plane,
 * imaged through the cell's camera (distortion included), as the polyline a
 * predicted band is built on. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "lasercal/model.h"
#include "lasercal/render.h"
#include "lasercal/stripe.h"

int lc_stripe_predict(const lc_cell *cell, int plane, const lc_rigid *hand, double **uv, size_t *n,
		      lc_diag *diag)
{
	*uv = NULL;
	*n = 0;
	if (plane < 0 || plane >= cell->n_planes)
		return lc_fail(diag, LC_EINVAL, "stripe prediction: plane %d of %d", plane, cell->n_planes);
	double p0[3], dir[3];
	if (lc_stripe_line_base(cell, plane, hand->R, hand->t, p0, dir) < 0)
		return 0; /* the laser plane is parallel to the working plane: no stripe to predict */
	lc_polyline pl = { 0 };
	/* every 8 px is close enough for a band of tens of pixels; the ends well
	 * outside the image (a band cuts the stripe at its ends: here the plane
	 * has none, the image's border is no end of the stripe) */
	double margin = 0.25 * hypot(cell->camera.width, cell->camera.height);
	int rc = lc_render_base_line(&pl, cell, p0, dir, 8.0, margin);
	if (rc == LC_ENOMEM) {
		lc_polyline_free(&pl);
		return lc_fail(diag, LC_ENOMEM, "stripe prediction: out of memory");
	}
	if (rc < 0 || pl.n < 2) {
		lc_polyline_free(&pl);
		return 0; /* the predicted stripe misses the image */
	}
	*uv = pl.pts;
	*n = pl.n;
	return 0;
}

/* The parameter range of x = p0 + s dir inside the box; 0 when it misses. */
static int clip_to_box(const double p0[3], const double dir[3], const lc_plane_extent *ext, double s[2])
{
	s[0] = -INFINITY;
	s[1] = INFINITY;
	for (int k = 0; k < 3; k++) {
		if (fabs(dir[k]) < 1e-12) {
			if (p0[k] < ext->min[k] || p0[k] > ext->max[k])
				return 0;
			continue;
		}
		double a = (ext->min[k] - p0[k]) / dir[k], b = (ext->max[k] - p0[k]) / dir[k];
		if (a > b) {
			double t = a;
			a = b;
			b = t;
		}
		if (a > s[0])
			s[0] = a;
		if (b < s[1])
			s[1] = b;
	}
	return s[0] < s[1];
}

int lc_stripe_predict_within(const lc_cell *cell, int plane, const lc_rigid *hand, const lc_plane_extent *ext,
			     double **uv, size_t *n, lc_diag *diag)
{
	if (!ext || !ext->set)
		return lc_stripe_predict(cell, plane, hand, uv, n, diag);
	*uv = NULL;
	*n = 0;
	if (plane < 0 || plane >= cell->n_planes)
		return lc_fail(diag, LC_EINVAL, "stripe prediction: plane %d of %d", plane, cell->n_planes);
	double p0[3], dir[3], box[2], vis[2], chord = 0;
	if (lc_stripe_line_base(cell, plane, hand->R, hand->t, p0, dir) < 0 || !clip_to_box(p0, dir, ext, box))
		return 0;
	/* the visible part, grown by half its length on either side (as the
	 * unbounded prediction runs beyond the image), cut by the box */
	double vp[3], vd[3];
	if (lc_stripe_visible_segment(cell, plane, hand->R, hand->t, 0, vp, vd, vis, &chord) < 0)
		return 0;
	/* the same line, maybe another origin and sense: in p0/dir's parameter */
	double off = lc_vec3_dot((double[3]){ vp[0] - p0[0], vp[1] - p0[1], vp[2] - p0[2] }, dir);
	double sense = lc_vec3_dot(vd, dir) < 0 ? -1 : 1;
	double v0 = off + sense * vis[0], v1 = off + sense * vis[1];
	if (v0 > v1) {
		double t = v0;
		v0 = v1;
		v1 = t;
	}
	double grow = 0.5 * (v1 - v0);
	double s0 = fmax(box[0], v0 - grow), s1 = fmin(box[1], v1 + grow);
	if (!(s0 < s1))
		return 0;
	size_t m = (size_t)fmin(512, fmax(16, 2 * chord / 8));
	double *pts = malloc(2 * m * sizeof *pts);
	if (!pts)
		return lc_fail(diag, LC_ENOMEM, "stripe prediction: out of memory");
	size_t k = 0;
	for (size_t i = 0; i < m; i++) {
		double s = s0 + (s1 - s0) * (double)i / (double)(m - 1);
		double x[3] = { p0[0] + s * dir[0], p0[1] + s * dir[1], p0[2] + s * dir[2] };
		if (lc_project_base_point(cell, x, pts + 2 * k) == 0)
			k++;
	}
	if (k < 2) {
		free(pts);
		return 0;
	}
	*uv = pts;
	*n = k;
	return 0;
}
