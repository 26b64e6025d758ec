// Each sample against the noise model (problem.hpp, check_samples), and the
// hand-pose noise from the data (estimate_hand_noise).
//
// A hand-pose error moves the laser plane and so the whole stripe: its image
// line l changes by dl = D e (D = dl/d(pose error), 3 x 6), which shows in the
// point residuals as r_i = -g_i . dl + noise (g_i = dr_i/dl). The residuals of
// a sample are therefore split into beta, the least-squares change of l in the
// two directions that move the line (the scale of l is no change), and the
// rest, the scatter of the points about the line's curve. Under the model
//   beta ~ N(0, s_mm^2 Tmm + s_deg^2 Tdeg + sigma^2 (G'^T G')^-1),
//   |rest|^2 / sigma^2 ~ chi^2 with (points - 2) degrees of freedom,
// which gives both the tests of each sample and, over all samples, the two
// variance components of the hand-pose error (restricted maximum likelihood
// by Fisher scoring; the point noise sigma comes from the stripes' own
// scatter, pixel_noise.cpp).
#include <ceres/jet.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <vector>

#include "solver/problem.hpp"
#include "solver/residuals.hpp"

namespace lc {
namespace {

using Jet6 = ceres::Jet<double, 6>;
constexpr double kTrimSigmas = 5;  // a point this far from its curve is an outlier
constexpr double kDeg = M_PI / 180;

// The cell's parameters in the refinement's form (unit normals and offsets).
struct CellForm {
	double k[kIntrinsics];
	double R0[9], t[3], nE[3], s;
	std::vector<std::array<double, 4>> planes;
	bool ok = true;

	explicit CellForm(const lc_cell &c)
	{
		const lc_camera &m = c.camera;
		const double kk[kIntrinsics] = { m.fu, m.fv, m.skew, m.u0, m.v0, m.k1, m.k2, m.p1, m.p2 };
		std::copy(kk, kk + kIntrinsics, k);
		std::copy(c.camera_in_base.R, c.camera_in_base.R + 9, R0);
		std::copy(c.camera_in_base.t, c.camera_in_base.t + 3, t);
		ok = lc_plane_from_a(c.laser_a, nE, &s) == 0;
		planes.resize((size_t)std::max(0, c.n_planes));
		for (int p = 0; p < c.n_planes; p++)
			if (lc_plane_from_a(c.plane_a[p], planes[p].data(), &planes[p][3]) < 0)
				planes[p] = { 0, 0, 0, 0 };
	}
};

// Stripe line of sample smp and its derivative over the pose error
// (e1 e2 e3 rad, dt mm: hand_pose_corrected).
void line_and_jacobian(const CellForm &c, const Sample &smp, Eigen::Vector3d *l, Eigen::Matrix<double, 3, 6> *D)
{
	double R[9], t[3];
	for (int i = 0; i < 3; i++) {
		t[i] = smp.t(i);
		for (int j = 0; j < 3; j++)
			R[3 * i + j] = smp.R(i, j);
	}
	Jet6 d[6], Rc[9], tc[3], w[3], ct[3], nE[3], np[3], L[3];
	for (int i = 0; i < 6; i++)
		d[i] = Jet6(0.0, i);
	hand_pose_corrected(R, t, d, Rc, tc);
	const std::array<double, 4> &pl = c.planes[(size_t)smp.plane];
	for (int i = 0; i < 3; i++) {
		w[i] = Jet6(0.0);
		ct[i] = Jet6(c.t[i]);
		nE[i] = Jet6(c.nE[i]);
		np[i] = Jet6(pl[i]);
	}
	stripe_image_line(c.R0, Rc, tc, w, ct, nE, Jet6(c.s), np, Jet6(pl[3]), L);
	for (int r = 0; r < 3; r++) {
		(*l)(r) = L[r].a;
		D->row(r) = L[r].v.transpose();
	}
}

double median(std::vector<double> v)
{
	if (v.empty())
		return NAN;
	const size_t h = v.size() / 2;
	std::nth_element(v.begin(), v.begin() + h, v.end());
	return v[h];
}

// The points' residuals about the line moved by beta: e_k = r_k + G_k beta.
// Trimming: points beyond `cut` left out and beta refitted, three passes,
// from beta0 (least squares over all points first when ls_first). false
// when too few points are left to fit a line change.
bool trim_points(const Eigen::VectorXd &r, const Eigen::MatrixXd &G, double cut, const Eigen::Vector2d &beta0,
		 bool ls_first, std::vector<char> *out, Eigen::Vector2d *beta, Eigen::Matrix2d *H)
{
	const size_t m = (size_t)r.size();
	std::vector<char> &o = *out;
	*beta = beta0;
	if (!ls_first)
		for (size_t k = 0; k < m; k++)
			o[k] = std::fabs(r[k] + G.row((Eigen::Index)k).dot(*beta)) > cut;
	for (int pass = 0; pass < 3; pass++) {
		H->setZero();
		Eigen::Vector2d b = Eigen::Vector2d::Zero();
		for (size_t k = 0; k < m; k++)
			if (!o[k]) {
				*H += G.row((Eigen::Index)k).transpose() * G.row((Eigen::Index)k);
				b += G.row((Eigen::Index)k).transpose() * r[k];
			}
		if (!(H->determinant() > 1e-300))
			return false;
		*beta = -H->ldlt().solve(b);
		bool changed = false;
		for (size_t k = 0; k < m; k++) {
			const bool x = std::fabs(r[k] + G.row((Eigen::Index)k).dot(*beta)) > cut;
			changed |= x != (bool)o[k];
			o[k] = x;
		}
		if (!changed)
			break;
	}
	return true;
}

// A line change the majority of the points agree with: least median of
// squares over pairs of points a third of the stripe apart (a line change
// has two numbers; pairs far apart fix its turn well).
Eigen::Vector2d median_line(const Eigen::VectorXd &r, const Eigen::MatrixXd &G)
{
	const size_t m = (size_t)r.size();
	Eigen::Vector2d best = Eigen::Vector2d::Zero();
	double best_med = INFINITY;
	std::vector<double> e(m);
	const size_t gap = std::max<size_t>(1, m / 3);
	for (size_t a = 0; a + gap < m; a += std::max<size_t>(1, m / 40)) {
		const size_t c = a + gap;
		Eigen::Matrix2d A;
		A.row(0) = G.row((Eigen::Index)a);
		A.row(1) = G.row((Eigen::Index)c);
		if (!(std::fabs(A.determinant()) > 1e-12 * A.squaredNorm()))
			continue;
		const Eigen::Vector2d bt = -A.inverse() * Eigen::Vector2d(r[(Eigen::Index)a], r[(Eigen::Index)c]);
		for (size_t k = 0; k < m; k++)
			e[k] = std::fabs(r[(Eigen::Index)k] + G.row((Eigen::Index)k).dot(bt));
		const double med = median(e);
		if (med < best_med)
			best_med = med, best = bt;
	}
	return best;
}

}  // namespace

int check_samples(const Problem &pb, const lc_cell &cell, const std::vector<double> &sigma_px, double shape_scale,
		  std::vector<SampleCheck> *out)
{
	const CellForm c(cell);
	out->assign(pb.samples.size(), SampleCheck{});
	int invalid = 0;
	for (size_t i = 0; i < pb.samples.size(); i++) {
		const Sample &smp = pb.samples[i];
		SampleCheck &sc = (*out)[i];
		sc.sigma_px = sigma_px[i];
		const size_t m = smp.uv.size();
		sc.out.assign(m, 0);
		if (!c.ok || smp.plane < 0 || (size_t)smp.plane >= c.planes.size() || c.planes[smp.plane][3] == 0 ||
		    m < 3) {
			invalid++;
			continue;
		}
		Eigen::Vector3d l;
		Eigen::Matrix<double, 3, 6> D;
		line_and_jacobian(c, smp, &l, &D);
		const double ln = l.norm();
		if (!(ln > 0) || !D.allFinite()) {
			invalid++;
			continue;
		}
		// basis of the line changes that move the line (l-perp)
		Eigen::Matrix<double, 3, 2> P;
		const Eigen::Vector3d lu = l / ln;
		P.col(0) = lu.unitOrthogonal();
		P.col(1) = lu.cross(P.col(0));
		Eigen::VectorXd r(m);
		Eigen::MatrixXd G(m, 2);
		for (size_t k = 0; k < m; k++) {
			double g[kIntrinsics + 3];
			r[k] = point_residual_px_grad(c.k, l.data(), smp.uv[k].x(), smp.uv[k].y(), g);
			const Eigen::Vector3d gl(g[kIntrinsics], g[kIntrinsics + 1], g[kIntrinsics + 2]);
			G.row(k) = (P.transpose() * gl).transpose();
		}
		if (!r.allFinite() || !G.allFinite()) {
			invalid++;
			continue;
		}
		sc.rms_px = std::sqrt(r.squaredNorm() / (double)m);
		// beta from the kept points; points beyond kTrimSigmas of the curve
		// are left out and beta refitted (three passes)
		const double cut = kTrimSigmas * sc.sigma_px * std::max(1.0, shape_scale);
		Eigen::Matrix2d H = Eigen::Matrix2d::Zero();
		trim_points(r, G, cut, Eigen::Vector2d::Zero(), true, &sc.out, &sc.beta, &H);
		const size_t n_out = (size_t)std::count(sc.out.begin(), sc.out.end(), 1);
		if (n_out > 0) {
			// The least-squares start is pulled by the outliers themselves:
			// a few points tens of pixels off can move the line so far that
			// the good points land beyond the cut and the sample looks wrong
			// (whole stripes lost for 5 % of their points), or keep some
			// outliers and trim good points instead. Again from the line the
			// median of the points agrees with; the trimming of the lower
			// truncated cost sum min(e^2, cut^2) wins (MSAC's).
			auto msac = [&](const Eigen::Vector2d &bt) {
				double sum = 0;
				for (size_t k = 0; k < m; k++) {
					const double e = r[(Eigen::Index)k] + G.row((Eigen::Index)k).dot(bt);
					sum += std::min(e * e, cut * cut);
				}
				return sum;
			};
			std::vector<char> out2(m, 0);
			Eigen::Vector2d beta2;
			Eigen::Matrix2d H2;
			const bool ok1 = H.determinant() > 1e-300;
			if (trim_points(r, G, cut, median_line(r, G), false, &out2, &beta2, &H2) &&
			    (!ok1 || msac(beta2) < msac(sc.beta)))
				sc.out.swap(out2), sc.beta = beta2, H = H2;
		}
		sc.trimmed = (size_t)std::count(sc.out.begin(), sc.out.end(), 1);
		sc.points = m - sc.trimmed;
		if (sc.points < 3 || !(H.determinant() > 1e-300)) {
			invalid++;
			continue;
		}
		double ss_in = 0, ss_line = 0;
		for (size_t k = 0; k < m; k++)
			if (!sc.out[k]) {
				const double lp = G.row(k).dot(sc.beta);
				ss_in += (r[k] + lp) * (r[k] + lp);
				ss_line += lp * lp;
			}
		sc.shape_rms_px = std::sqrt(ss_in / (double)(sc.points - 2));
		sc.line_rms_px = std::sqrt(ss_line / (double)sc.points);
		const double s2 = sc.sigma_px * sc.sigma_px;
		sc.shape_ratio = ss_in / s2 / (double)(sc.points - 2);
		sc.C = s2 * H.inverse();
		const Eigen::Matrix<double, 2, 6> Dp = P.transpose() * D;
		sc.Tdeg = Dp.leftCols<3>() * Dp.leftCols<3>().transpose() * (kDeg * kDeg);
		sc.Tmm = Dp.rightCols<3>() * Dp.rightCols<3>().transpose();
		sc.valid = true;
	}
	return invalid;
}

namespace {

// line_chi2 with k, the mm^2 per deg^2 of the same mean line effect, given.
void line_chi2_scaled(std::vector<SampleCheck> *checks, const HandNoise &h, double k)
{
	const double a = h.mm * h.mm, b = h.deg * h.deg;
	for (SampleCheck &sc : *checks) {
		if (!sc.valid)
			continue;
		auto q = [&](double va, double vb) {
			const Eigen::Matrix2d S = sc.C + va * sc.Tmm + vb * sc.Tdeg;
			return sc.beta.dot(S.ldlt().solve(sc.beta));
		};
		sc.line_q = q(a, b);
		sc.line_q_test = sc.line_q;
		if (k > 0 && a + b > 0)
			sc.line_q_test = std::min({ sc.line_q, q(a + b * k, 0), q(0, b + a / k) });
	}
}

}  // namespace

void line_chi2(std::vector<SampleCheck> *checks, const HandNoise &h)
{
	// The split between the two components is what the data determine
	// least (a rotation of the hand mostly shifts a stripe as a translation
	// does): the test takes the most lenient of the estimate and the same
	// line variance all in one component or all in the other.
	double tm = 0, td = 0;
	for (const SampleCheck &sc : *checks)
		if (sc.valid)
			tm += sc.Tmm.trace(), td += sc.Tdeg.trace();
	line_chi2_scaled(checks, h, tm > 0 && td > 0 ? td / tm : 0);
}

namespace {

// The chi^2 (2 dof) quantile 1 - alpha: -2 ln(alpha).
double chi2_2(double alpha)
{
	return -2 * std::log(alpha);
}

// The objective: the log-likelihood of the line misfits of the samples in
// idx for theta = (s_mm^2, s_deg^2), each sample's outer product scaled by f
// (the correction for the fitted cell).
double loglik(const std::vector<SampleCheck> &c, const std::vector<size_t> &idx, double f, const Eigen::Vector2d &th)
{
	double L = 0;
	for (size_t i : idx) {
		const Eigen::Matrix2d S = c[i].C + th[0] * c[i].Tmm + th[1] * c[i].Tdeg;
		const double det = S.determinant();
		if (!(det > 0))
			return -INFINITY;
		L -= 0.5 * (std::log(det) + f * c[i].beta.dot(S.ldlt().solve(c[i].beta)));
	}
	return L;
}

// Fisher scoring for theta >= 0 from *theta, each step halved until the
// likelihood rises (scoring alone can overshoot). false when it ends
// non-finite.
bool reml(const std::vector<SampleCheck> &c, const std::vector<size_t> &idx, double f, Eigen::Vector2d *theta)
{
	Eigen::Vector2d th = theta->cwiseMax(0);
	double L = loglik(c, idx, f, th);
	for (int it = 0; it < 200; it++) {
		Eigen::Vector2d g = Eigen::Vector2d::Zero();
		Eigen::Matrix2d I = Eigen::Matrix2d::Zero();
		for (size_t i : idx) {
			const SampleCheck &sc = c[i];
			const Eigen::Matrix2d S = sc.C + th[0] * sc.Tmm + th[1] * sc.Tdeg;
			const Eigen::Matrix2d Si = S.inverse();
			const Eigen::Matrix2d Q[2] = { Si * sc.Tmm, Si * sc.Tdeg };
			const Eigen::Matrix2d E = f * sc.beta * sc.beta.transpose() * Si - Eigen::Matrix2d::Identity();
			for (int a = 0; a < 2; a++) {
				g[a] += 0.5 * (E * Q[a]).trace();
				for (int b2 = 0; b2 < 2; b2++)
					I(a, b2) += 0.5 * (Q[a] * Q[b2]).trace();
			}
		}
		// free components only (a variance at 0 with the gradient pushing
		// below stays there)
		Eigen::Vector2d step = Eigen::Vector2d::Zero();
		bool fr[2];
		for (int a = 0; a < 2; a++)
			fr[a] = th[a] > 0 || g[a] > 0;
		if (fr[0] && fr[1] && std::fabs(I.determinant()) > 1e-30 * I.squaredNorm())
			step = I.ldlt().solve(g);
		else
			for (int a = 0; a < 2; a++)
				if (fr[a] && I(a, a) > 0)
					step[a] = g[a] / I(a, a);
		bool moved = false;
		for (double t = 1; t > 1e-6; t *= 0.5) {
			Eigen::Vector2d nt = (th + t * step).cwiseMax(0);
			const double Ln = loglik(c, idx, f, nt);
			if (Ln > L) {
				moved = (nt - th).norm() > 1e-10 * std::max(1e-300, th.norm());
				th = nt;
				L = Ln;
				break;
			}
		}
		if (!moved)
			break;
	}
	if (!th.allFinite())
		return false;
	*theta = th;
	return true;
}

// The best of the scoring from the given start and from the same line
// variance all in one component or all in the other (the likelihood can have
// more than one local maximum along the split).
bool reml_multi(const std::vector<SampleCheck> &c, const std::vector<size_t> &idx, double f, double k,
		Eigen::Vector2d *theta)
{
	const Eigen::Vector2d t0 = *theta;
	const Eigen::Vector2d starts[3] = { t0, Eigen::Vector2d(t0[0] + t0[1] * k, 0),
					    Eigen::Vector2d(0, t0[1] + (k > 0 ? t0[0] / k : 0)) };
	double bestL = -INFINITY;
	bool ok = false;
	for (const Eigen::Vector2d &st : starts) {
		Eigen::Vector2d th = st;
		// a zero start component could never leave the boundary in the
		// direction of a rising likelihood if the gradient there is tiny: nudge
		for (int a = 0; a < 2; a++)
			if (th[a] == 0)
				th[a] = 1e-3 * (a == 0 ? st[1] * k : (k > 0 ? st[0] / k : 0));
		if (!reml(c, idx, f, &th))
			continue;
		const double L = loglik(c, idx, f, th);
		if (L > bestL)
			bestL = L, *theta = th, ok = true;
	}
	return ok;
}

}  // namespace

bool estimate_hand_noise(std::vector<SampleCheck> *checks, const std::vector<char> &use, int n_params,
			 HandNoise *out)
{
	std::vector<SampleCheck> &c = *checks;
	std::vector<size_t> idx;
	for (size_t i = 0; i < c.size(); i++)
		if (use[i] && c[i].valid)
			idx.push_back(i);
	const double N = 2.0 * (double)idx.size();
	if (idx.size() < 3 || N <= n_params + 2)
		return false;
	// Robust start: the split of the two components as their mean line
	// effects, scaled so that the median chi^2 is chi^2_2's (ln 4).
	double tm = 0, td = 0;
	for (size_t i : idx)
		tm += c[i].Tmm.trace(), td += c[i].Tdeg.trace();
	if (!(tm > 0) || !(td > 0))
		return false;
	const Eigen::Vector2d unit(1 / tm, 1 / td);  // equal mean contributions
	auto median_q = [&](double lam) {
		std::vector<double> q;
		for (size_t i : idx) {
			const SampleCheck &sc = c[i];
			const Eigen::Matrix2d S = sc.C + lam * (unit[0] * sc.Tmm + unit[1] * sc.Tdeg);
			q.push_back(sc.beta.dot(S.ldlt().solve(sc.beta)));
		}
		return median(q);
	};
	const double target = std::log(4.0);
	double lam = 0;
	if (median_q(0) > target) {
		double lo = 0, hi = 1e-12;
		for (hi = 1e-12; median_q(hi) > target && hi < 1e30; hi *= 4)
			lo = hi;
		for (int it = 0; it < 60; it++) {
			const double mid = std::sqrt(std::max(lo, 1e-300) * hi);
			(median_q(mid) > target ? lo : hi) = mid;
		}
		lam = hi;
	}
	Eigen::Vector2d theta = lam * unit;
	// Iterated: REML on the samples the current estimate does not reject.
	const double cut = chi2_2(1e-3 / (double)idx.size());
	std::vector<size_t> in;
	line_chi2(checks, HandNoise{ std::sqrt(theta[0]), std::sqrt(theta[1]) });
	for (size_t i : idx)
		if (c[i].line_q_test <= cut)
			in.push_back(i);
	if (in.size() < 3)
		in = idx;
	for (int round = 0; round < 8; round++) {
		const double Nin = 2.0 * (double)in.size();
		if (Nin <= n_params + 2 || !reml_multi(c, in, Nin / (Nin - n_params), td / tm, &theta))
			return false;
		line_chi2(checks, HandNoise{ std::sqrt(theta[0]), std::sqrt(theta[1]) });
		std::vector<size_t> next;
		for (size_t i : idx)
			if (c[i].line_q_test <= cut)
				next.push_back(i);
		if (next == in || next.size() < 3)
			break;
		in.swap(next);
	}
	// Deletion test: a wrong sample the estimate keeps inflates the noise it
	// is tested against (a stripe of another pose 1 px off its own, seed
	// 20264952: the deg component 0.0115 against 0 without it, its chi^2 12
	// under the cut of 23, over 100 without). The worst kept sample is tested
	// against the estimate from the others, as an externally studentised
	// residual, which has the same distribution on good data; removed while
	// it fails (the five worst tried in turn).
	for (int it = 0; it < 16 && in.size() > 4; it++) {
		// the few worst (one good sample may be worse than the wrong one
		// hiding behind the noise the rest inflate)
		std::vector<size_t> worst(in);
		std::sort(worst.begin(), worst.end(),
			  [&](size_t x, size_t y) { return c[x].line_q_test > c[y].line_q_test; });
		worst.resize(std::min<size_t>(worst.size(), 5));
		bool removed = false;
		for (size_t w : worst) {
			if (!(c[w].line_q_test > 0.25 * cut))
				break;
			std::vector<size_t> wo;
			for (size_t i : in)
				if (i != w)
					wo.push_back(i);
			const double Nwo = 2.0 * (double)wo.size();
			Eigen::Vector2d th = theta;
			if (Nwo <= n_params + 2 || !reml_multi(c, wo, Nwo / (Nwo - n_params), td / tm, &th))
				break;
			std::vector<SampleCheck> v(1, c[w]);
			line_chi2_scaled(&v, HandNoise{ std::sqrt(th[0]), std::sqrt(th[1]) }, td / tm);
			if (v[0].line_q_test <= cut)
				continue;
			in.swap(wo);
			theta = th;
			line_chi2(checks, HandNoise{ std::sqrt(theta[0]), std::sqrt(theta[1]) });
			removed = true;
			break;
		}
		if (!removed)
			break;
	}
	out->mm = std::sqrt(theta[0]);
	out->deg = std::sqrt(theta[1]);
	line_chi2(checks, *out);
	return true;
}

}  // namespace lc
