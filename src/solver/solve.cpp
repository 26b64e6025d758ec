// lc_solver_solve: a robust start for the refinement, then the refinement on
// all points and the covariance.
//
// The paper's closed form alone is fragile (short translations, plane poses
// close together, strong distortion, hand-pose noise), so several closed-form
// variants are computed, each is refined briefly on a subsample, and the best
// (lowest cost among the sane ones) is refined on all points to convergence.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <exception>
#include <limits>
#include <map>
#include <string>
#include <vector>

#include "lasercal/log.h"
#include "solver/opencv_model.hpp"
#include "solver/problem.hpp"

namespace {

double since(std::chrono::steady_clock::time_point t0)
{
	return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

const size_t kStartGroups = 3;   // per plane, for the closed forms
const size_t kStartPoints = 60;  // per sample, for the closed forms
const size_t kQuickPoints = 40;  // per sample, for ranking the starts
const double kMinPixelSigma = 0.01;  // px, floor of the estimated point noise

struct Candidate {
	const char *name;
	lc::ClosedFormOptions cfo;
	lc_cell closed_form{};
	lc::RefineResult quick;  // the brief refinement on a subsample
};

// The plumb-line correction is radial distortion in pixel units about the
// image centre; if the closed form did not already carry it over, express it
// as the model's k1, k2 so that the refinement starts from it.
void adopt_plumb_distortion(const lc::ClosedFormOptions &cfo, lc_cell *c)
{
	if ((cfo.c1 == 0 && cfo.c2 == 0) || c->camera.k1 != 0 || c->camera.k2 != 0)
		return;
	const double f2 = c->camera.fu * c->camera.fv;
	c->camera.k1 = cfo.c1 * f2;
	c->camera.k2 = cfo.c2 * f2 * f2;
}

void fill(const lc::Problem &pb, const Candidate &c, const lc::RefineResult &r, lc_solution *out)
{
	out->closed_form = c.closed_form;
	out->refined = r.cell;
	out->sigma = r.sigma;
	out->converged = r.converged;
	out->rms_px = r.rms_px;
	out->samples = pb.samples.size();
	out->points = r.points;
	out->iterations = r.iterations;
	out->cost = r.cost;
	std::snprintf(out->start, sizeof out->start, "%s", c.name);
}

// The data a start needs: at most `max_groups` hand-orientation groups per
// plane (the first ones) and `max_points` points per sample, evenly spread
// along the stripe. The closed form's cost grows with the cube of the number
// of samples, and the refinement on all data follows anyway.
lc::Problem thinned(const lc::Problem &pb, size_t max_groups, size_t max_points)
{
	lc::Problem t = pb;
	t.samples.clear();
	std::map<int, std::vector<int>> groups;  // plane -> groups kept
	for (const lc::Sample &smp : pb.samples) {
		std::vector<int> &g = groups[smp.plane];
		if (std::find(g.begin(), g.end(), smp.group) == g.end()) {
			if (g.size() >= max_groups)
				continue;
			g.push_back(smp.group);
		}
		lc::Sample c = smp;
		const size_t n = c.uv.size();
		if (n > max_points) {
			std::vector<Eigen::Vector2d> keep;
			keep.reserve(max_points);
			for (size_t i = 0; i < max_points; i++)
				keep.push_back(c.uv[i * (n - 1) / (max_points - 1)]);
			c.uv.swap(keep);
		}
		t.samples.push_back(std::move(c));
	}
	return t;
}

int solve(lc_solver *s, lc_solution *out)
{
	const lc_solver_options &opt = s->opt;
	const lc::Problem &pb = s->pb;
	if (pb.samples.empty()) {
		s->err = "no samples";
		return LC_EINVAL;
	}
	const auto t0 = std::chrono::steady_clock::now();
	// (0) the estimator: the paper's eq. (26), or errors-in-variables with
	// the points weighted by their noise (given, or from the data)
	if (!(opt.hand_sigma_mm >= 0 && opt.hand_sigma_deg >= 0 && std::isfinite(opt.hand_sigma_mm) &&
	      std::isfinite(opt.hand_sigma_deg)) ||
	    !(opt.pixel_sigma >= 0 && std::isfinite(opt.pixel_sigma))) {
		s->err = "solver options: hand and pixel sigmas must be finite and >= 0";
		return LC_EINVAL;
	}
	const bool eiv = opt.hand_sigma_mm > 0 || opt.hand_sigma_deg > 0;
	const bool weighted = eiv || opt.robust_loss;
	std::snprintf(out->estimator, sizeof out->estimator, "%s", eiv ? "eiv" : "paper");
	out->hand_sigma_mm = opt.hand_sigma_mm;
	out->hand_sigma_deg = opt.hand_sigma_deg;
	out->robust_loss = opt.robust_loss != 0;
	out->pixel_sigma = std::numeric_limits<double>::quiet_NaN();
	if (weighted) {
		out->pixel_sigma = opt.pixel_sigma;
		std::vector<double> det;  // the detector's noise of each sample, when all have one
		for (const lc::Sample &smp : pb.samples)
			if (smp.point_sigma > 0)
				det.push_back(smp.point_sigma);
		if (!(opt.pixel_sigma > 0) && det.size() == pb.samples.size()) {
			std::nth_element(det.begin(), det.begin() + det.size() / 2, det.end());
			out->pixel_sigma = det[det.size() / 2];  // reported; each sample has its own
			out->pixel_sigma_estimated = 2;
		} else if (!(opt.pixel_sigma > 0)) {
			out->pixel_sigma = lc::estimate_pixel_sigma(pb);
			out->pixel_sigma_estimated = 1;
			if (!std::isfinite(out->pixel_sigma)) {
				s->err = "the point noise cannot be estimated (no stripe with 15 points or more): "
					 "give pixel_sigma";
				return LC_EINVAL;
			}
			// no detector is better than this; keeps noise-free data finite
			out->pixel_sigma = std::max(out->pixel_sigma, kMinPixelSigma);
		}
		static const char *const src[] = { "given", "from the data", "median of the detector's" };
		LC_LOG(LC_LOG_INFO, "solve: %s estimator, pixel sigma %.3g px (%s), hand sigma %g mm %g deg%s",
		       out->estimator, out->pixel_sigma, src[out->pixel_sigma_estimated],
		       opt.hand_sigma_mm, opt.hand_sigma_deg, opt.robust_loss ? ", Cauchy loss" : "");
	}
	const lc::Problem start_pb = thinned(pb, kStartGroups, kStartPoints);
	const bool start_is_subset = start_pb.samples.size() < pb.samples.size();

	// (1) plumb-line distortion estimate for the "+plumb" starts
	double c1 = 0, c2 = 0;
	bool have_plumb = false;
	if (!opt.full_closed_form_only) {
		std::string e;
		have_plumb = lc::estimate_distortion_from_curvature(start_pb, &c1, &c2, &e) == 0 &&
			     std::isfinite(c1) && std::isfinite(c2);
		if (!have_plumb)
			LC_LOG(LC_LOG_INFO, "solve: no plumb-line distortion estimate (%s)", e.c_str());
		// A correction that moves the image corners by under half a pixel
		// cannot change the closed form: skip the "+plumb" starts.
		const double rc = 0.5 * std::hypot(pb.width > 0 ? pb.width : opt.image_width,
						   pb.height > 0 ? pb.height : opt.image_height);
		if (have_plumb && std::fabs(c1) * rc * rc * rc + std::fabs(c2) * std::pow(rc, 5) < 0.5)
			have_plumb = false;
		LC_LOG(LC_LOG_DEBUG, "solve: plumb line c1 %.4g c2 %.4g, %.3f s", c1, c2, since(t0));
	}

	// (2) candidate starts, each refined briefly on a subsample
	std::vector<Candidate> cands;
	auto add = [&](const char *name, bool constrained, bool plumb) {
		Candidate c;
		c.name = name;
		c.cfo.constrained = constrained;
		if (plumb)
			c.cfo.c1 = c1, c.cfo.c2 = c2;
		cands.push_back(c);
	};
	add("full", false, false);
	if (!opt.full_closed_form_only) {
		if (have_plumb)
			add("full+plumb", false, true);
		add("constrained", true, false);
		if (have_plumb)
			add("constrained+plumb", true, true);
	}

	lc::RefineOptions quick;
	quick.max_iterations = opt.closed_form_only ? 0 : 30;
	quick.compute_covariance = false;
	quick.threads = opt.threads;
	quick.max_points_per_sample = kQuickPoints;
	quick.robust = opt.robust_loss != 0;  // outliers would mislead the ranking too
	quick.pixel_sigma = out->pixel_sigma;
	quick.use_point_sigma = out->pixel_sigma_estimated == 2;

	std::string first_err;
	std::vector<Candidate *> ranked;
	Candidate *first_ok = nullptr;  // the first start whose closed form exists
	for (Candidate &c : cands) {
		std::string e;
		int rc = lc::closed_form(start_pb, c.cfo, &c.closed_form, &e);
		if (rc < 0 && start_is_subset)  // the groups left out may be the ones it needs
			rc = lc::closed_form(thinned(pb, pb.samples.size(), kStartPoints), c.cfo, &c.closed_form, &e);
		if (rc < 0) {
			LC_LOG(LC_LOG_INFO, "solve: start %s: %s", c.name, e.c_str());
			if (first_err.empty())
				first_err = std::string(c.name) + " closed form: " + e;
			continue;
		}
		adopt_plumb_distortion(c.cfo, &c.closed_form);
		LC_LOG(LC_LOG_DEBUG, "solve: start %s: closed form fu %.2f, %.3f s", c.name, c.closed_form.camera.fu,
		       since(t0));
		out->starts_tried++;
		if (!first_ok)
			first_ok = &c;
		c.quick.cell = c.closed_form;
		// Distortion held at the start's value first: a poor start with free
		// distortion is where the refinement runs away.
		quick.estimate_distortion = false;
		if (lc::refine(pb, c.closed_form, quick, &c.quick, &e) < 0) {
			LC_LOG(LC_LOG_INFO, "solve: start %s: %s", c.name, e.c_str());
			continue;
		}
		if (!opt.closed_form_only && opt.estimate_distortion) {
			lc::RefineResult freed;
			quick.estimate_distortion = true;
			if (lc::refine(pb, c.quick.sane ? c.quick.cell : c.closed_form, quick, &freed, &e) == 0 &&
			    freed.sane && (!c.quick.sane || freed.cost < c.quick.cost))
				c.quick = freed;
		}
		LC_LOG(LC_LOG_DEBUG, "solve: start %s: quick cost %.6g (rms %.3g px, %d iterations)%s, %.3f s",
		       c.name, c.quick.cost, c.quick.rms_px, c.quick.iterations, c.quick.sane ? "" : ", not sane",
		       since(t0));
		if (c.quick.sane)
			ranked.push_back(&c);
	}
	if (out->starts_tried == 0) {
		s->err = first_err.empty() ? "no start could be computed" : first_err;
		return LC_EDEGENERATE;
	}
	std::stable_sort(ranked.begin(), ranked.end(),
			 [](const Candidate *a, const Candidate *b) { return a->quick.cost < b->quick.cost; });
	// Starts that reached the same minimum (or the noise-free floor) tie:
	// prefer the simplest (earliest).
	for (size_t i = 1; i < ranked.size(); i++)
		if (ranked[i]->quick.cost <= ranked[0]->quick.cost * (1 + 1e-9) + 1e-12 && ranked[i] < ranked[0])
			std::swap(ranked[0], ranked[i]);

	if (opt.closed_form_only) {  // no refinement: report the best start as is
		Candidate *c = ranked.empty() ? first_ok : ranked[0];
		lc::RefineOptions eval = quick;
		eval.max_points_per_sample = 0;  // rms over all points
		lc::RefineResult r;
		std::string e;
		if (lc::refine(pb, c->closed_form, eval, &r, &e) < 0)
			r = c->quick;
		r.cell = c->closed_form;
		r.converged = false;
		fill(pb, *c, r, out);
		return 0;
	}
	if (ranked.empty()) {
		s->err = "no start refined to a sane solution";
		fill(pb, *first_ok, first_ok->quick, out);
		return LC_ENOCONV;
	}

	// (3) the best start on all points, to convergence; the runner-up if it fails
	lc::RefineOptions full;
	full.max_iterations = opt.max_iterations > 0 ? opt.max_iterations : 100;
	full.estimate_distortion = opt.estimate_distortion;
	full.compute_covariance = opt.compute_covariance;
	full.threads = opt.threads;
	full.verbose = opt.verbose;
	full.initial_trust_region_radius = 1e8;  // the quick refinement is already close
	full.hand_sigma_mm = opt.hand_sigma_mm;
	full.hand_sigma_deg = opt.hand_sigma_deg;
	full.pixel_sigma = out->pixel_sigma;
	full.robust = opt.robust_loss != 0;
	full.use_point_sigma = out->pixel_sigma_estimated == 2;
	bool have = false;
	lc::RefineResult best;
	for (size_t i = 0; i < ranked.size() && i < 2; i++) {
		lc::RefineResult r;
		std::string e;
		lc_cell start = ranked[i]->quick.cell;
		if (opt.camera_model == LC_CAMERA_OPENCV)  // the starts are the paper's model
			lc::opencv_start_from_paper(&start.camera);
		if (lc::refine(pb, start, full, &r, &e) < 0) {
			s->err = e;
			continue;
		}
		LC_LOG(LC_LOG_DEBUG, "solve: final from %s: cost %.6g, %d iterations, %s, %.3f s", ranked[i]->name,
		       r.cost, r.iterations, r.converged ? "converged" : "not converged", since(t0));
		if (!r.converged)
			s->err = std::string("start ") + ranked[i]->name + ": " + e;
		if (!have || (r.converged && !best.converged) ||
		    (r.converged == best.converged && r.cost < best.cost)) {
			best = r;
			fill(pb, *ranked[i], r, out);
			have = true;
		}
		if (r.converged)
			break;
	}
	if (!have)
		return LC_EINTERNAL;
	if (!best.converged)
		return LC_ENOCONV;
	s->err.clear();
	return 0;
}

}  // namespace

extern "C" int lc_solver_solve(lc_solver *s, lc_solution *out)
{
	if (!s || !out)
		return LC_EINVAL;
	auto t0 = std::chrono::steady_clock::now();
	std::memset(out, 0, sizeof *out);
	double *sig = reinterpret_cast<double *>(&out->sigma);
	for (size_t i = 0; i < sizeof out->sigma / sizeof(double); i++)
		sig[i] = std::numeric_limits<double>::quiet_NaN();
	int rc;
	try {
		rc = solve(s, out);
	} catch (const std::exception &e) {
		s->err = std::string("solver: ") + e.what();
		rc = LC_EINTERNAL;
	} catch (...) {
		s->err = "solver: unknown exception";
		rc = LC_EINTERNAL;
	}
	out->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
	return rc;
}
