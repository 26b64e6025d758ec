// The point mode's distortion estimate (src/solver/point.hpp): the spots of
// one hand orientation are the projective image of its translations, so the
// radial correction about the image centre that makes every group's DLT fit
// best is an estimate of the lens's radial distortion (c2 = 0: one number,
// which ~10 spots per orientation determine well). A scan in the
// displacement of the image corner, then golden-section search.
#include <cmath>
#include <limits>

#include "solver/point.hpp"

namespace lc {

int point_estimate_distortion(const Problem &pb, double *c1, double *c2, std::string *err)
{
	*c1 = *c2 = 0;
	if (pb.width <= 0 || pb.height <= 0) {
		*err = "the image size is needed";
		return LC_EINVAL;
	}
	const double rc = 0.5 * std::hypot(pb.width, pb.height);
	// c1 from the corner displacement delta (px): delta = c1 rc^3
	auto cost = [&](double delta, bool *ok) {
		double ss;
		size_t dof;
		std::string e;
		*ok = point_grid_residual(pb, delta / (rc * rc * rc), 0, &ss, &dof, &e) == 0;
		return *ok ? ss : std::numeric_limits<double>::infinity();
	};
	bool ok;
	double ss0;
	size_t dof;
	LC_TRY(point_grid_residual(pb, 0, 0, &ss0, &dof, err));
	if (dof < 8) {
		*err = "too few spots per hand orientation beyond the DLT's to see the distortion";
		return LC_EDEGENERATE;
	}
	const int n = 48;
	const double span = 0.3 * rc;
	double best = ss0, best_d = 0;
	for (int i = 0; i <= n; i++) {
		const double d = -span + 2 * span * i / n, c = cost(d, &ok);
		if (ok && c < best)
			best = c, best_d = d;
	}
	double a = best_d - 2 * span / n, b = best_d + 2 * span / n;
	const double gr = (std::sqrt(5.0) - 1) / 2;
	double x1 = b - gr * (b - a), x2 = a + gr * (b - a);
	double f1 = cost(x1, &ok), f2 = cost(x2, &ok);
	for (int it = 0; it < 60 && b - a > 1e-6; it++) {
		if (f1 < f2) {
			b = x2, x2 = x1, f2 = f1;
			x1 = b - gr * (b - a), f1 = cost(x1, &ok);
		} else {
			a = x1, x1 = x2, f1 = f2;
			x2 = a + gr * (b - a), f2 = cost(x2, &ok);
		}
	}
	const double d = 0.5 * (a + b);
	if (std::fabs(d) < 0.5)  // under half a pixel at the corner: nothing to correct
		return 0;
	*c1 = d / (rc * rc * rc);
	return 0;
}

}  // namespace lc
