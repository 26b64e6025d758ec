/* The point laser's spot (include/lasercal/model.h): where a ray fixed in the
 * hand frame meets a working plane, and its image. */
#include <math.h>

#include "lasercal/common.h"
#include "lasercal/model.h"

int lc_point_ray_normalize(double point[3], double dir[3])
{
	if (lc_vec3_normalize(dir) < 0)
		return -1;
	double k = lc_vec3_dot(point, dir);
	for (int i = 0; i < 3; i++)
		point[i] -= k * dir[i];
	return 0;
}

int lc_spot_base(const lc_cell *cell, int plane, const double R[9], const double t[3], double X[3])
{
	if (cell->laser != LC_LASER_POINT || plane < 0 || plane >= cell->n_planes)
		return LC_EINVAL;
	double n[3], d, p[3], D[3];
	if (lc_plane_from_a(cell->plane_a[plane], n, &d) < 0)
		return LC_EINVAL;
	lc_mat3_apply(R, cell->laser_point, p);
	lc_mat3_apply(R, cell->laser_dir, D);
	for (int i = 0; i < 3; i++)
		p[i] += t[i];
	double den = lc_vec3_dot(n, D);
	if (!(fabs(den) > 1e-9))
		return LC_EDEGENERATE;
	double lambda = (d - lc_vec3_dot(n, p)) / den;
	if (!(lambda > 0))
		return LC_EDEGENERATE;
	for (int i = 0; i < 3; i++)
		X[i] = p[i] + lambda * D[i];
	return 0;
}

int lc_spot_image_point(const lc_cell *cell, int plane, const double R[9], const double t[3],
			double margin_px, double uv[2])
{
	double X[3];
	LC_TRY(lc_spot_base(cell, plane, R, t, X));
	if (lc_project_base_point(cell, X, uv) < 0)
		return LC_EDEGENERATE;
	const lc_camera *k = &cell->camera;
	if (!(uv[0] >= margin_px && uv[0] <= k->width - 1 - margin_px && uv[1] >= margin_px &&
	      uv[1] <= k->height - 1 - margin_px))
		return LC_EDEGENERATE;
	return 0;
}
