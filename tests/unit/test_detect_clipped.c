/* Wide clipped stripes in colour (issue 16): on a bright white board the
 * laser's channel has little headroom, and a wide stripe clips over tens of
 * pixels, its flanks rising by the headroom only. In RGB with --laser-color
 * the stripe is found along its length with its centre on the truth; a
 * wide saturated white edge or bar (a bright board margin, a clipped lamp),
 * whose laser signal rises to the clip level and stays there, is not
 * reported as a stripe. Table-driven; LC_SEED=N replays the noise. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "lasercal/image.h"
#include "lasercal/render.h"
#include "lasercal/stripe.h"

#include "test_util.h"

static uint64_t base_seed;

enum { W = 480, H = 360 };

static const double green_rgb[3] = { 0.25, 1, 0.35 }, red_rgb[3] = { 1, 0.12, 0.08 };
/* the room light slightly warm, as in the distractor matrix */
static const double warm[3] = { 1.1, 1, 0.85 };

typedef struct stripe_case {
	const char *what;
	int color;        /* LC_LASER_GREEN or LC_LASER_RED */
	double board;     /* the board's level in its brightest channel, DN */
	double sigma, amp, angle;
	int with_off;     /* a laser-off frame given */
	double rms_max;   /* bound on the centres' RMS distance from the truth, px */
} stripe_case;

/* The board's brightest channel (red, under the warm light) at 215-224 DN
 * as auto exposure leaves it: the laser's channel keeps 40-56 DN of
 * headroom under a 110 DN laser, and its core clips over 2.5-3 sigma
 * (15-25 px). Bounds: the flanks carry the centre, each flank sample a
 * fraction of the laser's amplitude; 3-4 x the measured RMS. */
static const stripe_case stripes[] = {
	{ "green, sigma 7, board 224", LC_LASER_GREEN, 224, 7, 110, 12, 0, 0.35 },
	{ "green, sigma 9, board 219, 70 deg", LC_LASER_GREEN, 219, 9, 110, 70, 0, 0.4 },
	{ "red, sigma 6, board 215, 150 deg", LC_LASER_RED, 215, 6, 110, 150, 0, 0.35 },
	{ "green, sigma 8, board 219, laser-off frame", LC_LASER_GREEN, 219, 8, 110, 30, 1, 0.5 },
};

/* Render the scene (canvas) in RGB with the laser's responses and the warm
 * light; the laser-off frame is the same without the laser layer. */
static void render_rgb(const lc_canvas *cv, int color, uint64_t seed, lc_image *img, lc_image *off)
{
	lc_render_opts o = { .noise = 2.5, .seed = seed };
	for (int k = 0; k < 3; k++) {
		o.laser_rgb[k] = color == LC_LASER_RED ? red_rgb[k] : green_rgb[k];
		o.ambient_rgb[k] = warm[k];
	}
	assert_int_equal(lc_image_alloc_channels(img, W, H, 3, 8, 0, NULL), 0);
	assert_int_equal(lc_render_finish(cv, &o, img, NULL), 0);
	if (off) {
		lc_canvas bgonly;
		assert_int_equal(lc_canvas_init(&bgonly, W, H, NULL), 0);
		for (size_t i = 0; i < (size_t)W * H; i++)
			bgonly.bg[i] = cv->bg[i];
		o.seed = seed + 1;
		assert_int_equal(lc_image_alloc_channels(off, W, H, 3, 8, 0, NULL), 0);
		assert_int_equal(lc_render_finish(&bgonly, &o, off, NULL), 0);
		lc_canvas_free(&bgonly);
	}
}

static void test_wide_clipped_stripe(void **state)
{
	(void)state;
	for (size_t c = 0; c < sizeof stripes / sizeof stripes[0]; c++) {
		const stripe_case *sc = &stripes[c];
		lc_canvas cv;
		assert_int_equal(lc_canvas_init(&cv, W, H, NULL), 0);
		lc_canvas_background(&cv, sc->board / warm[0], 0, 0); /* red, the warm light's brightest, at `board` */
		lc_polyline pl = { 0 };
		assert_int_equal(lc_render_line(&pl, W, H, W / 2 + 7.3, H / 2 - 4.6, sc->angle), 0);
		lc_canvas_stripe(&cv, &pl, sc->sigma, sc->amp);
		lc_image img = { 0 }, off = { 0 };
		render_rgb(&cv, sc->color, base_seed + c, &img, sc->with_off ? &off : NULL);
		/* the laser's channel clips on the truth, and over more than 2 sigma */
		int lc = sc->color - 1;
		double nx = -sin(sc->angle * M_PI / 180), ny = cos(sc->angle * M_PI / 180);
		int clipped = 0;
		for (int t = -40; t <= 40; t++) {
			int x = (int)lround(W / 2 + 7.3 + t * nx), y = (int)lround(H / 2 - 4.6 + t * ny);
			clipped += lc_image_sample(&img, x, y, lc) == 255;
		}
		lc_stripe_opts o;
		lc_stripe_opts_default(&o);
		o.laser_color = sc->color;
		o.background = sc->with_off ? &off : NULL;
		lc_stripe_result res = { 0 };
		lc_diag dg = { { 0 } };
		assert_int_equal(lc_stripe_detect_once(&img, &o, &res, &dg), 0);
		long on = 0, far = 0;
		double sq = 0, sum = 0;
		for (size_t i = 0; i < res.n; i++) {
			double s, d = lc_polyline_distance(&pl, res.pts[i].u, res.pts[i].v, &s);
			if (d > 2) {
				far++;
				continue;
			}
			on++;
			sq += s * s;
			sum += s;
		}
		double m = 3 * sc->sigma;
		double len = lc_polyline_length_in(&pl, m, m, W - 1 - m, H - 1 - m);
		double rms = on ? sqrt(sq / on) : INFINITY, bias = on ? sum / on : INFINITY;
		print_message("  %s: clipped %d px across, n %zu far %ld coverage %.2f rms %.3f bias %+.3f amb %d\n",
			      sc->what, clipped, res.n, far, on / len, rms, bias, res.ambiguous);
		assert_true(clipped > 2 * sc->sigma);
		assert_int_equal(far, 0);
		assert_true(on >= 0.6 * len);
		assert_true(rms < sc->rms_max);
		assert_true(fabs(bias) < 0.5 * sc->rms_max);
		assert_false(res.ambiguous);
		lc_stripe_result_free(&res);
		lc_image_free(&img);
		lc_image_free(&off);
		lc_polyline_free(&pl);
		lc_canvas_free(&cv);
	}
}

typedef struct white_case {
	const char *what;
	double width;     /* 0: a single edge (bright on one side); else a bar this wide, px */
	double blur, angle;
	int color;
} white_case;

/* White light far over the clip: the laser's channel clips with the others
 * over the bright side, and under the warm light its contrast 2 L - O1 - O2
 * rises to the clip level across the blurred transition and stays there. */
static const white_case whites[] = {
	{ "saturated edge, blur 4, green laser", 0, 4, 20, LC_LASER_GREEN },
	{ "saturated edge, blur 8, red laser", 0, 8, 100, LC_LASER_RED },
	{ "saturated bar 30 px, blur 4, green laser", 30, 4, 35, LC_LASER_GREEN },
	{ "saturated bar 20 px, blur 6, red laser", 20, 6, 160, LC_LASER_RED },
	{ "saturated bar 50 px, blur 3, green laser", 50, 3, 80, LC_LASER_GREEN },
};

static void test_wide_saturated_white(void **state)
{
	(void)state;
	for (size_t c = 0; c < sizeof whites / sizeof whites[0]; c++) {
		const white_case *wc = &whites[c];
		lc_canvas cv;
		assert_int_equal(lc_canvas_init(&cv, W, H, NULL), 0);
		lc_canvas_background(&cv, 120, 0, 0);
		double a = wc->angle * M_PI / 180, nx = -sin(a), ny = cos(a);
		double cx = W / 2 + 3.3, cy = H / 2 + 1.7;
		lc_canvas_edge(&cv, cx, cy, wc->angle, 400, wc->blur);
		if (wc->width > 0) /* the bar's far side: the step taken back */
			lc_canvas_edge(&cv, cx - wc->width * nx, cy - wc->width * ny, wc->angle, -400, wc->blur);
		lc_image img = { 0 };
		render_rgb(&cv, wc->color, base_seed + 100 + c, &img, NULL);
		lc_stripe_opts o;
		lc_stripe_opts_default(&o);
		o.laser_color = wc->color;
		lc_stripe_result res = { 0 };
		lc_diag dg = { { 0 } };
		assert_int_equal(lc_stripe_detect_once(&img, &o, &res, &dg), 0);
		print_message("  %s: %zu centres, ambiguous %d, %zu fits rejected\n", wc->what, res.n, res.ambiguous,
			      res.rejected);
		assert_int_equal(res.n, 0);
		lc_stripe_result_free(&res);
		lc_image_free(&img);
		lc_canvas_free(&cv);
	}
}

int main(void)
{
	base_seed = seed_from_env(clock_seed());
	printf("LC_SEED=%llu\n", (unsigned long long)base_seed);
	const struct CMUnitTest tests[] = {
		CASE("a wide stripe clipped on a bright board, in RGB: found, centre on the truth",
		     test_wide_clipped_stripe, NULL),
		CASE("a wide saturated white edge or bar is not a stripe", test_wide_saturated_white, NULL),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
