/* Stripe detector benchmark: throughput (Mpx/s, best of several repetitions,
 * one core) on 8-bit frames of 640x480, 1280x1024 and 1920x1080: grey
 * frames, the same scene as RGB frames (a green laser, --laser-color green),
 * with and without the laser-off frame; on the same grey frames in the same
 * run the detector issue 16 started from ("before", mk/detect.mk: today's
 * grey throughput may not drop by more than 1.5x against it, colour may cost
 * at most 3x grey), and the OpenCV baseline (full-frame Gaussian
 * derivative Hessian / Steger detector, src/detect/cv_baseline.cpp, in two
 * variants: cv::sepFilter2D with Gaussian derivative kernels, and
 * cv::GaussianBlur + 3x3 cv::Sobel) with the accuracy of all against the
 * rendered ground truth and the speed ratios.
 * Frames: a curved stripe (image of a 3D line through a distorting camera),
 * profile sigma 2.5 px, amplitude 150 DN over an ambient gradient, noise 3 DN.
 * Environment: LC_SEED, LC_REPS (repetitions of our detector, default 200). */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "detect/cv_baseline.h"
#include "lasercal/render.h"
#include "lasercal/stripe.h"

/* The detector before issue 16 (mk/detect.mk), its symbols renamed. */
typedef struct lc_stripe_detector_v0 lc_stripe_detector_v0;
lc_stripe_detector_v0 *lc_stripe_detector_create_v0(void);
void lc_stripe_detector_free_v0(lc_stripe_detector_v0 *d);
int lc_stripe_detect_v0(lc_stripe_detector_v0 *d, const lc_image *img, const lc_stripe_opts *opts,
			lc_stripe_result *res, lc_diag *diag);
int lc_detect_v0_available(void);

typedef int (*detect_fn)(void *d, const lc_image *img, const lc_stripe_opts *opts, lc_stripe_result *res,
			 lc_diag *diag);
static int run_now(void *d, const lc_image *img, const lc_stripe_opts *o, lc_stripe_result *r, lc_diag *g)
{
	return lc_stripe_detect(d, img, o, r, g);
}
static int run_v0(void *d, const lc_image *img, const lc_stripe_opts *o, lc_stripe_result *r, lc_diag *g)
{
	return lc_stripe_detect_v0(d, img, o, r, g);
}

static double now_s(void)
{
	struct timespec ts;
	clock_gettime(CLOCK_MONOTONIC, &ts);
	return ts.tv_sec + ts.tv_nsec * 1e-9;
}

static uint64_t env_u64(const char *name, uint64_t def)
{
	const char *v = getenv(name);
	return v && *v ? strtoull(v, NULL, 0) : def;
}

typedef struct acc {
	size_t n, outliers;
	double rms, bias, density;
	double rms_smooth; /* RMS of the error smoothed along the stripe (Gaussian, SMOOTH px) */
} acc;

#define SMOOTH 2.5

typedef struct perr {
	double s, e; /* arc position, signed error */
} perr;

static int cmp_perr(const void *a, const void *b)
{
	double x = ((const perr *)a)->s, y = ((const perr *)b)->s;
	return x < y ? -1 : x > y;
}

/* Arc-length position of the point of pl nearest to (u, v). */
static double arc_pos(const lc_polyline *pl, double u, double v)
{
	double best = INFINITY, pos = 0, acc_len = 0;
	for (size_t i = 0; i + 1 < pl->n; i++) {
		double ax = pl->pts[2 * i], ay = pl->pts[2 * i + 1];
		double dx = pl->pts[2 * i + 2] - ax, dy = pl->pts[2 * i + 3] - ay, l2 = dx * dx + dy * dy;
		double t = l2 > 0 ? ((u - ax) * dx + (v - ay) * dy) / l2 : 0;
		t = t < 0 ? 0 : t > 1 ? 1 : t;
		double d = hypot(u - ax - t * dx, v - ay - t * dy);
		if (d < best) {
			best = d;
			pos = acc_len + t * sqrt(l2);
		}
		acc_len += sqrt(l2);
	}
	return pos;
}

/* Errors of the points against the truth; points farther than 3 px are
 * counted as outliers (false detections) and left out of the RMS. */
static acc accuracy(const lc_stripe_result *res, const lc_polyline *pl, int w, int h, double margin)
{
	acc a = { 0 };
	double sq = 0, sum = 0;
	perr *pe = malloc((res->n + 1) * sizeof *pe);
	for (size_t i = 0; i < res->n; i++) {
		double u = res->pts[i].u, v = res->pts[i].v, e;
		if (u < margin || v < margin || u > w - 1 - margin || v > h - 1 - margin)
			continue;
		lc_polyline_distance(pl, u, v, &e);
		if (fabs(e) > 3) {
			a.outliers++;
			continue;
		}
		sq += e * e;
		sum += e;
		pe[a.n].s = arc_pos(pl, u, v);
		pe[a.n].e = e;
		a.n++;
	}
	/* the error of a centre line smoothed along the stripe: what a detector
	 * that smooths along the stripe (the baseline) reports per point */
	qsort(pe, a.n, sizeof *pe, cmp_perr);
	double sqs = 0;
	size_t lo = 0;
	for (size_t i = 0; i < a.n; i++) {
		while (pe[lo].s < pe[i].s - 3 * SMOOTH)
			lo++;
		double wsum = 0, esum = 0;
		for (size_t j = lo; j < a.n && pe[j].s <= pe[i].s + 3 * SMOOTH; j++) {
			double wt = exp(-0.5 * (pe[j].s - pe[i].s) * (pe[j].s - pe[i].s) / (SMOOTH * SMOOTH));
			wsum += wt;
			esum += wt * pe[j].e;
		}
		double es = esum / wsum;
		sqs += es * es;
	}
	a.rms_smooth = a.n ? sqrt(sqs / a.n) : NAN;
	free(pe);
	a.rms = a.n ? sqrt(sq / a.n) : NAN;
	a.bias = a.n ? sum / a.n : NAN;
	double len = lc_polyline_length_in(pl, margin, margin, w - 1 - margin, h - 1 - margin);
	a.density = len > 0 ? a.n / len : 0;
	return a;
}

/* Best time of reps runs of fn on img (opts), the last result in res. */
static double best_time(detect_fn fn, void *det, const lc_image *img, const lc_stripe_opts *o, int reps,
			lc_stripe_result *res)
{
	lc_diag dg = { { 0 } };
	double best = INFINITY;
	for (int r = 0; r < reps; r++) {
		double t0 = now_s();
		int rc = fn(det, img, o, res, &dg);
		double t = now_s() - t0;
		if (rc) {
			fprintf(stderr, "bench_detect: %s\n", dg.msg);
			exit(1);
		}
		if (t < best)
			best = t;
	}
	return best;
}

static void print_row(const char *size, const char *name, double t, int W, int H, const lc_stripe_result *res,
		      const lc_polyline *pl, double crb, double sigma)
{
	acc a = accuracy(res, pl, W, H, 3 * sigma);
	printf("%-10s %-9s %9.3f %9.1f %7zu %8.4f %9.3f %8.4f %+8.4f %6zu %7.3f\n", size, name, t * 1e3,
	       W * (double)H / t / 1e6, res->n, a.rms, a.rms / crb, a.rms_smooth, a.bias, a.outliers, a.density);
}

int main(void)
{
	static const int sizes[3][2] = { { 640, 480 }, { 1280, 1024 }, { 1920, 1080 } };
	uint64_t seed = env_u64("LC_SEED", 12345);
	int reps = (int)env_u64("LC_REPS", 200);
	const double sigma = 2.5, amp = 150, noise = 3;
	printf("bench_detect: 8-bit frames, curved stripe sigma %.1f px, A %.0f DN, noise %.0f DN, "
	       "LC_SEED=%llu, best of %d (ours) / 5 (OpenCV) runs, one thread\n",
	       sigma, amp, noise, (unsigned long long)seed, reps);
	double crb = sqrt(2 * sigma / sqrt(M_PI)) * sqrt(noise * noise + 1.0 / 12) / amp;
	printf("Cramer-Rao bound per centre: %.4f px (grey; rgb: the green channel's)\n", crb);
	printf("(rms_sm: the error smoothed along the stripe with a %.1f px Gaussian, as the baseline's\n"
	       " smoothing does to its own points; rms/crb compares per-point rms with the per-profile bound)\n", SMOOTH);
	printf("(before: the detector issue 16 started from, %s; rgb: the same scene in colour, green laser,\n"
	       " --laser-color green; rgb+off: with its laser-off frame)\n",
	       lc_detect_v0_available() ? "built from git (mk/detect.mk)" : "NOT AVAILABLE (no git history)");
	printf("%-10s %-9s %9s %9s %7s %8s %9s %8s %8s %6s %7s\n", "size", "detector", "ms", "Mpx/s", "points",
	       "rms_px", "rms/crb", "rms_sm", "bias_px", "outl", "pts/px");
	int status = 0;
	double worst_grey = 0, worst_rgb = 0;
	for (int s = 0; s < 3; s++) {
		int W = sizes[s][0], H = sizes[s][1];
		lc_canvas cv;
		lc_image img, rgb, rgb_off;
		lc_diag dg = { { 0 } };
		if (lc_canvas_init(&cv, W, H, &dg) || lc_image_alloc(&img, W, H, 8, 0, &dg) ||
		    lc_image_alloc_channels(&rgb, W, H, 3, 8, 0, &dg) ||
		    lc_image_alloc_channels(&rgb_off, W, H, 3, 8, 0, &dg)) {
			fprintf(stderr, "bench_detect: %s\n", dg.msg);
			return 1;
		}
		/* the camera: fu scaled with the width, barrel distortion */
		lc_camera cam = { .width = W, .height = H, .fu = 0.8 * W, .fv = 0.8 * W, .u0 = W / 2.0 + 3,
				  .v0 = H / 2.0 - 2, .k1 = -0.25, .k2 = 0.05 };
		double p0[3] = { 3, 40 + 0.1 * s, 500 }, dir[3] = { 0.94, 0.34, 0.2 };
		lc_polyline pl = { 0 };
		if (lc_render_camera_line(&pl, &cam, p0, dir, 1.0, 30) < 0) {
			fprintf(stderr, "bench_detect: the stripe misses the frame\n");
			return 1;
		}
		lc_canvas_background(&cv, 30, 0.02, -0.015);
		lc_canvas_stripe(&cv, &pl, sigma, amp);
		lc_render_opts ro = { .noise = noise, .seed = seed + (uint64_t)s };
		lc_render_finish(&cv, &ro, &img, &dg);
		lc_render_opts rc_opts = { .noise = noise, .seed = seed + 100 + (uint64_t)s, .laser_rgb = { 0.25, 1, 0.35 } };
		lc_render_finish(&cv, &rc_opts, &rgb, &dg);
		memset(cv.laser, 0, (size_t)W * H * sizeof(float));
		rc_opts.seed += 1000;
		lc_render_finish(&cv, &rc_opts, &rgb_off, &dg);

		char name[32];
		snprintf(name, sizeof name, "%dx%d", W, H);
		lc_stripe_detector *det = lc_stripe_detector_create();
		lc_stripe_result res = { 0 };
		lc_stripe_opts og;
		lc_stripe_opts_default(&og);
		double t_now = best_time(run_now, det, &img, &og, reps, &res);
		print_row(name, "lasercal", t_now, W, H, &res, &pl, crb, sigma);
		if (lc_detect_v0_available()) {
			lc_stripe_detector_v0 *d0 = lc_stripe_detector_create_v0();
			double t_v0 = best_time(run_v0, d0, &img, &og, reps, &res);
			print_row(name, "before", t_v0, W, H, &res, &pl, crb, sigma);
			lc_stripe_detector_free_v0(d0);
			printf("%-10s grey: %.2fx the time of the detector before issue 16 (limit 1.5x)\n", name, t_now / t_v0);
			worst_grey = fmax(worst_grey, t_now / t_v0);
		}
		lc_stripe_opts oc = og;
		oc.laser_color = LC_LASER_GREEN;
		double t_rgb = best_time(run_now, det, &rgb, &oc, reps, &res);
		print_row(name, "rgb", t_rgb, W, H, &res, &pl, crb, sigma);
		oc.background = &rgb_off;
		double t_rgbo = best_time(run_now, det, &rgb, &oc, reps, &res);
		print_row(name, "rgb+off", t_rgbo, W, H, &res, &pl, crb, sigma);
		printf("%-10s colour: %.2fx (rgb) and %.2fx (rgb+off) the grey time (limit 3x)\n", name, t_rgb / t_now,
		       t_rgbo / t_now);
		worst_rgb = fmax(worst_rgb, fmax(t_rgb, t_rgbo) / t_now);

		static const struct {
			int method;
			const char *name;
		} base[2] = { { LC_CV_SEPFILTER, "cv-sep" }, { LC_CV_BLUR_SOBEL, "cv-sobel" } };
		lc_stripe_result cres = { 0 };
		for (int b = 0; b < 2; b++) {
			double cbest = INFINITY;
			for (int r = 0; r < 5; r++) {
				double t0 = now_s();
				int rc = lc_cv_steger_detect(&img, sigma, 0.3, base[b].method, &cres, &dg);
				double t = now_s() - t0;
				if (rc) {
					fprintf(stderr, "bench_detect: %s\n", dg.msg);
					status = 1;
					break;
				}
				if (t < cbest)
					cbest = t;
			}
			print_row(name, base[b].name, cbest, W, H, &cres, &pl, crb, sigma);
			printf("%-10s speed ratio lasercal / OpenCV baseline (%s): %.1fx\n", name, base[b].name,
			       cbest / t_now);
		}
		lc_stripe_result_free(&res);
		lc_stripe_result_free(&cres);
		lc_stripe_detector_free(det);
		lc_polyline_free(&pl);
		lc_image_free(&img);
		lc_image_free(&rgb);
		lc_image_free(&rgb_off);
		lc_canvas_free(&cv);
	}
	if (worst_grey > 0)
		printf("worst grey time against before issue 16: %.2fx (limit 1.5x)%s\n", worst_grey,
		       worst_grey <= 1.5 ? "" : "  <-- OVER");
	printf("worst colour time against grey: %.2fx (limit 3x)%s\n", worst_rgb, worst_rgb <= 3 ? "" : "  <-- OVER");
	return status;
}
