// The per-sample cost of the refinement (eq. 26), shared by the paper's
// estimator (src/solver/refine.cpp) and the errors-in-variables one
// (src/solver/refine_eiv.cpp), which adds a hand-pose correction block.
#pragma once

#include <ceres/ceres.h>

#include <Eigen/Core>
#include <Eigen/QR>
#include <algorithm>
#include <cmath>
#include <vector>

#include "solver/opencv_model.hpp"
#include "solver/residuals.hpp"

namespace lc {

// Points of a sample held elsewhere (not copied: at 1,100 points a stripe
// a 210-pose refinement would hold another 3.7 MB).
struct PointSpan {
	const Eigen::Vector2d *p = nullptr;
	size_t n = 0;
	size_t size() const { return n; }
	bool empty() const { return n == 0; }
	const Eigen::Vector2d &operator[](size_t i) const { return p[i]; }
	const Eigen::Vector2d *begin() const { return p; }
	const Eigen::Vector2d *end() const { return p + n; }
};

// Hand pose of one sample, row-major, plus the points used from it: the
// Problem's own, or the thinned ones it keeps (so it is moved, not copied).
struct SampleData {
	SampleData() = default;
	SampleData(SampleData &&) = default;
	SampleData &operator=(SampleData &&) = default;
	SampleData(const SampleData &) = delete;
	SampleData &operator=(const SampleData &) = delete;

	double R[9], t[3];
	int plane;
	PointSpan uv;
	std::vector<Eigen::Vector2d> thinned;  // uv's storage when the points were thinned
	// Point weighting: each point residual (px) is divided by sigma_px; with
	// cauchy_c > 0 the weighted residual z goes through the Cauchy loss
	// rho(z^2) = c^2 log(1 + z^2 / c^2). 1 and 0 = the paper's estimator.
	double sigma_px = 1;
	double cauchy_c = 0;
	double point_sigma = 0;  // the sample's noise from the detector, px; 0 = unknown
	bool opencv = false;     // the camera model: OpenCV's forward one (opencv_model.hpp)
};

// Blocks of the per-sample cost after the intrinsics: w, t, nE, s, n_p, d_p
// and, for the errors-in-variables estimator, the hand-pose correction d (6).
// The stripe line l depends on these 14 (20) numbers.
constexpr int kExtSizes[7] = { 3, 3, 3, 1, 3, 1, 6 };
constexpr int kExtOffsets[7] = { 0, 3, 6, 9, 10, 13, 14 };
constexpr int kPoseBlock = 6;

// All points of one sample. l and dl/d(extrinsic, laser, plane[, pose]) are
// computed once per sample (Jet); each point needs only its gradient over
// (intrinsics, l), in closed form.
//
// Ceres does not see the m point residuals but an exact compression of them:
// every point's Jacobian row is [g_k, g_l D] with D = dl/d(ext) the same for
// the whole sample, so with M = [g_k g_l] (m x 12) = Q R the sample's part of
// the Levenberg-Marquardt model is
//     |r + J dx|^2 = |Q^T r + R T dx|^2 + |r - Q Q^T r|^2,   T = diag(I_9, D),
// i.e. 12 rows (Q^T r, R T) plus one row |r - Q Q^T r| with zero Jacobian. Cost,
// gradient, J^T J and hence every step are those of the full problem, while
// Ceres handles 13 rows per sample instead of hundreds. (Without Jacobians the
// residual is (|r|, 0, ...): only its norm is used then.) Samples with fewer
// points than that are passed as they are. The pose correction, like the
// extrinsics, reaches the points only through l, so the compression holds.
//
// The robust loss is applied per point before the compression, as the
// residual z' = sign(z) sqrt(rho(z^2)) with Jacobian rho'(z^2) z / z' dz:
// the same cost and gradient as Ceres' loss on each point.
constexpr int kRowsCompressed = kIntrinsics + 3 + 1;

// The weighted (and robustified) residual of a point and its derivative.
inline double point_row(const SampleData &d, double r_px, double *dz)
{
	const double z = r_px / d.sigma_px;
	*dz = 1 / d.sigma_px;
	if (d.cauchy_c <= 0)
		return z;
	const double c2 = d.cauchy_c * d.cauchy_c, q = z * z / c2;
	if (q < 1e-12)  // rho ~ z^2
		return z;
	const double zr = std::copysign(std::sqrt(c2 * std::log1p(q)), z);
	*dz *= z / ((1 + q) * zr);
	return zr;
}

// The cost of one sample, with or without the hand-pose correction block
// (src/solver/sample_cost.cpp holds the Jet instantiations).
class SampleCostBase : public ceres::CostFunction {
public:
	// Sum of squared point residuals in pixels (unweighted, no loss) at the
	// parameters p, for the reported rms.
	virtual double sum_sq_px(double const *const *p) const = 0;
};
// Parameter blocks: k, w, t, nE, s, n_p, d_p[, pose correction (6)].
SampleCostBase *new_sample_cost(const double *R0, const SampleData *d, bool with_pose);
// Gaussian prior of a pose correction: residuals (e1 e2 e3) / sigma_rad and
// dt / sigma_mm. A zero sigma gives a zero row (hold that part constant).
ceres::CostFunction *new_pose_prior(double sigma_mm, double sigma_deg);

template <bool kWithPose>
class SampleCostT final : public SampleCostBase {
public:
	static constexpr int kExt = kWithPose ? 20 : 14;
	static constexpr int kBlocks = kWithPose ? 7 : 6;

	SampleCostT(const double *R0, const SampleData *smp) : R0_(R0), smp_(smp)
	{
		const int m = (int)smp->uv.size();
		compressed_ = m > kRowsCompressed;
		set_num_residuals(compressed_ ? kRowsCompressed : m);
		*mutable_parameter_block_sizes() = { kIntrinsics, 3, 3, 3, 1, 3, 1 };
		if (kWithPose)
			mutable_parameter_block_sizes()->push_back(kPoseBlock);
	}

	bool Evaluate(double const *const *p, double *res, double **jac) const override
	{
		const double *k = p[0];
		const size_t m = smp_->uv.size();
		double l[3], dl[3][kExt];
		if (jac) {
			using JE = ceres::Jet<double, kExt>;
			JE w[3], t[3], nE[3], np[3], s(p[4][0], 9), dp(p[6][0], 13), L[3];
			for (int i = 0; i < 3; i++) {
				w[i] = JE(p[1][i], i);
				t[i] = JE(p[2][i], 3 + i);
				nE[i] = JE(p[3][i], 6 + i);
				np[i] = JE(p[5][i], 10 + i);
			}
			if constexpr (kWithPose) {
				JE d[kPoseBlock], Rc[9], tc[3];
				for (int i = 0; i < kPoseBlock; i++)
					d[i] = JE(p[7][i], 14 + i);
				hand_pose_corrected(smp_->R, smp_->t, d, Rc, tc);
				stripe_image_line(R0_, Rc, tc, w, t, nE, s, np, dp, L);
			} else {
				stripe_image_line(R0_, smp_->R, smp_->t, w, t, nE, s, np, dp, L);
			}
			for (int c = 0; c < 3; c++) {
				l[c] = L[c].a;
				for (int j = 0; j < kExt; j++)
					dl[c][j] = L[c].v[j];
			}
		} else {
			line(p, l);
		}

		if (!jac) {
			double ss = 0;
			for (size_t i = 0; i < m; i++) {
				double dz;
				const double r = point_row(
					*smp_, camera_point_residual_px(smp_->opencv, k, l, smp_->uv[i].x(), smp_->uv[i].y()), &dz);
				if (!compressed_)
					res[i] = r;
				ss += r * r;
			}
			if (compressed_) {
				res[0] = std::sqrt(ss);
				std::fill(res + 1, res + kRowsCompressed, 0.0);
			}
			return std::isfinite(ss);
		}

		// point rows r and M = d r / d(k, l)
		Eigen::Matrix<double, Eigen::Dynamic, kIntrinsics + 3> M(m, kIntrinsics + 3);
		Eigen::VectorXd r(m);
		for (size_t i = 0; i < m; i++) {
			double g[kIntrinsics + 3], dz;
			r[i] = point_row(*smp_, camera_point_residual_px_grad(smp_->opencv, k, l, smp_->uv[i].x(),
								       smp_->uv[i].y(), g),
					 &dz);
			for (int j = 0; j < kIntrinsics + 3; j++)
				M(i, j) = g[j] * dz;
		}
		if (!r.allFinite() || !M.allFinite())
			return false;
		const int rows = num_residuals();
		Eigen::Matrix<double, Eigen::Dynamic, kIntrinsics + 3> B;  // rows x 12: d res / d(k, l)
		if (compressed_) {
			Eigen::HouseholderQR<Eigen::Matrix<double, Eigen::Dynamic, kIntrinsics + 3>> qr(M);
			const Eigen::VectorXd qtr = qr.householderQ().adjoint() * r;
			const Eigen::VectorXd y = qtr.head(kIntrinsics + 3);
			for (int i = 0; i < kIntrinsics + 3; i++)
				res[i] = y[i];
			res[kIntrinsics + 3] = std::sqrt(std::max(0.0, r.squaredNorm() - y.squaredNorm()));
			B.setZero(rows, kIntrinsics + 3);
			B.topRows(kIntrinsics + 3) =
				qr.matrixQR().topRows(kIntrinsics + 3).template triangularView<Eigen::Upper>();
		} else {
			for (size_t i = 0; i < m; i++)
				res[i] = r[i];
			B = M;
		}
		if (jac[0])
			for (int i = 0; i < rows; i++)
				for (int j = 0; j < kIntrinsics; j++)
					jac[0][i * kIntrinsics + j] = B(i, j);
		for (int b = 0; b < kBlocks; b++) {
			if (!jac[b + 1])
				continue;
			const int n = kExtSizes[b], o = kExtOffsets[b];
			for (int i = 0; i < rows; i++) {
				const double g0 = B(i, kIntrinsics), g1 = B(i, kIntrinsics + 1), g2 = B(i, kIntrinsics + 2);
				for (int j = 0; j < n; j++)
					jac[b + 1][i * n + j] = g0 * dl[0][o + j] + g1 * dl[1][o + j] + g2 * dl[2][o + j];
			}
		}
		return true;
	}

	double sum_sq_px(double const *const *p) const override
	{
		double l[3], ss = 0;
		line(p, l);
		for (const Eigen::Vector2d &uv : smp_->uv) {
			const double r = camera_point_residual_px(smp_->opencv, p[0], l, uv.x(), uv.y());
			ss += r * r;
		}
		return ss;
	}

private:
	void line(double const *const *p, double l[3]) const
	{
		if constexpr (kWithPose) {
			double Rc[9], tc[3];
			hand_pose_corrected(smp_->R, smp_->t, p[7], Rc, tc);
			stripe_image_line(R0_, Rc, tc, p[1], p[2], p[3], p[4][0], p[5], p[6][0], l);
		} else {
			stripe_image_line(R0_, smp_->R, smp_->t, p[1], p[2], p[3], p[4][0], p[5], p[6][0], l);
		}
	}

	const double *R0_;
	const SampleData *smp_;
	bool compressed_;
};

}  // namespace lc
