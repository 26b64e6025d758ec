/* The opencv camera model: OpenCV's and ROS's plumb_bob (Brown-Conrady with
 * k3), which maps the undistorted point to the distorted one, the opposite
 * direction of the paper's eq. (1). A camera estimated with it is written to
 * the OpenCV and ROS files as it is: the export is exact by construction. */
#include <math.h>
#include <string.h>

#include "lasercal/model.h"

const char *lc_camera_model_name(int model)
{
	switch (model) {
	case LC_CAMERA_PAPER:
		return "paper";
	case LC_CAMERA_OPENCV:
		return "opencv";
	default:
		return NULL;
	}
}

int lc_camera_model_from_name(const char *name)
{
	if (name && strcmp(name, "paper") == 0)
		return LC_CAMERA_PAPER;
	if (name && strcmp(name, "opencv") == 0)
		return LC_CAMERA_OPENCV;
	return -1;
}

/* x_d and its Jacobian d x_d / d x_u (row-major; NULL: not wanted). */
static void forward_jac(const lc_camera *c, double x, double y, double xd[2], double J[4])
{
	const double r2 = x * x + y * y;
	const double f = 1 + r2 * (c->k1 + r2 * (c->k2 + r2 * c->k3));
	xd[0] = x * f + 2 * c->p1 * x * y + c->p2 * (r2 + 2 * x * x);
	xd[1] = y * f + c->p1 * (r2 + 2 * y * y) + 2 * c->p2 * x * y;
	if (!J)
		return;
	const double fp = c->k1 + r2 * (2 * c->k2 + 3 * c->k3 * r2); /* d f / d r2 */
	const double cross = 2 * x * y * fp + 2 * c->p1 * x + 2 * c->p2 * y;
	J[0] = f + 2 * x * x * fp + 2 * c->p1 * y + 6 * c->p2 * x;
	J[1] = cross;
	J[2] = cross;
	J[3] = f + 2 * y * y * fp + 6 * c->p1 * y + 2 * c->p2 * x;
}

void lc_camera_opencv_forward(const lc_camera *c, const double xu[2], double xd[2])
{
	forward_jac(c, xu[0], xu[1], xd, NULL);
}

int lc_camera_opencv_distort(const lc_camera *c, const double xu[2], double uv[2])
{
	double xd[2], J[4];
	forward_jac(c, xu[0], xu[1], xd, J);
	/* Beyond the radial fold (d r_d / d r_u <= 0) the forward map folds the
	 * image back onto itself: no camera sees such a point there. */
	const double r2 = xu[0] * xu[0] + xu[1] * xu[1];
	if (1 + r2 * (3 * c->k1 + r2 * (5 * c->k2 + 7 * c->k3 * r2)) <= 0 || !isfinite(xd[0]) ||
	    !isfinite(xd[1]))
		return -1;
	uv[0] = c->fu * xd[0] + c->u0;
	uv[1] = c->fv * xd[1] + c->v0;
	return 0;
}

void lc_camera_opencv_undistort(const lc_camera *c, double u, double v, double xu[2])
{
	const double xd[2] = { (u - c->u0) / c->fu, (v - c->v0) / c->fv };
	double x = xd[0], y = xd[1];
	for (int it = 0; it < 50; it++) {
		double f[2], J[4];
		forward_jac(c, x, y, f, J);
		const double ex = f[0] - xd[0], ey = f[1] - xd[1];
		const double det = J[0] * J[3] - J[1] * J[2];
		if (!(fabs(det) > 1e-12))
			break;
		const double dx = (J[3] * ex - J[1] * ey) / det, dy = (-J[2] * ex + J[0] * ey) / det;
		x -= dx;
		y -= dy;
		if (fabs(dx) + fabs(dy) < 1e-15 * (1 + fabs(x) + fabs(y)))
			break;
	}
	xu[0] = x;
	xu[1] = y;
}
