// The OpenCV camera file, written with cv::FileStorage. A camera of the opencv
// model (solver.camera_model: opencv) is written as it is: exact. The paper's
// model maps distorted -> undistorted (eq. 1) while OpenCV maps undistorted ->
// distorted, so its coefficients cannot be copied: plumb_bob (or, where that
// is not close enough, rational_polynomial) is fitted over the whole image to
// what OpenCV will compute, which ignores K's skew entry, and the fidelity
// measured the same way is stated.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <string>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "lasercal/model.h"
#include "report/report_internal.h"

namespace {

// Pinhole part of OpenCV's model: cv::projectPoints and undistortPoints
// ignore K[0][1], so lasercal's skew is not applied (the fit and the stated
// fidelity are those of the file as OpenCV uses it).
void pixel_of(const lc_camera *c, double xd, double yd, double uv[2])
{
	uv[0] = c->fu * xd + c->u0;
	uv[1] = c->fv * yd + c->v0;
}

// Coordinates 0, step, 2 step, ..., n-1 (the last one always included).
std::vector<double> axis_samples(int n, double step)
{
	std::vector<double> v;
	for (double x = 0; x < n - 1; x += step)
		v.push_back(x);
	v.push_back(n - 1);
	return v;
}

} // namespace

extern "C" void lc_report_cv_model_project(const lc_camera *c, const double *D, int n,
					   const double xu[2], double uv[2])
{
	double k[12] = { 0 };
	for (int i = 0; i < n && i < 12; i++)
		k[i] = D[i];
	double x = xu[0], y = xu[1], r2 = x * x + y * y, r4 = r2 * r2, r6 = r4 * r2;
	double f = (1 + k[0] * r2 + k[1] * r4 + k[4] * r6) / (1 + k[5] * r2 + k[6] * r4 + k[7] * r6);
	double xd = x * f + 2 * k[2] * x * y + k[3] * (r2 + 2 * x * x) + k[8] * r2 + k[9] * r4;
	double yd = y * f + k[2] * (r2 + 2 * y * y) + 2 * k[3] * x * y + k[10] * r2 + k[11] * r4;
	pixel_of(c, xd, yd, uv);
}

extern "C" void lc_report_plumb_bob_project(const lc_camera *c, const double D[5], const double xu[2],
					    double uv[2])
{
	lc_report_cv_model_project(c, D, 5, xu, uv);
}

namespace {

struct Grid {
	std::vector<double> u, v, xu, yu; // distorted pixel, its undistorted point
};

Grid make_grid(const lc_camera *c, double step)
{
	Grid g;
	std::vector<double> us = axis_samples(c->width, step), vs = axis_samples(c->height, step);
	for (double v : vs)
		for (double u : us) {
			double xu[2];
			lc_camera_undistort(c, u, v, xu);
			g.u.push_back(u);
			g.v.push_back(v);
			g.xu.push_back(xu[0]);
			g.yu.push_back(xu[1]);
		}
	return g;
}

// Residuals (model - pixel, 2 per point) and, when J is not null, their
// Jacobian w.r.t. the n coefficients (2m x n, row-major), in pixels.
double eval(const lc_camera *c, const Grid &g, const double *D, int n, std::vector<double> *res,
	    std::vector<double> *J)
{
	double k[12] = { 0 };
	for (int i = 0; i < n; i++)
		k[i] = D[i];
	size_t m = g.u.size();
	if (res)
		res->resize(2 * m);
	if (J)
		J->assign(2 * m * n, 0.0);
	double cost = 0;
	for (size_t i = 0; i < m; i++) {
		double x = g.xu[i], y = g.yu[i], r2 = x * x + y * y, r4 = r2 * r2, r6 = r4 * r2;
		double N = 1 + k[0] * r2 + k[1] * r4 + k[4] * r6, Q = 1 + k[5] * r2 + k[6] * r4 + k[7] * r6;
		double xuv[2] = { x, y }, uv[2];
		lc_report_cv_model_project(c, k, 12, xuv, uv);
		double eu = uv[0] - g.u[i], ev = uv[1] - g.v[i];
		cost += eu * eu + ev * ev;
		if (res) {
			(*res)[2 * i] = eu;
			(*res)[2 * i + 1] = ev;
		}
		if (!J)
			continue;
		// d(x_d, y_d)/dk in OpenCV's order k1 k2 p1 p2 k3 k4 k5 k6 s1 s2 s3 s4
		double ax[12] = { x * r2 / Q, x * r4 / Q, 2 * x * y, r2 + 2 * x * x, x * r6 / Q,
				  -x * N * r2 / (Q * Q), -x * N * r4 / (Q * Q), -x * N * r6 / (Q * Q),
				  r2, r4, 0, 0 };
		double ay[12] = { y * r2 / Q, y * r4 / Q, r2 + 2 * y * y, 2 * x * y, y * r6 / Q,
				  -y * N * r2 / (Q * Q), -y * N * r4 / (Q * Q), -y * N * r6 / (Q * Q),
				  0, 0, r2, r4 };
		double *ru = &(*J)[2 * i * n], *rv = ru + n;
		for (int j = 0; j < n; j++) {
			ru[j] = c->fu * ax[j];
			rv[j] = c->fv * ay[j];
		}
	}
	return cost;
}

// Levenberg-Marquardt on the normal equations (n <= 12 unknowns); the 5
// coefficient case is linear and converges in one step from zero.
void fit(const lc_camera *c, const Grid &g, int n, double *D)
{
	std::vector<double> res, J;
	double lambda = 1e-6;
	double cost = eval(c, g, D, n, &res, &J);
	size_t rows = res.size();
	for (int it = 0; it < 100; it++) {
		cv::Mat JtJ = cv::Mat::zeros(n, n, CV_64F), Jte = cv::Mat::zeros(n, 1, CV_64F);
		for (size_t r = 0; r < rows; r++) {
			const double *jr = &J[r * n];
			for (int a = 0; a < n; a++) {
				Jte.at<double>(a) += jr[a] * res[r];
				for (int b = 0; b <= a; b++)
					JtJ.at<double>(a, b) += jr[a] * jr[b];
			}
		}
		for (int a = 0; a < n; a++)
			for (int b = 0; b < a; b++)
				JtJ.at<double>(b, a) = JtJ.at<double>(a, b);
		bool improved = false;
		for (int tries = 0; tries < 12 && !improved; tries++) {
			cv::Mat A = JtJ.clone(), step;
			for (int a = 0; a < n; a++)
				A.at<double>(a, a) *= 1 + lambda;
			if (!cv::solve(A, -Jte, step, cv::DECOMP_SVD))
				break;
			double trial[12];
			for (int a = 0; a < n; a++)
				trial[a] = D[a] + step.at<double>(a);
			double tc = eval(c, g, trial, n, nullptr, nullptr);
			if (std::isfinite(tc) && tc < cost) {
				bool done = (cost - tc) < 1e-12 * cost;
				std::memcpy(D, trial, sizeof(double) * n);
				cost = eval(c, g, D, n, &res, &J);
				lambda = std::fmax(lambda / 10, 1e-12);
				improved = true;
				if (done)
					return;
			} else {
				lambda *= 10;
			}
		}
		if (!improved)
			return;
	}
}

} // namespace

extern "C" int lc_report_fit_opencv(const lc_camera *c, int n, double step_px, lc_plumb_bob *out,
				    lc_diag *diag)
{
	try {
		std::memset(out, 0, sizeof *out);
		if (n != 5 && n != 8 && n != 12)
			return lc_fail(diag, LC_EINVAL, "OpenCV distortion fit: %d coefficients (5, 8 or 12)", n);
		if (!(c->fu > 0) || !(c->fv > 0) || c->width < 2 || c->height < 2 || !std::isfinite(c->skew))
			return lc_fail(diag, LC_EINVAL, "OpenCV distortion fit: camera has no valid K or image size");
		if (!(step_px > 0))
			step_px = 4;
		// at most ~1024 x 1024 fitting points, whatever the image size (64 Mpx at most)
		step_px = std::fmax(step_px, std::fmax(c->width, c->height) / 1024.0);
		out->n = n;
		if (c->model == LC_CAMERA_OPENCV) {
			// OpenCV's own model: the coefficients are the camera's (any n
			// >= 5 holds them: the rational terms are 0).
			const double D[5] = { c->k1, c->k2, c->p1, c->p2, c->k3 };
			std::memcpy(out->D, D, sizeof D);
		} else if (!(c->k1 == 0 && c->k2 == 0 && c->p1 == 0 && c->p2 == 0)) {
			// (a distortion-free camera keeps exactly zero, not 1e-20 noise)
			// The richer models start from the plumb_bob optimum.
			Grid g = make_grid(c, n == 5 ? step_px : 2 * step_px);
			fit(c, g, 5, out->D);
			if (n > 5)
				fit(c, g, n, out->D);
		}
		for (int j = 0; j < n; j++)
			if (!std::isfinite(out->D[j]))
				return lc_fail(diag, LC_EINTERNAL, "OpenCV distortion fit: coefficients not finite");

		// Error over every pixel of the image, so that the stated maximum
		// holds for any pixel a user may try, not just the fitting grid
		// (above 16 Mpx every stride-th pixel per axis: the cost stays bounded).
		const int stride = (int)std::ceil(std::sqrt((double)c->width * c->height / (16.0 * 1024 * 1024)));
		double worst = 0, sum2 = 0, skew_worst = 0, ring[4] = { 0, 0, 0, 0 }, count = 0;
		double rmax = 0;
		for (int cu = 0; cu < 2; cu++)
			for (int cv_ = 0; cv_ < 2; cv_++)
				rmax = std::fmax(rmax, std::hypot(cu * (c->width - 1) - c->u0, cv_ * (c->height - 1) - c->v0));
		// the next index after i in 0..n-1 by stride, the last one always included
		auto next = [stride](int i, int n) { return i + stride < n || i == n - 1 ? i + stride : n - 1; };
		for (int v = 0; v < c->height; v = next(v, c->height)) {
			skew_worst = std::fmax(skew_worst, std::fabs(c->skew * c->fu * (v - c->v0) / c->fv));
			for (int u = 0; u < c->width; u = next(u, c->width)) {
				count++;
				double xu[2], uv[2];
				lc_camera_undistort(c, u, v, xu);
				lc_report_cv_model_project(c, out->D, n, xu, uv);
				double e2 = (uv[0] - u) * (uv[0] - u) + (uv[1] - v) * (uv[1] - v);
				if (!(e2 <= worst * worst))
					worst = std::sqrt(e2);
				sum2 += e2;
				double fr = std::hypot(u - c->u0, v - c->v0) / rmax;
				int b = fr <= 0.25 ? 0 : fr <= 0.5 ? 1 : fr <= 0.75 ? 2 : 3;
				ring[b] = std::fmax(ring[b], std::sqrt(e2));
			}
		}
		for (int b = 0; b < 4; b++)
			out->max_px_by_radius[b] = b ? std::fmax(ring[b], out->max_px_by_radius[b - 1]) : ring[0];
		out->max_px = worst;
		out->rms_px = std::sqrt(sum2 / count);
		out->skew_px = skew_worst;
		if (!std::isfinite(worst))
			return lc_fail(diag, LC_EINTERNAL, "OpenCV distortion fit: error not finite");
		return 0;
	} catch (const std::exception &e) {
		return lc_fail(diag, LC_EINTERNAL, "OpenCV distortion fit: %s", e.what());
	} catch (...) {
		return lc_fail(diag, LC_EINTERNAL, "OpenCV distortion fit: unknown exception");
	}
}

extern "C" int lc_report_fit_plumb_bob(const lc_camera *c, double step_px, lc_plumb_bob *out,
				       lc_diag *diag)
{
	return lc_report_fit_opencv(c, 5, step_px, out, diag);
}

extern "C" const char *lc_report_cv_model_name(int n)
{
	return n == 5 ? "plumb_bob" : n == 8 ? "rational_polynomial" : nullptr;
}

extern "C" int lc_report_export_model(const lc_camera *c, double step_px, lc_plumb_bob *out,
				      lc_diag *diag)
{
	LC_TRY(lc_report_fit_opencv(c, 5, step_px, out, diag));
	if (c->model == LC_CAMERA_OPENCV || out->max_px <= LC_REPORT_FIDELITY_PX)
		return 0;
	lc_plumb_bob rational;
	LC_TRY(lc_report_fit_opencv(c, 8, step_px, &rational, diag));
	if (rational.max_px < out->max_px)
		*out = rational;
	return 0;
}

namespace {

cv::Mat mat_of(const double *v, int rows, int cols)
{
	cv::Mat m(rows, cols, CV_64F);
	for (int i = 0; i < rows * cols; i++)
		m.at<double>(i) = v[i];
	return m;
}

} // namespace

extern "C" int lc_report_opencv_text(const lc_cell *cell, const lc_plumb_bob *pb, const char *source,
				     lc_report_buf *out, lc_diag *diag)
{
	out->data = nullptr;
	out->len = 0;
	try {
		const lc_camera *c = &cell->camera;
		const lc_rigid *T = &cell->camera_in_base;
		const char *model = lc_report_cv_model_name(pb->n);
		if (!model)
			return lc_fail(diag, LC_EINVAL, "opencv camera file: %d coefficients (5 or 8)", pb->n);
		// OpenCV ignores K[0][1]: the file's K has 0 there, so that the file
		// is the camera OpenCV computes with; lasercal's K follows for reference.
		double K[9] = { c->fu, 0, c->u0, 0, c->fv, c->v0, 0, 0, 1 };
		double K_lc[9] = { c->fu, c->skew * c->fu, c->u0, 0, c->fv, c->v0, 0, 0, 1 };
		// base -> camera for cv::projectPoints: p_C = R^T (p_B - t)
		double Rt[9], tc[3];
		for (int i = 0; i < 3; i++)
			for (int j = 0; j < 3; j++)
				Rt[3 * i + j] = T->R[3 * j + i];
		lc_mat3_apply(Rt, T->t, tc);
		for (double &x : tc)
			x = -x;
		cv::Mat rvec;
		cv::Rodrigues(mat_of(Rt, 3, 3), rvec);

		cv::FileStorage fs(".yaml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY);
		fs.writeComment(" lasercal camera calibration for OpenCV (cv::FileStorage)");
		if (source && *source)
			fs.writeComment(std::string(" from ") + source);
		char line[320];
		if (c->model == LC_CAMERA_OPENCV)
			std::snprintf(line, sizeof line,
				      " camera model opencv: lasercal estimated this %s camera itself; the file is exact"
				      " (max %.2g px, RMS %.2g px over every pixel)", model, pb->max_px, pb->rms_px);
		else
			std::snprintf(line, sizeof line,
				      " camera model paper (eq. 1): %s fitted to it; fidelity over every pixel, as OpenCV"
				      " uses this file (K[0][1] ignored): max %.3g px, RMS %.3g px%s", model, pb->max_px,
				      pb->rms_px,
				      pb->max_px > LC_REPORT_FIDELITY_PX ?
					      ". WARNING: above 0.05 px; calibrate with solver.camera_model: opencv"
					      " (--camera-model opencv) for an exact file" : "");
		fs.writeComment(line);
		fs << "image_width" << c->width << "image_height" << c->height;
		fs << "camera_matrix" << mat_of(K, 3, 3);
		fs << "distortion_model" << model;
		fs << "distortion_coefficients" << mat_of(pb->D, 1, pb->n);
		fs.writeComment(" the max and RMS distance over every pixel from cv::projectPoints of lasercal's"
				" undistorted point to the pixel");
		fs << "fidelity_max_px" << pb->max_px;
		fs << "fidelity_rms_px" << pb->rms_px;
		fs.writeComment(" max distance within 25, 50, 75, 100 % of the largest distance from (u0, v0) to a pixel");
		fs << "fidelity_max_px_by_radius" << mat_of(pb->max_px_by_radius, 1, 4);
		fs.writeComment(" cv::undistortPoints stops after 5 iterations unless given cv::TermCriteria;"
				" strong lenses need more in the corners");
		fs << "lasercal_camera_model" << (lc_camera_model_name(c->model) ? lc_camera_model_name(c->model) : "?");
		if (c->model != LC_CAMERA_OPENCV) {
			double lc_dist[4] = { c->k1, c->k2, c->p1, c->p2 };
			fs.writeComment(" lasercal's own camera (K with skew, inverse model k1 k2 p1 p2), for reference only;"
					" the skew alone moves pixels by up to skew_max_px, included in the fidelity above");
			fs << "lasercal_camera_matrix" << mat_of(K_lc, 3, 3);
			fs << "lasercal_distortion_inverse" << mat_of(lc_dist, 1, 4);
			fs << "skew_max_px" << pb->skew_px;
		}
		fs.writeComment(" camera in the robot base: p_B = R p_C + t, mm");
		fs << "camera_in_base_R" << mat_of(T->R, 3, 3);
		fs << "camera_in_base_t" << mat_of(T->t, 3, 1);
		fs.writeComment(" the same as cv::projectPoints' rvec/tvec for points in the base frame (mm)");
		fs << "base_to_camera_rvec" << rvec;
		fs << "base_to_camera_tvec" << mat_of(tc, 3, 1);
		std::string s = fs.releaseAndGetString();
		out->data = static_cast<unsigned char *>(std::malloc(s.size() + 1));
		if (!out->data)
			return lc_fail(diag, LC_ENOMEM, "opencv camera file: out of memory");
		std::memcpy(out->data, s.data(), s.size());
		out->data[s.size()] = 0;
		out->len = s.size();
		return 0;
	} catch (const std::exception &e) {
		std::free(out->data);
		out->data = nullptr;
		return lc_fail(diag, LC_EINTERNAL, "opencv camera file: %s", e.what());
	} catch (...) {
		std::free(out->data);
		out->data = nullptr;
		return lc_fail(diag, LC_EINTERNAL, "opencv camera file: unknown exception");
	}
}
