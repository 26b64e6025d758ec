/* Where a cell says the stripe of a pose appears (lasercal/stripe.h): the
 * line where the laser plane of the hand pose meets the working plane,
 * imaged through the cell's camera (distortion included), as the polyline a
 * predicted band is built on. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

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
