// OpenCV baseline of the stripe detector (see cv_baseline.h).
#include "detect/cv_baseline.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace {

// Sampled Gaussian derivative kernels of order 0, 1, 2 (the 0th normalised
// to sum 1; the others to the exact moments so that a linear / quadratic
// ramp gives its derivative).
void gauss_kernels(double s, cv::Mat &k0, cv::Mat &k1, cv::Mat &k2)
{
	int r = (int)std::ceil(4 * s);
	k0.create(2 * r + 1, 1, CV_32F);
	k1.create(2 * r + 1, 1, CV_32F);
	k2.create(2 * r + 1, 1, CV_32F);
	std::vector<double> g(2 * r + 1);
	double sum = 0;
	for (int i = -r; i <= r; i++)
		sum += g[i + r] = std::exp(-0.5 * i * i / (s * s));
	double m1 = 0, m2 = 0, m0 = 0;
	for (int i = -r; i <= r; i++) {
		double gi = g[i + r] / sum;
		double d1 = -i / (s * s) * gi;
		double d2 = (i * (double)i / (s * s * s * s) - 1 / (s * s)) * gi;
		g[i + r] = gi;
		m1 += -i * d1;        // sum_i d1(i) * (-i) must be 1 for filter2D correlation
		m2 += 0.5 * i * i * d2;
		m0 += d2;
		k0.at<float>(i + r) = (float)gi;
		k1.at<float>(i + r) = (float)d1;
		k2.at<float>(i + r) = (float)d2;
	}
	// correlation (filter2D) flips nothing: out(x) = sum k(i) in(x + i);
	// for in = x, sum k1(i) (x + i) = sum i k1(i) = -m1 -> scale to +1
	k1 *= (float)(-1.0 / m1);
	(void)m0;
	// second derivative: remove the DC part, scale so that x^2/2 -> 1
	double dc = 0;
	for (int i = -r; i <= r; i++)
		dc += k2.at<float>(i + r);
	double mom = 0;
	for (int i = -r; i <= r; i++) {
		k2.at<float>(i + r) -= (float)(dc * g[i + r]);
		mom += 0.5 * i * i * k2.at<float>(i + r);
	}
	k2 *= (float)(1.0 / mom);
	(void)m2;
}

int push(lc_stripe_result *res, double u, double v, double w, double s)
{
	if (res->n == res->cap) {
		size_t cap = res->cap ? 2 * res->cap : 1024;
		void *p = std::realloc(res->pts, cap * sizeof *res->pts);
		if (!p)
			return LC_ENOMEM;
		res->pts = (lc_stripe_point *)p;
		res->cap = cap;
	}
	res->pts[res->n++] = lc_stripe_point{ u, v, w, s };
	return 0;
}

} // namespace

extern "C" int lc_cv_steger_detect(const lc_image *img, double sigma, double rel_thresh, int method,
				   lc_stripe_result *res, lc_diag *diag)
{
	if (lc_image_require_grey(img, "OpenCV baseline detector", diag) < 0)
		return LC_EINVAL;
	try {
		cv::setNumThreads(1);
		res->n = 0;
		int type = img->bits == 8 ? CV_8U : CV_16U;
		cv::Mat src(img->height, img->width, type, img->data,
			    img->stride * (size_t)(img->bits / 8));
		// working images kept across calls (as the C detector keeps its
		// workspace): no page faults for fresh buffers in the timing
		static thread_local cv::Mat f, bl, k0, k1, k2, rx, ry, rxx, ryy, rxy, lam, nxm, nym;
		src.convertTo(f, CV_32F);
		if (method == LC_CV_BLUR_SOBEL) {
			// smoothing by sqrt(sigma^2 - 0.5) so that with the Sobel's own [1 2 1]
			// (variance 1/2) the total is sigma
			double sb = std::sqrt(std::max(sigma * sigma - 0.5, 0.25));
			cv::GaussianBlur(f, bl, cv::Size(0, 0), sb, sb, cv::BORDER_REPLICATE);
			cv::Sobel(bl, rx, CV_32F, 1, 0, 3, 1.0 / 8, 0, cv::BORDER_REPLICATE);
			cv::Sobel(bl, ry, CV_32F, 0, 1, 3, 1.0 / 8, 0, cv::BORDER_REPLICATE);
			cv::Sobel(bl, rxx, CV_32F, 2, 0, 3, 1.0 / 4, 0, cv::BORDER_REPLICATE);
			cv::Sobel(bl, ryy, CV_32F, 0, 2, 3, 1.0 / 4, 0, cv::BORDER_REPLICATE);
			cv::Sobel(bl, rxy, CV_32F, 1, 1, 3, 1.0 / 4, 0, cv::BORDER_REPLICATE);
		} else {
			gauss_kernels(sigma, k0, k1, k2);
			cv::sepFilter2D(f, rx, CV_32F, k1, k0, cv::Point(-1, -1), 0, cv::BORDER_REPLICATE);
			cv::sepFilter2D(f, ry, CV_32F, k0, k1, cv::Point(-1, -1), 0, cv::BORDER_REPLICATE);
			cv::sepFilter2D(f, rxx, CV_32F, k2, k0, cv::Point(-1, -1), 0, cv::BORDER_REPLICATE);
			cv::sepFilter2D(f, ryy, CV_32F, k0, k2, cv::Point(-1, -1), 0, cv::BORDER_REPLICATE);
			cv::sepFilter2D(f, rxy, CV_32F, k1, k1, cv::Point(-1, -1), 0, cv::BORDER_REPLICATE);
		}
		// eigen analysis at every pixel: the strongest negative curvature
		lam.create(f.size(), CV_32F);
		nxm.create(f.size(), CV_32F);
		nym.create(f.size(), CV_32F);
		float lmin = 0;
		for (int y = 0; y < f.rows; y++) {
			const float *a = rxx.ptr<float>(y), *b = rxy.ptr<float>(y), *c = ryy.ptr<float>(y);
			float *l = lam.ptr<float>(y), *nx = nxm.ptr<float>(y), *ny = nym.ptr<float>(y);
			for (int x = 0; x < f.cols; x++) {
				float tr = 0.5f * (a[x] + c[x]);
				float d = std::sqrt(0.25f * (a[x] - c[x]) * (a[x] - c[x]) + b[x] * b[x]);
				float l1 = tr - d; // the smaller eigenvalue
				// eigenvector of l1: (b, l1 - a) or (l1 - c, b)
				float ex = b[x], ey = l1 - a[x];
				if (std::fabs(a[x] - l1) < std::fabs(c[x] - l1)) {
					ex = l1 - c[x];
					ey = b[x];
				}
				float en = std::sqrt(ex * ex + ey * ey);
				if (en > 0) {
					ex /= en;
					ey /= en;
				} else {
					ex = 1;
					ey = 0;
				}
				l[x] = l1;
				nx[x] = ex;
				ny[x] = ey;
				if (l1 < lmin)
					lmin = l1;
			}
		}
		float thr = (float)(rel_thresh * lmin);
		for (int y = 0; y < f.rows; y++) {
			const float *l = lam.ptr<float>(y), *nx = nxm.ptr<float>(y), *ny = nym.ptr<float>(y);
			const float *gx = rx.ptr<float>(y), *gy = ry.ptr<float>(y);
			const float *a = rxx.ptr<float>(y), *b = rxy.ptr<float>(y), *c = ryy.ptr<float>(y);
			for (int x = 0; x < f.cols; x++) {
				if (!(l[x] < thr))
					continue;
				float ex = nx[x], ey = ny[x];
				float den = a[x] * ex * ex + 2 * b[x] * ex * ey + c[x] * ey * ey;
				if (!(den < 0))
					continue;
				float t = -(gx[x] * ex + gy[x] * ey) / den;
				float px = t * ex, py = t * ey;
				if (std::fabs(px) <= 0.5f && std::fabs(py) <= 0.5f)
					if (push(res, x + px, y + py, sigma, -l[x]))
						return lc_fail(diag, LC_ENOMEM, "cv baseline: out of memory");
			}
		}
		return 0;
	} catch (const std::exception &e) {
		return lc_fail(diag, LC_EINTERNAL, "cv baseline: %s", e.what());
	} catch (...) {
		return lc_fail(diag, LC_EINTERNAL, "cv baseline: unknown exception");
	}
}
