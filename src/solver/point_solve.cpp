// lc_solver_solve for a point laser (src/solver/point.hpp): the robust start
// (closed-form variants, each refined briefly, the best kept), then the
// refinement to convergence and the covariance. The line mode's scheme
// (src/solver/solve.cpp) with the spot's closed form and refinement.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <vector>

#include "lasercal/log.h"
#include "solver/geometry.hpp"
#include "solver/point.hpp"

namespace lc {
namespace {

// Refined candidates kept to the full refinement (the best by cost of those
// that converge wins).
constexpr size_t kFullStarts = 3;
// The start's refinement: a noisy spot closed form can be far off (tens of
// % in f at the paper's noise) and Levenberg-Marquardt then needs a few
// hundred steps to reach the minimum; the final refinement (max_iterations,
// default 100) then starts near it.
constexpr int kQuickIterations = 300;
// The local-minimum test of (3): refined spot RMS against the orientations'
// DLT fits (measured at the paper's noise: 1.2 - 1.4 x at the true minimum,
// 15 x at a wrong one).
constexpr double kMaxFitRatio = 3.0;
constexpr double kFitFloorPx = 0.01;

struct PointCandidate {
	const char *name;
	PointClosedFormOptions cfo;
	lc_cell closed_form{};
	RefineResult quick;
};

void adopt_distortion(const PointClosedFormOptions &cfo, lc_cell *c)
{
	if ((cfo.c1 == 0 && cfo.c2 == 0) || c->camera.k1 != 0 || c->camera.k2 != 0)
		return;
	const double f2 = c->camera.fu * c->camera.fv;
	c->camera.k1 = cfo.c1 * f2;
	c->camera.k2 = cfo.c2 * f2 * f2;
}

void fill(const Problem &pb, const PointCandidate &c, const RefineResult &r, lc_solution *out)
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

// The spot noise of the weighted estimators: given, or the detector's.
bool spot_sigma(const lc_solver_options &opt, const Problem &pb, lc_solution *out, std::string *err)
{
	if (opt.pixel_sigma > 0) {
		out->pixel_sigma = opt.pixel_sigma;
		return true;
	}
	std::vector<double> det;
	for (const Sample &s : pb.samples)
		if (s.point_sigma > 0)
			det.push_back(s.point_sigma);
	if (det.size() != pb.samples.size()) {
		*err = "the spot noise cannot be estimated from one spot per image: give pixel_sigma, or record the spot detector's point_sigma with every sample";
		return false;
	}
	std::nth_element(det.begin(), det.begin() + long(det.size() / 2), det.end());
	out->pixel_sigma = det[det.size() / 2];
	out->pixel_sigma_estimated = 2;
	return true;
}

}  // namespace

int point_solve(lc_solver *s, lc_solution *out)
{
	const lc_solver_options &opt = s->opt;
	const Problem &pb = s->pb;
	if (pb.samples.empty()) {
		s->err = "no samples";
		return LC_EINVAL;
	}
	if (!(opt.hand_sigma_mm >= 0 && opt.hand_sigma_deg >= 0 && std::isfinite(opt.hand_sigma_mm) &&
	      std::isfinite(opt.hand_sigma_deg)) ||
	    !(opt.pixel_sigma >= 0 && std::isfinite(opt.pixel_sigma))) {
		s->err = "solver options: hand and pixel sigmas must be finite and >= 0";
		return LC_EINVAL;
	}
	out->refined.laser = out->closed_form.laser = LC_LASER_POINT;  // also for a failed solve's result
	const bool eiv = opt.hand_sigma_mm > 0 || opt.hand_sigma_deg > 0;
	const bool weighted = eiv || opt.robust_loss;
	std::snprintf(out->estimator, sizeof out->estimator, "%s", eiv ? "eiv" : "paper");
	out->hand_sigma_mm = opt.hand_sigma_mm;
	out->hand_sigma_deg = opt.hand_sigma_deg;
	out->robust_loss = opt.robust_loss != 0;
	out->pixel_sigma = std::numeric_limits<double>::quiet_NaN();
	if (weighted && !spot_sigma(opt, pb, out, &s->err))
		return LC_EINVAL;

	// (1) the spots' distortion estimate for the "+grid" starts
	double c1 = 0, c2 = 0;
	bool have_grid = false;
	if (!opt.full_closed_form_only && opt.estimate_distortion) {
		std::string e;
		have_grid = point_estimate_distortion(pb, &c1, &c2, &e) == 0 && (c1 != 0 || c2 != 0);
		if (!have_grid && !e.empty())
			LC_LOG(LC_LOG_INFO, "solve: no spot-grid distortion estimate (%s)", e.c_str());
	}

	// (2) the candidate starts, each refined briefly
	std::vector<PointCandidate> cands;
	auto add = [&](const char *name, bool constrained, bool grid) {
		PointCandidate c;
		c.name = name;
		c.cfo.constrained = constrained;
		if (grid)
			c.cfo.c1 = c1, c.cfo.c2 = c2;
		cands.push_back(c);
	};
	add("full", false, false);
	if (!opt.full_closed_form_only) {
		if (have_grid)
			add("full+grid", false, true);
		add("constrained", true, false);
		if (have_grid)
			add("constrained+grid", true, true);
	}
	RefineOptions quick;
	quick.max_iterations = opt.closed_form_only ? 0 : kQuickIterations;
	quick.compute_covariance = false;
	quick.threads = opt.threads;
	quick.robust = opt.robust_loss != 0;
	quick.pixel_sigma = out->pixel_sigma;
	quick.use_point_sigma = out->pixel_sigma_estimated == 2;

	std::string first_err;
	std::vector<PointCandidate *> ranked;
	PointCandidate *first_ok = nullptr;
	for (PointCandidate &c : cands) {
		std::string e;
		if (point_closed_form(pb, c.cfo, &c.closed_form, &e) < 0) {
			LC_LOG(LC_LOG_INFO, "solve: start %s: %s", c.name, e.c_str());
			if (first_err.empty())
				first_err = e;
			continue;
		}
		adopt_distortion(c.cfo, &c.closed_form);
		out->starts_tried++;
		if (!first_ok)
			first_ok = &c;
		c.quick.cell = c.closed_form;
		quick.estimate_distortion = false;  // distortion held first: a poor start runs away with it free
		// staged: skew and principal point held first (a poor start trades them
		// against the camera pose), then freed
		RefineResult held;
		if (point_refine(pb, c.closed_form, quick, &held, &e, true) < 0) {
			LC_LOG(LC_LOG_INFO, "solve: start %s: %s", c.name, e.c_str());
			continue;
		}
		if (opt.closed_form_only || point_refine(pb, held.sane ? held.cell : c.closed_form, quick, &c.quick, &e) < 0 ||
		    !c.quick.sane || (held.sane && held.cost < c.quick.cost))
			c.quick = held;
		if (!opt.closed_form_only && opt.estimate_distortion) {
			RefineResult freed;
			quick.estimate_distortion = true;
			if (point_refine(pb, c.quick.sane ? c.quick.cell : c.closed_form, quick, &freed, &e) == 0 &&
			    freed.sane && (!c.quick.sane || freed.cost < c.quick.cost))
				c.quick = freed;
		}
		LC_LOG(LC_LOG_DEBUG, "solve: point start %s: quick cost %.6g (rms %.3g px)%s", c.name, c.quick.cost,
		       c.quick.rms_px, c.quick.sane ? "" : ", not sane");
		if (c.quick.sane)
			ranked.push_back(&c);
	}
	if (out->starts_tried == 0) {
		s->err = first_err.empty() ? "no start could be computed" : first_err;
		return LC_EDEGENERATE;
	}
	std::stable_sort(ranked.begin(), ranked.end(),
			 [](const PointCandidate *a, const PointCandidate *b) { return a->quick.cost < b->quick.cost; });
	if (opt.closed_form_only) {
		PointCandidate *c = ranked.empty() ? first_ok : ranked[0];
		RefineResult r = c->quick;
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

	// (3) the kFullStarts best starts to convergence, the converged one of
	// least cost kept (two starts can refine to different minima)
	RefineOptions full;
	full.max_iterations = opt.max_iterations > 0 ? opt.max_iterations : 100;
	full.estimate_distortion = opt.estimate_distortion;
	full.compute_covariance = opt.compute_covariance;
	full.threads = opt.threads;
	full.verbose = opt.verbose;
	full.initial_trust_region_radius = 1e8;
	full.hand_sigma_mm = opt.hand_sigma_mm;
	full.hand_sigma_deg = opt.hand_sigma_deg;
	full.pixel_sigma = out->pixel_sigma;
	full.robust = opt.robust_loss != 0;
	full.use_point_sigma = out->pixel_sigma_estimated == 2;
	// A refinement that converged to a local minimum fits the spots far worse
	// than each orientation's own spot map does (the DLTs: 11 numbers an
	// orientation, where the cell has about 24 in all): beyond kMaxFitRatio
	// times their RMS (per degree of freedom) it is not a solution.
	double local_rms = HUGE_VAL;
	{
		double ss = 0;
		size_t red = 0;
		std::string e;
		if (point_grid_residual(pb, 0, 0, &ss, &red, &e) == 0 && red > 0)
			local_rms = std::sqrt(ss / double(red) / 2);
	}
	bool have = false;
	RefineResult best;
	for (size_t i = 0; i < ranked.size() && i < kFullStarts; i++) {
		RefineResult r;
		std::string e;
		if (point_refine(pb, ranked[i]->quick.cell, full, &r, &e) < 0) {
			s->err = e;
			continue;
		}
		const double bound = kMaxFitRatio * local_rms + kFitFloorPx;
		if (r.converged && r.rms_px > bound) {
			r.converged = false;
			e = strf("a local minimum: spot RMS %.3g px, more than %.3g px (%.0f x the orientations' own spot maps')",
				 r.rms_px, bound, kMaxFitRatio);
		}
		LC_LOG(LC_LOG_DEBUG, "solve: point start %s refined: cost %.6g, rms %.3g px (local fits %.3g px)%s",
		       ranked[i]->name, r.cost, r.rms_px, local_rms, r.converged ? "" : ", not converged");
		if (!r.converged)
			s->err = std::string("start ") + ranked[i]->name + ": " + e;
		if (!have || (r.converged && !best.converged) || (r.converged == best.converged && r.cost < best.cost)) {
			best = r;
			fill(pb, *ranked[i], r, out);
			have = true;
		}
	}
	if (!have)
		return LC_EINTERNAL;
	if (!best.converged)
		return LC_ENOCONV;
	s->err.clear();
	return 0;
}

}  // namespace lc
