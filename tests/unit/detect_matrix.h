/* The detector's distractor matrix (issue 16): scenes that look like real
 * cells (lc_render_scene) x the ways a frame reaches the detector (grey as a
 * user converts it, with and without the laser-off frame; RGB with
 * --laser-color; a Bayer mosaic demosaiced as the v4l2 driver does; grey with
 * a predicted band; the RGB frame as a photograph's JPEG (quality 85, chroma
 * subsampled) and the demosaiced mosaic, both without a laser-off frame).
 * The room light is not white: each frame's ambient has a white-balance
 * error (red and blue gains 0.85-1.15 and 0.8-1.2 of green's), so that
 * colour contrast, not a perfectly grey world, tells the laser from white
 * light. Per frame the answer is
 *   found: at most 10 % of the centres off the true stripe (> 2 px) and
 *          centres along at least a quarter of its visible length;
 *   wrong: more than 10 % of the centres elsewhere (the wrong candidate, or
 *          part of one, was chosen); "silent" when not flagged ambiguous;
 *   miss:  neither (no stripe, or too little of it).
 * Accuracy (RMS distance of the centres within 2 px of the truth) where
 * found. Header-only (static), shared by tests/unit/test_detect_accuracy.c
 * (a few frames per cell) and tools/bench/bench_detect_matrix.c (many). */
#ifndef LASERCAL_DETECT_MATRIX_H
#define LASERCAL_DETECT_MATRIX_H

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "lasercal/image.h"
#include "lasercal/render.h"
#include "lasercal/stripe.h"

enum { DM_GREY, DM_GREY_OFF, DM_RGB, DM_RGB_OFF, DM_BAYER_OFF, DM_GREY_BAND, DM_JPEG, DM_BAYER, DM_MODES };
static const char *const dm_mode_names[DM_MODES] = { "grey", "grey+off", "rgb", "rgb+off", "bayer+off",
						     "grey+band", "jpeg", "bayer" };

typedef struct dm_cell {
	long frames, found, wrong, silent_wrong, miss, ambiguous;
	double sq;  /* sum of squared errors of the centres on the stripe, found frames */
	long n;     /* their number */
} dm_cell;

typedef struct dm_ctx {
	lc_stripe_detector *det;
	int W, H;
	lc_image img, off, rgb;       /* the frame as rendered; a demosaiced mosaic */
	lc_image mos, mos_off, rgb_off;
	lc_polyline truth, distractor;
	lc_stripe_result res;
	double band_pts[8];
	double sigma_scale; /* the stripes' widths times this (0: 1): wide stripes of large sensors */
} dm_ctx;

static inline int dm_init(dm_ctx *c, int W, int H)
{
	memset(c, 0, sizeof *c);
	c->W = W;
	c->H = H;
	c->det = lc_stripe_detector_create();
	return c->det ? 0 : -1;
}

static inline void dm_free(dm_ctx *c)
{
	lc_stripe_detector_free(c->det);
	lc_image_free(&c->img);
	lc_image_free(&c->off);
	lc_image_free(&c->rgb);
	lc_image_free(&c->mos);
	lc_image_free(&c->mos_off);
	lc_image_free(&c->rgb_off);
	lc_polyline_free(&c->truth);
	lc_polyline_free(&c->distractor);
	lc_stripe_result_free(&c->res);
}

/* The scene of frame `trial` of scene kind `kind`: random angle, width,
 * green or red laser. */
static inline lc_scene_spec dm_spec(int kind, int W, int H, uint64_t seed, int trial)
{
	lc_render_rng r;
	lc_render_rng_seed(&r, seed ^ 0x5bd1e995u);
	lc_scene_spec sp = { .kind = kind, .width = W, .height = H };
	sp.color = trial % 2 ? LC_LASER_RED : LC_LASER_GREEN;
	sp.angle = 180 * lc_render_rng_uniform(&r);
	sp.sigma = 1.5 + 1.5 * lc_render_rng_uniform(&r);
	sp.amplitude = 110;
	sp.noise = 2.5;
	sp.ambient = 40;
	/* drawn last: the angles and widths stay those of the matrix before the tint */
	sp.ambient_rgb[0] = 0.85 + 0.3 * lc_render_rng_uniform(&r);
	sp.ambient_rgb[1] = 1;
	sp.ambient_rgb[2] = 0.8 + 0.4 * lc_render_rng_uniform(&r);
	return sp;
}

/* One frame of one cell: render, detect, score into cell. 0, or -1 with a
 * message on stderr when something other than detection failed. */
static inline int dm_frame(dm_ctx *c, int kind, int mode, uint64_t seed, int trial, dm_cell *cell)
{
	lc_diag dg = { { 0 } };
	lc_scene_spec sp = dm_spec(kind, c->W, c->H, seed, trial);
	if (c->sigma_scale > 0)
		sp.sigma *= c->sigma_scale;
	int rgb = mode == DM_RGB || mode == DM_RGB_OFF || mode == DM_JPEG;
	int bayer = mode == DM_BAYER_OFF || mode == DM_BAYER;
	int use_off = mode == DM_GREY_OFF || mode == DM_RGB_OFF || mode == DM_BAYER_OFF;
	int ch = rgb ? 3 : 1;
	if (!c->img.data || lc_image_nchannels(&c->img) != ch) {
		lc_image_free(&c->img);
		lc_image_free(&c->off);
		if (lc_image_alloc_channels(&c->img, c->W, c->H, ch, 8, 0, &dg) < 0 ||
		    lc_image_alloc_channels(&c->off, c->W, c->H, ch, 8, 0, &dg) < 0)
			goto fail;
	}
	if (bayer)
		sp.bayer = 1 + (int)(seed % 4);
	if (lc_render_scene(&sp, seed, &c->img, use_off ? &c->off : NULL, &c->truth, &c->distractor, &dg) < 0)
		goto fail;
	const lc_image *in = &c->img, *bg = use_off ? &c->off : NULL;
	if (bayer) {
		if (lc_image_demosaic(&c->img, (lc_bayer)(sp.bayer - 1), &c->rgb, &dg) < 0 ||
		    (use_off && lc_image_demosaic(&c->off, (lc_bayer)(sp.bayer - 1), &c->rgb_off, &dg) < 0))
			goto fail;
		in = &c->rgb;
		bg = use_off ? &c->rgb_off : NULL;
	}
	if (mode == DM_JPEG) {
		/* as a photograph reaches us: JPEG, its chroma at half resolution */
		unsigned char *jpg = NULL;
		size_t jlen = 0;
		lc_image_free(&c->rgb);
		int jrc = lc_image_encode_jpeg(&c->img, 85, &jpg, &jlen, &dg);
		if (jrc == 0)
			jrc = lc_image_decode_jpeg(jpg, jlen, "matrix.jpg", &c->rgb, &dg);
		free(jpg);
		if (jrc < 0)
			goto fail;
		in = &c->rgb;
	}
	lc_stripe_opts o;
	lc_stripe_opts_default(&o);
	o.background = bg;
	o.laser_color = sp.color;
	if (mode == DM_GREY_BAND) {
		/* a rough prediction: the stripe's line shifted and turned a little */
		lc_render_rng r;
		lc_render_rng_seed(&r, seed * 3 + 1);
		double a = sp.angle * M_PI / 180, sh = 8 * (2 * lc_render_rng_uniform(&r) - 1);
		const double *p0 = &c->truth.pts[0], *p1 = &c->truth.pts[2 * c->truth.n - 2];
		double mx = 0.5 * (p0[0] + p1[0]), my = 0.5 * (p0[1] + p1[1]), L = hypot(c->W, c->H);
		double t = a + 0.02 * (2 * lc_render_rng_uniform(&r) - 1);
		c->band_pts[0] = mx - L * cos(t) + sh * sin(a);
		c->band_pts[1] = my - L * sin(t) - sh * cos(a);
		c->band_pts[2] = mx + L * cos(t) + sh * sin(a);
		c->band_pts[3] = my + L * sin(t) - sh * cos(a);
		o.predict = c->band_pts;
		o.predict_n = 2;
		o.predict_halfwidth = 30;
	}
	if (lc_stripe_detect(c->det, in, &o, &c->res, &dg) < 0)
		goto fail;
	const lc_stripe_result *res = &c->res;
	double m = 3 * sp.sigma;
	long on = 0, offn = 0;
	double sq = 0;
	for (size_t i = 0; i < res->n; i++) {
		double d = lc_polyline_distance(&c->truth, res->pts[i].u, res->pts[i].v, NULL);
		if (d <= 2) {
			on++;
			sq += d * d;
		} else {
			offn++;
		}
	}
	double vis = lc_polyline_length_in(&c->truth, m, m, c->W - 1 - m, c->H - 1 - m);
	cell->frames++;
	cell->ambiguous += res->ambiguous;
	if (res->n > 0 && offn > 0.1 * (double)res->n) {
		cell->wrong++;
		cell->silent_wrong += !res->ambiguous;
	} else if (res->n > 0 && on >= 0.25 * vis) {
		cell->found++;
		cell->sq += sq;
		cell->n += on;
	} else {
		cell->miss++;
	}
	const char *dump = getenv("LC_DUMP");
	int bad = !(res->n > 0 && offn <= 0.1 * (double)res->n && on >= 0.25 * vis);
	if (dump && *dump && (bad || res->ambiguous)) {
		char path[600];
		snprintf(path, sizeof path, "%s/%s_%s_%d%s", dump, lc_scene_name(kind), dm_mode_names[mode], trial,
			 lc_image_pnm_suffix(in));
		lc_image_write_pnm(path, in, NULL);
		if (bg) {
			snprintf(path, sizeof path, "%s/%s_%s_%d_off%s", dump, lc_scene_name(kind), dm_mode_names[mode],
				 trial, lc_image_pnm_suffix(bg));
			lc_image_write_pnm(path, bg, NULL);
		}
		fprintf(stderr, "%s %s %d (%s, angle %.0f, sigma %.1f): n %zu on %ld off %ld vis %.0f amb %d rival %.2f edges %zu %s\n",
			lc_scene_name(kind), dm_mode_names[mode], trial, lc_laser_color_name(sp.color), sp.angle, sp.sigma,
			res->n, on, offn, vis, res->ambiguous, res->rival, res->edge_like, res->why);
	}
	return 0;
fail:
	fprintf(stderr, "detect matrix: %s (scene %s, mode %s)\n", dg.msg, lc_scene_name(kind), dm_mode_names[mode]);
	return -1;
}

static inline void dm_print_header(FILE *f)
{
	fprintf(f, "# %-11s %-10s %6s %6s %6s %6s %6s %6s %8s\n", "scene", "mode", "frames", "found", "wrong",
		"silent", "miss", "ambig", "rms_px");
}

static inline void dm_print_cell(FILE *f, int kind, int mode, const dm_cell *c)
{
	fprintf(f, "  %-11s %-10s %6ld %6ld %6ld %6ld %6ld %6ld %8.4f\n", lc_scene_name(kind), dm_mode_names[mode],
		c->frames, c->found, c->wrong, c->silent_wrong, c->miss, c->ambiguous,
		c->n ? sqrt(c->sq / (double)c->n) : NAN);
}

#endif
