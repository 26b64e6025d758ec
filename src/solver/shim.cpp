// The extern "C" side of include/lasercal/solver.h (all but lc_solver_solve,
// which is in solve.cpp): handle life cycle, sample validation, the closed
// form alone. No exception crosses: every entry point catches everything.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <exception>
#include <new>
#include <string>

#include "solver/point.hpp"
#include "solver/problem.hpp"

namespace {

// Orthonormality tolerance, the dataset contract's.
constexpr double kMaxOrthoError = 1e-6;

bool all_finite(const double *x, size_t n)
{
	for (size_t i = 0; i < n; i++)
		if (!std::isfinite(x[i]))
			return false;
	return true;
}

double det3(const double R[9])
{
	return R[0] * (R[4] * R[8] - R[5] * R[7]) - R[1] * (R[3] * R[8] - R[5] * R[6]) +
	       R[2] * (R[3] * R[7] - R[4] * R[6]);
}

// Why the sample cannot be used, or "" when it can.
std::string sample_problem(const lc_sample &in, int laser)
{
	char buf[160];
	if (in.plane < 0 || in.plane >= LC_MAX_PLANES) {
		std::snprintf(buf, sizeof buf, "plane %d out of range 0..%d", in.plane, LC_MAX_PLANES - 1);
		return buf;
	}
	if (in.direction < -1) {
		std::snprintf(buf, sizeof buf, "direction %d (must be -1 for the start pose or >= 0)",
			      in.direction);
		return buf;
	}
	if (!all_finite(in.hand.R, 9) || !all_finite(in.hand.t, 3))
		return "hand pose has a non-finite number";
	if (lc_rot_orthonormality_error(in.hand.R) > kMaxOrthoError || det3(in.hand.R) < 0) {
		std::snprintf(buf, sizeof buf, "hand_R is not a rotation (orthonormality error %.2g)",
			      lc_rot_orthonormality_error(in.hand.R));
		return buf;
	}
	if (laser == LC_LASER_POINT && in.n_points != 1) {
		std::snprintf(buf, sizeof buf, "%zu image points (a point laser's sample has one: its spot)", in.n_points);
		return buf;
	}
	if (laser != LC_LASER_POINT && in.n_points < 2) {
		std::snprintf(buf, sizeof buf, "%zu stripe points (at least 2 are needed)", in.n_points);
		return buf;
	}
	if (!in.points)
		return "points must not be NULL";
	if (!all_finite(in.points, 2 * in.n_points))
		return "a stripe point is not finite";
	if (!(in.point_sigma >= 0 && std::isfinite(in.point_sigma)))
		return "point_sigma must be finite and >= 0";
	return "";
}

int fail_with_exception(lc_solver *s, const char *where)
{
	try {
		throw;
	} catch (const std::bad_alloc &) {
		if (s)
			s->err = std::string(where) + ": out of memory";
		return LC_ENOMEM;
	} catch (const std::exception &e) {
		if (s)
			s->err = std::string(where) + ": " + e.what();
	} catch (...) {
		if (s)
			s->err = std::string(where) + ": unknown exception";
	}
	return LC_EINTERNAL;
}

}  // namespace

// The one conversion of a sample at the C/C++ boundary.
lc::Sample lc::Sample::from_c(const lc_sample &in)
{
	Sample s;
	static_cast<lc_sample &>(s) = in;
	s.points = nullptr;
	s.image = s.background = nullptr;
	for (int i = 0; i < 3; i++) {
		for (int j = 0; j < 3; j++)
			s.R(i, j) = in.hand.R[3 * i + j];
		s.t(i) = in.hand.t[i];
	}
	s.uv.reserve(in.n_points);
	for (size_t k = 0; k < in.n_points; k++)
		s.uv.emplace_back(in.points[2 * k], in.points[2 * k + 1]);
	return s;
}

extern "C" void lc_solver_options_default(lc_solver_options *opt)
{
	if (!opt)
		return;
	*opt = lc_solver_options{};
	opt->max_iterations = 100;
	opt->estimate_distortion = 1;
	opt->compute_covariance = 1;
	opt->threads = 1;
	opt->estimate_hand_sigma = 1;
	opt->reject_outliers = 1;
	opt->max_reject_fraction = 0.2;
}

extern "C" lc_solver *lc_solver_create(const lc_solver_options *opt)
{
	try {
		lc_solver *s = new lc_solver;
		if (opt)
			s->opt = *opt;
		else
			lc_solver_options_default(&s->opt);
		s->pb.width = s->opt.image_width;
		s->pb.height = s->opt.image_height;
		return s;
	} catch (...) {
		return nullptr;
	}
}

extern "C" int lc_solver_add_sample(lc_solver *s, const lc_sample *sample)
{
	if (!s)
		return LC_EINVAL;
	try {
		if (!sample) {
			s->err = "add_sample: no sample";
			return LC_EINVAL;
		}
		std::string why = sample_problem(*sample, s->opt.laser);
		if (!why.empty()) {
			s->err = "sample " + std::to_string(s->pb.samples.size()) + ": " + why;
			return LC_EINVAL;
		}
		s->pb.samples.push_back(lc::Sample::from_c(*sample));
		s->pb.n_planes = std::max(s->pb.n_planes, sample->plane + 1);
		return 0;
	} catch (...) {
		return fail_with_exception(s, "add_sample");
	}
}

// The closed form alone. With opt.estimate_distortion (and the image size
// known) the stripes are first straightened by the plumb-line estimate, as
// lc_solver_solve's "+plumb" starts do; its k1, k2 are then reported.
extern "C" int lc_solver_closed_form(lc_solver *s, int constrained, lc_cell *out)
{
	if (!s)
		return LC_EINVAL;
	try {
		if (!out) {
			s->err = "closed_form: no output";
			return LC_EINVAL;
		}
		if (s->pb.samples.empty()) {
			s->err = "closed_form: no samples";
			return LC_EINVAL;
		}
		if (s->opt.laser == LC_LASER_POINT) {  // the spot's closed form, without the distortion estimate
			lc::PointClosedFormOptions pco;
			pco.constrained = constrained != 0;
			s->err.clear();
			return lc::point_closed_form(s->pb, pco, out, &s->err);
		}
		lc::ClosedFormOptions cfo;
		cfo.constrained = constrained != 0;
		if (s->opt.estimate_distortion && s->pb.width > 0 && s->pb.height > 0) {
			std::string e;
			if (lc::estimate_distortion_from_curvature(s->pb, &cfo.c1, &cfo.c2, &e) < 0)
				cfo.c1 = cfo.c2 = 0;  // straight stripes are not needed; go on without
		}
		s->err.clear();
		int rc = lc::closed_form(s->pb, cfo, out, &s->err);
		for (int p = 0; rc == 0 && p < s->pb.n_planes; p++)
			if (out->plane_a[p][0] == 0 && out->plane_a[p][1] == 0 && out->plane_a[p][2] == 0 &&
			    !lc::complete_plane(s->pb, out, p)) {
				s->err = "plane " + std::to_string(p) + ": fewer than two usable stripes";
				rc = LC_EDEGENERATE;
			}
		return rc;
	} catch (...) {
		return fail_with_exception(s, "closed_form");
	}
}

extern "C" const char *lc_solver_error(const lc_solver *s)
{
	if (!s)
		return "no solver";
	return s->err.c_str();
}

extern "C" void lc_solver_free(lc_solver *s)
{
	delete s;
}
