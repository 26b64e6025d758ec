/* Staubli pose convention: x y z rx ry rz (mm, deg) mean
 * T = Trans(x,y,z) Rx(rx) Ry(ry) Rz(rz), rotations about the moving axes. */
#include "lasercal/link.h"

#include <math.h>

static const double DEG = M_PI / 180.0;

void lc_staubli_to_rigid(const double p[6], lc_rigid *T)
{
	double ca = cos(p[3] * DEG), sa = sin(p[3] * DEG);
	double cb = cos(p[4] * DEG), sb = sin(p[4] * DEG);
	double cc = cos(p[5] * DEG), sc = sin(p[5] * DEG);
	/* Rx(a) Ry(b) Rz(c) multiplied out */
	double *R = T->R;
	R[0] = cb * cc;                R[1] = -cb * sc;               R[2] = sb;
	R[3] = ca * sc + sa * sb * cc; R[4] = ca * cc - sa * sb * sc; R[5] = -sa * cb;
	R[6] = sa * sc - ca * sb * cc; R[7] = sa * cc + ca * sb * sc; R[8] = ca * cb;
	T->t[0] = p[0];
	T->t[1] = p[1];
	T->t[2] = p[2];
}

/* (-180, 180]: the controller's range, so -180 and 180 print alike. */
static double wrap180(double d)
{
	if (d <= -180.0)
		d += 360.0;
	if (d > 180.0)
		d -= 360.0;
	return d;
}

int lc_staubli_from_rigid(const lc_rigid *T, double p[6])
{
	const double *R = T->R;
	for (int i = 0; i < 9; i++)
		if (!isfinite(R[i]))
			return LC_EINVAL;
	for (int i = 0; i < 3; i++)
		if (!isfinite(T->t[i]))
			return LC_EINVAL;
	double det = R[0] * (R[4] * R[8] - R[5] * R[7]) - R[1] * (R[3] * R[8] - R[5] * R[6]) +
		     R[2] * (R[3] * R[7] - R[4] * R[6]);
	if (lc_rot_orthonormality_error(R) > 1e-6 || det < 0)
		return LC_EINVAL;
	double cb = hypot(R[0], R[1]);
	double a, b = atan2(R[2], cb), c;
	if (cb > 1e-9) {
		a = atan2(-R[5], R[8]);
		c = atan2(-R[1], R[0]);
	} else {
		/* gimbal lock: only rx +- rz is defined; put it all in rz */
		a = 0.0;
		c = atan2(R[3], R[4]);
	}
	p[0] = T->t[0];
	p[1] = T->t[1];
	p[2] = T->t[2];
	p[3] = wrap180(a / DEG);
	p[4] = b / DEG;
	p[5] = wrap180(c / DEG);
	return 0;
}
