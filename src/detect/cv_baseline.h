/* The OpenCV baseline of the stripe detector (benchmarks only): a full-frame
 * Steger detector built on OpenCV 4 (cv::sepFilter2D with Gaussian
 * derivative kernels for the gradient and the Hessian, eigen analysis of the
 * Hessian at every pixel, subpixel offset along the normal). C API; no C++
 * exception crosses it. */
#ifndef LASERCAL_DETECT_CV_BASELINE_H
#define LASERCAL_DETECT_CV_BASELINE_H

#include <stddef.h>

#include "lasercal/image.h"
#include "lasercal/stripe.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Detect line points in img (method: enum lc_cv_method) with smoothing sigma (px; matched to the stripe
 * width) and a threshold on -lambda of rel_thresh times the frame's
 * strongest response. Points are appended to res (res->n reset first); width
 * is the smoothing sigma, strength -lambda. Runs on one thread. 0, or
 * LC_EINTERNAL / LC_ENOMEM with the reason in diag. */
enum lc_cv_method {
	LC_CV_SEPFILTER = 0,   /* cv::sepFilter2D with sampled Gaussian derivative kernels (5 passes) */
	LC_CV_BLUR_SOBEL = 1,  /* cv::GaussianBlur once, then 3x3 cv::Sobel derivatives (faster) */
};
int lc_cv_steger_detect(const lc_image *img, double sigma, double rel_thresh, int method,
			lc_stripe_result *res, lc_diag *diag);

#ifdef __cplusplus
}
#endif
#endif
