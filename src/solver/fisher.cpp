// Fisher information of the refinement's residual and the Cramer-Rao bound it
// implies (include/lasercal/fisher.h).
//
// Tangent-space parameters of the cell ("global"): k (9: fu fv skew u0 v0 k1
// k2 p1 p2), camera rotation w (3, R = R0 exp([w]x) about the true rotation
// R0), camera translation t (3), laser normal (2 tangent directions), laser
// offset s, and per used working plane its normal (2) and offset (1). A unit
// normal n is moved as n + a b1 + b b2 with b1, b2 an orthonormal basis of its
// tangent plane; to first order that is the sphere manifold's retraction, so
// the information matrix is regular when the data determine the cell.
//
// Per sample the stripe line l depends on 18 local numbers: w t (6), laser
// normal (2), s, plane normal (2), plane offset, and the hand-pose error
// e (3, deg) and dt (3, mm) of hand_pose_corrected (residuals.hpp).
// Each point contributes g g^T / sigma_px^2 with g its gradient over (k, l);
// per sample, F = T^T (sum g g^T) T / sigma_px^2 with T = diag(I_9, dl/dlocal).
// The hand error parameters get prior information 1/sigma^2 and are
// eliminated per sample (Schur complement) before the sample's information is
// added to the global matrix.
#include <ceres/jet.h>
#include <ceres/rotation.h>

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include "lasercal/fisher.h"
#include "lasercal/positioning.h"
#include "solver/residuals.hpp"

namespace lc {
namespace {

const double kNaN = std::numeric_limits<double>::quiet_NaN();
const double kDeg = M_PI / 180.0;

// Local per-sample parameters of the stripe line.
enum { lW = 0, lT = 3, lNE = 6, lS = 8, lNP = 9, lDP = 11, lE = 12, lDT = 15, kLocal = 18 };
constexpr int kLocalGlobal = 12;  // lW..lDP map to global blocks
using Jet = ceres::Jet<double, kLocal>;

// Orthonormal tangent basis of unit vector n.
void tangent_basis(const double n[3], double b1[3], double b2[3])
{
	const int a = std::fabs(n[0]) < std::fabs(n[1]) ? (std::fabs(n[0]) < std::fabs(n[2]) ? 0 : 2)
							: (std::fabs(n[1]) < std::fabs(n[2]) ? 1 : 2);
	double e[3] = { 0, 0, 0 };
	e[a] = 1;
	// b1 = normalize(e - (e.n) n), b2 = n x b1
	double k = n[a];
	double nb = 0;
	for (int i = 0; i < 3; i++) {
		b1[i] = e[i] - k * n[i];
		nb += b1[i] * b1[i];
	}
	nb = std::sqrt(nb);
	for (int i = 0; i < 3; i++)
		b1[i] /= nb;
	b2[0] = n[1] * b1[2] - n[2] * b1[1];
	b2[1] = n[2] * b1[0] - n[0] * b1[2];
	b2[2] = n[0] * b1[1] - n[1] * b1[0];
}

struct UnitFrame {
	double n[3], d, b1[3], b2[3];
	bool set(const double a[3])
	{
		if (lc_plane_from_a(a, n, &d) < 0)
			return false;
		tangent_basis(n, b1, b2);
		return true;
	}
};

// The global layout.
struct Layout {
	int k0 = 0, w0 = 9, t0 = 12, ne0 = 15, s0 = 17, planes0 = 18;
	int n_planes = 0;
	std::vector<int> plane_off;  // per plane: offset of its 3 numbers, -1 = unused
	int dim = 18;
};

std::vector<std::string> param_names(const Layout &L)
{
	std::vector<std::string> v(L.dim);
	static const char *const k[9] = { "focal length fu", "focal length fv", "skew", "principal point u0",
					  "principal point v0", "radial distortion k1", "radial distortion k2",
					  "tangential distortion p1", "tangential distortion p2" };
	for (int i = 0; i < 9; i++)
		v[L.k0 + i] = k[i];
	for (int i = 0; i < 3; i++) {
		v[L.w0 + i] = std::string("camera rotation about its ") + "xyz"[i];
		v[L.t0 + i] = std::string("camera t_") + "xyz"[i];
	}
	v[L.ne0] = "laser normal tilt 1";
	v[L.ne0 + 1] = "laser normal tilt 2";
	v[L.s0] = "laser offset";
	for (int p = 0; p < L.n_planes; p++) {
		if (L.plane_off[p] < 0)
			continue;
		const std::string pl = "plane " + std::to_string(p);
		v[L.plane_off[p]] = pl + " normal tilt 1";
		v[L.plane_off[p] + 1] = pl + " normal tilt 2";
		v[L.plane_off[p] + 2] = pl + " offset";
	}
	return v;
}

// Typical size of a unit change of each parameter, for naming the weak
// combination in comparable units: pixels of image motion. Intrinsics k1..p2
// move a corner pixel by about fu * r^3; rotations by fu per radian; lengths
// by fu / depth per mm.
void param_scales(const lc_cell &c, const Layout &L, std::vector<double> *s)
{
	s->assign(L.dim, 1.0);
	const double fu = c.camera.fu, w = c.camera.width, h = c.camera.height;
	const double r = 0.5 * std::hypot(w, h) / fu;  // corner radius, unit-z plane
	double depth = 0;
	for (int p = 0; p < c.n_planes; p++) {
		double n[3], d;
		if (lc_plane_from_a(c.plane_a[p], n, &d) == 0)
			depth = std::max(depth, std::fabs(d - (n[0] * c.camera_in_base.t[0] + n[1] * c.camera_in_base.t[1] +
							     n[2] * c.camera_in_base.t[2])));
	}
	if (!(depth > 0))
		depth = 1000;
	const double sc[9] = { r, r, fu * r, 1, 1, fu * r * r * r, fu * std::pow(r, 5), fu * r * r, fu * r * r };
	for (int i = 0; i < 9; i++)
		(*s)[L.k0 + i] = sc[i];
	for (int i = 0; i < 3; i++) {
		(*s)[L.w0 + i] = fu;
		(*s)[L.t0 + i] = fu / depth;
	}
	(*s)[L.ne0] = (*s)[L.ne0 + 1] = fu;
	(*s)[L.s0] = fu / depth;
	for (int p = 0; p < L.n_planes; p++)
		if (L.plane_off[p] >= 0) {
			(*s)[L.plane_off[p]] = (*s)[L.plane_off[p] + 1] = fu;
			(*s)[L.plane_off[p] + 2] = fu / depth;
		}
}

// Stripe line of one sample with derivatives over the 18 local parameters;
// the hand-pose error enters through hand_pose_corrected, the model of the
// errors-in-variables refinement (and of src/sim/synth.c).
void sample_line(const lc_rigid &cam, const double *hand_R, const double *hand_t, const UnitFrame &laser,
		 const UnitFrame &plane, Jet l[3])
{
	Jet w[3], t[3], nE[3], np[3], d[6];
	for (int i = 0; i < 3; i++) {
		w[i] = Jet(0.0, lW + i);
		t[i] = Jet(cam.t[i], lT + i);
		d[i] = Jet(0.0, lE + i) * kDeg;
		d[3 + i] = Jet(0.0, lDT + i);
	}
	const Jet a1(0.0, lNE), a2(0.0, lNE + 1), c1(0.0, lNP), c2(0.0, lNP + 1);
	for (int i = 0; i < 3; i++) {
		nE[i] = laser.n[i] + a1 * laser.b1[i] + a2 * laser.b2[i];
		np[i] = plane.n[i] + c1 * plane.b1[i] + c2 * plane.b2[i];
	}
	Jet Rc[9], tc[3];
	hand_pose_corrected(hand_R, hand_t, d, Rc, tc);
	const Jet s(laser.d, lS), dp(plane.d, lDP);
	stripe_image_line(cam.R, Rc, tc, w, t, nE, s, np, dp, l);
}

// Back-projection of pixel (u, v) onto plane p: X = o + z R [xu 1].
template <typename T>
bool backproject(const T k[kIntrinsics], const double R0[9], const T w[3], const T o[3], const T n[3],
		 const T &d, double u, double v, T X[3])
{
	T xu[2], A[4];
	undistort_with_jacobian(k, u, v, xu, A);
	const T rc[3] = { xu[0], xu[1], T(1.0) };
	T rr[3];
	ceres::AngleAxisRotatePoint(w, rc, rr);
	T ray[3];
	for (int i = 0; i < 3; i++)
		ray[i] = R0[3 * i] * rr[0] + R0[3 * i + 1] * rr[1] + R0[3 * i + 2] * rr[2];
	const T den = n[0] * ray[0] + n[1] * ray[1] + n[2] * ray[2];
	const T z = (d - (n[0] * o[0] + n[1] * o[1] + n[2] * o[2])) / den;
	using ceres::abs;
	using std::abs;
	if (!(abs(den) > 1e-12) || !(z > 0))
		return false;
	for (int i = 0; i < 3; i++)
		X[i] = o[i] + z * ray[i];
	return true;
}

// The image grid of lc_positioning_error on one plane, for the predicted
// positioning error: with G the 3 x 18 gradient of a pixel's back-projected
// point over (k 9, w 3, t 3, plane 3), the mean over the grid of
// trace(G C G^T) is trace(C M) with M the mean of G^T G. M depends on the
// nominal cell alone, so a predictor evaluating many plans computes it once.
struct PlaneGrid {
	bool set = false;
	Eigen::Matrix<double, 18, 18> M;  // sum of G^T G over the grid
	int cnt = 0;                       // pixels whose ray meets the plane
};

void plane_grid(const lc_cell &c, const UnitFrame &pl, PlaneGrid *g)
{
	using J18 = ceres::Jet<double, 18>;
	const double kk[kIntrinsics] = { c.camera.fu, c.camera.fv, c.camera.skew, c.camera.u0, c.camera.v0,
					 c.camera.k1, c.camera.k2, c.camera.p1, c.camera.p2 };
	J18 k[kIntrinsics], w[3], o[3], n[3];
	for (int i = 0; i < kIntrinsics; i++)
		k[i] = J18(kk[i], i);
	const J18 c1(0.0, 15), c2(0.0, 16), d(pl.d, 17);
	for (int i = 0; i < 3; i++) {
		w[i] = J18(0.0, 9 + i);
		o[i] = J18(c.camera_in_base.t[i], 12 + i);
		n[i] = pl.n[i] + c1 * pl.b1[i] + c2 * pl.b2[i];
	}
	g->M.setZero();
	g->cnt = 0;
	for (int px = 0; px < LC_POSITIONING_PIXELS; px++) {
		double u, v;
		lc_positioning_pixel(c.camera.width, c.camera.height, px, &u, &v);
		J18 X[3];
		if (!backproject(k, c.camera_in_base.R, w, o, n, d, u, v, X))
			continue;
		Eigen::Matrix<double, 3, 18> G;
		for (int r = 0; r < 3; r++)
			G.row(r) = X[r].v.transpose();
		g->M.noalias() += G.transpose() * G;
		g->cnt++;
	}
	g->set = true;
}

// Predicted RMS positioning error on plane p: sqrt(trace(Cs M) / cnt), Cs the
// covariance of the 18 parameters of the plane's grid (PlaneGrid).
double positioning_rms(const Layout &L, int p, const Eigen::MatrixXd &C, const PlaneGrid &g)
{
	// global indices of the 18 local derivatives (-1: parameter fixed)
	int gi[18];
	for (int i = 0; i < 9; i++)
		gi[i] = L.k0 + i;
	for (int i = 0; i < 3; i++)
		gi[9 + i] = L.w0 + i, gi[12 + i] = L.t0 + i, gi[15 + i] = L.plane_off[p] + i;
	double sum = 0;
	for (int a = 0; a < 18; a++)
		for (int b = 0; b < 18; b++)
			sum += C(gi[a], gi[b]) * g.M(b, a);
	return g.cnt ? std::sqrt(std::max(0.0, sum) / g.cnt) : kNaN;
}

// What one prediction needs besides the samples: optional per-sample weights
// of the stripe information (a stripe of fewer points standing for more),
// the planes' grids (cached by a predictor; else computed here), and whether
// the contract parameters' sigmas are wanted (else only the positioning
// error, the rank and the condition: the plan search's objective).
struct PredictCtx {
	const double *weight = nullptr;
	std::vector<PlaneGrid> *grids = nullptr;
	bool full = true;
};

// Contract quantities (lc_cell_sigma order: k 9, zyx deg 3, t 3, laser a 3,
// plane a 3 per plane) as a function of the tangent vector x.
void contract_values(const lc_cell &c, const Layout &L, const UnitFrame &laser,
		     const std::vector<UnitFrame> &planes, const Eigen::VectorXd &x, Eigen::VectorXd *y)
{
	y->resize(18 + 3 * L.n_planes);
	const double kk[kIntrinsics] = { c.camera.fu, c.camera.fv, c.camera.skew, c.camera.u0, c.camera.v0,
					 c.camera.k1, c.camera.k2, c.camera.p1, c.camera.p2 };
	for (int i = 0; i < 9; i++)
		(*y)[i] = kk[i] + x[L.k0 + i];
	double w[3] = { x[L.w0], x[L.w0 + 1], x[L.w0 + 2] }, E[9], R[9], zyx[3];
	ceres::AngleAxisToRotationMatrix(w, ceres::RowMajorAdapter3x3(E));
	lc_mat3_mul(c.camera_in_base.R, E, R);
	lc_rot_to_zyx_deg(R, zyx);
	auto plane_a = [&](const UnitFrame &f, int off, double out[3]) {
		double n[3], nn = 0;
		for (int i = 0; i < 3; i++) {
			n[i] = f.n[i] + x[off] * f.b1[i] + x[off + 1] * f.b2[i];
			nn += n[i] * n[i];
		}
		nn = std::sqrt(nn);
		for (int i = 0; i < 3; i++)
			out[i] = (f.d + x[off + 2]) * n[i] / nn;
	};
	double la[3];
	plane_a(laser, L.ne0, la);  // ne0, ne0 + 1, s0 = ne0 + 2
	for (int i = 0; i < 3; i++) {
		(*y)[9 + i] = zyx[i];
		(*y)[12 + i] = c.camera_in_base.t[i] + x[L.t0 + i];
		(*y)[15 + i] = la[i];
	}
	for (int p = 0; p < L.n_planes; p++) {
		double a[3] = { kNaN, kNaN, kNaN };
		if (L.plane_off[p] >= 0)
			plane_a(planes[p], L.plane_off[p], a);
		for (int i = 0; i < 3; i++)
			(*y)[18 + 3 * p + i] = a[i];
	}
}

void fill_nan(lc_cell_sigma *s)
{
	double *d = reinterpret_cast<double *>(s);
	for (size_t i = 0; i < sizeof *s / sizeof(double); i++)
		d[i] = kNaN;
}

int predict(const lc_cell &c, const lc_sample *samples, size_t n, const lc_noise_model &noise,
	    const lc_solver_options &opt, const PredictCtx &ctx, lc_prediction *out, std::string *err)
{
	std::memset(out, 0, sizeof *out);
	fill_nan(&out->sigma);
	for (double &v : out->positioning_mm)
		v = kNaN;
	out->rcond = 0;
	out->condition = INFINITY;
	if (!(noise.pixel_sigma > 0) || !(noise.hand_sigma_mm >= 0) || !(noise.hand_sigma_deg >= 0)) {
		*err = "noise model: pixel_sigma must be > 0 and the hand sigmas >= 0";
		return LC_EINVAL;
	}
	if (c.n_planes < 1 || c.n_planes > LC_MAX_PLANES) {
		*err = "cell has " + std::to_string(c.n_planes) + " working planes";
		return LC_EINVAL;
	}
	UnitFrame laser;
	if (!laser.set(c.laser_a)) {
		*err = "laser plane a = 0";
		return LC_EINVAL;
	}
	std::vector<UnitFrame> planes(c.n_planes);
	for (int p = 0; p < c.n_planes; p++)
		if (!planes[p].set(c.plane_a[p])) {
			*err = "working plane " + std::to_string(p) + " has a = 0";
			return LC_EINVAL;
		}
	Layout L;
	L.n_planes = 0;
	for (size_t i = 0; i < n; i++) {
		if (samples[i].plane < 0 || samples[i].plane >= c.n_planes) {
			*err = "sample " + std::to_string(i) + ": plane " + std::to_string(samples[i].plane) +
			       " is not in the cell";
			return LC_EINVAL;
		}
		L.n_planes = std::max(L.n_planes, samples[i].plane + 1);
	}
	L.plane_off.assign(L.n_planes, -1);
	for (size_t i = 0; i < n; i++)
		if (samples[i].n_points > 0 && L.plane_off[samples[i].plane] < 0)
			L.plane_off[samples[i].plane] = 0;
	L.dim = L.planes0;
	for (int p = 0; p < L.n_planes; p++)
		if (L.plane_off[p] == 0)
			L.plane_off[p] = L.dim, L.dim += 3;
	if (L.dim == L.planes0) {
		*err = "no stripe points";
		return LC_EINVAL;
	}

	// nuisance parameters with a prior (a sigma of 0 = known exactly)
	std::vector<int> nz;
	std::vector<double> prior;
	if (noise.hand_sigma_deg > 0)
		for (int i = 0; i < 3; i++)
			nz.push_back(lE + i), prior.push_back(1 / (noise.hand_sigma_deg * noise.hand_sigma_deg));
	if (noise.hand_sigma_mm > 0)
		for (int i = 0; i < 3; i++)
			nz.push_back(lDT + i), prior.push_back(1 / (noise.hand_sigma_mm * noise.hand_sigma_mm));
	const int nh = (int)nz.size();

	const double kk[kIntrinsics] = { c.camera.fu, c.camera.fv, c.camera.skew, c.camera.u0, c.camera.v0,
					 c.camera.k1, c.camera.k2, c.camera.p1, c.camera.p2 };
	const double inv_var = 1 / (noise.pixel_sigma * noise.pixel_sigma);
	Eigen::MatrixXd F = Eigen::MatrixXd::Zero(L.dim, L.dim);
	size_t points = 0;
	for (size_t i = 0; i < n; i++) {
		const lc_sample &s = samples[i];
		if (s.n_points == 0)
			continue;
		Jet l[3];
		sample_line(c.camera_in_base, s.hand.R, s.hand.t, laser, planes[s.plane], l);
		const double lv[3] = { l[0].a, l[1].a, l[2].a };
		Eigen::Matrix<double, 12, 12> H = Eigen::Matrix<double, 12, 12>::Zero();
		for (size_t j = 0; j < s.n_points; j++) {
			double g[12];
			point_residual_px_grad(kk, lv, s.points[2 * j], s.points[2 * j + 1], g);
			Eigen::Map<const Eigen::Matrix<double, 12, 1>> gv(g);
			H.noalias() += gv * gv.transpose();
		}
		if (!H.allFinite()) {
			*err = "sample " + std::to_string(i) + ": non-finite residual gradient";
			return LC_EINVAL;
		}
		points += s.n_points;
		// T: (k 9, l 3) <- (k 9, local 18)
		Eigen::Matrix<double, 12, 9 + kLocal> T = Eigen::Matrix<double, 12, 9 + kLocal>::Zero();
		T.topLeftCorner<9, 9>().setIdentity();
		for (int r = 0; r < 3; r++)
			for (int q = 0; q < kLocal; q++)
				T(9 + r, 9 + q) = l[r].v[q];
		const double wi = ctx.weight ? ctx.weight[i] : 1.0;
		const Eigen::Matrix<double, 9 + kLocal, 9 + kLocal> Fs = (wi * inv_var) * T.transpose() * H * T;
		// global part: k 9 + local 0..11
		const int ng = 9 + kLocalGlobal;
		Eigen::MatrixXd Fg = Fs.topLeftCorner(ng, ng);
		if (nh > 0) {
			Eigen::MatrixXd Fgh(ng, nh), Fhh(nh, nh);
			for (int a = 0; a < nh; a++) {
				Fgh.col(a) = Fs.block(0, 9 + nz[a], ng, 1);
				for (int b = 0; b < nh; b++)
					Fhh(a, b) = Fs(9 + nz[a], 9 + nz[b]);
				Fhh(a, a) += prior[a];
			}
			Eigen::LDLT<Eigen::MatrixXd> ldlt(Fhh);
			Fg -= Fgh * ldlt.solve(Fgh.transpose());
		}
		// scatter
		int gi[9 + kLocalGlobal];
		for (int q = 0; q < 9; q++)
			gi[q] = L.k0 + q;
		for (int q = 0; q < 3; q++)
			gi[9 + lW + q] = L.w0 + q, gi[9 + lT + q] = L.t0 + q;
		gi[9 + lNE] = L.ne0, gi[9 + lNE + 1] = L.ne0 + 1, gi[9 + lS] = L.s0;
		for (int q = 0; q < 3; q++)
			gi[9 + lNP + q] = L.plane_off[s.plane] + q;
		for (int a = 0; a < ng; a++)
			for (int b = 0; b < ng; b++)
				F(gi[a], gi[b]) += Fg(a, b);
	}
	out->points = points;

	// free parameters (distortion fixed when not estimated)
	std::vector<int> freep;
	for (int q = 0; q < L.dim; q++)
		if (opt.estimate_distortion || q < L.k0 + kK1 || q > L.k0 + kP2)
			freep.push_back(q);
	const int nf = (int)freep.size();
	Eigen::MatrixXd Ff(nf, nf);
	for (int a = 0; a < nf; a++)
		for (int b = 0; b < nf; b++)
			Ff(a, b) = F(freep[a], freep[b]);
	out->n_params = nf;
	out->n_planes = L.n_planes;

	// scaled to unit diagonal (correlation form)
	Eigen::VectorXd dsc(nf);
	for (int a = 0; a < nf; a++)
		dsc[a] = Ff(a, a) > 0 ? 1 / std::sqrt(Ff(a, a)) : 0;
	const Eigen::MatrixXd S = dsc.asDiagonal() * Ff * dsc.asDiagonal();
	Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(S);
	if (es.info() != Eigen::Success) {
		*err = "eigen decomposition of the information matrix failed";
		return LC_EINTERNAL;
	}
	const Eigen::VectorXd ev = es.eigenvalues();
	const double lmax = ev[nf - 1], lmin = ev[0];
	out->rcond = lmax > 0 ? std::max(0.0, lmin) / lmax : 0;
	out->condition = out->rcond > 0 ? 1 / out->rcond : INFINITY;
	int rank = 0;
	for (int a = 0; a < nf; a++)
		rank += ev[a] > 1e-13 * lmax;
	out->rank = rank;

	// the weakest combination, in comparable units (pixels of image motion
	// per unit of each parameter), or the parameter no sample sees
	{
		std::vector<double> sc;
		param_scales(c, L, &sc);
		const std::vector<std::string> names = param_names(L);
		const int nullity = nf - rank;
		if (nullity > 1) {
			// several undetermined combinations: name the parameters they
			// involve most (their weight in the null space, image-motion units)
			Eigen::VectorXd inv = Eigen::VectorXd::Zero(nf);
			for (int c2 = 0; c2 < nullity; c2++) {
				Eigen::VectorXd u = es.eigenvectors().col(c2);
				for (int a = 0; a < nf; a++)
					u[a] *= dsc[a] > 0 ? dsc[a] * sc[freep[a]] : 1;
				u.normalize();
				inv += u.cwiseAbs2();
			}
			inv /= nullity;
			std::vector<int> idx(nf);
			for (int a = 0; a < nf; a++)
				idx[a] = a;
			std::sort(idx.begin(), idx.end(), [&](int a, int b) { return inv[a] > inv[b]; });
			std::string w = std::to_string(nullity) + " combinations, mostly of";
			for (int q = 0; q < 5 && inv[idx[q]] > 0.02; q++)
				w += (q ? ", " : " ") + names[freep[idx[q]]];
			std::snprintf(out->weak, sizeof out->weak, "%s", w.c_str());
		}
		Eigen::VectorXd v(nf);
		int zero_diag = -1;
		for (int a = 0; a < nf; a++)
			if (dsc[a] == 0)
				zero_diag = a;
		if (zero_diag >= 0) {
			v.setZero();
			v[zero_diag] = 1;
		} else {
			// the null vector of S in the parameters' own units is dsc .* u;
			// expressed as image motion it is sc .* dsc .* u
			v = es.eigenvectors().col(0);
			for (int a = 0; a < nf; a++)
				v[a] *= dsc[a] * sc[freep[a]];
			v.normalize();
		}
		std::vector<int> idx(nf);
		for (int a = 0; a < nf; a++)
			idx[a] = a;
		std::sort(idx.begin(), idx.end(), [&](int a, int b) { return std::fabs(v[a]) > std::fabs(v[b]); });
		// sign convention: largest component positive
		const double sg = v[idx[0]] < 0 ? -1 : 1;
		// in words first ("A versus B"), then the direction itself with signs
		std::string w, words;
		double covered = 0;
		int terms = 0;
		for (int q = 0; q < nf && q < 5; q++) {
			const double x = sg * v[idx[q]];
			if (q > 0 && (std::fabs(x) < 0.2 || covered > 0.9))
				break;
			char buf[96];
			const std::string &nm = names[freep[idx[q]]];
			std::snprintf(buf, sizeof buf, "%s%s %+.2f", q ? ", " : "", nm.c_str(), x);
			w += buf;
			if (q < 3)  // words for the leading three, the signed list has them all
				words += (q ? " versus " : "") + nm;
			covered += x * x;
			terms++;
		}
		if (terms > 1)
			w = words + " (" + w + ")";
		if (nullity <= 1)
			std::snprintf(out->weak, sizeof out->weak, "%s", w.c_str());
	}
	if (out->rcond < LC_FISHER_MIN_RCOND) {
		char buf[400];
		std::snprintf(buf, sizeof buf,
			      "the plan cannot determine the cell (information matrix rank %d of %d, condition %.2g): "
			      "undetermined combination %s",
			      rank, nf, out->condition, out->weak);
		*err = buf;
		return LC_EDEGENERATE;
	}

	// the bound: inverse of the (scaled) information
	const Eigen::MatrixXd Sinv = es.eigenvectors() * ev.cwiseInverse().asDiagonal() * es.eigenvectors().transpose();
	const Eigen::MatrixXd Cf = dsc.asDiagonal() * Sinv * dsc.asDiagonal();
	Eigen::MatrixXd C = Eigen::MatrixXd::Zero(L.dim, L.dim);
	for (int a = 0; a < nf; a++)
		for (int b = 0; b < nf; b++)
			C(freep[a], freep[b]) = Cf(a, b);

	std::vector<PlaneGrid> own;
	std::vector<PlaneGrid> &grids = ctx.grids ? *ctx.grids : own;
	if ((int)grids.size() < c.n_planes)
		grids.resize(c.n_planes);
	for (int p = 0; p < L.n_planes; p++)
		if (L.plane_off[p] >= 0) {
			if (!grids[p].set)
				plane_grid(c, planes[p], &grids[p]);
			out->positioning_mm[p] = positioning_rms(L, p, C, grids[p]);
		}
	if (!ctx.full)
		return 0;

	// propagate to the contract quantities (central differences)
	Eigen::VectorXd x0 = Eigen::VectorXd::Zero(L.dim), y0;
	contract_values(c, L, laser, planes, x0, &y0);
	Eigen::MatrixXd Jc(y0.size(), L.dim);
	for (int q = 0; q < L.dim; q++) {
		const double h = 1e-6;
		Eigen::VectorXd xp = x0, xm = x0, yp, ym;
		xp[q] += h, xm[q] -= h;
		contract_values(c, L, laser, planes, xp, &yp);
		contract_values(c, L, laser, planes, xm, &ym);
		Eigen::VectorXd dy = yp - ym;
		for (int r = 9; r < 12; r++)
			dy[r] = std::remainder(dy[r], 360.0);
		Jc.col(q) = dy / (2 * h);
	}
	for (int r = 0; r < Jc.rows(); r++)
		for (int q = 0; q < L.dim; q++)
			if (!std::isfinite(Jc(r, q)))
				Jc(r, q) = 0;  // unused planes: NaN rows, set below
	const Eigen::VectorXd var = (Jc * C * Jc.transpose()).diagonal();
	auto sd = [&](int r) { return std::sqrt(std::max(0.0, var[r])); };
	lc_cell_sigma &sg = out->sigma;
	double *intr[kIntrinsics] = { &sg.fu, &sg.fv, &sg.skew, &sg.u0, &sg.v0, &sg.k1, &sg.k2, &sg.p1, &sg.p2 };
	for (int q = 0; q < kIntrinsics; q++)
		*intr[q] = (opt.estimate_distortion || q < kK1) ? sd(q) : kNaN;
	for (int q = 0; q < 3; q++) {
		sg.camera_zyx_deg[q] = sd(9 + q);
		sg.camera_t[q] = sd(12 + q);
		sg.laser_a[q] = sd(15 + q);
	}
	for (int p = 0; p < L.n_planes; p++)
		if (L.plane_off[p] >= 0)
			for (int q = 0; q < 3; q++)
				sg.plane_a[p][q] = sd(18 + 3 * p + q);
	return 0;
}

}  // namespace
}  // namespace lc

extern "C" int lc_predict_samples(const lc_cell *truth, const lc_sample *samples, size_t n,
				  const lc_noise_model *noise, const lc_solver_options *opt,
				  lc_prediction *out, lc_diag *diag)
{
	try {
		lc_solver_options o;
		if (opt)
			o = *opt;
		else
			lc_solver_options_default(&o);
		std::string err;
		int rc = lc::predict(*truth, samples, n, *noise, o, lc::PredictCtx(), out, &err);
		if (rc < 0)
			return lc_fail(diag, rc, "%s", err.c_str());
		return 0;
	} catch (const std::exception &ex) {
		return lc_fail(diag, LC_EINTERNAL, "prediction: exception: %s", ex.what());
	}
}

struct lc_plan_predictor {
	lc_cell cell;
	lc_noise_model noise;
	std::vector<lc::PlaneGrid> grids;  // per plane, filled on first use
	// scratch, kept between plans
	std::vector<lc_sample> smp;
	std::vector<std::vector<double>> uv;
	std::vector<double> weight;
};

extern "C" int lc_plan_predictor_create(const lc_cell *nominal, const lc_noise_model *noise,
					lc_plan_predictor **out, lc_diag *diag)
{
	*out = nullptr;
	try {
		lc_plan_predictor *p = new lc_plan_predictor;
		p->cell = *nominal;
		p->noise = *noise;
		*out = p;
		return 0;
	} catch (const std::exception &ex) {
		return lc_fail(diag, LC_ENOMEM, "prediction: %s", ex.what());
	}
}

extern "C" void lc_plan_predictor_free(lc_plan_predictor *p)
{
	delete p;
}

extern "C" int lc_plan_predictor_run(lc_plan_predictor *pp, const lc_plan *plan, int points_per_stripe,
				     unsigned flags, lc_prediction *out, lc_diag *diag)
{
	try {
		const lc_cell *cell = &pp->cell;
		const bool weighted = (flags & LC_PREDICT_DETECTOR_WEIGHT) && points_per_stripe > 0;
		pp->smp.assign(plan->poses, plan->poses + plan->n);
		pp->uv.resize(plan->n);
		pp->weight.assign(plan->n, 1.0);
		for (size_t i = 0; i < plan->n; i++) {
			lc_sample &s = pp->smp[i];
			if (s.plane < 0 || s.plane >= cell->n_planes)
				return lc_fail(diag, LC_EINVAL, "pose %zu: plane %d is not in the cell", i, s.plane);
			double pt[3], dir[3], sr[2], uv0[2], uv1[2], x0[3], x1[3];
			if (lc_stripe_visible_segment(cell, s.plane, s.hand.R, s.hand.t, LC_VIEW_MARGIN_PX, pt, dir, sr,
						      nullptr) < 0)
				return lc_fail(diag, LC_EDEGENERATE, "pose %zu (plane %d): the stripe is not in view", i,
					       s.plane);
			int L = points_per_stripe, arc = LC_STRIPE_ARC_SAMPLES;
			if (L <= 0 || weighted) {
				// the detector: about one point per image column or row
				for (int j = 0; j < 3; j++)
					x0[j] = pt[j] + sr[0] * dir[j], x1[j] = pt[j] + sr[1] * dir[j];
				if (lc_project_base_point(cell, x0, uv0) < 0 || lc_project_base_point(cell, x1, uv1) < 0)
					return lc_fail(diag, LC_EINTERNAL, "pose %zu: projection failed", i);
				const int det = std::max(2, (int)std::lround(std::max(std::fabs(uv1[0] - uv0[0]),
										    std::fabs(uv1[1] - uv0[1]))));
				if (L <= 0)
					L = det;
				else
					pp->weight[i] = (double)det / L;  // L points standing for det
			}
			if (flags & LC_PREDICT_COARSE_ARC)
				arc = std::min(LC_STRIPE_ARC_SAMPLES, std::max(16, 2 * L));
			pp->uv[i].resize(2 * (size_t)L);
			int rc = lc_stripe_segment_points(cell, pt, dir, sr, L, arc, pp->uv[i].data());
			if (rc < 0)
				return lc_fail(diag, rc, "pose %zu (plane %d): projection failed inside the view", i, s.plane);
			s.points = pp->uv[i].data();
			s.n_points = (size_t)L;
			s.has_points = 1;
		}
		lc_solver_options o;
		lc_solver_options_default(&o);
		o.image_width = cell->camera.width, o.image_height = cell->camera.height;
		lc::PredictCtx ctx;
		ctx.weight = weighted ? pp->weight.data() : nullptr;
		ctx.grids = &pp->grids;
		ctx.full = !(flags & LC_PREDICT_POSITIONING_ONLY);
		std::string err;
		int rc = lc::predict(*cell, pp->smp.data(), pp->smp.size(), pp->noise, o, ctx, out, &err);
		if (rc < 0)
			return lc_fail(diag, rc, "%s", err.c_str());
		return 0;
	} catch (const std::exception &ex) {
		return lc_fail(diag, LC_EINTERNAL, "prediction: exception: %s", ex.what());
	}
}

extern "C" int lc_predict_plan(const lc_cell *cell, const lc_plan *plan, const lc_noise_model *noise,
			       int points_per_stripe, lc_prediction *out, lc_diag *diag)
{
	lc_plan_predictor *pp;
	LC_TRY(lc_plan_predictor_create(cell, noise, &pp, diag));
	int rc = lc_plan_predictor_run(pp, plan, points_per_stripe, 0, out, diag);
	lc_plan_predictor_free(pp);
	return rc;
}

extern "C" double lc_positioning_ms(const lc_cell *est, const lc_cell *truth, int p)
{
	if (p < 0 || p >= est->n_planes || p >= truth->n_planes)
		return lc::kNaN;
	auto point = [p](const lc_cell &c, double u, double v, double X[3]) {
		const double k[lc::kIntrinsics] = { c.camera.fu, c.camera.fv, c.camera.skew, c.camera.u0, c.camera.v0,
						    c.camera.k1, c.camera.k2, c.camera.p1, c.camera.p2 };
		double n[3], d;
		const double w[3] = { 0, 0, 0 };
		if (lc_plane_from_a(c.plane_a[p], n, &d) < 0)
			return false;
		return lc::backproject(k, c.camera_in_base.R, w, c.camera_in_base.t, n, d, u, v, X);
	};
	double sum = 0;
	int cnt = 0;
	for (int px = 0; px < LC_POSITIONING_PIXELS; px++) {
		double u, v;
		lc_positioning_pixel(truth->camera.width, truth->camera.height, px, &u, &v);
		double a[3], b[3];
		if (!point(*truth, u, v, b) || !point(*est, u, v, a))
			continue;
		sum += (a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) + (a[2] - b[2]) * (a[2] - b[2]);
		cnt++;
	}
	return cnt ? sum / cnt : lc::kNaN;
}

extern "C" void lc_prediction_print(FILE *f, const lc_prediction *p)
{
	const lc_cell_sigma &s = p->sigma;
	std::fprintf(f, "# predicted uncertainty (Cramer-Rao bound, 1 sigma; %zu stripe points, %d parameters, condition %.3g)\n",
		     p->points, p->n_params, p->condition);
	std::fprintf(f, "#   fu %.4g  fv %.4g  skew %.3g  u0 %.4g  v0 %.4g px\n", s.fu, s.fv, s.skew, s.u0, s.v0);
	std::fprintf(f, "#   k1 %.3g  k2 %.3g  p1 %.3g  p2 %.3g\n", s.k1, s.k2, s.p1, s.p2);
	std::fprintf(f, "#   camera zyx %.4g %.4g %.4g deg   t %.4g %.4g %.4g mm\n", s.camera_zyx_deg[0],
		     s.camera_zyx_deg[1], s.camera_zyx_deg[2], s.camera_t[0], s.camera_t[1], s.camera_t[2]);
	std::fprintf(f, "#   laser a %.4g %.4g %.4g mm\n", s.laser_a[0], s.laser_a[1], s.laser_a[2]);
	for (int q = 0; q < p->n_planes; q++)
		std::fprintf(f, "#   plane %d a %.4g %.4g %.4g mm   positioning error (RMS over the image) %.4g mm\n", q,
			     s.plane_a[q][0], s.plane_a[q][1], s.plane_a[q][2], p->positioning_mm[q]);
	std::fprintf(f, "#   weakest combination: %s\n", p->weak);
}
