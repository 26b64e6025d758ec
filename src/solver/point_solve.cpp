// lc_solver_solve for a point laser (src/solver/point.hpp): the robust start
// (closed-form variants, each refined briefly, the best kept), then the
// refinement to convergence and the covariance. The line mode's scheme
// (src/solver/solve.cpp) with the spot's closed form and refinement.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <utility>
#include <Eigen/Geometry>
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
// The wider starts of (4): focal-length / camera-distance scales, about the
// kWideBases best starts.
const std::vector<double> kWideScales = { 0.6, 0.8, 1.25, 1.6 };
constexpr size_t kWideBases = 2;


struct PointCandidate {
	std::string name;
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
	for (int p = 0; p < LC_MAX_PLANES; p++)
		out->sigma.positioning_mm[p] = r.positioning_mm[size_t(p)];
	out->converged = r.converged;
	out->rms_px = r.rms_px;
	out->samples = pb.samples.size();
	out->points = r.points;
	out->iterations = r.iterations;
	out->cost = r.cost;
	std::snprintf(out->start, sizeof out->start, "%s", c.name.c_str());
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

// The start's short refinement of one cell (the stages of (2)): skew and
// principal point held first (a poor start trades them against the camera
// pose), then freed; distortion held (a poor start runs away with it free),
// then freed when estimated. planes_first: the working planes alone first
// (the camera and the ray held), for the wider starts of (4), whose planes
// are moved or mirrored. False when no stage could run.
bool quick_refine(const Problem &pb, const lc_cell &start, RefineOptions quick, bool estimate_distortion,
		  bool planes_first, RefineResult *out, std::string *err)
{
	quick.estimate_distortion = false;
	lc_cell from = start;
	if (planes_first) {
		RefineResult planes;
		if (point_refine(pb, start, quick, &planes, err, true, true) == 0 && planes.sane)
			from = planes.cell;
	}
	RefineResult held;
	if (point_refine(pb, from, quick, &held, err, true) < 0)
		return false;
	if (point_refine(pb, held.sane ? held.cell : from, quick, out, err) < 0 || !out->sane ||
	    (held.sane && held.cost < out->cost))
		*out = held;
	if (estimate_distortion) {
		RefineResult freed;
		quick.estimate_distortion = true;
		if (point_refine(pb, out->sane ? out->cell : from, quick, &freed, err) == 0 && freed.sane &&
		    (!out->sane || freed.cost < out->cost))
			*out = freed;
	}
	return true;
}

// The wider starts of (4) about a start cell c whose refinement found no
// sane minimum: f scaled by s with the camera moved along its line to the
// spots' centroid X (its distance scaled by s: the centroid's image kept,
// the scene's image scale nearly so; the spots fix the image of the scene
// well and its depth poorly), and every set of working planes mirrored
// (below).
std::vector<std::pair<std::string, lc_cell>> wider_starts(const Problem &pb, const lc_cell &c,
							 const std::vector<double> &scales)
{
	std::vector<std::pair<std::string, lc_cell>> out;
	// the spots' centroid X, and each plane's (for the mirrored planes below)
	const int np = std::min(pb.n_planes, c.n_planes);
	Eigen::Vector3d X = Eigen::Vector3d::Zero();
	int n = 0;
	std::vector<Eigen::Vector3d> Xp(size_t(std::max(np, 0)), Eigen::Vector3d::Zero());
	std::vector<int> cnt(Xp.size(), 0);
	for (const Sample &sm : pb.samples) {
		double R[9], t[3], x[3];
		for (int i = 0; i < 3; i++) {
			t[i] = sm.t[i];
			for (int j = 0; j < 3; j++)
				R[3 * i + j] = sm.R(i, j);
		}
		if (lc_spot_base(&c, sm.plane, R, t, x) != 0)
			continue;
		X += Eigen::Vector3d(x[0], x[1], x[2]), n++;
		if (sm.plane < np)
			Xp[size_t(sm.plane)] += Eigen::Vector3d(x[0], x[1], x[2]), cnt[size_t(sm.plane)]++;
	}
	if (n == 0)
		return out;
	X /= n;
	const Eigen::Vector3d t0(c.camera_in_base.t[0], c.camera_in_base.t[1], c.camera_in_base.t[2]);
	for (double sc : scales) {
		lc_cell p = c;
		p.camera.fu *= sc, p.camera.fv *= sc;
		const Eigen::Vector3d t = X + sc * (t0 - X);
		for (int i = 0; i < 3; i++)
			p.camera_in_base.t[i] = t(i);
		out.emplace_back(strf("f x %.2g", sc), p);
	}
	// The planes' tilt ambiguity: spots on a plane seen nearly in weak
	// perspective fit the plane and its mirror image about the line of sight
	// almost as well (n' = 2 (n . v) v - n through the plane's spot centroid);
	// a noisy start takes the wrong one for one or more planes and refines to
	// a local minimum (measured: spot RMS about 30 px at the paper's noise).
	for (int mask = 1; np <= 8 && mask < (1 << np); mask++) {
		lc_cell p = c;
		bool ok = true;
		for (int k = 0; k < np && ok; k++) {
			if (!(mask >> k & 1))
				continue;
			double n[3], d;
			ok = cnt[size_t(k)] > 0 && lc_plane_from_a(c.plane_a[k], n, &d) == 0;
			if (!ok)
				break;
			const Eigen::Vector3d X = Xp[size_t(k)] / cnt[size_t(k)], v = (X - t0).normalized();
			const Eigen::Vector3d nv(n[0], n[1], n[2]), n2 = (2 * nv.dot(v) * v - nv).normalized();
			const double d2 = n2.dot(X);
			for (int i = 0; i < 3; i++)
				p.plane_a[k][i] = d2 * n2(i);
		}
		if (ok)
			out.emplace_back(strf("planes %#x mirrored", mask), p);
	}
	return out;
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
	const bool free_distortion = !opt.closed_form_only && opt.estimate_distortion;

	std::string first_err;
	std::vector<PointCandidate *> ranked;
	PointCandidate *first_ok = nullptr;
	for (PointCandidate &c : cands) {
		std::string e;
		if (point_closed_form(pb, c.cfo, &c.closed_form, &e) < 0) {
			LC_LOG(LC_LOG_INFO, "solve: start %s: %s", c.name.c_str(), e.c_str());
			if (first_err.empty())
				first_err = e;
			continue;
		}
		adopt_distortion(c.cfo, &c.closed_form);
		out->starts_tried++;
		if (!first_ok)
			first_ok = &c;
		c.quick.cell = c.closed_form;
		if (opt.closed_form_only) {
			RefineOptions zero = quick;
			if (point_refine(pb, c.closed_form, zero, &c.quick, &e, true) < 0)
				continue;
		} else if (!quick_refine(pb, c.closed_form, quick, free_distortion, false, &c.quick, &e)) {
			LC_LOG(LC_LOG_INFO, "solve: start %s: %s", c.name.c_str(), e.c_str());
			continue;
		}
		LC_LOG(LC_LOG_DEBUG, "solve: point start %s: quick cost %.6g (rms %.3g px)%s", c.name.c_str(),
		       c.quick.cost, c.quick.rms_px, c.quick.sane ? "" : ", not sane");
		if (c.quick.sane)
			ranked.push_back(&c);
	}
	if (out->starts_tried == 0) {
		s->err = first_err.empty() ? "no start could be computed" : first_err;
		return LC_EDEGENERATE;
	}
	auto by_cost = [](const PointCandidate *a, const PointCandidate *b) { return a->quick.cost < b->quick.cost; };
	std::stable_sort(ranked.begin(), ranked.end(), by_cost);
	if (opt.closed_form_only) {
		PointCandidate *c = ranked.empty() ? first_ok : ranked[0];
		RefineResult r = c->quick;
		r.cell = c->closed_form;
		r.converged = false;
		fill(pb, *c, r, out);
		return 0;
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
	const double bound = kMaxFitRatio * local_rms + kFitFloorPx;
	bool have = false;
	RefineResult best;
	auto refine_best = [&](const std::vector<PointCandidate *> &list) {
		for (size_t i = 0; i < list.size() && i < kFullStarts; i++) {
			RefineResult r;
			std::string e;
			if (point_refine(pb, list[i]->quick.cell, full, &r, &e) < 0) {
				s->err = e;
				continue;
			}
			if (r.converged && r.rms_px > bound) {
				r.converged = false;
				e = strf("a local minimum: spot RMS %.3g px, more than %.3g px (%.0f x the orientations' own spot maps')",
					 r.rms_px, bound, kMaxFitRatio);
			}
			LC_LOG(LC_LOG_DEBUG, "solve: point start %s refined: cost %.6g, rms %.3g px (local fits %.3g px)%s",
			       list[i]->name.c_str(), r.cost, r.rms_px, local_rms, r.converged ? "" : ", not converged");
			if (!r.converged && !best.converged)
				s->err = "start " + list[i]->name + ": " + e;
			if (!have || (r.converged && !best.converged) || (r.converged == best.converged && r.cost < best.cost)) {
				best = r;
				fill(pb, *list[i], r, out);
				have = true;
			}
		}
	};
	refine_best(ranked);

	// (4) no start converged to a sane minimum: the wider starts about the
	// best of them (or about each closed form when none refined sanely),
	// each refined briefly, the best kFullStarts to convergence. Only here,
	// so a solve that converged from (3) costs nothing more.
	std::vector<PointCandidate> wide;
	if (!best.converged) {
		std::vector<const PointCandidate *> bases;
		if (!ranked.empty())
			bases.assign(ranked.begin(), ranked.begin() + long(std::min(ranked.size(), kWideBases)));
		else
			for (const PointCandidate &c : cands)
				if (c.closed_form.laser == LC_LASER_POINT && c.closed_form.camera.fu > 0)
					bases.push_back(&c);
		for (const PointCandidate *b : bases) {
			const lc_cell &base = b->quick.sane ? b->quick.cell : b->closed_form;
			for (auto &st : wider_starts(pb, base, kWideScales)) {
				PointCandidate c;
				c.name = b->name + ", " + st.first;
				c.cfo = b->cfo;
				c.closed_form = st.second;
				wide.push_back(c);
			}
		}
		std::vector<PointCandidate *> wranked;
		for (PointCandidate &c : wide) {
			std::string e;
			if (!quick_refine(pb, c.closed_form, quick, free_distortion, true, &c.quick, &e))
				continue;
			out->starts_tried++;
			LC_LOG(LC_LOG_DEBUG, "solve: point start %s: quick cost %.6g (rms %.3g px)%s", c.name.c_str(),
			       c.quick.cost, c.quick.rms_px, c.quick.sane ? "" : ", not sane");
			if (c.quick.sane)
				wranked.push_back(&c);
		}
		std::stable_sort(wranked.begin(), wranked.end(), by_cost);
		refine_best(wranked);
	}
	if (!have) {
		s->err = "no start refined to a sane solution";
		fill(pb, *first_ok, first_ok->quick, out);
		return LC_ENOCONV;
	}
	if (!best.converged)
		return LC_ENOCONV;
	s->err.clear();
	return 0;
}

}  // namespace lc
