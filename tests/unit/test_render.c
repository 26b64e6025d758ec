/* Unit tests of the stripe renderer (src/render/render.c): the ground truth
 * is exact (noise-free pixels equal the profile at their distance from the
 * polyline), camera-model stripes lie on the distorted image of the 3D line,
 * and the nuisances (noise, antithetic pairs, saturation, blur, speckle)
 * have the stated statistics; colour: each channel mixes the layers with
 * its responses and clips on its own (an over-exposed green stripe turns
 * white in its core), a Bayer render is the mosaic of the RGB render; the
 * realistic scenes hold their stripe where the truth says and none in their
 * laser-off frame. Seeds printed; LC_SEED=N replays. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "lasercal/render.h"
#include "lasercal/stripe.h"

#include "test_util.h"

static uint64_t base_seed;

static void test_polyline_geometry(void **state)
{
	(void)state;
	lc_polyline pl = { 0 };
	assert_int_equal(lc_polyline_push(&pl, 0, 0), 0);
	assert_int_equal(lc_polyline_push(&pl, 10, 0), 0);
	assert_int_equal(lc_polyline_push(&pl, 10, 10), 0);
	double sd;
	assert_float_equal(lc_polyline_distance(&pl, 5, 2, &sd), 2, 1e-12);
	/* x right, y down: (5, 2) is on the right of the +x direction -> negative */
	assert_float_equal(sd, -2, 1e-12);
	assert_float_equal(lc_polyline_distance(&pl, 5, -3, &sd), 3, 1e-12);
	assert_float_equal(sd, 3, 1e-12);
	assert_float_equal(lc_polyline_distance(&pl, 13, 5, NULL), 3, 1e-12);
	assert_float_equal(lc_polyline_distance(&pl, -3, -4, NULL), 5, 1e-12); /* end cap */
	assert_float_equal(lc_polyline_length_in(&pl, -1, -1, 100, 100), 20, 1e-12);
	assert_float_equal(lc_polyline_length_in(&pl, 2, -1, 12, 5), 13, 1e-12);
	assert_int_equal(lc_render_line(&pl, 640, 480, 100, 50, 30), 0);
	assert_float_equal(lc_polyline_distance(&pl, 100, 50, NULL), 0, 1e-9);
	double a = 30 * M_PI / 180;
	assert_float_equal(lc_polyline_distance(&pl, 100 + 77 * cos(a), 50 + 77 * sin(a), NULL), 0, 1e-9);
	assert_float_equal(lc_polyline_distance(&pl, 100 - 5 * sin(a), 50 + 5 * cos(a), NULL), 5, 1e-9);
	lc_polyline_free(&pl);
}

typedef struct truth_case {
	double angle, sigma, amp;
	int curved;
} truth_case;

/* Noise-free 16-bit render: every pixel equals round(bg + A exp(-d^2 / 2 s^2)). */
static void test_exact_profile(void **state)
{
	const truth_case *c = *state;
	int W = 200, H = 150;
	lc_canvas cv;
	lc_image img;
	assert_int_equal(lc_canvas_init(&cv, W, H, NULL), 0);
	assert_int_equal(lc_image_alloc(&img, W, H, 16, 0, NULL), 0);
	lc_polyline pl = { 0 };
	if (c->curved) {
		lc_camera cam = { .width = W, .height = H, .fu = 160, .fv = 160, .u0 = 100, .v0 = 75, .k1 = -0.3 };
		double p0[3] = { -5, 8, 100 }, dir[3] = { cos(c->angle * M_PI / 180), sin(c->angle * M_PI / 180), 0.3 };
		assert_int_equal(lc_render_camera_line(&pl, &cam, p0, dir, 1.0, 20), 0);
	} else {
		assert_int_equal(lc_render_line(&pl, W, H, 101.3, 70.6, c->angle), 0);
	}
	lc_canvas_background(&cv, 100, 0, 0);
	lc_canvas_stripe(&cv, &pl, c->sigma, c->amp);
	lc_render_opts o = { 0 };
	assert_int_equal(lc_render_finish(&cv, &o, &img, NULL), 0);
	for (int y = 0; y < H; y += 3)
		for (int x = 0; x < W; x += 2) {
			double d = lc_polyline_distance(&pl, x, y, NULL);
			double want = 100 + c->amp * exp(-d * d / (2 * c->sigma * c->sigma));
			int got = lc_image_get(&img, x, y);
			if (fabs(got - want) > 0.5 + 1e-3 * c->amp)
				fail_msg("pixel (%d, %d): %d, want %.3f (d %.3f)", x, y, got, want, d);
		}
	lc_polyline_free(&pl);
	lc_image_free(&img);
	lc_canvas_free(&cv);
}

static const truth_case tc_straight = { 37, 2.0, 3000, 0 };
static const truth_case tc_steep = { 93, 5.5, 20000, 0 };
static const truth_case tc_curved = { 20, 1.5, 8000, 1 };

/* A camera stripe: its points undistort onto one straight line (the image of
 * a 3D line), agree with lc_project_base_point, and are ~step apart. */
static void test_camera_line(void **state)
{
	(void)state;
	lc_cell cell;
	memset(&cell, 0, sizeof cell);
	cell.camera = (lc_camera){ .width = 640, .height = 480, .fu = 500, .fv = 505, .skew = 0.001,
				   .u0 = 322, .v0 = 238, .k1 = -0.25, .k2 = 0.08, .p1 = 0.001, .p2 = -0.002 };
	double zyx[3] = { 10, -20, 175 };
	lc_rot_from_zyx_deg(zyx, cell.camera_in_base.R);
	cell.camera_in_base.t[0] = 500;
	cell.camera_in_base.t[1] = 100;
	cell.camera_in_base.t[2] = 600;
	/* a line 500 mm in front of the camera, in the base frame */
	double pc[3] = { 20, -10, 500 }, dc[3] = { 0.8, 0.5, 0.1 }, pb[3], db[3];
	lc_mat3_apply(cell.camera_in_base.R, pc, pb);
	for (int i = 0; i < 3; i++)
		pb[i] += cell.camera_in_base.t[i];
	lc_mat3_apply(cell.camera_in_base.R, dc, db);
	lc_polyline pl = { 0 };
	assert_int_equal(lc_render_base_line(&pl, &cell, pb, db, 1.0, 10), 0);
	assert_true(pl.n > 300);
	/* collinear after undistortion */
	double a[2], b[2];
	lc_camera_undistort(&cell.camera, pl.pts[0], pl.pts[1], a);
	lc_camera_undistort(&cell.camera, pl.pts[2 * pl.n - 2], pl.pts[2 * pl.n - 1], b);
	double ex = b[0] - a[0], ey = b[1] - a[1], el = hypot(ex, ey);
	double maxdev = 0, maxstep = 0, curv = 0;
	for (size_t i = 0; i < pl.n; i++) {
		double q[2];
		lc_camera_undistort(&cell.camera, pl.pts[2 * i], pl.pts[2 * i + 1], q);
		double dev = fabs((q[0] - a[0]) * ey - (q[1] - a[1]) * ex) / el;
		maxdev = fmax(maxdev, dev);
		if (i > 0)
			maxstep = fmax(maxstep, hypot(pl.pts[2 * i] - pl.pts[2 * i - 2], pl.pts[2 * i + 1] - pl.pts[2 * i - 1]));
		double chord = hypot(pl.pts[2 * i] - pl.pts[0], pl.pts[2 * i + 1] - pl.pts[1]);
		(void)chord;
	}
	assert_true(maxdev * cell.camera.fu < 1e-6); /* px */
	assert_true(maxstep <= 1.6);
	/* it is curved in the image (distortion), by more than a pixel */
	for (size_t i = 0; i < pl.n; i++) {
		double d = fabs((pl.pts[2 * i] - pl.pts[0]) * (pl.pts[2 * pl.n - 1] - pl.pts[1]) -
				(pl.pts[2 * i + 1] - pl.pts[1]) * (pl.pts[2 * pl.n - 2] - pl.pts[0])) /
			   hypot(pl.pts[2 * pl.n - 2] - pl.pts[0], pl.pts[2 * pl.n - 1] - pl.pts[1]);
		curv = fmax(curv, d);
	}
	assert_true(curv > 1);
	/* points of the 3D line project onto the polyline */
	for (double s = -200; s <= 200; s += 25) {
		double p[3] = { pb[0] + s * db[0], pb[1] + s * db[1], pb[2] + s * db[2] }, uv[2];
		if (lc_project_base_point(&cell, p, uv) < 0)
			continue;
		if (uv[0] < 5 || uv[1] < 5 || uv[0] > 635 || uv[1] > 475)
			continue;
		assert_true(lc_polyline_distance(&pl, uv[0], uv[1], NULL) < 2e-3);
	}
	print_message("  %zu points, curvature %.2f px off the chord\n", pl.n, curv);
	lc_polyline_free(&pl);
	/* a line behind the camera does not reach the image */
	double pbk[3] = { 0, 0, -100 }, dz[3] = { 0, 0, -1 };
	assert_int_not_equal(lc_render_camera_line(&pl, &cell.camera, pbk, dz, 1, 0), 0);
	lc_polyline_free(&pl);
}

/* Noise statistics, antithetic pairs, determinism. */
static void test_noise(void **state)
{
	(void)state;
	int W = 256, H = 256;
	lc_canvas cv;
	lc_image a, b, c;
	assert_int_equal(lc_canvas_init(&cv, W, H, NULL), 0);
	assert_int_equal(lc_image_alloc(&a, W, H, 16, 0, NULL), 0);
	assert_int_equal(lc_image_alloc(&b, W, H, 16, 0, NULL), 0);
	assert_int_equal(lc_image_alloc(&c, W, H, 16, 0, NULL), 0);
	lc_canvas_background(&cv, 10000, 0, 0);
	lc_render_opts o = { .noise = 50, .seed = base_seed };
	assert_int_equal(lc_render_finish(&cv, &o, &a, NULL), 0);
	assert_int_equal(lc_render_finish(&cv, &o, &c, NULL), 0);
	o.antithetic = 1;
	assert_int_equal(lc_render_finish(&cv, &o, &b, NULL), 0);
	double s1 = 0, s2 = 0;
	int maxsum = 0;
	for (int i = 0; i < W * H; i++) {
		double v = ((uint16_t *)a.data)[i] - 10000.0;
		s1 += v;
		s2 += v * v;
		int pair = ((uint16_t *)a.data)[i] + ((uint16_t *)b.data)[i] - 20000;
		maxsum = abs(pair) > maxsum ? abs(pair) : maxsum;
		assert_int_equal(((uint16_t *)a.data)[i], ((uint16_t *)c.data)[i]);
	}
	double mean = s1 / (W * H), sd = sqrt(s2 / (W * H) - mean * mean);
	print_message("  noise mean %.3f sd %.3f (want 0, 50), antithetic pair |sum| <= %d\n", mean, sd, maxsum);
	assert_true(fabs(mean) < 1.0);
	assert_true(fabs(sd / 50 - 1) < 0.02);
	assert_true(maxsum <= 1); /* rounding only */
	lc_image_free(&a);
	lc_image_free(&b);
	lc_image_free(&c);
	lc_canvas_free(&cv);
}

static void test_saturation_and_depth(void **state)
{
	(void)state;
	int W = 120, H = 80;
	lc_canvas cv;
	lc_image img8, img12;
	assert_int_equal(lc_canvas_init(&cv, W, H, NULL), 0);
	assert_int_equal(lc_image_alloc(&img8, W, H, 8, 0, NULL), 0);
	assert_int_equal(lc_image_alloc(&img12, W, H, 16, 4095, NULL), 0);
	lc_polyline pl = { 0 };
	lc_render_line(&pl, W, H, 60, 40, 0);
	lc_canvas_background(&cv, 20, 0, 0);
	lc_canvas_stripe(&cv, &pl, 3, 10000);
	lc_render_opts o = { .noise = 2, .seed = base_seed };
	assert_int_equal(lc_render_finish(&cv, &o, &img8, NULL), 0);
	assert_int_equal(lc_render_finish(&cv, &o, &img12, NULL), 0);
	assert_int_equal(lc_image_get(&img8, 10, 40), 255);
	assert_int_equal(lc_image_get(&img12, 10, 40), 4095);
	o.saturation = 200;
	assert_int_equal(lc_render_finish(&cv, &o, &img8, NULL), 0);
	int maxv = 0;
	for (int y = 0; y < H; y++)
		for (int x = 0; x < W; x++)
			maxv = lc_image_get(&img8, x, y) > maxv ? lc_image_get(&img8, x, y) : maxv;
	assert_int_equal(maxv, 200);
	/* a canvas of another size is refused */
	lc_image small;
	lc_diag dg = { { 0 } };
	assert_int_equal(lc_image_alloc(&small, 10, 10, 8, 0, NULL), 0);
	assert_int_equal(lc_render_finish(&cv, &o, &small, &dg), LC_EINVAL);
	assert_non_null(strstr(dg.msg, "does not match"));
	lc_image_free(&small);
	lc_polyline_free(&pl);
	lc_image_free(&img8);
	lc_image_free(&img12);
	lc_canvas_free(&cv);
}

/* Blur keeps the centre and widens the profile to sqrt(s^2 + b^2);
 * speckle multiplies the laser light with the given contrast. */
static void test_blur_and_speckle(void **state)
{
	(void)state;
	int W = 160, H = 120;
	lc_canvas cv;
	lc_image img;
	assert_int_equal(lc_canvas_init(&cv, W, H, NULL), 0);
	assert_int_equal(lc_image_alloc(&img, W, H, 16, 0, NULL), 0);
	lc_polyline pl = { 0 };
	lc_render_line(&pl, W, H, 80, 60.3, 0);
	lc_canvas_stripe(&cv, &pl, 2.0, 20000);
	lc_render_opts o = { .blur = 1.5 };
	assert_int_equal(lc_render_finish(&cv, &o, &img, NULL), 0);
	double m0 = 0, m1 = 0, m2 = 0;
	for (int y = 0; y < H; y++) {
		double v = lc_image_get(&img, 80, y);
		m0 += v;
		m1 += v * y;
		m2 += v * y * y;
	}
	double mu = m1 / m0, sd = sqrt(m2 / m0 - mu * mu);
	print_message("  blurred centre %.4f (60.3), sigma %.4f (2.5)\n", mu, sd);
	assert_true(fabs(mu - 60.3) < 2e-3);
	assert_true(fabs(sd - 2.5) < 5e-3);
	/* speckle: ratio to the noise-free stripe on the ridge */
	lc_image ref;
	assert_int_equal(lc_image_alloc(&ref, W, H, 16, 0, NULL), 0);
	lc_render_opts o0 = { 0 }, os = { .speckle = 0.2, .seed = base_seed };
	assert_int_equal(lc_render_finish(&cv, &o0, &ref, NULL), 0);
	assert_int_equal(lc_render_finish(&cv, &os, &img, NULL), 0);
	double s1 = 0, s2 = 0;
	int n = 0;
	for (int x = 0; x < W; x++)
		for (int y = 59; y <= 61; y++) {
			double r = (double)lc_image_get(&img, x, y) / lc_image_get(&ref, x, y);
			s1 += r;
			s2 += r * r;
			n++;
		}
	double mean = s1 / n, sdv = sqrt(s2 / n - mean * mean);
	print_message("  speckle factor mean %.3f sd %.3f (1, 0.2)\n", mean, sdv);
	assert_true(fabs(mean - 1) < 0.05);
	assert_true(fabs(sdv - 0.2) < 0.04);
	/* with grain: same contrast, neighbours correlated */
	lc_render_opts og = { .speckle = 0.2, .speckle_grain = 2.0, .seed = base_seed };
	assert_int_equal(lc_render_finish(&cv, &og, &img, NULL), 0);
	double c1 = 0, c0 = 0, q1 = 0, q2 = 0;
	n = 0;
	for (int y = 56; y <= 64; y++)
		for (int x = 0; x + 1 < W; x++) {
			double r0 = (double)lc_image_get(&img, x, y) / lc_image_get(&ref, x, y) - 1;
			double r1 = (double)lc_image_get(&img, x + 1, y) / lc_image_get(&ref, x + 1, y) - 1;
			c1 += r0 * r1;
			c0 += r0 * r0;
			q1 += r0;
			q2 += r0 * r0;
			n++;
		}
	double corr = c1 / c0, sdg = sqrt(q2 / n - (q1 / n) * (q1 / n));
	print_message("  grain 2 px: sd %.3f (0.2), neighbour correlation %.2f\n", sdg, corr);
	assert_true(fabs(sdg - 0.2) < 0.08); /* few independent grains per frame */
	assert_true(corr > 0.7);
	lc_image_free(&ref);
	lc_polyline_free(&pl);
	lc_image_free(&img);
	lc_canvas_free(&cv);
}

static void test_blob_and_occluder(void **state)
{
	(void)state;
	lc_canvas cv;
	assert_int_equal(lc_canvas_init(&cv, 64, 64, NULL), 0);
	lc_canvas_background(&cv, 10, 1, 0);
	assert_float_equal(cv.bg[32 * 64 + 32], 10, 1e-6);
	assert_float_equal(cv.bg[32 * 64 + 33], 11, 1e-6);
	lc_canvas_blob(&cv, 20, 20, 3, 100);
	assert_float_equal(cv.bg[20 * 64 + 20], 10 + (20 - 32) + 100, 1e-3);
	lc_polyline pl = { 0 };
	lc_render_line(&pl, 64, 64, 32, 40, 0);
	lc_canvas_stripe(&cv, &pl, 2, 50);
	lc_canvas_occlude(&cv, 30, 30, 40, 50, 5);
	assert_float_equal(cv.laser[40 * 64 + 35], 0, 0);
	assert_float_equal(cv.bg[40 * 64 + 35], 5, 0);
	assert_float_equal(cv.laser[40 * 64 + 45], 50, 1e-3);
	lc_canvas_clear(&cv);
	assert_float_equal(cv.laser[40 * 64 + 45], 0, 0);
	lc_polyline_free(&pl);
	lc_canvas_free(&cv);
}

/* RGB: channel c = ambient_rgb[c] bg + laser_rgb[c] laser, clipped per
 * channel; Bayer: the RGB render's samples in the pattern's places. */
static void test_colour(void **state)
{
	(void)state;
	const int W = 64, H = 48;
	lc_canvas cv;
	assert_int_equal(lc_canvas_init(&cv, W, H, NULL), 0);
	lc_polyline pl = { 0 };
	assert_int_equal(lc_render_line(&pl, W, H, 32, 24, 0), 0); /* along y = 24 */
	lc_canvas_background(&cv, 40, 0, 0);
	lc_canvas_stripe(&cv, &pl, 2.0, 400); /* green: 440 in G, clipped */
	lc_render_opts o = { .laser_rgb = { 0.25, 1, 0.35 }, .ambient_rgb = { 1, 0.9, 0.8 } };
	lc_image rgb, mos, ref = { 0 };
	assert_int_equal(lc_image_alloc_channels(&rgb, W, H, 3, 8, 0, NULL), 0);
	assert_int_equal(lc_render_finish(&cv, &o, &rgb, NULL), 0);
	/* far from the stripe: the ambient responses */
	assert_int_equal(lc_image_sample(&rgb, 10, 2, 0), 40);
	assert_int_equal(lc_image_sample(&rgb, 10, 2, 1), 36);
	assert_int_equal(lc_image_sample(&rgb, 10, 2, 2), 32);
	/* on it: G clips, R and B rise by their crosstalk (white-ish core) */
	assert_int_equal(lc_image_sample(&rgb, 10, 24, 1), 255);
	assert_int_equal(lc_image_sample(&rgb, 10, 24, 0), 140);
	assert_int_equal(lc_image_sample(&rgb, 10, 24, 2), 172);
	/* 3 px off the centre: exp(-9/8) of it */
	double g = 400 * exp(-9.0 / 8);
	assert_int_equal(lc_image_sample(&rgb, 10, 27, 0), (int)floor(40 + 0.25 * g + 0.5));
	for (int p = 0; p < 4; p++) {
		o.bayer = 1 + p;
		assert_int_equal(lc_image_alloc(&mos, W, H, 8, 0, NULL), 0);
		assert_int_equal(lc_render_finish(&cv, &o, &mos, NULL), 0);
		assert_int_equal(lc_image_mosaic(&rgb, (lc_bayer)p, &ref, NULL), 0);
		assert_memory_equal(mos.data, ref.data, (size_t)W * H);
		lc_image_free(&mos);
	}
	/* a mosaic is grey; a colour target is refused for it */
	lc_diag dg = { { 0 } };
	o.bayer = 1;
	assert_int_equal(lc_render_finish(&cv, &o, &rgb, &dg), LC_EINVAL);
	lc_image_free(&ref);
	lc_image_free(&rgb);
	lc_polyline_free(&pl);
	lc_canvas_free(&cv);
}

/* An edge adds its step on its left side; the surround dims outside a box. */
static void test_edge_and_surround(void **state)
{
	(void)state;
	lc_canvas cv;
	assert_int_equal(lc_canvas_init(&cv, 40, 30, NULL), 0);
	lc_canvas_background(&cv, 10, 0, 0);
	lc_canvas_edge(&cv, 20, 15, 0, 100, 0); /* along +x: left is y < 15 */
	assert_float_equal(cv.bg[5 * 40 + 3], 110, 1e-4);
	assert_float_equal(cv.bg[25 * 40 + 3], 10, 1e-4);
	lc_canvas_edge(&cv, 20, 15, 90, 50, 2.0); /* along +y: left is x > 20 */
	assert_float_equal(cv.bg[25 * 40 + 39], 60, 1e-3);
	assert_float_equal(cv.bg[25 * 40 + 20], 35, 1e-3); /* on the line: half the step */
	lc_canvas_surround(&cv, 0, 0, 9, 29, 0.5);
	assert_float_equal(cv.bg[25 * 40 + 39], 30, 1e-3);
	assert_float_equal(cv.bg[25 * 40 + 3], 10, 1e-4);
	lc_canvas_free(&cv);
}

/* Every realistic scene: the truth crosses the frame, the laser-off frame
 * has no stripe on the truth (the frames differ there by the laser), and in
 * RGB a green laser raises G more than R and B on the stripe. */
static void test_scenes(void **state)
{
	(void)state;
	const int W = 160, H = 120;
	lc_image img, off;
	assert_int_equal(lc_image_alloc_channels(&img, W, H, 3, 8, 0, NULL), 0);
	assert_int_equal(lc_image_alloc_channels(&off, W, H, 3, 8, 0, NULL), 0);
	lc_polyline truth = { 0 }, dis = { 0 };
	for (int k = 0; k < LC_SCENE_COUNT; k++) {
		lc_scene_spec sp = { .kind = k, .width = W, .height = H, .color = LC_LASER_GREEN, .angle = 20,
				     .sigma = 2, .amplitude = 100, .noise = 0, .ambient = 40 };
		lc_diag dg = { { 0 } };
		assert_int_equal(lc_render_scene(&sp, base_seed + (uint64_t)k, &img, &off, &truth, &dis, &dg), 0);
		double len = lc_polyline_length_in(&truth, 0, 0, W - 1, H - 1);
		assert_true(len > 0.8 * W);
		/* the laser's excess on the truth, away from the border */
		double dg_sum = 0, dr_sum = 0;
		int cnt = 0;
		for (int x = 20; x < W - 20; x += 4) {
			double best = INFINITY;
			int by = -1;
			for (int y = 0; y < H; y++) {
				double d = lc_polyline_distance(&truth, x, y, NULL);
				if (d < best) {
					best = d;
					by = y;
				}
			}
			if (best > 0.5)
				continue;
			dg_sum += lc_image_sample(&img, x, by, 1) - lc_image_sample(&off, x, by, 1);
			dr_sum += lc_image_sample(&img, x, by, 0) - lc_image_sample(&off, x, by, 0);
			cnt++;
		}
		print_message("  scene %-11s: truth %.0f px, distractor %zu points, mean laser excess G %.1f R %.1f\n",
			      lc_scene_name(k), len, dis.n, dg_sum / cnt, dr_sum / cnt);
		assert_true(cnt > 10);
		assert_true(dg_sum / cnt > 20);
		/* (on the white board G clips: its excess is smaller, still above R's) */
		assert_true(dg_sum > (k == LC_SCENE_WHITE_BOARD ? 1 : 2) * dr_sum);
	}
	lc_polyline_free(&truth);
	lc_polyline_free(&dis);
	lc_image_free(&img);
	lc_image_free(&off);
}

int main(void)
{
	base_seed = seed_from_env(clock_seed());
	printf("LC_SEED=%llu\n", (unsigned long long)base_seed);
	const struct CMUnitTest tests[] = {
		CASE("polyline distance, sign, clipped length; image-space line", test_polyline_geometry, NULL),
		CASE("noise-free pixels equal the profile: straight 37 deg sigma 2", test_exact_profile, (void *)&tc_straight),
		CASE("noise-free pixels equal the profile: straight 93 deg sigma 5.5", test_exact_profile, (void *)&tc_steep),
		CASE("noise-free pixels equal the profile: curved (camera, k1 -0.3)", test_exact_profile, (void *)&tc_curved),
		CASE("camera stripe: distorted image of the 3D line, agrees with projection", test_camera_line, NULL),
		CASE("additive noise: sigma, antithetic pairs, same seed same frame", test_noise, NULL),
		CASE("saturation, 8-bit and 12-bit maxval, size mismatch refused", test_saturation_and_depth, NULL),
		CASE("blur keeps the centre, widens to sqrt(s^2+b^2); speckle contrast", test_blur_and_speckle, NULL),
		CASE("background gradient, blob, occluder, clear", test_blob_and_occluder, NULL),
		CASE("colour: per-channel responses and clipping, Bayer mosaics of the RGB render", test_colour, NULL),
		CASE("straight edges and a dimmed surround", test_edge_and_surround, NULL),
		CASE("realistic scenes: truth across the frame, laser only in the laser-on frame", test_scenes, NULL),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
