/* Stripe detector under every nuisance of issue 3, and `lasercald --detect`.
 *
 * Each scene is rendered with exact ground truth (src/render), detected, and
 * every reported centre is compared with the true centre curve: no centre may
 * lie more than 2 px from it, the RMS (or RMS / Cramer-Rao bound) and the
 * density of centres along the visible stripe must meet the scene's limits,
 * and frames without a stripe must give no centre at all. Seeds are printed;
 * LC_SEED=N replays a run. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <fcntl.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "lasercal/cli.h"
#include "lasercal/render.h"
#include "lasercal/stripe.h"

#include "test_util.h"

static uint64_t base_seed;

typedef struct rect {
	double x0, y0, x1, y1;
} rect;

typedef struct scene {
	const char *desc;
	int w, h, bits, maxval;     /* maxval 0: 2^bits - 1 */
	double angle, sigma, amp, noise;
	double bg, gx, gy;        /* ambient: level and gradient (DN/px) */
	double blur, speckle, grain, sat;
	int curved;               /* stripe = image of a 3D line through a distorting camera */
	int blobs;                /* specular blobs away from the stripe (saturating) */
	int blob_on_stripe;       /* one more blob centred on the stripe */
	double refl_amp;          /* reflections: a parallel and a crossing weaker stripe */
	int occlusions;           /* dark occluders across the stripe */
	int partial;              /* the stripe starts in the middle of the frame */
	double albedo;            /* laser light times this on the right half (a darker surface) */
	int ambient_line;         /* a bright ambient line (lamp), removed by the background frame */
	int use_background;       /* a laser-off frame is rendered and subtracted */
	int no_stripe;
	int frames;
	/* limits */
	double max_ratio;         /* RMS / CRB (0: not checked) */
	double max_rms;           /* px (0: not checked) */
	double max_bias;          /* |mean signed error| px (0: not checked) */
	double min_density;       /* centres per px of visible stripe */
	double width_tol;         /* relative tolerance of the median width (0: not checked) */
} scene;

typedef struct eval {
	long n, outliers, in_masked;
	double rms, bias, maxerr, density, med_width, med_strength, max_gap;
} eval;

static int cmp_d(const void *a, const void *b)
{
	double x = *(const double *)a, y = *(const double *)b;
	return x < y ? -1 : x > y;
}

/* The scene's truth polyline. */
static void scene_truth(const scene *sc, lc_polyline *pl, lc_render_rng *r)
{
	double cx = sc->w / 2.0 + 30 * (lc_render_rng_uniform(r) - 0.5);
	double cy = sc->h / 2.0 + 30 * (lc_render_rng_uniform(r) - 0.5);
	if (sc->curved) {
		lc_camera cam = { .width = sc->w, .height = sc->h, .fu = 520, .fv = 520,
				  .u0 = sc->w / 2.0, .v0 = sc->h / 2.0, .k1 = -0.28, .k2 = 0.05 };
		double a = sc->angle * M_PI / 180;
		double p0[3] = { 10 * (lc_render_rng_uniform(r) - 0.5), 10 * (lc_render_rng_uniform(r) - 0.5), 400 };
		double dir[3] = { cos(a), sin(a), 0.25 };
		assert_int_equal(lc_render_camera_line(pl, &cam, p0, dir, 1.0, 12 * sc->sigma), 0);
	} else if (sc->partial) {
		double a = sc->angle * M_PI / 180, L = 2.0 * (sc->w + sc->h);
		pl->n = 0;
		assert_int_equal(lc_polyline_push(pl, cx, cy), 0);
		assert_int_equal(lc_polyline_push(pl, cx + L * cos(a), cy + L * sin(a)), 0);
	} else {
		assert_int_equal(lc_render_line(pl, sc->w, sc->h, cx, cy, sc->angle), 0);
	}
}

/* A point of the truth at arc-length fraction t of its part inside the image. */
static void point_on(const lc_polyline *pl, int w, int h, double t, double *x, double *y)
{
	double total = lc_polyline_length_in(pl, 0, 0, w - 1, h - 1), acc = 0;
	double target = t * total;
	for (size_t i = 0; i + 1 < pl->n; i++) {
		double ax = pl->pts[2 * i], ay = pl->pts[2 * i + 1], bx = pl->pts[2 * i + 2], by = pl->pts[2 * i + 3];
		for (int k = 0; k < 1000; k++) {
			double px = ax + (bx - ax) * k / 1000.0, py = ay + (by - ay) * k / 1000.0;
			double qx = ax + (bx - ax) * (k + 1) / 1000.0, qy = ay + (by - ay) * (k + 1) / 1000.0;
			if (px >= 0 && py >= 0 && px <= w - 1 && py <= h - 1) {
				acc += hypot(qx - px, qy - py);
				if (acc >= target) {
					*x = px;
					*y = py;
					return;
				}
			}
		}
	}
	*x = w / 2.0;
	*y = h / 2.0;
}

static int in_rect(const rect *r, double x, double y, double grow)
{
	return x >= r->x0 - grow && x <= r->x1 + grow && y >= r->y0 - grow && y <= r->y1 + grow;
}

/* Render one frame of the scene (and its laser-off frame when asked). masks
 * receive the regions where the stripe is not visible. */
static void render_scene(const scene *sc, uint64_t seed, lc_polyline *pl, lc_image *img,
			 lc_image *bgimg, rect *masks, int *nmasks)
{
	lc_render_rng r;
	lc_render_rng_seed(&r, seed);
	lc_canvas cv;
	assert_int_equal(lc_canvas_init(&cv, sc->w, sc->h, NULL), 0);
	scene_truth(sc, pl, &r);
	lc_canvas_background(&cv, sc->bg, sc->gx, sc->gy);
	if (sc->ambient_line) {
		/* a lamp: a bright straight ridge at another angle, brighter than the laser */
		lc_polyline lamp = { 0 };
		lc_render_line(&lamp, sc->w, sc->h, sc->w * 0.5, sc->h * 0.5, sc->angle + 70);
		lc_canvas tmp;
		assert_int_equal(lc_canvas_init(&tmp, sc->w, sc->h, NULL), 0);
		lc_canvas_stripe(&tmp, &lamp, 3.0, 2.0 * sc->amp);
		for (size_t i = 0; i < (size_t)sc->w * sc->h; i++)
			cv.bg[i] += tmp.laser[i];
		lc_canvas_free(&tmp);
		lc_polyline_free(&lamp);
		/* and a texture */
		for (int y = 0; y < sc->h; y++)
			for (int x = 0; x < sc->w; x++)
				cv.bg[(size_t)y * sc->w + x] += (float)(0.3 * sc->amp * (1 + sin(x * 0.05) * cos(y * 0.07)));
	}
	*nmasks = 0;
	if (!sc->no_stripe) {
		lc_canvas_stripe(&cv, pl, sc->sigma, sc->amp);
		if (sc->refl_amp > 0) {
			/* a parallel reflection offset by 28 px and a crossing one */
			lc_polyline rp = { 0 };
			double a = sc->angle * M_PI / 180;
			double ox = -sin(a) * 28, oy = cos(a) * 28;
			lc_polyline_push(&rp, pl->pts[0] + ox, pl->pts[1] + oy);
			lc_polyline_push(&rp, pl->pts[2 * pl->n - 2] + ox, pl->pts[2 * pl->n - 1] + oy);
			lc_canvas_stripe(&cv, &rp, sc->sigma * 1.5, sc->refl_amp * sc->amp);
			lc_render_line(&rp, sc->w, sc->h, sc->w * 0.4, sc->h * 0.6, sc->angle + 25);
			lc_canvas_stripe(&cv, &rp, sc->sigma * 2, sc->refl_amp * sc->amp);
			/* where the crossing reflection overlaps the stripe the profile is the
			 * sum of both: left out of the RMS (but not of the outlier count) */
			double reach = 3 * (2 * sc->sigma + sc->sigma) / sin(25 * M_PI / 180);
			double X = sc->w * 0.4, Y = sc->h * 0.6; /* the crossing is near here */
			double best = INFINITY, bx = X, by = Y;
			for (double t = -400; t <= 400; t += 0.5) {
				double x = X + t * cos((sc->angle + 25) * M_PI / 180);
				double y = Y + t * sin((sc->angle + 25) * M_PI / 180);
				double dd = lc_polyline_distance(pl, x, y, NULL);
				if (dd < best) {
					best = dd;
					bx = x;
					by = y;
				}
			}
			masks[(*nmasks)++] = (rect){ bx - reach, by - reach, bx + reach, by + reach };
			lc_polyline_free(&rp);
		}
	}
	if (sc->albedo > 0)
		for (int y = 0; y < sc->h; y++)
			for (int x = sc->w / 2; x < sc->w; x++)
				cv.laser[(size_t)y * sc->w + x] *= (float)sc->albedo;
	for (int b = 0; b < sc->blobs; b++) {
		/* away from the stripe */
		for (int tries = 0; tries < 100; tries++) {
			double bx = 20 + (sc->w - 40) * lc_render_rng_uniform(&r);
			double by = 20 + (sc->h - 40) * lc_render_rng_uniform(&r);
			double bs = 3 + 6 * lc_render_rng_uniform(&r);
			if (!sc->no_stripe && lc_polyline_distance(pl, bx, by, NULL) < 6 * bs + 6 * sc->sigma)
				continue;
			lc_canvas_blob(&cv, bx, by, bs, 4.0 * sc->amp);
			break;
		}
	}
	if (sc->partial) /* the cap where the stripe starts */
		masks[(*nmasks)++] = (rect){ pl->pts[0] - 3 * sc->sigma, pl->pts[1] - 3 * sc->sigma,
					     pl->pts[0] + 3 * sc->sigma, pl->pts[1] + 3 * sc->sigma };
	if (sc->blob_on_stripe) {
		double bx, by;
		point_on(pl, sc->w, sc->h, 0.3, &bx, &by);
		lc_canvas_blob(&cv, bx, by, 5, 4.0 * sc->amp);
		masks[(*nmasks)++] = (rect){ bx - 20, by - 20, bx + 20, by + 20 };
	}
	if (sc->occlusions) {
		for (int k = 0; k < 2; k++) {
			double ox, oy;
			point_on(pl, sc->w, sc->h, k == 0 ? 0.3 : 0.7, &ox, &oy);
			rect q = { ox - 20, oy - 20, ox + 20, oy + 20 };
			lc_canvas_occlude(&cv, q.x0, q.y0, q.x1, q.y1, sc->bg);
			masks[(*nmasks)++] = q;
		}
	}
	lc_render_opts o = { .noise = sc->noise, .blur = sc->blur, .speckle = sc->speckle, .speckle_grain = sc->grain,
			     .saturation = sc->sat, .seed = seed * 31 + 1 };
	assert_int_equal(lc_render_finish(&cv, &o, img, NULL), 0);
	if (bgimg) {
		memset(cv.laser, 0, (size_t)sc->w * sc->h * sizeof(float));
		o.seed = seed * 31 + 2;
		assert_int_equal(lc_render_finish(&cv, &o, bgimg, NULL), 0);
	}
	lc_canvas_free(&cv);
}

static void evaluate(const scene *sc, const lc_polyline *pl, const lc_stripe_result *res,
		     const rect *masks, int nmasks, eval *ev, double *visible)
{
	double m = 3 * sc->sigma;
	double sum = 0, sq = 0;
	ev->n = 0;
	ev->outliers = 0;
	ev->in_masked = 0;
	ev->maxerr = 0;
	ev->max_gap = 0;
	for (size_t i = 0; i < res->n; i++) {
		double u = res->pts[i].u, v = res->pts[i].v, e;
		lc_polyline_distance(pl, u, v, &e);
		ev->maxerr = fmax(ev->maxerr, fabs(e));
		if (fabs(e) > 2)
			ev->outliers++;
		int masked = 0;
		for (int k = 0; k < nmasks; k++)
			if (in_rect(&masks[k], u, v, -1))
				masked = 1;
		if (sc->occlusions && masked)
			ev->in_masked++;
		if (u < m || v < m || u > sc->w - 1 - m || v > sc->h - 1 - m || masked)
			continue;
		sq += e * e;
		sum += e;
		ev->n++;
		if (i > 0)
			ev->max_gap = fmax(ev->max_gap, hypot(u - res->pts[i - 1].u, v - res->pts[i - 1].v));
	}
	ev->rms = ev->n ? sqrt(sq / ev->n) : 0;
	ev->bias = ev->n ? sum / ev->n : 0;
	double len = lc_polyline_length_in(pl, m, m, sc->w - 1 - m, sc->h - 1 - m);
	for (int k = 0; k < nmasks; k++)
		len -= lc_polyline_length_in(pl, masks[k].x0, masks[k].y0, masks[k].x1, masks[k].y1);
	*visible = len;
}

static void test_scene(void **state)
{
	const scene *sc = *state;
	lc_image img, bgimg;
	assert_int_equal(lc_image_alloc(&img, sc->w, sc->h, sc->bits, sc->maxval, NULL), 0);
	assert_int_equal(lc_image_alloc(&bgimg, sc->w, sc->h, sc->bits, sc->maxval, NULL), 0);
	lc_stripe_detector *det = lc_stripe_detector_create();
	lc_stripe_opts opts;
	lc_stripe_opts_default(&opts);
	if (sc->use_background)
		opts.background = &bgimg;
	lc_polyline pl = { 0 };
	lc_stripe_result res = { 0 };
	double sq = 0, sum = 0, vis = 0;
	long n = 0, outl = 0, masked = 0, total = 0;
	double maxerr = 0, maxgap = 0;
	double *wid = NULL, *str = NULL;
	size_t nw = 0;
	int frames = sc->frames ? sc->frames : 3;
	for (int f = 0; f < frames; f++) {
		uint64_t seed = base_seed + (uint64_t)f * 7777;
		rect masks[8];
		int nmasks;
		render_scene(sc, seed, &pl, &img, sc->use_background ? &bgimg : NULL, masks, &nmasks);
		lc_diag dg = { { 0 } };
		assert_int_equal(lc_stripe_detect(det, &img, &opts, &res, &dg), 0);
		total += (long)res.n;
		if (sc->no_stripe) {
			if (res.n && getenv("LC_DUMP_DIR")) {
				char dp[512];
				snprintf(dp, sizeof dp, "%s/failed.pgm", getenv("LC_DUMP_DIR"));
				lc_image_write_pgm(dp, &img, NULL);
			}
			if (res.n)
				fail_msg("frame %d (seed %llu): %zu centres invented, first at (%.1f, %.1f)", f,
					 (unsigned long long)seed, res.n, res.pts[0].u, res.pts[0].v);
			continue;
		}
		eval ev;
		double visible;
		evaluate(sc, &pl, &res, masks, nmasks, &ev, &visible);
		sq += ev.rms * ev.rms * ev.n;
		sum += ev.bias * ev.n;
		n += ev.n;
		vis += visible;
		outl += ev.outliers;
		masked += ev.in_masked;
		maxerr = fmax(maxerr, ev.maxerr);
		maxgap = fmax(maxgap, ev.max_gap);
		wid = realloc(wid, (nw + res.n) * sizeof *wid);
		str = realloc(str, (nw + res.n) * sizeof *str);
		for (size_t i = 0; i < res.n; i++) {
			wid[nw] = res.pts[i].width;
			str[nw++] = res.pts[i].strength;
		}
	}
	if (sc->no_stripe) {
		print_message("  %s: %d frames, %ld centres (seed %llu)\n", sc->desc, frames, total,
			      (unsigned long long)base_seed);
	} else {
		double rms = n ? sqrt(sq / n) : INFINITY, bias = n ? sum / n : INFINITY;
		double sn = sqrt(sc->noise * sc->noise + 1.0 / 12) * (sc->use_background ? sqrt(2.0) : 1);
		double crb = sqrt(2 * sc->sigma / sqrt(M_PI)) * sn / sc->amp;
		double dens = vis > 0 ? n / vis : 0;
		qsort(wid, nw, sizeof *wid, cmp_d);
		qsort(str, nw, sizeof *str, cmp_d);
		double mw = nw ? wid[nw / 2] : 0, ms = nw ? str[nw / 2] : 0;
		print_message("  %s: n %ld rms %.4f px (crb %.4f, ratio %.3f) bias %+.4f max %.3f "
			      "outliers %ld masked %ld density %.3f width %.3f strength %.1f (seed %llu)\n",
			      sc->desc, n, rms, crb, rms / crb, bias, maxerr, outl, masked, dens, mw, ms,
			      (unsigned long long)base_seed);
		assert_true(n > 0);
		assert_int_equal(outl, 0);
		assert_int_equal(masked, 0);
		if (sc->max_ratio > 0)
			assert_true(rms / crb <= sc->max_ratio);
		if (sc->max_rms > 0)
			assert_true(rms <= sc->max_rms);
		if (sc->max_bias > 0)
			assert_true(fabs(bias) <= sc->max_bias);
		assert_true(dens >= sc->min_density);
		if (sc->width_tol > 0) {
			double wexp = sqrt(sc->sigma * sc->sigma + sc->blur * sc->blur);
			assert_true(fabs(mw / wexp - 1) <= sc->width_tol);
			if (sc->blur == 0)
				assert_true(fabs(ms / sc->amp - 1) <= sc->width_tol);
		}
	}
	free(wid);
	free(str);
	lc_polyline_free(&pl);
	lc_stripe_result_free(&res);
	lc_stripe_detector_free(det);
	lc_image_free(&img);
	lc_image_free(&bgimg);
}

#define S8 .w = 640, .h = 480, .bits = 8
#define S16 .w = 640, .h = 480, .bits = 16

static const scene scenes[] = {
	/* geometry, widths, depths */
	{ "straight 8-bit, 20 deg", S8, .angle = 20, .sigma = 2.5, .amp = 150, .noise = 3, .bg = 20,
	  .max_ratio = 1.2, .min_density = 2.0 / 3, .width_tol = 0.03 },
	{ "straight 16-bit, 110 deg", S16, .angle = 110, .sigma = 2.5, .amp = 2400, .noise = 48, .bg = 400,
	  .max_ratio = 1.15, .min_density = 2.0 / 3, .width_tol = 0.03 },
	{ "narrowest profile, sigma 1", S16, .angle = 10, .sigma = 1.0, .amp = 2000, .noise = 40, .bg = 300,
	  .max_ratio = 1.2, .min_density = 2.0 / 3, .width_tol = 0.05 },
	{ "widest profile, sigma 8", S16, .angle = 80, .sigma = 8.0, .amp = 2000, .noise = 40, .bg = 300,
	  .max_ratio = 1.2, .min_density = 2.0 / 3, .width_tol = 0.05 },
	{ "curved (distortion k1 -0.28), 15 deg", S16, .angle = 15, .sigma = 2.0, .amp = 2000, .noise = 40,
	  .bg = 300, .curved = 1, .max_ratio = 1.25, .max_bias = 0.01, .min_density = 2.0 / 3 },
	{ "curved (distortion k1 -0.28), 60 deg", S16, .angle = 60, .sigma = 3.0, .amp = 2000, .noise = 40,
	  .bg = 300, .curved = 1, .max_ratio = 1.25, .max_bias = 0.01, .min_density = 2.0 / 3 },
	{ "curved (distortion k1 -0.28), 135 deg", S8, .angle = 135, .sigma = 2.0, .amp = 160, .noise = 3,
	  .bg = 20, .curved = 1, .max_ratio = 1.3, .min_density = 2.0 / 3 },
	{ "blurred optics (blur 1.5 px)", S16, .angle = 35, .sigma = 2.0, .amp = 2000, .noise = 30, .bg = 300,
	  .blur = 1.5, .max_rms = 0.05, .max_bias = 0.01, .min_density = 2.0 / 3, .width_tol = 0.05 },
	/* ambient light */
	{ "ambient gradient, 16-bit", S16, .angle = 5, .sigma = 3.0, .amp = 2000, .noise = 40, .bg = 5000,
	  .gx = 4, .gy = -3, .max_ratio = 1.25, .max_bias = 0.01, .min_density = 2.0 / 3 },
	{ "ambient gradient, 8-bit", S8, .angle = 100, .sigma = 2.0, .amp = 120, .noise = 3, .bg = 60,
	  .gx = 0.06, .gy = 0.05, .max_ratio = 1.3, .min_density = 2.0 / 3 },
	{ "lamp + texture, background frame subtracted", S16, .angle = 25, .sigma = 2.5, .amp = 2000,
	  .noise = 40, .bg = 1000, .gx = 2, .ambient_line = 1, .use_background = 1, .blobs = 3,
	  .max_ratio = 1.25, .min_density = 2.0 / 3 },
	/* saturation */
	{ "clipped 2x over-exposure, sigma 1.5, 0 deg", S8, .angle = 0, .sigma = 1.5, .amp = 470, .noise = 2,
	  .bg = 20, .max_rms = 0.1, .min_density = 2.0 / 3 },
	{ "clipped 2x over-exposure, sigma 3, 30 deg", S8, .angle = 30, .sigma = 3, .amp = 470, .noise = 2,
	  .bg = 20, .max_rms = 0.1, .min_density = 2.0 / 3 },
	{ "clipped 2x over-exposure, sigma 6, 75 deg", S8, .angle = 75, .sigma = 6, .amp = 470, .noise = 2,
	  .bg = 20, .max_rms = 0.1, .min_density = 2.0 / 3 },
	{ "clipped 2x over-exposure, sigma 2, 135 deg", S8, .angle = 135, .sigma = 2, .amp = 470, .noise = 2,
	  .bg = 20, .max_rms = 0.1, .min_density = 2.0 / 3 },
	{ "clipped 10x over-exposure, sigma 5, 60 deg (beyond the issue's 2x)", S8, .angle = 60, .sigma = 5, .amp = 2350,
	  .noise = 2, .bg = 20, .max_rms = 0.1, .min_density = 2.0 / 3 },
	{ "clipped 2x over-exposure 12-bit (maxval 4000), sigma 2.5, 95 deg", S16, .maxval = 4000, .angle = 95, .sigma = 2.5,
	  .amp = 7600, .noise = 30, .bg = 200, .sat = 4000, .max_rms = 0.1, .min_density = 2.0 / 3 },
	/* speckle, blobs, reflections */
	{ "laser speckle (contrast 0.15)", S8, .angle = 40, .sigma = 2.5, .amp = 150, .noise = 2, .bg = 20,
	  .speckle = 0.15, .max_rms = 0.2, .min_density = 0.6 },
	/* correlated speckle really moves the light's centre: ~0.35 px RMS here,
	 * the point is that it is tolerated (no outliers, the stripe is kept) */
	{ "laser speckle with 1.5 px grain (contrast 0.2)", S8, .angle = 115, .sigma = 3, .amp = 150, .noise = 2,
	  .bg = 20, .speckle = 0.2, .grain = 1.5, .max_rms = 0.5, .min_density = 0.6 },
	{ "specular blobs off and on the stripe", S8, .angle = 12, .sigma = 2.5, .amp = 120, .noise = 3,
	  .bg = 25, .blobs = 6, .blob_on_stripe = 1, .max_ratio = 1.3, .min_density = 0.6 },
	{ "reflections (parallel and crossing, 40%)", S8, .angle = 65, .sigma = 2.5, .amp = 140, .noise = 3,
	  .bg = 20, .refl_amp = 0.4, .max_ratio = 1.35, .min_density = 0.6 },
	/* visibility */
	{ "two occlusions across the stripe", S8, .angle = 150, .sigma = 2.5, .amp = 140, .noise = 3, .bg = 20,
	  .occlusions = 1, .max_ratio = 1.3, .min_density = 0.6 },
	{ "partly visible stripe (starts mid-frame)", S8, .angle = 160, .sigma = 2.5, .amp = 140, .noise = 3,
	  .bg = 20, .partial = 1, .max_ratio = 1.3, .min_density = 0.6 },
	{ "surface edge: laser 3x dimmer on the right half", S8, .angle = 10, .sigma = 2.5, .amp = 180, .noise = 3,
	  .bg = 20, .albedo = 0.33, .max_ratio = 2.4 /* sqrt((1 + 9) / 2) = 2.24 with the bound of the bright half */,
	  .min_density = 2.0 / 3 },
	/* no stripe */
	{ "no stripe: noise only (8-bit)", S8, .noise = 3, .bg = 40, .no_stripe = 1, .frames = 5 },
	{ "no stripe: noise only (16-bit)", S16, .noise = 50, .bg = 3000, .no_stripe = 1, .frames = 5 },
	{ "no stripe: strong gradient", S8, .noise = 3, .bg = 100, .gx = 0.25, .gy = 0.2, .no_stripe = 1, .frames = 5 },
	{ "no stripe: saturated blobs", S8, .sigma = 2.5, .amp = 150, .noise = 3, .bg = 30, .blobs = 8,
	  .no_stripe = 1, .frames = 5 },
	{ "no stripe: black frame", S8, .noise = 0, .bg = 0, .no_stripe = 1, .frames = 1 },
	{ "no stripe: saturated frame", S8, .noise = 0, .bg = 400, .no_stripe = 1, .frames = 1 },
};

/* ------------------------------------------------ ordering and contract --- */

static void test_order(void **state)
{
	(void)state;
	const double angs[] = { 3, 44, 46, 91, 133, 178 };
	for (size_t a = 0; a < sizeof angs / sizeof angs[0]; a++) {
		scene sc = { "order", S8, .angle = angs[a], .sigma = 2, .amp = 150, .noise = 3, .bg = 20 };
		lc_image img;
		assert_int_equal(lc_image_alloc(&img, sc.w, sc.h, 8, 0, NULL), 0);
		lc_polyline pl = { 0 };
		rect masks[8];
		int nm;
		render_scene(&sc, base_seed + a, &pl, &img, NULL, masks, &nm);
		lc_stripe_result res = { 0 };
		assert_int_equal(lc_stripe_detect_once(&img, NULL, &res, NULL), 0);
		assert_true(res.n > 100);
		double dx = cos(angs[a] * M_PI / 180), dy = sin(angs[a] * M_PI / 180);
		int sgn = 0;
		size_t big = 0;
		for (size_t i = 1; i < res.n; i++) {
			double step = (res.pts[i].u - res.pts[i - 1].u) * dx + (res.pts[i].v - res.pts[i - 1].v) * dy;
			int s = step > 0 ? 1 : -1;
			if (!sgn)
				sgn = s;
			assert_int_equal(s, sgn); /* monotonic along the stripe */
			assert_true(fabs(step) <= 8);
			big += fabs(step) > 1.6; /* 1.44 at 44-46 deg plus the centre noise */
		}
		if (big > res.n / 50)
			fail_msg("angle %.0f: %zu of %zu steps > 1.6 px (vertical %d)", angs[a], big, res.n, res.vertical);
		/* spacing <= 1.5 px except at a few rejected fits */
		lc_stripe_result_free(&res);
		lc_polyline_free(&pl);
		lc_image_free(&img);
	}
}

static void test_bad_args(void **state)
{
	(void)state;
	lc_image a, b;
	lc_diag dg = { { 0 } };
	assert_int_equal(lc_image_alloc(&a, 64, 48, 8, 0, NULL), 0);
	assert_int_equal(lc_image_alloc(&b, 64, 40, 8, 0, NULL), 0);
	lc_stripe_opts o;
	lc_stripe_opts_default(&o);
	o.background = &b;
	lc_stripe_result res = { 0 };
	assert_int_equal(lc_stripe_detect_once(&a, &o, &res, &dg), LC_EINVAL);
	assert_non_null(strstr(dg.msg, "background"));
	/* tiny frames: no stripe, no error */
	lc_image t;
	assert_int_equal(lc_image_alloc(&t, 5, 3, 8, 0, NULL), 0);
	assert_int_equal(lc_stripe_detect_once(&t, NULL, &res, &dg), 0);
	assert_int_equal(res.n, 0);
	lc_image_free(&t);
	lc_image_free(&a);
	lc_image_free(&b);
	lc_stripe_result_free(&res);
}

/* ------------------------------------------------------- lasercald --detect --- */

static char tmpdir[256];

/* Run lc_cmd_detect with stdout and stderr captured into files. */
static int run_cli(int argc, char **argv, char *out, size_t outn, char *err, size_t errn)
{
	return run_captured(lc_cmd_detect, argc, argv, tmpdir, out, outn, err, errn);
}

static void write_scene(const scene *sc, const char *name, int png, lc_polyline *pl, char *path, size_t n)
{
	lc_image img;
	assert_int_equal(lc_image_alloc(&img, sc->w, sc->h, sc->bits, 0, NULL), 0);
	rect masks[8];
	int nm;
	render_scene(sc, base_seed, pl, &img, NULL, masks, &nm);
	snprintf(path, n, "%s/%s", tmpdir, name);
	assert_int_equal(png ? lc_image_write_png(path, &img, NULL) : lc_image_write_pgm(path, &img, NULL), 0);
	lc_image_free(&img);
}

static void test_cli_centres(void **state)
{
	(void)state;
	static char out[1 << 20], err[4096];
	const int pngs[2] = { 0, 1 };
	for (int k = 0; k < 2; k++) {
		scene sc = { "cli", .w = 320, .h = 240, .bits = k ? 16 : 8, .angle = 30, .sigma = 2,
			     .amp = k ? 3000 : 150, .noise = k ? 50 : 3, .bg = k ? 500 : 20 };
		lc_polyline pl = { 0 };
		char path[512];
		write_scene(&sc, k ? "frame16.png" : "frame8.pgm", pngs[k], &pl, path, sizeof path);
		char *argv[] = { "--detect", path, NULL };
		int rc = run_cli(2, argv, out, sizeof out, err, sizeof err);
		assert_int_equal(rc, 0);
		/* every non-comment line: u v width strength, on the stripe */
		long lines = 0;
		for (char *line = strtok(out, "\n"); line; line = strtok(NULL, "\n")) {
			if (line[0] == '#')
				continue;
			double u, v, w, s;
			assert_int_equal(sscanf(line, "%lf %lf %lf %lf", &u, &v, &w, &s), 4);
			assert_true(lc_polyline_distance(&pl, u, v, NULL) < 1);
			assert_true(fabs(w - 2) < 0.3);
			lines++;
		}
		assert_true(lines > 200);
		lc_polyline_free(&pl);
	}
}

static void test_cli_no_stripe(void **state)
{
	(void)state;
	static char out[65536], err[4096];
	scene sc = { "cli", .w = 320, .h = 240, .bits = 8, .noise = 3, .bg = 30, .no_stripe = 1 };
	lc_polyline pl = { 0 };
	char path[512];
	write_scene(&sc, "empty.pgm", 0, &pl, path, sizeof path);
	char *argv[] = { "--detect", path, NULL };
	assert_int_equal(run_cli(2, argv, out, sizeof out, err, sizeof err), 0);
	assert_non_null(strstr(out, "# no stripe found"));
	for (char *line = strtok(out, "\n"); line; line = strtok(NULL, "\n"))
		assert_int_equal(line[0], '#');
	lc_polyline_free(&pl);
}

static void test_cli_background(void **state)
{
	(void)state;
	static char out[1 << 20], err[4096];
	scene sc = { "cli", .w = 320, .h = 240, .bits = 8, .angle = 100, .sigma = 2, .amp = 120,
		     .noise = 2, .bg = 40, .ambient_line = 1, .use_background = 1 };
	lc_image img, bg;
	assert_int_equal(lc_image_alloc(&img, sc.w, sc.h, 8, 0, NULL), 0);
	assert_int_equal(lc_image_alloc(&bg, sc.w, sc.h, 8, 0, NULL), 0);
	lc_polyline pl = { 0 };
	rect masks[8];
	int nm;
	render_scene(&sc, base_seed, &pl, &img, &bg, masks, &nm);
	char p1[512], p2[512];
	snprintf(p1, sizeof p1, "%s/on.pgm", tmpdir);
	snprintf(p2, sizeof p2, "%s/off.pgm", tmpdir);
	assert_int_equal(lc_image_write_pgm(p1, &img, NULL), 0);
	assert_int_equal(lc_image_write_pgm(p2, &bg, NULL), 0);
	char *argv[] = { "--detect", p1, "--background", p2, NULL };
	assert_int_equal(run_cli(4, argv, out, sizeof out, err, sizeof err), 0);
	long lines = 0;
	for (char *line = strtok(out, "\n"); line; line = strtok(NULL, "\n")) {
		if (line[0] == '#')
			continue;
		double u, v, w, s;
		assert_int_equal(sscanf(line, "%lf %lf %lf %lf", &u, &v, &w, &s), 4);
		assert_true(lc_polyline_distance(&pl, u, v, NULL) < 2);
		lines++;
	}
	assert_true(lines > 150);
	lc_polyline_free(&pl);
	lc_image_free(&img);
	lc_image_free(&bg);
}

static void test_detect_file(void **state)
{
	(void)state;
	scene sc = { "file", .w = 320, .h = 240, .bits = 8, .angle = 75, .sigma = 2, .amp = 150, .noise = 3, .bg = 20 };
	scene s2 = { "file", .w = 200, .h = 240, .bits = 8, .noise = 3, .bg = 20, .no_stripe = 1 };
	lc_polyline pl = { 0 }, pl2 = { 0 };
	char path[512], other[512], missing[600];
	write_scene(&sc, "file.pgm", 0, &pl, path, sizeof path);
	write_scene(&s2, "other.pgm", 0, &pl2, other, sizeof other);
	double *uv = NULL;
	size_t n = 0;
	lc_diag dg = { { 0 } };
	assert_int_equal(lc_stripe_detect_file(path, NULL, NULL, &uv, &n, &dg), 0);
	assert_true(n > 200);
	for (size_t i = 0; i < n; i++)
		assert_true(lc_polyline_distance(&pl, uv[2 * i], uv[2 * i + 1], NULL) < 1);
	free(uv);
	assert_int_equal(lc_stripe_detect_file(other, NULL, NULL, &uv, &n, &dg), 0);
	assert_int_equal(n, 0);
	assert_null(uv);
	snprintf(missing, sizeof missing, "%s/none.pgm", tmpdir);
	assert_int_equal(lc_stripe_detect_file(missing, NULL, NULL, &uv, &n, &dg), LC_EIO);
	assert_non_null(strstr(dg.msg, missing));
	assert_int_equal(lc_stripe_detect_file(path, other, NULL, &uv, &n, &dg), LC_EDATA);
	assert_non_null(strstr(dg.msg, other));
	lc_polyline_free(&pl);
	lc_polyline_free(&pl2);
}

/* --saturation: a 12-bit camera's clipped frame in a 16-bit PNG (maxval 65535) */
static double cli_median_width(char **argv, int argc)
{
	static char out[1 << 20], err[4096];
	assert_int_equal(run_cli(argc, argv, out, sizeof out, err, sizeof err), 0);
	double w[4096];
	size_t n = 0;
	for (char *line = strtok(out, "\n"); line && n < 4096; line = strtok(NULL, "\n")) {
		double u, v, s;
		if (line[0] != '#' && sscanf(line, "%lf %lf %lf %lf", &u, &v, &w[n], &s) == 4)
			n++;
	}
	assert_true(n > 100);
	qsort(w, n, sizeof *w, cmp_d);
	return w[n / 2];
}

static void test_cli_saturation(void **state)
{
	(void)state;
	scene sc = { "cli", .w = 320, .h = 240, .bits = 16, .angle = 20, .sigma = 2.5, .amp = 7600, .noise = 20,
		     .bg = 200, .sat = 4000 };
	lc_polyline pl = { 0 };
	char path[512];
	write_scene(&sc, "clip12.png", 1, &pl, path, sizeof path);
	char *a1[] = { "--detect", path, NULL };
	char *a2[] = { "--detect", path, "--saturation", "4000", NULL };
	double w1 = cli_median_width(a1, 2), w2 = cli_median_width(a2, 4);
	print_message("  median width without --saturation %.3f, with %.3f (true 2.5)\n", w1, w2);
	assert_true(fabs(w2 / 2.5 - 1) < 0.03);
	assert_true(fabs(w1 / 2.5 - 1) > 0.1);
	lc_polyline_free(&pl);
}

typedef struct cli_err_case {
	const char *desc;
	const char *content; /* file content; NULL: no file */
	size_t len;
	int extra;           /* 1: pass a mismatched background; 2: usage error */
	int code;
	const char *msg;
} cli_err_case;

static const cli_err_case cli_errs[] = {
	{ "missing file: exit 4", NULL, 0, 0, 4, "cannot open" },
	{ "zero-sized file: exit 4", "", 0, 0, 4, "empty file" },
	{ "truncated PGM: exit 4", "P5\n640 480\n255\n\x01\x02\x03", 0, 0, 4, "truncated PGM" },
	{ "absurd PGM: exit 4", "P5\n30000 30000\n255\n", 0, 0, 4, "absurdly large" },
	{ "wrong depth: exit 4", "P5\n2 1\n1023\n\xff\xff\x00\x00", 12 + 4, 0, 4, "exceeds maxval" },
	{ "corrupt PNG: exit 4", "\x89PNG\r\n\x1a\n\x00\x00\x00\x0dIHDRxxxx", 0, 0, 4, "PNG" },
	{ "background of another size: exit 4", NULL, 0, 1, 4, "background" },
	{ "no image: usage, exit 2", NULL, 0, 2, 2, "usage" },
	{ "unknown option: usage, exit 2", NULL, 0, 3, 2, "unknown option" },
	{ "bad --saturation: usage, exit 2", NULL, 0, 4, 2, "--saturation needs" },
};

static void test_cli_error(void **state)
{
	const cli_err_case *c = *state;
	static char out[65536], err[4096];
	char path[512];
	snprintf(path, sizeof path, "%s/bad_%p.pgm", tmpdir, (const void *)c);
	if (c->content) {
		FILE *f = fopen(path, "wb");
		size_t len = c->len ? c->len : strlen(c->content);
		if (len)
			assert_int_equal(fwrite(c->content, 1, len, f), len);
		fclose(f);
	}
	int rc;
	if (c->extra == 1) {
		scene s1 = { "cli", .w = 320, .h = 240, .bits = 8, .noise = 3, .bg = 30, .no_stripe = 1 };
		scene s2 = { "cli", .w = 160, .h = 240, .bits = 8, .noise = 3, .bg = 30, .no_stripe = 1 };
		lc_polyline pl = { 0 };
		char p1[512], p2[512];
		write_scene(&s1, "img_a.pgm", 0, &pl, p1, sizeof p1);
		write_scene(&s2, "img_b.pgm", 0, &pl, p2, sizeof p2);
		lc_polyline_free(&pl);
		char *argv[] = { "--detect", p1, "--background", p2, NULL };
		rc = run_cli(4, argv, out, sizeof out, err, sizeof err);
		strcpy(path, p2);
	} else if (c->extra == 2) {
		char *argv[] = { "--detect", NULL };
		rc = run_cli(1, argv, out, sizeof out, err, sizeof err);
	} else if (c->extra == 4) {
		char *argv[] = { "--detect", path, "--saturation", "x12", NULL };
		rc = run_cli(4, argv, out, sizeof out, err, sizeof err);
	} else if (c->extra == 3) {
		char *argv[] = { "--detect", "--frobnicate", path, NULL };
		rc = run_cli(3, argv, out, sizeof out, err, sizeof err);
	} else {
		char *argv[] = { "--detect", path, NULL };
		rc = run_cli(2, argv, out, sizeof out, err, sizeof err);
	}
	print_message("  %s -> exit %d: %s", c->desc, rc, err);
	assert_int_equal(rc, c->code);
	if (!strstr(err, c->msg))
		fail_msg("stderr \"%s\" lacks \"%s\"", err, c->msg);
	if (c->code == 4 && !strstr(err, path))
		fail_msg("stderr \"%s\" does not name %s", err, path);
}

int main(void)
{
	base_seed = seed_from_env(clock_seed());
	printf("LC_SEED=%llu\n", (unsigned long long)base_seed);
	snprintf(tmpdir, sizeof tmpdir, "/tmp/lc_test_detect.XXXXXX");
	if (!mkdtemp(tmpdir)) {
		perror("mkdtemp");
		return 1;
	}
	struct CMUnitTest tests[96];
	size_t n = 0;
	for (size_t i = 0; i < sizeof scenes / sizeof scenes[0]; i++)
		tests[n++] = (struct CMUnitTest)CASE(scenes[i].desc, test_scene, (void *)&scenes[i]);
	tests[n++] = (struct CMUnitTest)CASE("centres ordered along the stripe, spacing <= 1.6 px (98%)", test_order, NULL);
	tests[n++] = (struct CMUnitTest)CASE("bad arguments and tiny frames", test_bad_args, NULL);
	tests[n++] = (struct CMUnitTest)CASE("--detect prints u v width strength (PGM 8-bit, PNG 16-bit)", test_cli_centres, NULL);
	tests[n++] = (struct CMUnitTest)CASE("--detect on a frame without stripe: exit 0, '# no stripe found'", test_cli_no_stripe, NULL);
	tests[n++] = (struct CMUnitTest)CASE("--detect --background removes a lamp", test_cli_background, NULL);
	tests[n++] = (struct CMUnitTest)CASE("--detect --saturation: clipped 12-bit data in a 16-bit PNG", test_cli_saturation, NULL);
	tests[n++] = (struct CMUnitTest)CASE("lc_stripe_detect_file: centres, none, missing file, mismatched background", test_detect_file, NULL);
	for (size_t i = 0; i < sizeof cli_errs / sizeof cli_errs[0]; i++)
		tests[n++] = (struct CMUnitTest)CASE(cli_errs[i].desc, test_cli_error, (void *)&cli_errs[i]);
	int rc = _cmocka_run_group_tests("detect", tests, n, NULL, NULL);
	char cmd[300];
	snprintf(cmd, sizeof cmd, "rm -rf '%s'", tmpdir);
	if (system(cmd) != 0)
		fprintf(stderr, "could not remove %s\n", tmpdir);
	return rc;
}
