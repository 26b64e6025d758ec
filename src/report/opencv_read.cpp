// The OpenCV camera file as other tools see it: read back with
// cv::FileStorage and used through cv::projectPoints / cv::undistortPoints.
// For the tests (tests/unit/test_report.c, test_opencv_model.c): they check
// the report against OpenCV itself, not against a copy of its formulas.
#include <cstdio>
#include <cstring>
#include <exception>
#include <string>
#include <vector>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include "report/report_internal.h"

namespace {

cv::Mat mat_of(const double *v, int rows, int cols)
{
	cv::Mat m(rows, cols, CV_64F);
	for (int i = 0; i < rows * cols; i++)
		m.at<double>(i) = v[i];
	return m;
}

// Copy a CV_64F-convertible matrix of rows x cols; false when the shape differs.
bool get_mat(const cv::FileNode &node, double *dst, int rows, int cols)
{
	cv::Mat m;
	node >> m;
	if (m.empty() || m.rows != rows || m.cols != cols)
		return false;
	m.convertTo(m, CV_64F);
	for (int i = 0; i < rows * cols; i++)
		dst[i] = m.at<double>(i);
	return true;
}

} // namespace

extern "C" int lc_report_opencv_read(const char *path, lc_report_opencv_file *o, lc_diag *diag)
{
	try {
		std::memset(o, 0, sizeof *o);
		cv::FileStorage fs(path, cv::FileStorage::READ);
		if (!fs.isOpened())
			return lc_fail(diag, LC_EIO, "%s: cv::FileStorage cannot open it", path);
		o->image_width = (int)fs["image_width"];
		o->image_height = (int)fs["image_height"];
		std::string model = (std::string)fs["distortion_model"];
		std::snprintf(o->distortion_model, sizeof o->distortion_model, "%s", model.c_str());
		std::string lmodel = (std::string)fs["lasercal_camera_model"];
		std::snprintf(o->camera_model, sizeof o->camera_model, "%s", lmodel.c_str());
		o->max_px = (double)fs["fidelity_max_px"];
		o->rms_px = (double)fs["fidelity_rms_px"];
		cv::Mat D;
		fs["distortion_coefficients"] >> D;
		if (D.empty() || D.rows != 1 || (D.cols != 5 && D.cols != 8))
			return lc_fail(diag, LC_EDATA, "%s: key 'distortion_coefficients' missing or not 1x5 / 1x8",
				       path);
		o->n_D = D.cols;
		struct {
			const char *key;
			double *dst;
			int rows, cols;
		} mats[] = { { "camera_matrix", o->K, 3, 3 },       { "distortion_coefficients", o->D, 1, o->n_D },
			     { "camera_in_base_R", o->R, 3, 3 },    { "camera_in_base_t", o->t, 3, 1 },
			     { "base_to_camera_rvec", o->rvec, 3, 1 }, { "base_to_camera_tvec", o->tvec, 3, 1 } };
		for (const auto &m : mats)
			if (!get_mat(fs[m.key], m.dst, m.rows, m.cols))
				return lc_fail(diag, LC_EDATA, "%s: key '%s' missing or not %dx%d", path, m.key,
					       m.rows, m.cols);
		return 0;
	} catch (const std::exception &e) {
		return lc_fail(diag, LC_EDATA, "%s: %s", path, e.what());
	} catch (...) {
		return lc_fail(diag, LC_EDATA, "%s: unknown exception", path);
	}
}

extern "C" int lc_report_cv_project(const double *xyz, size_t n, const double rvec[3],
				    const double tvec[3], const double K[9], const double *D, int n_D,
				    double *uv, lc_diag *diag)
{
	try {
		std::vector<cv::Point3d> p(n);
		for (size_t i = 0; i < n; i++)
			p[i] = cv::Point3d(xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]);
		cv::Vec3d r(0, 0, 0), t(0, 0, 0);
		if (rvec)
			r = cv::Vec3d(rvec[0], rvec[1], rvec[2]);
		if (tvec)
			t = cv::Vec3d(tvec[0], tvec[1], tvec[2]);
		std::vector<cv::Point2d> q;
		cv::projectPoints(p, r, t, mat_of(K, 3, 3), mat_of(D, 1, n_D), q);
		for (size_t i = 0; i < n; i++) {
			uv[2 * i] = q[i].x;
			uv[2 * i + 1] = q[i].y;
		}
		return 0;
	} catch (const std::exception &e) {
		return lc_fail(diag, LC_EINTERNAL, "cv::projectPoints: %s", e.what());
	} catch (...) {
		return lc_fail(diag, LC_EINTERNAL, "cv::projectPoints: unknown exception");
	}
}

extern "C" int lc_report_cv_undistort(const double *uv, size_t n, const double K[9], const double *D,
				      int n_D, int iterations, double *xu, lc_diag *diag)
{
	try {
		std::vector<cv::Point2d> p(n), q;
		for (size_t i = 0; i < n; i++)
			p[i] = cv::Point2d(uv[2 * i], uv[2 * i + 1]);
		if (iterations > 0)
			cv::undistortPoints(p, q, mat_of(K, 3, 3), mat_of(D, 1, n_D), cv::noArray(), cv::noArray(),
					    cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS,
							     iterations, 1e-15));
		else
			cv::undistortPoints(p, q, mat_of(K, 3, 3), mat_of(D, 1, n_D));
		for (size_t i = 0; i < n; i++) {
			xu[2 * i] = q[i].x;
			xu[2 * i + 1] = q[i].y;
		}
		return 0;
	} catch (const std::exception &e) {
		return lc_fail(diag, LC_EINTERNAL, "cv::undistortPoints: %s", e.what());
	} catch (...) {
		return lc_fail(diag, LC_EINTERNAL, "cv::undistortPoints: unknown exception");
	}
}
