/* The stripe detector in real-looking scenes (issue 16): colour frames with
 * --laser-color (a saturated white core neither breaks nor shifts the
 * centre), laser-off frames in colour, Bayer mosaics, a region of interest,
 * a predicted band (the stripe cut where the band ends, candidates across it
 * refused), ambiguity (two comparable stripes are flagged, a prediction
 * settles it), step edges are not stripes; and `lasercald --detect` with
 * the new options and their errors. Seeds printed; LC_SEED=N replays. */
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
#include "lasercal/image.h"
#include "lasercal/render.h"
#include "lasercal/stripe.h"

#include "test_util.h"

static uint64_t base_seed;
static char tmpdir[256];

enum { W = 320, H = 240 };

/* Errors of the centres against the truth: RMS, mean signed, max, count. */
typedef struct errs {
	double rms, bias, max;
	long n, far; /* far: > 2 px */
	double coverage; /* centres per px of the truth inside the frame */
} errs;

static errs score(const lc_stripe_result *res, const lc_polyline *truth, double margin)
{
	errs e = { 0 };
	double sq = 0, sum = 0;
	for (size_t i = 0; i < res->n; i++) {
		double s, d = lc_polyline_distance(truth, res->pts[i].u, res->pts[i].v, &s);
		if (d > 2) {
			e.far++;
			continue;
		}
		sq += s * s;
		sum += s;
		e.max = fmax(e.max, d);
		e.n++;
	}
	e.rms = e.n ? sqrt(sq / e.n) : INFINITY;
	e.bias = e.n ? sum / e.n : INFINITY;
	double len = lc_polyline_length_in(truth, margin, margin, W - 1 - margin, H - 1 - margin);
	e.coverage = len > 0 ? e.n / len : 0;
	return e;
}

/* A canvas with a stripe along the line through (cx, cy) at angle a (deg). */
static void stripe_on(lc_canvas *cv, lc_polyline *pl, double cx, double cy, double a, double sigma, double amp)
{
	assert_int_equal(lc_render_line(pl, W, H, cx, cy, a), 0);
	lc_canvas_stripe(cv, pl, sigma, amp);
}

/* ------------------------------------------------------------- colour --- */

/* A green stripe so bright that G clips over several pixels and R, B clip in
 * the middle too (white core), on a white board: in colour the centres are
 * on the truth without bias along the whole stripe, the core is no gap. */
static void test_saturated_green_core(void **state)
{
	(void)state;
	lc_canvas cv;
	assert_int_equal(lc_canvas_init(&cv, W, H, NULL), 0);
	lc_polyline pl = { 0 };
	lc_canvas_background(&cv, 170, 0.02, 0);
	stripe_on(&cv, &pl, 160, 118, 12, 2.2, 900); /* G: 5x over the clip; R, B: crosstalk clips too */
	lc_render_opts o = { .noise = 2, .seed = base_seed, .laser_rgb = { 0.25, 1, 0.35 } };
	lc_image rgb, grey = { 0 };
	assert_int_equal(lc_image_alloc_channels(&rgb, W, H, 3, 8, 0, NULL), 0);
	assert_int_equal(lc_render_finish(&cv, &o, &rgb, NULL), 0);
	/* the core is white: all three channels clip on the truth */
	int x = 160, y = (int)floor(118 + 0.5);
	assert_int_equal(lc_image_sample(&rgb, x, y, 0), 255);
	assert_int_equal(lc_image_sample(&rgb, x, y, 1), 255);
	assert_int_equal(lc_image_sample(&rgb, x, y, 2), 255);
	lc_stripe_opts opts;
	lc_stripe_opts_default(&opts);
	opts.laser_color = LC_LASER_GREEN;
	lc_stripe_result res = { 0 };
	lc_diag dg = { { 0 } };
	assert_int_equal(lc_stripe_detect_once(&rgb, &opts, &res, &dg), 0);
	errs e = score(&res, &pl, 8);
	/* the largest step between successive centres: no gap at the core */
	double gap = 0;
	for (size_t i = 1; i < res.n; i++)
		gap = fmax(gap, hypot(res.pts[i].u - res.pts[i - 1].u, res.pts[i].v - res.pts[i - 1].v));
	print_message("  green, white core: n %ld rms %.4f bias %+.4f max %.3f far %ld coverage %.2f gap %.1f px\n",
		      e.n, e.rms, e.bias, e.max, e.far, e.coverage, gap);
	assert_int_equal(e.far, 0);
	assert_true(e.coverage > 0.9);
	assert_true(fabs(e.bias) < 0.03);
	assert_true(e.rms < 0.15);
	assert_true(gap < 5); /* a few columns at most (1.02 px apart) */
	assert_false(res.ambiguous);
	/* the same photo as a user converts it to grey: printed for comparison */
	assert_int_equal(lc_image_to_grey(&rgb, &grey, NULL), 0);
	assert_int_equal(lc_stripe_detect_once(&grey, NULL, &res, &dg), 0);
	errs eg = score(&res, &pl, 8);
	print_message("  the same in grey: n %ld rms %.4f far %ld coverage %.2f\n", eg.n, eg.rms, eg.far, eg.coverage);
	lc_stripe_result_free(&res);
	lc_image_free(&rgb);
	lc_image_free(&grey);
	lc_polyline_free(&pl);
	lc_canvas_free(&cv);
}

/* White light is not a coloured laser: a lamp line twice as bright as the
 * red laser, in RGB, is ignored with --laser-color red (but wins in grey,
 * flagged); every colour finds its own laser. */
static void test_colour_against_white_light(void **state)
{
	(void)state;
	static const double resp[4][3] = { { 1, 1, 1 }, { 1, 0.12, 0.08 }, { 0.25, 1, 0.35 }, { 0.08, 0.3, 1 } };
	for (int colour = LC_LASER_RED; colour <= LC_LASER_BLUE; colour++) {
		lc_canvas cv, lamp;
		assert_int_equal(lc_canvas_init(&cv, W, H, NULL), 0);
		assert_int_equal(lc_canvas_init(&lamp, W, H, NULL), 0);
		lc_polyline pl = { 0 }, lp = { 0 };
		lc_canvas_background(&cv, 50, 0, 0);
		stripe_on(&cv, &pl, 150, 110, 30 + 20 * colour, 2.0, 90);
		stripe_on(&lamp, &lp, 170, 130, 100 + 20 * colour, 2.5, 180);
		for (size_t i = 0; i < (size_t)W * H; i++)
			cv.bg[i] += lamp.laser[i];
		lc_render_opts o = { .noise = 2, .seed = base_seed + (uint64_t)colour };
		memcpy(o.laser_rgb, resp[colour], sizeof o.laser_rgb);
		lc_image rgb;
		assert_int_equal(lc_image_alloc_channels(&rgb, W, H, 3, 8, 0, NULL), 0);
		assert_int_equal(lc_render_finish(&cv, &o, &rgb, NULL), 0);
		lc_stripe_opts opts;
		lc_stripe_opts_default(&opts);
		opts.laser_color = colour;
		lc_stripe_result res = { 0 };
		assert_int_equal(lc_stripe_detect_once(&rgb, &opts, &res, NULL), 0);
		errs e = score(&res, &pl, 6);
		print_message("  %s laser, white lamp 2x: n %ld far %ld coverage %.2f rms %.4f ambiguous %d\n",
			      lc_laser_color_name(colour), e.n, e.far, e.coverage, e.rms, res.ambiguous);
		assert_int_equal(e.far, 0);
		/* 0.80-0.81 for red: where it crosses the lamp the red channel clips
		 * under white light, and a clipped run that white light lifts is
		 * not taken for the laser's (4 columns) */
		assert_true(e.coverage > 0.78);
		assert_false(res.ambiguous);
		/* white (the channels' sum): the lamp is the stronger ridge; said so */
		opts.laser_color = LC_LASER_WHITE;
		assert_int_equal(lc_stripe_detect_once(&rgb, &opts, &res, NULL), 0);
		errs ew = score(&res, &pl, 6);
		print_message("    as white: n %ld far %ld ambiguous %d (%s)\n", ew.n, ew.far, res.ambiguous, res.why);
		if (ew.far > 0)
			assert_true(res.ambiguous);
		lc_stripe_result_free(&res);
		lc_image_free(&rgb);
		lc_polyline_free(&pl);
		lc_polyline_free(&lp);
		lc_canvas_free(&cv);
		lc_canvas_free(&lamp);
	}
}

/* Every realistic scene through a Bayer mosaic (each pattern), demosaiced,
 * with its laser-off frame and --laser-color: on the stripe, not ambiguous. */
static void test_bayer_scenes(void **state)
{
	(void)state;
	lc_image mos, mos_off, rgb = { 0 }, rgb_off = { 0 };
	assert_int_equal(lc_image_alloc(&mos, W, H, 8, 0, NULL), 0);
	assert_int_equal(lc_image_alloc(&mos_off, W, H, 8, 0, NULL), 0);
	lc_polyline truth = { 0 };
	lc_stripe_result res = { 0 };
	for (int k = 0; k < LC_SCENE_COUNT; k++) {
		lc_scene_spec sp = { .kind = k, .width = W, .height = H, .color = k % 2 ? LC_LASER_RED : LC_LASER_GREEN,
				     .bayer = 1 + k % 4, .angle = 15 + 37 * k, .sigma = 2, .amplitude = 110,
				     .noise = 2.5, .ambient = 40 };
		assert_int_equal(lc_render_scene(&sp, base_seed + 11 * (uint64_t)k, &mos, &mos_off, &truth, NULL, NULL), 0);
		assert_int_equal(lc_image_demosaic(&mos, (lc_bayer)(sp.bayer - 1), &rgb, NULL), 0);
		assert_int_equal(lc_image_demosaic(&mos_off, (lc_bayer)(sp.bayer - 1), &rgb_off, NULL), 0);
		lc_stripe_opts o;
		lc_stripe_opts_default(&o);
		o.laser_color = sp.color;
		o.background = &rgb_off;
		assert_int_equal(lc_stripe_detect_once(&rgb, &o, &res, NULL), 0);
		errs e = score(&res, &truth, 6);
		print_message("  bayer %s, %s laser, %s: n %ld far %ld coverage %.2f rms %.4f ambiguous %d\n",
			      (const char *[]){ "RGGB", "BGGR", "GRBG", "GBRG" }[sp.bayer - 1],
			      lc_laser_color_name(sp.color), lc_scene_name(k), e.n, e.far, e.coverage, e.rms, res.ambiguous);
		assert_int_equal(e.far, 0);
		assert_true(e.coverage > 0.3);
		assert_true(e.rms < 0.3);
	}
	lc_stripe_result_free(&res);
	lc_polyline_free(&truth);
	lc_image_free(&mos);
	lc_image_free(&mos_off);
	lc_image_free(&rgb);
	lc_image_free(&rgb_off);
}

/* ------------------------------------------------- where to look, doubt --- */

/* Two parallel stripes of the same strength: ambiguous (centres on one of
 * them); a region of interest or a band around either picks that one and is
 * sure; a band beyond the end cuts the stripe there; a band at 25 deg to the
 * stripes finds none; a band far from both finds none. */
static void test_two_stripes_roi_band(void **state)
{
	(void)state;
	lc_canvas cv;
	assert_int_equal(lc_canvas_init(&cv, W, H, NULL), 0);
	lc_polyline a = { 0 }, b = { 0 };
	lc_canvas_background(&cv, 30, 0, 0);
	stripe_on(&cv, &a, 160, 80, 8, 2.0, 120);
	stripe_on(&cv, &b, 160, 170, 8, 2.0, 115);
	lc_render_opts ro = { .noise = 2, .seed = base_seed };
	lc_image img;
	assert_int_equal(lc_image_alloc(&img, W, H, 8, 0, NULL), 0);
	assert_int_equal(lc_render_finish(&cv, &ro, &img, NULL), 0);
	lc_stripe_detector *det = lc_stripe_detector_create();
	lc_stripe_opts o;
	lc_stripe_opts_default(&o);
	lc_stripe_result res = { 0 };
	lc_diag dg = { { 0 } };
	assert_int_equal(lc_stripe_detect(det, &img, &o, &res, &dg), 0);
	errs ea = score(&res, &a, 6), eb = score(&res, &b, 6);
	print_message("  two stripes: n %zu on a %ld on b %ld ambiguous %d: %s\n", res.n, ea.n, eb.n, res.ambiguous, res.why);
	assert_true(res.ambiguous);
	assert_non_null(strstr(res.why, "second stripe candidate"));
	assert_true(ea.n == (long)res.n || eb.n == (long)res.n);
	/* the region of interest around b */
	double roi[4] = { 0, 130, W, 80 };
	memcpy(o.roi, roi, sizeof roi);
	assert_int_equal(lc_stripe_detect(det, &img, &o, &res, &dg), 0);
	eb = score(&res, &b, 6);
	assert_int_equal(eb.far, 0);
	assert_true(eb.coverage > 0.9);
	assert_false(res.ambiguous);
	for (size_t i = 0; i < res.n; i++)
		assert_true(res.pts[i].v >= 129.5 && res.pts[i].v <= 209.5);
	memset(o.roi, 0, sizeof o.roi);
	/* a band around a, shifted by 6 px and turned by 2 deg */
	double t = (8 + 2) * M_PI / 180;
	double band[4] = { 160 - 200 * cos(t), 86 - 200 * sin(t), 160 + 200 * cos(t), 86 + 200 * sin(t) };
	o.predict = band;
	o.predict_n = 2;
	o.predict_halfwidth = 20;
	assert_int_equal(lc_stripe_detect(det, &img, &o, &res, &dg), 0);
	ea = score(&res, &a, 6);
	print_message("  band around a: n %zu far %ld coverage %.2f ambiguous %d\n", res.n, ea.far, ea.coverage, res.ambiguous);
	assert_int_equal(ea.far, 0);
	assert_true(ea.coverage > 0.9);
	assert_false(res.ambiguous);
	/* the band ends at u = 200: the stripe is cut there (it leaves the plane) */
	double cut[4] = { band[0], band[1], 200, 86 + (200 - 160) * tan(t) };
	o.predict = cut;
	assert_int_equal(lc_stripe_detect(det, &img, &o, &res, &dg), 0);
	double umax = 0;
	for (size_t i = 0; i < res.n; i++) {
		int beyond;
		umax = fmax(umax, res.pts[i].u);
		lc_stripe_band_distance(cut, 2, res.pts[i].u, res.pts[i].v, &beyond);
		assert_false(beyond);
	}
	print_message("  band ending at u = 200: n %zu, last centre at u = %.1f\n", res.n, umax);
	assert_true(res.n > 100);
	/* the end is cut square to the band (10 deg), 6 px off the stripe */
	assert_true(umax >= 195 && umax <= 203);
	/* a band across the stripes at 25 deg: neither runs along it */
	double t2 = (8 + 25) * M_PI / 180;
	double across[4] = { 160 - 200 * cos(t2), 80 - 200 * sin(t2), 160 + 200 * cos(t2), 80 + 200 * sin(t2) };
	o.predict = across;
	assert_int_equal(lc_stripe_detect(det, &img, &o, &res, &dg), 0);
	print_message("  band across at 25 deg: n %zu\n", res.n);
	assert_true(res.n < 40);
	/* a band between them, far from both */
	double none[4] = { 0, 125, W, 125 + W * tan(8 * M_PI / 180) };
	o.predict = none;
	o.predict_halfwidth = 12;
	assert_int_equal(lc_stripe_detect(det, &img, &o, &res, &dg), 0);
	assert_int_equal(res.n, 0);
	/* bad predictions and regions are refused */
	o.predict_halfwidth = 0;
	assert_int_equal(lc_stripe_detect(det, &img, &o, &res, &dg), LC_EINVAL);
	o.predict_halfwidth = 10;
	o.predict_n = 1;
	assert_int_equal(lc_stripe_detect(det, &img, &o, &res, &dg), LC_EINVAL);
	o.predict_n = 0;
	double far_roi[4] = { 400, 0, 10, 10 };
	memcpy(o.roi, far_roi, sizeof far_roi);
	assert_int_equal(lc_stripe_detect(det, &img, &o, &res, &dg), LC_EINVAL);
	assert_non_null(strstr(dg.msg, "region of interest"));
	lc_stripe_result_free(&res);
	lc_stripe_detector_free(det);
	lc_image_free(&img);
	lc_polyline_free(&a);
	lc_polyline_free(&b);
	lc_canvas_free(&cv);
}

/* A step edge (a bright wall beside a dark frame) is not a stripe: alone it
 * gives no centres; beside a weaker stripe the stripe is found (not the edge). */
static void test_step_edge(void **state)
{
	(void)state;
	for (int with_stripe = 0; with_stripe < 2; with_stripe++)
		for (int k = 0; k < 4; k++) {
			double ang = 5 + 40 * k;
			lc_canvas cv;
			assert_int_equal(lc_canvas_init(&cv, W, H, NULL), 0);
			lc_canvas_background(&cv, 30, 0, 0);
			lc_canvas_edge(&cv, 160, 120, ang, 150, 0.8 + 0.5 * k);
			lc_polyline pl = { 0 };
			double a = ang * M_PI / 180, off = 45;
			if (with_stripe)
				stripe_on(&cv, &pl, 160 - off * sin(a), 120 + off * cos(a), ang + 3, 2.0, 70);
			lc_render_opts ro = { .noise = 2, .seed = base_seed + (uint64_t)k };
			lc_image img;
			assert_int_equal(lc_image_alloc(&img, W, H, 8, 0, NULL), 0);
			assert_int_equal(lc_render_finish(&cv, &ro, &img, NULL), 0);
			lc_stripe_result res = { 0 };
			assert_int_equal(lc_stripe_detect_once(&img, NULL, &res, NULL), 0);
			if (!with_stripe) {
				print_message("  step edge at %.0f deg alone: %zu centres\n", ang, res.n);
				assert_int_equal(res.n, 0);
			} else {
				errs e = score(&res, &pl, 6);
				print_message("  step edge at %.0f deg, stripe beside it: n %zu far %ld coverage %.2f ambiguous %d\n",
					      ang, res.n, e.far, e.coverage, res.ambiguous);
				assert_int_equal(e.far, 0);
				assert_true(e.coverage > 0.65); /* one centre per column or row: 0.71 per px at 45 deg */
			}
			lc_stripe_result_free(&res);
			lc_image_free(&img);
			lc_polyline_free(&pl);
			lc_canvas_free(&cv);
		}
}

static void test_band_distance(void **state)
{
	(void)state;
	const double pl[6] = { 0, 0, 10, 0, 10, 10 };
	int beyond;
	assert_float_equal(lc_stripe_band_distance(pl, 3, 5, 2, &beyond), 2, 1e-12);
	assert_false(beyond);
	assert_float_equal(lc_stripe_band_distance(pl, 3, -3, 0, &beyond), 3, 1e-12);
	assert_true(beyond); /* before the start */
	assert_float_equal(lc_stripe_band_distance(pl, 3, 12, 14, &beyond), hypot(2, 4), 1e-12);
	assert_true(beyond); /* past the end */
	assert_float_equal(lc_stripe_band_distance(pl, 3, 12, 5, &beyond), 2, 1e-12);
	assert_false(beyond);
	assert_int_equal(lc_laser_color_from_name("green"), LC_LASER_GREEN);
	assert_int_equal(lc_laser_color_from_name("Green"), -1);
	assert_string_equal(lc_laser_color_name(LC_LASER_RED), "red");
}

/* ------------------------------------------------------------------ CLI --- */

static int run_cli(int argc, char **argv, char *out, size_t outn, char *err, size_t errn)
{
	return run_captured(lc_cmd_detect, argc, argv, tmpdir, out, outn, err, errn);
}

/* Centre lines of --detect's output: how many, how many far from pl. */
static void count_centres(char *out, const lc_polyline *pl, long *n, long *far)
{
	*n = *far = 0;
	for (char *line = strtok(out, "\n"); line; line = strtok(NULL, "\n")) {
		if (line[0] == '#')
			continue;
		double u, v, w, s;
		assert_int_equal(sscanf(line, "%lf %lf %lf %lf", &u, &v, &w, &s), 4);
		(*n)++;
		*far += lc_polyline_distance(pl, u, v, NULL) > 2;
	}
}

/* --laser-color with a PPM / JPEG and its laser-off frame; the prediction as
 * a line and as a file; a region of interest; '# ambiguous'. */
static void test_cli_options(void **state)
{
	(void)state;
	static char out[1 << 20], err[4096];
	lc_scene_spec sp = { .kind = LC_SCENE_LINE, .width = W, .height = H, .color = LC_LASER_GREEN, .angle = 20,
			     .sigma = 2, .amplitude = 110, .noise = 2, .ambient = 40 };
	lc_image rgb, off, grey = { 0 };
	assert_int_equal(lc_image_alloc_channels(&rgb, W, H, 3, 8, 0, NULL), 0);
	assert_int_equal(lc_image_alloc_channels(&off, W, H, 3, 8, 0, NULL), 0);
	lc_polyline truth = { 0 };
	assert_int_equal(lc_render_scene(&sp, base_seed, &rgb, &off, &truth, NULL, NULL), 0);
	char pon[512], poff[512], pjpg[512], pgrey[512], ppred[512], pbad[512];
	snprintf(pon, sizeof pon, "%s/on.ppm", tmpdir);
	snprintf(poff, sizeof poff, "%s/off.ppm", tmpdir);
	snprintf(pjpg, sizeof pjpg, "%s/on.jpg", tmpdir);
	snprintf(pgrey, sizeof pgrey, "%s/on.pgm", tmpdir);
	snprintf(ppred, sizeof ppred, "%s/pred.txt", tmpdir);
	snprintf(pbad, sizeof pbad, "%s/bad.txt", tmpdir);
	assert_int_equal(lc_image_write_pnm(pon, &rgb, NULL), 0);
	assert_int_equal(lc_image_write_pnm(poff, &off, NULL), 0);
	unsigned char *jpg;
	size_t jlen;
	assert_int_equal(lc_image_encode_jpeg(&rgb, 95, &jpg, &jlen, NULL), 0);
	FILE *f = fopen(pjpg, "wb");
	assert_int_equal(fwrite(jpg, 1, jlen, f), jlen);
	fclose(f);
	free(jpg);
	assert_int_equal(lc_image_to_grey(&rgb, &grey, NULL), 0);
	assert_int_equal(lc_image_write_pgm(pgrey, &grey, NULL), 0);
	long n, far;
	{
		char *argv[] = { "--detect", pon, "--laser-color", "green", "--background", poff, NULL };
		assert_int_equal(run_cli(6, argv, out, sizeof out, err, sizeof err), 0);
		assert_non_null(strstr(out, "RGB"));
		assert_non_null(strstr(out, "# laser colour green"));
		assert_null(strstr(out, "# ambiguous"));
		count_centres(out, &truth, &n, &far);
		print_message("  --laser-color green --background: %ld centres, %ld far\n", n, far);
		assert_true(n > 200);
		assert_int_equal(far, 0);
	}
	{
		char *argv[] = { "--detect", pjpg, "--laser-color", "green", NULL };
		assert_int_equal(run_cli(4, argv, out, sizeof out, err, sizeof err), 0);
		count_centres(out, &truth, &n, &far);
		print_message("  JPEG --laser-color green: %ld centres, %ld far\n", n, far);
		assert_true(n > 200);
		assert_int_equal(far, 0);
	}
	{
		/* grey as a user converts it: the lamp may win, never silently */
		char *argv[] = { "--detect", pgrey, "--laser-color", "green", NULL };
		assert_int_equal(run_cli(4, argv, out, sizeof out, err, sizeof err), 0);
		assert_non_null(strstr(out, "# grey image: --laser-color green cannot be used"));
		int amb = strstr(out, "# ambiguous: ") != NULL;
		count_centres(out, &truth, &n, &far);
		print_message("  grey: %ld centres, %ld far, ambiguous %d\n", n, far, amb);
		if (far > 0)
			assert_true(amb);
	}
	/* the prediction: the truth's line shifted by 5 px, as U1,V1,U2,V2,HW and as a file */
	const double *p0 = &truth.pts[0], *p1 = &truth.pts[2 * truth.n - 2];
	char line[256];
	snprintf(line, sizeof line, "%.2f,%.2f,%.2f,%.2f,15", p0[0], p0[1] + 5, p1[0], p1[1] + 5);
	{
		char *argv[] = { "--detect", pgrey, "--predict", line, NULL };
		assert_int_equal(run_cli(4, argv, out, sizeof out, err, sizeof err), 0);
		assert_non_null(strstr(out, "# searched within 15.0 px of a 2-point prediction"));
		assert_null(strstr(out, "# ambiguous"));
		count_centres(out, &truth, &n, &far);
		print_message("  grey --predict line: %ld centres, %ld far\n", n, far);
		assert_true(n > 150);
		assert_int_equal(far, 0);
	}
	f = fopen(ppred, "w");
	fprintf(f, "# u v\n%.2f %.2f\n\n%.2f %.2f\n%.2f %.2f\n", p0[0], p0[1] + 5, 0.5 * (p0[0] + p1[0]),
		0.5 * (p0[1] + p1[1]) + 5, p1[0], p1[1] + 5);
	fclose(f);
	{
		char *argv[] = { "--detect", pgrey, "--predict", ppred, "--band", "15", NULL };
		assert_int_equal(run_cli(6, argv, out, sizeof out, err, sizeof err), 0);
		assert_non_null(strstr(out, "3-point prediction"));
		count_centres(out, &truth, &n, &far);
		assert_true(n > 150);
		assert_int_equal(far, 0);
	}
	{
		/* a region of interest around the middle of the stripe */
		double mx = 0.5 * (p0[0] + p1[0]), my = 0.5 * (p0[1] + p1[1]);
		snprintf(line, sizeof line, "%.0f,%.0f,120,60", mx - 60, my - 30);
		char *argv[] = { "--detect", pon, "--laser-color", "green", "--roi", line, NULL };
		assert_int_equal(run_cli(6, argv, out, sizeof out, err, sizeof err), 0);
		count_centres(out, &truth, &n, &far);
		assert_true(n > 60 && n <= 121);
		assert_int_equal(far, 0);
	}
	/* errors: usage (2) and bad prediction files (4, naming file and line) */
	f = fopen(pbad, "w");
	fprintf(f, "10 20\n30 x\n");
	fclose(f);
	static const struct {
		const char *opt, *val;
		int code;
		const char *msg;
	} bad[] = {
		{ "--laser-color", "purple", 2, "not red, green, blue or white" },
		{ "--predict", "1,2,3", 2, "--predict needs" },
		{ "--predict", "1,2,3,4,-5", 2, "half-width must be > 0" },
		{ "--roi", "1,2,0,5", 2, "--roi needs" },
		{ "--roi", "1000,1000,5,5", 2, "region of interest" },
		{ "--band", "4", 2, "--band needs --predict" },
		{ "--predict", "/nonexistent/pred.txt", 4, "cannot open" },
		{ "--predict", "/dev/zero", 4, "prediction files must be regular files" },
		{ "--predict", NULL, 4, ":2: expected 'u v'" },
	};
	for (size_t k = 0; k < sizeof bad / sizeof bad[0]; k++) {
		char *argv[] = { "--detect", pgrey, (char *)bad[k].opt, (char *)(bad[k].val ? bad[k].val : pbad), NULL };
		int rc = run_cli(4, argv, out, sizeof out, err, sizeof err);
		print_message("  %s %s -> exit %d: %s", bad[k].opt, bad[k].val ? bad[k].val : pbad, rc, err);
		assert_int_equal(rc, bad[k].code);
		if (!strstr(err, bad[k].msg))
			fail_msg("stderr \"%s\" lacks \"%s\"", err, bad[k].msg);
		if (!bad[k].val)
			assert_non_null(strstr(err, pbad));
	}
	{
		/* a grey laser-off frame for an RGB image */
		char *argv[] = { "--detect", pon, "--background", pgrey, NULL };
		assert_int_equal(run_cli(4, argv, out, sizeof out, err, sizeof err), 4);
		assert_non_null(strstr(err, "background is"));
		assert_non_null(strstr(err, "RGB"));
	}
	lc_image_free(&rgb);
	lc_image_free(&off);
	lc_image_free(&grey);
	lc_polyline_free(&truth);
}

/* '# ambiguous: ...' and exit 0 for two comparable stripes, with the
 * centres of the one chosen. */
static void test_cli_ambiguous(void **state)
{
	(void)state;
	static char out[1 << 20], err[4096];
	lc_canvas cv;
	assert_int_equal(lc_canvas_init(&cv, W, H, NULL), 0);
	lc_polyline a = { 0 }, b = { 0 };
	lc_canvas_background(&cv, 30, 0, 0);
	stripe_on(&cv, &a, 160, 70, 100, 2.0, 120);
	stripe_on(&cv, &b, 160, 170, 60, 2.5, 110);
	lc_render_opts ro = { .noise = 2, .seed = base_seed };
	lc_image img;
	assert_int_equal(lc_image_alloc(&img, W, H, 8, 0, NULL), 0);
	assert_int_equal(lc_render_finish(&cv, &ro, &img, NULL), 0);
	char p[512];
	snprintf(p, sizeof p, "%s/two.pgm", tmpdir);
	assert_int_equal(lc_image_write_pgm(p, &img, NULL), 0);
	char *argv[] = { "--detect", p, NULL };
	assert_int_equal(run_cli(2, argv, out, sizeof out, err, sizeof err), 0);
	assert_non_null(strstr(out, "\n# ambiguous: "));
	long na, fa, nb, fb;
	static char copy[1 << 20];
	memcpy(copy, out, sizeof copy);
	count_centres(out, &a, &na, &fa);
	count_centres(copy, &b, &nb, &fb);
	print_message("  two stripes: %ld centres, %ld off a, %ld off b\n", na, fa, fb);
	assert_true(na > 100);
	assert_true(fa == 0 || fb == 0);
	lc_image_free(&img);
	lc_polyline_free(&a);
	lc_polyline_free(&b);
	lc_canvas_free(&cv);
}

int main(void)
{
	base_seed = seed_from_env(clock_seed());
	printf("LC_SEED=%llu\n", (unsigned long long)base_seed);
	snprintf(tmpdir, sizeof tmpdir, "/tmp/lc_test_detect_scenes.XXXXXX");
	if (!mkdtemp(tmpdir)) {
		perror("mkdtemp");
		return 1;
	}
	const struct CMUnitTest tests[] = {
		CASE("green stripe with a white core: in colour unbiased, no gap", test_saturated_green_core, NULL),
		CASE("red/green/blue lasers against a brighter white lamp", test_colour_against_white_light, NULL),
		CASE("realistic scenes through Bayer mosaics with laser-off frames", test_bayer_scenes, NULL),
		CASE("two stripes: ambiguous; ROI and band pick one; band end cuts; band across finds none",
		     test_two_stripes_roi_band, NULL),
		CASE("a step edge is not a stripe", test_step_edge, NULL),
		CASE("band distance, laser colour names", test_band_distance, NULL),
		CASE("--detect --laser-color/--background/--predict/--band/--roi, JPEG, errors", test_cli_options, NULL),
		CASE("--detect prints '# ambiguous: ...' for two comparable stripes", test_cli_ambiguous, NULL),
	};
	int rc = cmocka_run_group_tests(tests, NULL, NULL);
	char cmd[300];
	snprintf(cmd, sizeof cmd, "rm -rf '%s'", tmpdir);
	if (system(cmd) != 0)
		fprintf(stderr, "could not remove %s\n", tmpdir);
	return rc;
}
