// lc_solver_solve: a robust start for the refinement, the refinement, the
// tests of every sample against the noise model, and the covariance.
//
// 1. Start: the paper's closed form alone is fragile (short translations,
//    plane poses close together, strong distortion, hand-pose noise, wrong
//    stripes), so several closed-form variants are computed from the stripes
//    their group agrees with (screen.cpp), each is refined briefly on a
//    subsample with a robust loss per sample, and the best is kept.
// 2. Samples: each is tested against the noise model (sample_check.cpp): the
//    position of its stripe against the hand-pose noise, which the data
//    estimate (variance components), the shape against the point noise.
//    Inconsistent samples are left out and the fit repeated, on the
//    subsample, until nothing changes.
// 3. Final: the errors-in-variables refinement with the estimated (or the
//    configured) hand-pose noise on all points, tested once more; the
//    result is converged only if the fit passes the tests, few samples had
//    to go and the rest still determine the cell.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <deque>
#include <exception>
#include <limits>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "lasercal/fisher.h"
#include "lasercal/log.h"
#include "solver/opencv_model.hpp"
#include "solver/point.hpp"
#include "solver/problem.hpp"

namespace {

double since(std::chrono::steady_clock::time_point t0)
{
	return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

const size_t kStartGroups = 3;     // per plane, for the closed forms
const size_t kStartPoints = 60;    // per sample, for the closed forms
const size_t kQuickPoints = 40;    // per sample, for ranking the starts and the sample tests
const double kMinPixelSigma = 0.01;  // px, floor of the estimated point noise
const double kStartCauchy = 3.0;   // sample loss of the starts, in typical sample residuals
const int kMaxRounds = 6;          // rejection rounds on the subsample
const int kMaxFinalRounds = 3;     // final refinements (each after new rejections)
const double kMaxTrimmed = 0.2;    // a sample with more of its points off its curve is wrong
const double kShapeFactor = 4.0;   // shape chi^2 per dof allowed above the typical sample's
const double kMaxShapeRatio = 2.25;  // typical shape chi^2 per dof: the camera model fits
const double kMaxHandMm = 5, kMaxHandDeg = 0.5;  // a robot worse than this: the data are wrong
const double kAlpha = 1e-3;        // family-wise false rejection rate of the shape test on clean data
// ... and of the line test: looser, because its statistic takes the most
// lenient split of the hand noise, so that good samples' tail is lighter
// than chi^2_2's (none of 12704 good samples of the independent spoiler's
// datasets above 13.8, where chi^2_2 puts 13), and because a stripe reflected
// 3-4 px at 1 px / 0.1 mm noise passed at chi^2 15-16 under 1e-3's cut of 23
// (14.8 at 5 % for 81 samples). A good sample lost costs 1/n of the data.
const double kLineAlpha = 0.05;

struct Candidate {
	const char *name;
	lc::ClosedFormOptions cfo;
	lc_cell closed_form{};
	lc::RefineResult quick;  // the brief refinement on a subsample
	double score = 0;        // for ranking: robust when samples are tested
	size_t order = 0;        // in the order tried: ties go to the earliest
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

// Points evenly spread along the stripe, both ends included.
std::vector<Eigen::Vector2d> spread(const std::vector<Eigen::Vector2d> &uv, size_t max_points)
{
	const size_t n = uv.size();
	if (max_points == 0 || n <= max_points)
		return uv;
	std::vector<Eigen::Vector2d> keep;
	keep.reserve(max_points);
	for (size_t i = 0; i < max_points; i++)
		keep.push_back(uv[max_points > 1 ? i * (n - 1) / (max_points - 1) : n / 2]);
	return keep;
}

// The samples with use[i] (all when use is empty), their points without the
// trimmed ones (trim[i], may be empty) and thinned to max_points; map[j] =
// the sample's index in pb.
lc::Problem subset(const lc::Problem &pb, const std::vector<char> &use, const std::vector<std::vector<char>> &trim,
		   size_t max_points, std::vector<size_t> *map)
{
	lc::Problem t;
	t.width = pb.width, t.height = pb.height, t.n_planes = pb.n_planes;
	map->clear();
	for (size_t i = 0; i < pb.samples.size(); i++) {
		if (!use.empty() && !use[i])
			continue;
		lc::Sample c = pb.samples[i];
		if (!trim.empty() && !trim[i].empty() && trim[i].size() == c.uv.size()) {
			std::vector<Eigen::Vector2d> keep;
			for (size_t k = 0; k < c.uv.size(); k++)
				if (!trim[i][k])
					keep.push_back(c.uv[k]);
			c.uv.swap(keep);
		}
		c.uv = spread(c.uv, max_points);
		t.samples.push_back(std::move(c));
		map->push_back(i);
	}
	return t;
}

// The data a start needs: at most `max_groups` hand-orientation groups per
// plane (those with the most samples) and `max_points` points per sample.
// The closed form's cost grows with the cube of the number of samples, and
// the refinement on all data follows anyway.
lc::Problem thinned(const lc::Problem &pb, const std::vector<char> &use, size_t max_groups, size_t max_points)
{
	std::map<int, std::map<int, size_t>> count;  // plane -> group -> samples
	for (size_t i = 0; i < pb.samples.size(); i++)
		if (use.empty() || use[i])
			count[pb.samples[i].plane][pb.samples[i].group]++;
	std::map<int, std::vector<int>> keep;  // plane -> groups kept
	for (const auto &pl : count) {
		std::vector<std::pair<size_t, int>> g;
		for (const auto &kv : pl.second)
			g.push_back({ kv.second, kv.first });
		std::stable_sort(g.begin(), g.end(), [](const auto &a, const auto &b) { return a.first > b.first; });
		for (size_t k = 0; k < g.size() && k < max_groups; k++)
			keep[pl.first].push_back(g[k].second);
	}
	std::vector<char> sel(pb.samples.size(), 0);
	for (size_t i = 0; i < pb.samples.size(); i++) {
		const std::vector<int> &g = keep[pb.samples[i].plane];
		sel[i] = (use.empty() || use[i]) && std::find(g.begin(), g.end(), pb.samples[i].group) != g.end();
	}
	std::vector<size_t> map;
	return subset(pb, sel, {}, max_points, &map);
}

double median(std::vector<double> v)
{
	if (v.empty())
		return NAN;
	std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
	return v[v.size() / 2];
}

// Upper 1 - alpha quantile of chi^2_k / k (Wilson-Hilferty).
double chi2_per_dof_quantile(double k, double alpha)
{
	const double t = std::sqrt(-2 * std::log(alpha));
	const double z = t - (2.515517 + 0.802853 * t + 0.010328 * t * t) /
				     (1 + 1.432788 * t + 0.189269 * t * t + 0.001308 * t * t * t);
	const double a = 2 / (9 * k);
	return std::pow(1 - a + z * std::sqrt(a), 3);
}

// Why a sample fails the tests, or "" when it passes. trimmed_only: it
// passes but has points to trim.
struct Verdict {
	std::string why;
	bool inconsistent = false;  // a test against the noise model (not structure)
};

struct Tests {
	double line_cut = 0;    // chi^2_2
	double shape_scale = 1; // the typical sample's shape chi^2 per dof (>= 1)
	size_t n = 0;
};

Verdict judge(const lc::SampleCheck &c, const Tests &t)
{
	Verdict v;
	char b[64];
	if (!c.valid) {
		v.why = "its stripe misses the fitted model";
		v.inconsistent = true;
		return v;
	}
	const size_t all = c.points + c.trimmed;
	if ((double)c.trimmed > kMaxTrimmed * (double)all) {
		std::snprintf(b, sizeof b, "%zu of %zu points off the stripe's curve", c.trimmed, all);
		v.why = b;
	} else if (c.shape_ratio >
		   t.shape_scale * std::max(kShapeFactor, chi2_per_dof_quantile((double)c.points - 2, kAlpha / (double)t.n))) {
		std::snprintf(b, sizeof b, "not the stripe's shape (%.3g px about it)", c.shape_rms_px);
		v.why = b;
	} else if (c.line_q_test > t.line_cut) {
		std::snprintf(b, sizeof b, "off its pose's stripe by %.3g px", c.line_rms_px);
		v.why = b;
	}
	v.inconsistent = !v.why.empty();
	return v;
}

struct Sigmas {
	std::vector<double> px;  // per sample of pb
};

int n_cell_params(const lc::Problem &pb, const std::vector<char> &use, bool distortion)
{
	std::vector<char> planes((size_t)std::max(1, pb.n_planes), 0);
	for (size_t i = 0; i < pb.samples.size(); i++)
		if (use.empty() || use[i])
			planes[(size_t)pb.samples[i].plane] = 1;
	int np = 0;
	for (char c : planes)
		np += c;
	return (distortion ? 9 : 5) + 3 + 3 + 3 + 3 * np;
}

// The hand-pose noise worth modelling: each component that adds at least
// 1 % to the line variance the point noise alone gives, on average (a
// vanishing one would only make the problem ill-conditioned).
lc::HandNoise significant(const std::vector<lc::SampleCheck> &c, const std::vector<size_t> &map,
			  const std::vector<char> &use, const lc::HandNoise &h)
{
	double mm = 0, deg = 0, pts = 0;
	for (size_t j = 0; j < c.size(); j++)
		if (use[map[j]] && c[j].valid) {
			mm += h.mm * h.mm * c[j].Tmm.trace();
			deg += h.deg * h.deg * c[j].Tdeg.trace();
			pts += c[j].C.trace();
		}
	lc::HandNoise out = h;
	if (!(mm > 0.01 * pts))
		out.mm = 0;
	if (!(deg > 0.01 * pts))
		out.deg = 0;
	return out;
}

// The mean line variance the hand noise h adds, over the valid samples.
double line_variance(const std::vector<lc::SampleCheck> &c, const lc::HandNoise &h)
{
	double v = 0;
	size_t k = 0;
	for (const lc::SampleCheck &x : c)
		if (x.valid)
			v += (h.mm * h.mm * x.Tmm + h.deg * h.deg * x.Tdeg).trace(), k++;
	return k ? v / (double)k : 0;
}

struct SolveState {
	const lc_solver_options &opt;
	const lc::Problem &pb;
	std::vector<double> sig;          // point noise per sample
	std::vector<std::string> why;     // per sample: why left out ("" = used)
	std::vector<char> inconsistent;   // left out by a test (not structure)
	std::vector<std::vector<char>> trim;  // per sample, per point: trimmed
	lc::HandNoise est{};              // the data's hand noise (tests)
	bool have_est = false;
	Tests tests;

	SolveState(const lc_solver_options &o, const lc::Problem &p) : opt(o), pb(p) {}

	std::vector<char> used() const
	{
		std::vector<char> u(pb.samples.size());
		for (size_t i = 0; i < u.size(); i++)
			u[i] = why[i].empty();
		return u;
	}

	// The hand noise alone, no verdicts (samples are not tested).
	void estimate_only(const lc::Problem &sub, const std::vector<size_t> &map, const lc_cell &cell)
	{
		std::vector<double> sp(map.size());
		for (size_t j = 0; j < map.size(); j++)
			sp[j] = sig[map[j]];
		lc::check_samples(sub, cell, sp, 1, &checks);
		std::vector<char> use(checks.size(), 1);
		have_est = lc::estimate_hand_noise(&checks, use, n_cell_params(sub, use, opt.estimate_distortion != 0), &est);
		check_map = map;
	}

	// Tests of the samples in sub (map: its samples in pb) against cell; new
	// verdicts in why/inconsistent and, when full_points, the trimmed points.
	// Returns whether any verdict (or trimming) changed.
	bool test(const lc::Problem &sub, const std::vector<size_t> &map, const lc_cell &cell, bool full_points)
	{
		std::vector<double> sp(map.size());
		for (size_t j = 0; j < map.size(); j++)
			sp[j] = sig[map[j]];
		std::vector<lc::SampleCheck> c;
		lc::check_samples(sub, cell, sp, 1, &c);
		// the typical shape scatter (shape model misfit shared by all)
		std::vector<double> ratios;
		for (size_t j = 0; j < c.size(); j++)
			if (c[j].valid && why[map[j]].empty())
				ratios.push_back(c[j].shape_ratio);
		const double typical = ratios.empty() ? 1 : std::max(1.0, median(ratios));
		if (typical > 1.2)  // the 5-sigma trimming with the population's scatter
			lc::check_samples(sub, cell, sp, std::sqrt(typical), &c);
		tests.shape_scale = typical;
		tests.n = map.size();
		tests.line_cut = -2 * std::log(kLineAlpha / (double)std::max<size_t>(1, map.size()));
		std::vector<char> use(c.size());
		for (size_t j = 0; j < c.size(); j++)
			use[j] = why[map[j]].empty() || inconsistent[map[j]];
		const int np = n_cell_params(sub, use, opt.estimate_distortion != 0);
		have_est = lc::estimate_hand_noise(&c, use, np, &est);
		if (!have_est)
			lc::line_chi2(&c, lc::HandNoise{});
		bool changed = false;
		for (size_t j = 0; j < c.size(); j++) {
			const size_t i = map[j];
			if (!why[i].empty() && !inconsistent[i])
				continue;  // left out for its structure
			const Verdict v = judge(c[j], tests);
			if (full_points && c[j].valid)
				LC_LOG(LC_LOG_DEBUG, "solve: test sample %zu: line chi2 %.3g (cut %.3g; %.3g at the estimated split), shape %.3g x, %zu trimmed%s%s",
				       i, c[j].line_q_test, tests.line_cut, c[j].line_q, c[j].shape_ratio, c[j].trimmed,
				       v.why.empty() ? "" : ": ", v.why.c_str());
			if (v.why != why[i] && (v.why.empty() != why[i].empty()))
				changed = true;
			why[i] = v.why;
			inconsistent[i] = v.inconsistent;
			if (full_points && v.why.empty() && c[j].trimmed != (size_t)std::count(trim[i].begin(), trim[i].end(), 1)) {
				trim[i] = c[j].out;
				changed = true;
			}
			rms[i] = c[j].rms_px;
		}
		checks = c;
		check_map = map;
		return changed;
	}

	std::vector<double> rms;
	std::vector<lc::SampleCheck> checks;  // of the last test
	std::vector<size_t> check_map;
};

void fill(const lc::Problem &pb, const Candidate &c, const lc::RefineResult &r, lc_solution *out)
{
	out->closed_form = c.closed_form;
	out->refined = r.cell;
	out->sigma = r.sigma;
	for (int p = 0; p < LC_MAX_PLANES; p++)
		out->sigma.positioning_mm[p] = r.positioning_mm[(size_t)p];
	out->converged = r.converged;
	out->rms_px = r.rms_px;
	out->samples = pb.samples.size();
	out->points = r.points;
	out->iterations = r.iterations;
	out->cost = r.cost;
	std::snprintf(out->start, sizeof out->start, "%s", c.name);
}

// The pose that would help, for a cell the data cannot determine.
std::string undetermined(const lc::Problem &pb, const lc_cell &cell, const lc_solver_options &opt)
{
	std::vector<lc_sample> in;
	std::vector<std::vector<double>> uv(pb.samples.size());
	for (size_t i = 0; i < pb.samples.size(); i++) {
		const lc::Sample &s = pb.samples[i];
		lc_sample x{};
		for (int a = 0; a < 3; a++) {
			x.hand.t[a] = s.t(a);
			for (int b = 0; b < 3; b++)
				x.hand.R[3 * a + b] = s.R(a, b);
		}
		for (const Eigen::Vector2d &p : s.uv)
			uv[i].push_back(p.x()), uv[i].push_back(p.y());
		x.plane = s.plane, x.group = s.group, x.direction = s.direction, x.step = s.step;
		x.points = uv[i].data(), x.n_points = s.uv.size(), x.has_points = 1;
		in.push_back(x);
	}
	lc_noise_model nm = { 0.1, 0, 0 };
	lc_prediction pr;
	lc_diag d = { "" };
	if (lc_predict_samples(&cell, in.data(), in.size(), &nm, &opt, &pr, &d) == LC_EDEGENERATE)
		return std::string("undetermined combination ") + pr.weak;
	return "";
}

// The whole solve; the samples marked in start_without (none, or as many as
// pb) stay out of the starts and of the brief fits that rank them.
int solve_from(lc_solver *s, const std::vector<char> &start_without, lc_solution *out)
{
	const lc_solver_options &opt = s->opt;
	const lc::Problem &pb = s->pb;
	if (pb.samples.empty()) {
		s->err = "no samples";
		return LC_EINVAL;
	}
	const auto t0 = std::chrono::steady_clock::now();
	if (!(opt.hand_sigma_mm >= 0 && opt.hand_sigma_deg >= 0 && std::isfinite(opt.hand_sigma_mm) &&
	      std::isfinite(opt.hand_sigma_deg)) ||
	    !(opt.pixel_sigma >= 0 && std::isfinite(opt.pixel_sigma)) ||
	    !(opt.max_reject_fraction >= 0 && opt.max_reject_fraction <= 1)) {
		s->err = "solver options: hand and pixel sigmas must be finite and >= 0, max_reject_fraction 0..1";
		return LC_EINVAL;
	}
	const bool configured = opt.hand_sigma_mm > 0 || opt.hand_sigma_deg > 0;
	bool estimate = !configured && opt.estimate_hand_sigma;
	bool reject = opt.reject_outliers != 0 && !opt.closed_form_only;
	const size_t n = pb.samples.size();
	out->hand_sigma_est_mm = out->hand_sigma_est_deg = std::numeric_limits<double>::quiet_NaN();
	out->robust_loss = opt.robust_loss != 0;

	// (0) the point noise: given, the detector's per sample, or from the data
	SolveState st(opt, pb);
	st.why.assign(n, "");
	st.inconsistent.assign(n, 0);
	st.trim.assign(n, {});
	st.rms.assign(n, std::numeric_limits<double>::quiet_NaN());
	for (size_t i = 0; i < n; i++)
		st.trim[i].assign(pb.samples[i].uv.size(), 0);
	out->pixel_sigma = opt.pixel_sigma;
	{
		std::vector<double> det;
		for (const lc::Sample &smp : pb.samples)
			if (smp.point_sigma > 0)
				det.push_back(smp.point_sigma);
		if (!(opt.pixel_sigma > 0) && det.size() == n) {
			out->pixel_sigma = median(det);  // reported; each sample has its own
			out->pixel_sigma_estimated = 2;
		} else if (!(opt.pixel_sigma > 0) && (reject || estimate || configured || opt.robust_loss)) {
			out->pixel_sigma = lc::estimate_pixel_sigma(pb);
			out->pixel_sigma_estimated = 1;
			if (!std::isfinite(out->pixel_sigma)) {
				if (configured || opt.robust_loss) {
					s->err = "the point noise cannot be estimated (no stripe with 3 points or more): "
						 "give pixel_sigma";
					return LC_EINVAL;
				}
				// nothing to test against: the paper's estimator, every sample
				LC_LOG(LC_LOG_WARN, "solve: no stripe has 3 points: the point noise cannot be estimated, "
				       "the samples are not tested and the hand poses taken as exact");
				estimate = reject = false;
				out->pixel_sigma = 0.1;
			}
			// no detector is better than this; keeps noise-free data finite
			out->pixel_sigma = std::max(out->pixel_sigma, kMinPixelSigma);
		}
		st.sig.resize(n);
		for (size_t i = 0; i < n; i++)
			st.sig[i] = out->pixel_sigma_estimated == 2 ? pb.samples[i].point_sigma : out->pixel_sigma;
	}
	// a plane needs two stripes; with fewer its samples cannot be used
	{
		std::vector<int> per((size_t)pb.n_planes, 0);
		for (const lc::Sample &smp : pb.samples)
			per[(size_t)smp.plane]++;
		for (size_t i = 0; i < n; i++)
			if (per[(size_t)pb.samples[i].plane] < 2)
				st.why[i] = "the only stripe on its plane";
	}
	const std::vector<char> structural = st.used();

	// (1) plumb-line distortion estimate for the "+plumb" starts
	const lc::Problem plumb_pb = thinned(pb, structural, kStartGroups, kStartPoints);
	double c1 = 0, c2 = 0;
	bool have_plumb = false;
	if (!opt.full_closed_form_only) {
		std::string e;
		have_plumb = lc::estimate_distortion_from_curvature(plumb_pb, &c1, &c2, &e) == 0 && std::isfinite(c1) &&
			     std::isfinite(c2);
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

	// (2) the stripes their groups contradict stay out of the closed forms
	std::vector<char> start_use = structural;
	size_t n_contradicted = 0;
	if (reject) {
		const std::vector<char> flag = lc::screen_stripes(pb, have_plumb ? c1 : 0, have_plumb ? c2 : 0);
		size_t nf = 0, n_flagged = 0;
		for (size_t i = 0; i < n; i++)
			if (flag[i] && start_use[i]) {
				start_use[i] = 0;
				nf += flag[i] == 1;
				n_flagged++;
				LC_LOG(LC_LOG_DEBUG, "solve: sample %zu (plane %d group %d) left out of the start: %s", i,
				       pb.samples[i].plane, pb.samples[i].group,
				       flag[i] == 1 ? "its group contradicts it" : "its group agrees on no consensus");
			}
		if (nf)
			LC_LOG(LC_LOG_INFO, "solve: %zu stripe%s left out of the start (their groups contradict them)", nf,
			       nf == 1 ? "" : "s");
		// with the stripes of groups that agree on no consensus: 40 % wrong
		// in a 42-pose plan flagged 7 + 7 of 42, and counting only the 7 made
		// the failure "the data cannot determine the calibration" (exit 4)
		// rather than what it is, inconsistent stripes
		n_contradicted = n_flagged;
	}
	// what a failure says when so many stripes contradict their groups
	auto failed = [&](const std::string &why) {
		std::string w = why;
		if (reject && (double)n_contradicted > opt.max_reject_fraction * (double)n) {
			char b[200];
			std::snprintf(b, sizeof b,
				      "%zu of %zu stripes contradict the other stripes of their group: check the detector's "
				      "overlay images (",
				      n_contradicted, n);
			w = b + why + ")";
		}
		std::snprintf(out->failure, sizeof out->failure, "%s", w.c_str());
		out->converged = 0;
		s->err = w;
		return LC_ENOCONV;
	};
	std::vector<char> rank_use = structural;
	for (size_t i = 0; i < start_without.size() && i < n; i++)
		if (start_without[i])
			start_use[i] = rank_use[i] = 0;
	LC_LOG(LC_LOG_DEBUG, "solve: screened, %.3f s", since(t0));
	// (3) candidate starts, each refined briefly on a subsample
	std::deque<Candidate> cands;  // stable addresses: ranked points into it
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
	const size_t n_kinds = cands.size();
	// a fresh copy of each kind of start, for another round; returns the first
	auto more_starts = [&]() {
		const size_t first = cands.size();
		for (size_t k = 0; k < n_kinds; k++)
			cands.push_back(cands[k]), cands.back().quick = {}, cands.back().score = 0;
		return first;
	};

	std::vector<size_t> quick_map;
	const lc::Problem quick_pb = subset(pb, rank_use, {}, kQuickPoints, &quick_map);
	lc::RefineOptions quick;
	quick.max_iterations = opt.closed_form_only ? 0 : 30;
	quick.compute_covariance = false;
	quick.threads = opt.threads;
	quick.robust = opt.robust_loss != 0;  // outliers would mislead the ranking too
	quick.pixel_sigma = out->pixel_sigma;
	quick.use_point_sigma = out->pixel_sigma_estimated == 2;
	quick.sample_cauchy = reject ? kStartCauchy : 0;

	std::string first_err;
	std::vector<Candidate *> ranked;
	Candidate *first_ok = nullptr;  // the first start whose closed form exists
	std::vector<std::string> left_out;
	// The starts from the stripes use (cands[first..]); a candidate that
	// refines to a sane solution joins `ranked`.
	auto run_starts = [&](const std::vector<char> &start_use, size_t first, const lc::Problem &rank_pb) {
		const lc::Problem start_pb = thinned(pb, start_use, kStartGroups, kStartPoints);
		size_t n_start_use = 0;
		for (char c : start_use)
			n_start_use += c;
		const bool start_is_subset = start_pb.samples.size() < n_start_use;
		for (size_t ci = first; ci < cands.size(); ci++) {
			Candidate &c = cands[ci];
			c.order = ci;
			std::string e;
			c.cfo.left_out = &left_out;
			int rc = lc::closed_form(start_pb, c.cfo, &c.closed_form, &e);
			if (rc < 0 && start_is_subset)  // the groups left out may be the ones it needs
				rc = lc::closed_form(thinned(pb, start_use, pb.samples.size(), kStartPoints), c.cfo, &c.closed_form,
						     &e);
			if (rc < 0 && n_start_use < pb.samples.size())  // or the stripes screened out
				rc = lc::closed_form(thinned(pb, structural, pb.samples.size(), kStartPoints), c.cfo, &c.closed_form,
						     &e);
			for (int p = 0; rc == 0 && p < pb.n_planes; p++)
				if (c.closed_form.plane_a[p][0] == 0 && c.closed_form.plane_a[p][1] == 0 &&
				    c.closed_form.plane_a[p][2] == 0 && !lc::complete_plane(rank_pb, &c.closed_form, p)) {
					e = "plane " + std::to_string(p) + ": fewer than two stripes the start can place";
					rc = LC_EDEGENERATE;
				}
			if (rc < 0) {
				LC_LOG(LC_LOG_INFO, "solve: start %s: %s", c.name, e.c_str());
				if (first_err.empty())
					first_err = std::string(c.name) + " closed form: " + e;
				continue;
			}
			for (const std::string &w : left_out)
				LC_LOG(LC_LOG_INFO, "solve: start %s without %s", c.name, w.c_str());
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
			if (lc::refine(rank_pb, c.closed_form, quick, &c.quick, &e) < 0) {
				LC_LOG(LC_LOG_INFO, "solve: start %s: %s", c.name, e.c_str());
				continue;
			}
			if (!opt.closed_form_only && opt.estimate_distortion) {
				lc::RefineResult freed;
				quick.estimate_distortion = true;
				if (lc::refine(rank_pb, c.quick.sane ? c.quick.cell : c.closed_form, quick, &freed, &e) == 0 &&
				    freed.sane && (!c.quick.sane || freed.cost < c.quick.cost))
					c.quick = freed;
			}
			c.score = c.quick.cost;
			if (reject && c.quick.sane) {
				// robust rank: the mean squared residual of the better 80 % of
				// the samples (the loss scales differ between the starts)
				std::vector<lc::SampleCheck> chk;
				// on every sample, whichever the start was refined on
				std::vector<double> sp(quick_pb.samples.size(), out->pixel_sigma);
				lc::check_samples(quick_pb, c.quick.cell, sp, 1, &chk);
				std::vector<double> ms;
				for (const lc::SampleCheck &k : chk)
					ms.push_back(k.valid ? k.rms_px * k.rms_px : INFINITY);
				std::sort(ms.begin(), ms.end());
				double sum = 0;
				const size_t m = std::max<size_t>(1, (ms.size() * 4) / 5);
				for (size_t k = 0; k < m; k++)
					sum += ms[k];
				c.score = sum / (double)m;
			}
			LC_LOG(LC_LOG_DEBUG, "solve: start %s: quick cost %.6g, score %.6g (rms %.3g px, %d iterations)%s, %.3f s",
			       c.name, c.quick.cost, c.score, c.quick.rms_px, c.quick.iterations, c.quick.sane ? "" : ", not sane",
			       since(t0));
			if (c.quick.sane && std::isfinite(c.score))
				ranked.push_back(&c);
		}
	};
	run_starts(start_use, 0, quick_pb);
	// Consensus over groups: when no start is sane, a wrong stripe the
	// screening could not see (the stripe of another pose, a swapped or
	// duplicated hand pose) may have spoilt the closed forms. Each group in
	// turn is left out of them (the refinement still uses it); the sane
	// starts compete on the same robust score.
	if (ranked.empty() && reject && !opt.closed_form_only) {
		std::vector<int> groups;
		for (size_t i = 0; i < n; i++)
			if (start_use[i] && std::find(groups.begin(), groups.end(), pb.samples[i].group) == groups.end())
				groups.push_back(pb.samples[i].group);
		for (int g : groups) {
			std::vector<char> su = start_use;
			for (size_t i = 0; i < n; i++)
				if (pb.samples[i].group == g)
					su[i] = 0;
			const size_t before = ranked.size();
			run_starts(su, more_starts(), quick_pb);
			LC_LOG(LC_LOG_INFO, "solve: starts without group %d: %zu sane", g, ranked.size() - before);
		}
	}
	// The brief refinements that rank the starts use every sample (a
	// Cauchy loss bounds each one's pull). Where the contradicted stripes
	// crowd one plane, they can still carry it away: a plane held by two
	// groups, four of whose 14 stripes were wrong (42 poses, 10 % wrong, all
	// in one group), moved onto the camera and left every start not sane.
	// Then once more with the refinements, too, without them; the starts are
	// still ranked on every sample, and the stripes left out are tested
	// against the fit as before. (Without a whole group as well was tried:
	// a wrong start that ignores a group of 7 of 42 samples then ranks first
	// on the best 80 %, and converged 20-30 mm off.)
	if (ranked.empty() && reject && !opt.closed_form_only && n_contradicted > 0) {
		std::vector<size_t> m;
		const lc::Problem agreed_pb = subset(pb, start_use, {}, kQuickPoints, &m);
		run_starts(start_use, more_starts(), agreed_pb);
		LC_LOG(LC_LOG_INFO, "solve: starts refined without the %zu contradicted stripes: %zu sane", n_contradicted,
		       ranked.size());
	}
	if (out->starts_tried == 0) {
		if (reject && (double)n_contradicted > opt.max_reject_fraction * (double)n)
			return failed(first_err);  // inconsistent data rather than missing poses
		s->err = first_err.empty() ? "no start could be computed" : first_err;
		return LC_EDEGENERATE;
	}
	std::stable_sort(ranked.begin(), ranked.end(),
			 [](const Candidate *a, const Candidate *b) { return a->score < b->score; });
	// Starts that reached the same minimum (or the noise-free floor) tie:
	// prefer the simplest (earliest).
	for (size_t i = 1; i < ranked.size(); i++)
		if (ranked[i]->score <= ranked[0]->score * (1 + 1e-9) + 1e-12 &&
		    ranked[i]->order < ranked[0]->order)
			std::swap(ranked[0], ranked[i]);

	if (opt.closed_form_only) {  // no refinement: report the best start as is
		Candidate *c = ranked.empty() ? first_ok : ranked[0];
		lc::RefineOptions eval = quick;
		eval.sample_cauchy = 0;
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
		fill(pb, *first_ok, first_ok->quick, out);
		return failed("no start refined to a sane solution");
	}

	// The hand noise a fit uses: the configured, the estimated (its
	// components that matter), or none (the paper's estimator).
	auto fit_noise = [&]() {
		if (configured)
			return lc::HandNoise{ opt.hand_sigma_mm, opt.hand_sigma_deg };
		if (estimate && st.have_est)
			return significant(st.checks, st.check_map, st.used(), st.est);
		return lc::HandNoise{};
	};

	// (4) on the subsample: the samples tested (the inconsistent left out)
	// and the hand noise estimated, against a fit with that noise, until
	// neither changes
	lc_cell cell = ranked[0]->quick.cell;
	bool any_trimmed = false;  // the tests of the subsample trimmed points
	if (reject || estimate) {
		lc::RefineOptions ro;
		ro.max_iterations = 50;
		// each refit starts from the last, already close: nearly Gauss-Newton
		// steps, and a stop once a step lowers the cost by under 1e-7 of it
		// (under 0.0005 of the ~5,000 of a 210 x 40-point fit, in units of
		// the noise: a parameter change far below its sigma, which the tests
		// and the noise estimate cannot tell from the converged fit)
		ro.initial_trust_region_radius = 1e8;
		ro.function_tolerance = 1e-7;
		ro.compute_covariance = false;
		ro.threads = opt.threads;
		ro.estimate_distortion = opt.estimate_distortion;
		ro.robust = opt.robust_loss != 0;
		ro.pixel_sigma = out->pixel_sigma;
		ro.use_point_sigma = out->pixel_sigma_estimated == 2;
		lc::HandNoise fitted{};  // the noise of the fit `cell` comes from (the quick fit: none)
		size_t fitted_trim = 0;  // the points trimmed from the fit `cell` comes from
		for (int round = 0; round < kMaxRounds; round++) {
			std::vector<size_t> map;
			const lc::Problem sub = subset(pb, structural, {}, kQuickPoints, &map);
			bool changed = false;
			if (reject)
				changed = st.test(sub, map, cell, false);
			else
				st.estimate_only(sub, map, cell);
			const lc::HandNoise h = fit_noise();
			const double v0 = line_variance(st.checks, fitted), v1 = line_variance(st.checks, h);
			const bool noise_moved = std::fabs(v1 - v0) > 0.1 * std::max(v0, v1);
			size_t left = 0;
			for (size_t i = 0; i < n; i++)
				left += !st.why[i].empty();
			LC_LOG(LC_LOG_DEBUG, "solve: round %d: %zu samples left out, hand noise %.3g mm %.3g deg, %.3f s", round,
			       left, st.est.mm, st.est.deg, since(t0));
			size_t n_trim = 0;
			if (reject)
				for (size_t j = 0; j < st.checks.size() && j < map.size(); j++)
					n_trim += st.why[map[j]].empty() ? st.checks[j].trimmed : 0;
			if (!changed && !noise_moved && n_trim == fitted_trim)
				break;  // the fit already is that of these samples with this noise
			// the samples used, without the points their test trimmed: a few
			// gross outliers in a good stripe would pull the fit, and the hand
			// noise estimated from it (0.42 deg for 0.005 with 9 such stripes)
			lc::Problem use;
			use.width = sub.width, use.height = sub.height, use.n_planes = sub.n_planes;
			for (size_t j = 0; j < sub.samples.size(); j++) {
				if (!st.why[map[j]].empty())
					continue;
				lc::Sample c = sub.samples[j];
				if (reject && j < st.checks.size() && st.checks[j].out.size() == c.uv.size() && st.checks[j].trimmed) {
					std::vector<Eigen::Vector2d> keep;
					for (size_t k = 0; k < c.uv.size(); k++)
						if (!st.checks[j].out[k])
							keep.push_back(c.uv[k]);
					c.uv.swap(keep);
					any_trimmed = true;
				}
				use.samples.push_back(std::move(c));
			}
			ro.hand_sigma_mm = h.mm, ro.hand_sigma_deg = h.deg;
			lc::RefineResult r;
			std::string e;
			if (use.samples.size() < 3 || lc::refine(use, cell, ro, &r, &e) < 0 || !r.sane)
				break;
			cell = r.cell;
			fitted = h;
			fitted_trim = n_trim;
		}
	}
	// the final fit without the trimmed points from its first round: their
	// trimming on all points, against the last fit
	if (reject && any_trimmed) {
		std::vector<size_t> tmap;
		const lc::Problem tpb = subset(pb, structural, {}, 0, &tmap);
		st.test(tpb, tmap, cell, true);
	}

	// (5) final: all points, the hand-noise model, the covariance; the tests
	// once more (all points now: trimming too)
	lc::RefineOptions full;
	full.max_iterations = opt.max_iterations > 0 ? opt.max_iterations : 100;
	full.estimate_distortion = opt.estimate_distortion;
	full.compute_covariance = opt.compute_covariance;
	full.threads = opt.threads;
	full.verbose = opt.verbose;
	full.initial_trust_region_radius = 1e8;  // the start is already close
	full.pixel_sigma = out->pixel_sigma;
	full.robust = opt.robust_loss != 0;
	full.use_point_sigma = out->pixel_sigma_estimated == 2;
	lc::RefineResult best;
	bool have = false;
	std::vector<size_t> fmap;
	lc::Problem fpb;
	for (int round = 0; round < kMaxFinalRounds; round++) {
		const lc::HandNoise h = fit_noise();
		full.hand_sigma_mm = h.mm, full.hand_sigma_deg = h.deg;
		out->hand_sigma_source = configured ? 1 : estimate ? 2 : 0;
		fpb = subset(pb, st.used(), st.trim, 0, &fmap);
		if (fpb.samples.size() < 3)
			break;
		lc::RefineResult r;
		std::string e;
		if (lc::refine(fpb, cell, full, &r, &e) < 0) {
			s->err = e;
			break;
		}
		if (round == 0 && !r.converged && ranked.size() > 1) {
			// the runner-up start, if the best does not converge
			lc::RefineResult r2;
			std::string e2;
			if (lc::refine(fpb, ranked[1]->quick.cell, full, &r2, &e2) == 0 &&
			    (r2.converged || (r2.sane && r2.cost < r.cost))) {
				LC_LOG(LC_LOG_INFO, "solve: the best start did not converge (%s); the runner-up %s did",
				       e.c_str(), ranked[1]->name);
				r = r2, e = e2;
				std::swap(ranked[0], ranked[1]);
			}
		}
		LC_LOG(LC_LOG_DEBUG, "solve: final %d: cost %.6g, %d iterations, %s, hand %g mm %g deg, %.3f s", round,
		       r.cost, r.iterations, r.converged ? "converged" : "not converged", full.hand_sigma_mm,
		       full.hand_sigma_deg, since(t0));
		if (!r.converged)
			s->err = std::string("start ") + ranked[0]->name + ": " + e;
		best = r;
		have = true;
		if (!reject || !r.sane)
			break;
		// the tests on all points of the samples in the fit, and of those left
		// out by a test (they may pass against the better fit)
		std::vector<char> testable(n, 0);
		for (size_t i = 0; i < n; i++)
			testable[i] = structural[i];
		std::vector<size_t> tmap;
		const lc::Problem tpb = subset(pb, testable, {}, 0, &tmap);
		const bool changed = st.test(tpb, tmap, r.cell, true);
		cell = r.cell;
		LC_LOG(LC_LOG_DEBUG, "solve: final %d tests: %s, hand noise %.3g mm %.3g deg, %.3f s", round,
		       changed ? "changed" : "unchanged", st.est.mm, st.est.deg, since(t0));
		// the estimate from all points against the one the fit used: a new
		// fit when the line variance it implies moved by half (the sigmas
		// would be a fifth off; the estimate itself hardly changes with a
		// weighting that much off)
		const double before = line_variance(st.checks, lc::HandNoise{ full.hand_sigma_mm, full.hand_sigma_deg });
		const double after = line_variance(st.checks, fit_noise());
		const bool noise_moved = estimate && out->hand_sigma_source == 2 &&
					 std::fabs(after - before) > 0.5 * std::max(before, after);
		if (!changed && !noise_moved)
			break;
	}
	if (!have) {
		fill(pb, *ranked[0], ranked[0]->quick, out);
		return failed(s->err.empty() ? "too few samples left to refine" : s->err);
	}
	if (opt.camera_model == LC_CAMERA_OPENCV && best.sane) {
		// the starts, the tests and the noise estimate are the paper model's;
		// the final fit and its covariance are OpenCV's, from the paper fit
		// converted, on the samples and points that fit kept
		lc_cell start = best.cell;
		lc::opencv_start_from_paper(&start.camera);
		lc::RefineResult r;
		std::string e;
		if (lc::refine(fpb, start, full, &r, &e) < 0) {
			fill(fpb, *ranked[0], best, out);
			return failed("the opencv camera model: " + e);
		}
		LC_LOG(LC_LOG_DEBUG, "solve: final in the opencv model: cost %.6g, %d iterations, %s, %.3f s", r.cost,
		       r.iterations, r.converged ? "converged" : "not converged", since(t0));
		if (!r.converged)
			s->err = "the opencv camera model: " + e;
		best = r;
	}
	fill(fpb, *ranked[0], best, out);
	snprintf(out->estimator, sizeof out->estimator, "%s",
		 full.hand_sigma_mm > 0 || full.hand_sigma_deg > 0 ? "eiv" : "paper");
	out->hand_sigma_mm = full.hand_sigma_mm;
	out->hand_sigma_deg = full.hand_sigma_deg;
	if (st.have_est) {
		out->hand_sigma_est_mm = st.est.mm;
		out->hand_sigma_est_deg = st.est.deg;
	}
	// the point noise is reported when something used it (the tests or the weighting)
	if (!reject && !(full.hand_sigma_mm > 0 || full.hand_sigma_deg > 0 || opt.robust_loss))
		out->pixel_sigma = std::numeric_limits<double>::quiet_NaN(), out->pixel_sigma_estimated = 0;
	for (size_t i = 0; i < n; i++)
		out->points_trimmed += (size_t)std::count(st.trim[i].begin(), st.trim[i].end(), 1) * st.why[i].empty();
	// the samples left out
	size_t n_incons = 0;
	for (size_t i = 0; i < n; i++) {
		if (st.why[i].empty())
			continue;
		n_incons += st.inconsistent[i];
		if (out->n_rejected < LC_MAX_REJECTED) {
			lc_rejected_sample &rj = out->rejected[out->n_rejected];
			const lc::Sample &smp = pb.samples[i];
			rj.sample = (int)i;
			rj.plane = smp.plane, rj.group = smp.group, rj.direction = smp.direction, rj.step = smp.step;
			rj.rms_px = st.rms[i];
			std::snprintf(rj.reason, sizeof rj.reason, "%s", st.why[i].c_str());
		}
		out->n_rejected++;
	}
	LC_LOG(LC_LOG_INFO, "solve: %s estimator, hand sigma %.3g mm %.3g deg (%s), pixel sigma %.3g px; the data's hand "
	       "noise %.3g mm %.3g deg; %zu samples left out, %zu points trimmed",
	       out->estimator, out->hand_sigma_mm, out->hand_sigma_deg,
	       out->hand_sigma_source == 1 ? "configured" : out->hand_sigma_source == 2 ? "estimated" : "none",
	       out->pixel_sigma, out->hand_sigma_est_mm, out->hand_sigma_est_deg, out->n_rejected, out->points_trimmed);

	// (6) a result the data do not support is not converged
	std::string fail;
	char b[256];
	if (!best.converged) {
		fail = s->err.empty() ? "the refinement did not converge" : s->err;
	} else if (reject && (double)n_incons > opt.max_reject_fraction * (double)n) {
		std::snprintf(b, sizeof b,
			      "%zu of %zu samples inconsistent with the others: check the detector's overlay images", n_incons,
			      n);
		fail = b;
	} else if (reject && st.tests.shape_scale > kMaxShapeRatio) {
		std::snprintf(b, sizeof b,
			      "the stripes do not fit the camera model: they scatter %.3g times the point noise of %.3g px "
			      "about the fitted curves",
			      std::sqrt(st.tests.shape_scale), out->pixel_sigma);
		fail = b;
	} else if (reject && st.have_est && (st.est.mm > kMaxHandMm || st.est.deg > kMaxHandDeg)) {
		std::snprintf(b, sizeof b,
			      "the stripes and the hand poses disagree as if the robot's error were %.3g mm and %.3g deg "
			      "(1 sigma): is every hand pose recorded with its own image?",
			      st.est.mm, st.est.deg);
		fail = b;
	} else if (opt.compute_covariance && !std::isfinite(out->sigma.fu)) {
		const std::string w = undetermined(fpb, best.cell, opt);
		fail = "the samples left do not determine the cell" + (w.empty() ? std::string() : ": " + w);
	} else {
		std::vector<int> per((size_t)pb.n_planes, 0);
		for (size_t i = 0; i < n; i++)
			per[(size_t)pb.samples[i].plane] += st.why[i].empty();
		for (int p = 0; p < pb.n_planes && fail.empty(); p++)
			if (per[(size_t)p] == 0) {
				std::snprintf(b, sizeof b, "no sample of plane %d left: record stripes on it again", p);
				fail = b;
			}
	}
	if (!fail.empty()) {
		if (!best.converged)
			return failed(fail);  // the fit itself failed: perhaps the data
		std::snprintf(out->failure, sizeof out->failure, "%s", fail.c_str());
		out->converged = 0;
		s->err = fail;
		return LC_ENOCONV;
	}
	if (configured && st.have_est &&
	    (st.est.mm > 2 * opt.hand_sigma_mm * 1.0001 + 1e-9 || st.est.deg > 2 * opt.hand_sigma_deg * 1.0001 + 1e-9))
		LC_LOG(LC_LOG_WARN, "solve: the stripes scatter as if the hand error were %.3g mm %.3g deg, over twice the "
		       "configured %g mm %g deg: the sigmas may be too small", st.est.mm, st.est.deg, opt.hand_sigma_mm,
		       opt.hand_sigma_deg);
	s->err.clear();
	return 0;
}

// Zeros, and every sigma NaN (not estimated).
void clear_solution(lc_solution *out)
{
	std::memset(out, 0, sizeof *out);
	double *sig = reinterpret_cast<double *>(&out->sigma);
	for (size_t i = 0; i < sizeof out->sigma / sizeof(double); i++)
		sig[i] = std::numeric_limits<double>::quiet_NaN();
}

double mean_positioning_sigma(const lc_solution &r, int planes)
{
	double sum = 0;
	for (int p = 0; p < planes && p < LC_MAX_PLANES; p++)
		sum += r.sigma.positioning_mm[p];
	return planes > 0 ? sum / planes : NAN;
}

// A start spoilt by wrong samples can lead the refinement, with the large
// hand noise it then estimates, into a wrong minimum the tests accept
// (42 poses, 4 wrong, all four rejected: converged 48 mm off the truth with
// the hand noise at 0.96 mm 0.11 deg, truth 0.02 mm 0.005 deg, and a
// predicted positioning sigma of 15 mm). So when a converged solve left
// samples out, it runs again with them out of the starts (its tests still see
// every sample), and the second result wins when it keeps as many samples
// and its predicted positioning sigma is under 0.9 of the first's: the data
// then need less noise to be explained. On the same minimum the first stays.
int solve(lc_solver *s, lc_solution *out)
{
	const size_t n = s->pb.samples.size();
	int rc = solve_from(s, std::vector<char>(), out);
	const double sig1 = mean_positioning_sigma(*out, s->pb.n_planes);
	if (rc != 0 || !out->converged || out->n_rejected == 0 || out->n_rejected > LC_MAX_REJECTED ||
	    !s->opt.reject_outliers || !std::isfinite(sig1))
		return rc;
	std::vector<char> without(n, 0);
	for (size_t k = 0; k < out->n_rejected; k++)
		if (out->rejected[k].sample >= 0 && (size_t)out->rejected[k].sample < n)
			without[(size_t)out->rejected[k].sample] = 1;
	std::unique_ptr<lc_solution> again(new lc_solution());
	clear_solution(again.get());
	const std::string err1 = s->err;
	const int rc2 = solve_from(s, without, again.get());
	const double sig2 = mean_positioning_sigma(*again, s->pb.n_planes);
	LC_LOG(LC_LOG_INFO, "solve: again with the %zu samples left out kept out of the starts: %s, %zu left out, "
	       "positioning sigma %.3g mm (first %.3g mm)", out->n_rejected, rc2 == 0 ? "converged" : "failed",
	       again->n_rejected, sig2, sig1);
	if (rc2 == 0 && again->converged && again->n_rejected <= out->n_rejected && sig2 < 0.9 * sig1) {
		again->starts_tried += out->starts_tried;
		*out = *again;
		return 0;
	}
	s->err = err1;
	return rc;
}

}  // namespace

extern "C" int lc_solver_solve(lc_solver *s, lc_solution *out)
{
	if (!s || !out)
		return LC_EINVAL;
	auto t0 = std::chrono::steady_clock::now();
	clear_solution(out);
	int rc;
	try {
		rc = s->opt.laser == LC_LASER_POINT ? lc::point_solve(s, out) : solve(s, out);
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
