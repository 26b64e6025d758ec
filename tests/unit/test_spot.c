/* The laser spot detector (src/detect/spot.c) on rendered spots with exact
 * ground truth (lc_canvas_spot).
 *
 * Accuracy: per table row, TRIALS frames (64x64, 16-bit unless the row says
 * otherwise, the spot at a random subpixel position) with Gaussian noise; the
 * RMS centre error over u and v against the Cramer-Rao bound of the model the
 * detector fits (lc_spot_model: background, amplitude, centre, the ellipse's
 * inverse covariance), computed here for every trial from the Fisher
 * information J^T J / sigma^2 of the model's Jacobian over the frame's
 * pixels at the true parameters (the unclipped ones for a saturated spot;
 * sigma^2 includes quantisation's 1/12). Required: RMS <= 1.15 x the bound
 * and |bias| <= 3 sd of the mean + 0.005 px per axis. Rows: round spots of
 * sigma 1-5 px at A/N 10-100, an elliptical one, one 2.5 px from the image
 * edge (its window cut), one whose core clips (8-bit, 3x the clip level:
 * fitted on the unclipped pixels only, so the centre is not biased).
 * Cases: noise-only frames give no spot; two equal spots are ambiguous (and
 * the one reported is one of them); a spot with a faint second one is not;
 * a stripe is no spot; a green spot in an RGB frame with white room light and
 * a white glint is found, with and without its laser-off frame.
 * Seeds printed; LC_SEED=N replays a run. LASERCAL_SAN_QUICK=1 (check-san):
 * 100 trials per row instead of 400, the ratio bound widened to 1.25 (the
 * RMS of 200 samples spreads twice as wide as of 800). LC_SPOT_TRIALS=N
 * runs N trials per row (the numbers in doc/detection.md). */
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
#include "lasercal/spot.h"
#include "lasercal/stripe.h"

#include "test_util.h"

static int TRIALS = 400;
static double RATIO_MAX = 1.15;
static uint64_t base_seed;

typedef struct accuracy_row {
	const char *what;
	int size, bits;
	double sx, sy, angle; /* px, deg */
	double snr;           /* amplitude / noise */
	double edge;          /* > 0: the centre this far from the left edge (px) */
	double clip;          /* > 0: amplitude / (clip level - ambient): a clipped core (8-bit) */
} accuracy_row;

static const accuracy_row rows[] = {
	{ "round, sigma 1.0, A/N 20", 64, 16, 1.0, 1.0, 0, 20, 0, 0 },
	{ "round, sigma 1.5, A/N 10", 64, 16, 1.5, 1.5, 0, 10, 0, 0 },
	{ "round, sigma 2.5, A/N 50", 64, 16, 2.5, 2.5, 0, 50, 0, 0 },
	{ "round, sigma 5, A/N 30", 64, 16, 5.0, 5.0, 0, 30, 0, 0 },
	{ "round, sigma 2, A/N 100", 64, 16, 2.0, 2.0, 0, 100, 0, 0 },
	{ "elliptical 3 x 1.5 px at 30 deg, A/N 20", 64, 16, 3.0, 1.5, 30, 20, 0, 0 },
	{ "near the edge: 2.5 px from it, sigma 2, A/N 30", 64, 16, 2.0, 2.0, 0, 30, 2.5, 0 },
	{ "saturated: 8-bit, core 3x the clip level, sigma 2.5", 64, 8, 2.5, 2.5, 0, 0, 0, 3 },
};
#define NROWS (sizeof rows / sizeof rows[0])

/* Invert the 7 x 7 SPD matrix F (Gauss-Jordan; no pivoting needed). */
static int invert7(const double *F, double *inv)
{
	enum { N = LC_SPOT_NPARAM };
	double a[N][2 * N];
	for (int i = 0; i < N; i++)
		for (int j = 0; j < 2 * N; j++)
			a[i][j] = j < N ? F[i * N + j] : (j - N == i);
	for (int c = 0; c < N; c++) {
		int p = c;
		for (int r = c + 1; r < N; r++)
			if (fabs(a[r][c]) > fabs(a[p][c]))
				p = r;
		if (!(fabs(a[p][c]) > 0))
			return -1;
		for (int j = 0; j < 2 * N; j++) {
			double t = a[c][j];
			a[c][j] = a[p][j];
			a[p][j] = t;
		}
		double d = a[c][c];
		for (int j = 0; j < 2 * N; j++)
			a[c][j] /= d;
		for (int r = 0; r < N; r++) {
			if (r == c)
				continue;
			double m = a[r][c];
			for (int j = 0; j < 2 * N; j++)
				a[r][j] -= m * a[c][j];
		}
	}
	for (int i = 0; i < N; i++)
		for (int j = 0; j < N; j++)
			inv[i * N + j] = a[i][N + j];
	return 0;
}

/* The Cramer-Rao bounds of u and v for parameters par in a W x H frame with
 * pixel noise sigma: (J^T J / sigma^2)^-1 over the pixels whose noise-free
 * value is below clip (0: all). */
static void crb(const double *par, int W, int H, double sigma, double clip, double *cu, double *cv)
{
	enum { N = LC_SPOT_NPARAM };
	double F[N * N] = { 0 }, g[N], inv[N * N];
	double w = 1 / (sigma * sigma);
	for (int y = 0; y < H; y++)
		for (int x = 0; x < W; x++) {
			double f = lc_spot_model(par, x, y, g);
			if (clip > 0 && f >= clip)
				continue;
			if (!(g[LC_SPOT_A] > 1e-15)) { /* far from the spot only the background is seen */
				F[0] += w;
				continue;
			}
			for (int a = 0; a < N; a++)
				for (int b = 0; b <= a; b++)
					F[a * N + b] += g[a] * g[b] * w;
		}
	for (int a = 0; a < N; a++)
		for (int b = a + 1; b < N; b++)
			F[a * N + b] = F[b * N + a];
	assert_int_equal(invert7(F, inv), 0);
	*cu = sqrt(inv[LC_SPOT_U * N + LC_SPOT_U]);
	*cv = sqrt(inv[LC_SPOT_V * N + LC_SPOT_V]);
}

static void test_accuracy(void **state)
{
	(void)state;
	printf("# %d trials per row, LC_SEED=%llu\n", TRIALS, (unsigned long long)base_seed);
	printf("# %-52s %8s %8s %7s %9s %9s %6s\n", "row", "rms px", "crb px", "ratio", "bias u", "bias v",
	       "found");
	int bad = 0;
	for (size_t ri = 0; ri < NROWS; ri++) {
		const accuracy_row *row = &rows[ri];
		int W = row->size, H = row->size;
		double ambient = row->bits == 16 ? 1000 : 20, A, noise, clip = 0;
		if (row->clip > 0) {
			noise = 3;
			clip = 255;
			A = row->clip * (clip - ambient);
		} else {
			A = 2000;
			noise = A / row->snr;
		}
		double sig_eff = sqrt(noise * noise + 1.0 / 12);
		lc_canvas cv;
		lc_image img = { 0 };
		lc_diag dg = { { 0 } };
		assert_int_equal(lc_canvas_init(&cv, W, H, &dg), 0);
		assert_int_equal(lc_image_alloc(&img, W, H, row->bits, 0, &dg), 0);
		lc_render_rng rng;
		lc_render_rng_seed(&rng, base_seed + 7919 * ri);
		double se = 0, sc = 0, su = 0, sv = 0, su2 = 0, sv2 = 0;
		int found = 0;
		for (int t = 0; t < TRIALS; t++) {
			double u = row->edge > 0 ? row->edge + lc_render_rng_uniform(&rng) - 0.5
						 : W / 2.0 + 8 * (lc_render_rng_uniform(&rng) - 0.5);
			double v = H / 2.0 + 8 * (lc_render_rng_uniform(&rng) - 0.5);
			lc_canvas_clear(&cv);
			lc_canvas_background(&cv, ambient, 0, 0);
			lc_canvas_spot(&cv, u, v, row->sx, row->sy, row->angle, A);
			lc_render_opts ro = { .noise = noise, .seed = base_seed ^ (ri << 40) ^ (uint64_t)t * 0x9e3779b97f4a7c15ULL };
			assert_int_equal(lc_render_finish(&cv, &ro, &img, &dg), 0);
			lc_spot_result res;
			assert_int_equal(lc_spot_detect(&img, NULL, &res, &dg), 0);
			if (!res.found || res.ambiguous)
				continue;
			found++;
			double par[LC_SPOT_NPARAM], cu, cvv;
			lc_spot_params(u, v, row->sx, row->sy, row->angle, A, ambient, par);
			crb(par, W, H, sig_eff, clip, &cu, &cvv);
			double eu = res.u - u, ev = res.v - v;
			se += eu * eu + ev * ev;
			sc += cu * cu + cvv * cvv;
			su += eu;
			sv += ev;
			su2 += eu * eu;
			sv2 += ev * ev;
		}
		lc_canvas_free(&cv);
		lc_image_free(&img);
		double n = found > 0 ? found : 1;
		double rms = sqrt(se / (2 * n)), bound = sqrt(sc / (2 * n)), ratio = rms / bound;
		double bu = su / n, bv = sv / n;
		double lim_u = 3 * sqrt(su2 / n) / sqrt(n) + 0.005, lim_v = 3 * sqrt(sv2 / n) / sqrt(n) + 0.005;
		int ok = found == TRIALS && ratio <= RATIO_MAX && fabs(bu) <= lim_u && fabs(bv) <= lim_v;
		printf("  %-52s %8.4f %8.4f %7.3f %+9.4f %+9.4f %3d/%d%s\n", row->what, rms, bound, ratio, bu, bv,
		       found, TRIALS, ok ? "" : "  <- FAIL");
		bad += !ok;
	}
	assert_int_equal(bad, 0);
}

/* Render one frame: spots (u, v, sigma, amplitude) over ambient with noise. */
static void render_spots(lc_image *img, int W, int H, const double (*s)[4], int n, double ambient, double noise,
			 uint64_t seed)
{
	lc_canvas cv;
	lc_diag dg = { { 0 } };
	assert_int_equal(lc_canvas_init(&cv, W, H, &dg), 0);
	lc_canvas_background(&cv, ambient, 0.05, -0.03);
	for (int k = 0; k < n; k++)
		lc_canvas_spot(&cv, s[k][0], s[k][1], s[k][2], s[k][2], 0, s[k][3]);
	assert_int_equal(lc_image_alloc(img, W, H, 8, 0, &dg), 0);
	lc_render_opts ro = { .noise = noise, .seed = seed };
	assert_int_equal(lc_render_finish(&cv, &ro, img, &dg), 0);
	lc_canvas_free(&cv);
}

static void test_no_spot(void **state)
{
	(void)state;
	for (int t = 0; t < 10; t++) {
		lc_image img = { 0 };
		render_spots(&img, 320, 240, NULL, 0, 40, 1 + t, base_seed + t);
		lc_spot_result res;
		lc_diag dg = { { 0 } };
		assert_int_equal(lc_spot_detect(&img, NULL, &res, &dg), 0);
		if (res.found)
			printf("noise %d DN: a spot at %.2f %.2f, strength %.1f\n", 1 + t, res.u, res.v, res.strength);
		assert_false(res.found);
		assert_false(res.ambiguous);
		lc_image_free(&img);
	}
}

static void test_two_spots(void **state)
{
	(void)state;
	static const struct {
		const char *what;
		double second; /* its amplitude / the first's */
		int ambiguous;
	} cases[] = {
		{ "two equal spots: ambiguous", 1.0, 1 },
		{ "a second spot at 70 %: ambiguous", 0.7, 1 },
		{ "a faint second spot (20 %): not ambiguous", 0.2, 0 },
	};
	for (size_t c = 0; c < sizeof cases / sizeof cases[0]; c++) {
		const double s[2][4] = { { 100.3, 120.6, 2.0, 150 }, { 210.7, 90.2, 2.0, 150 * cases[c].second } };
		lc_image img = { 0 };
		render_spots(&img, 320, 240, s, 2, 30, 3, base_seed + 100 + c);
		lc_spot_result res;
		lc_diag dg = { { 0 } };
		assert_int_equal(lc_spot_detect(&img, NULL, &res, &dg), 0);
		printf("%s: found %d ambiguous %d at %.3f %.3f rival %.2f%s%s\n", cases[c].what, res.found, res.ambiguous,
		       res.u, res.v, res.rival, res.why[0] ? ": " : "", res.why);
		assert_true(res.found);
		assert_int_equal(res.ambiguous, cases[c].ambiguous);
		double d0 = hypot(res.u - s[0][0], res.v - s[0][1]), d1 = hypot(res.u - s[1][0], res.v - s[1][1]);
		assert_true(fmin(d0, d1) < 0.1);
		if (!cases[c].ambiguous)
			assert_true(d0 < 0.1); /* the bright one */
		lc_image_free(&img);
	}
}

static void test_stripe_is_no_spot(void **state)
{
	(void)state;
	lc_canvas cv;
	lc_image img = { 0 };
	lc_polyline pl = { 0 };
	lc_diag dg = { { 0 } };
	assert_int_equal(lc_canvas_init(&cv, 320, 240, &dg), 0);
	lc_canvas_background(&cv, 30, 0, 0);
	assert_int_equal(lc_render_line(&pl, 320, 240, 160, 120, 20), 0);
	lc_canvas_stripe(&cv, &pl, 2.0, 150);
	assert_int_equal(lc_image_alloc(&img, 320, 240, 8, 0, &dg), 0);
	lc_render_opts ro = { .noise = 3, .seed = base_seed + 200 };
	assert_int_equal(lc_render_finish(&cv, &ro, &img, &dg), 0);
	lc_spot_result res;
	assert_int_equal(lc_spot_detect(&img, NULL, &res, &dg), 0);
	printf("a stripe: found %d ambiguous %d: %s\n", res.found, res.ambiguous, res.why);
	assert_true(!res.found || res.ambiguous);
	lc_polyline_free(&pl);
	lc_canvas_free(&cv);
	lc_image_free(&img);
}

/* A green laser's spot in an RGB frame under white room light with a white
 * glint brighter than the spot in the channels' sum, with and without the
 * laser-off frame: found, on the spot (A/N about 30 in 2 G - R - B). */
static void test_colour(void **state)
{
	(void)state;
	lc_canvas cv;
	lc_image img = { 0 }, off = { 0 };
	lc_diag dg = { { 0 } };
	assert_int_equal(lc_canvas_init(&cv, 320, 240, &dg), 0);
	lc_canvas_background(&cv, 90, 0.2, 0.1);
	lc_canvas_blob(&cv, 250, 60, 2.5, 140); /* white light: the ambient layer */
	lc_render_opts ro = { .noise = 2, .seed = base_seed + 300, .laser_rgb = { 0.25, 1, 0.35 } };
	assert_int_equal(lc_image_alloc_channels(&off, 320, 240, 3, 8, 0, &dg), 0);
	assert_int_equal(lc_image_alloc_channels(&img, 320, 240, 3, 8, 0, &dg), 0);
	assert_int_equal(lc_render_finish(&cv, &ro, &off, &dg), 0);
	lc_canvas_spot(&cv, 140.35, 101.8, 2.2, 2.2, 0, 150);
	ro.seed++;
	assert_int_equal(lc_render_finish(&cv, &ro, &img, &dg), 0);
	for (int with_off = 0; with_off < 2; with_off++) {
		lc_spot_opts o;
		lc_spot_opts_default(&o);
		o.laser_color = LC_LASER_GREEN;
		o.background = with_off ? &off : NULL;
		lc_spot_result res;
		assert_int_equal(lc_spot_detect(&img, &o, &res, &dg), 0);
		printf("green spot, RGB%s: found %d ambiguous %d at %.3f %.3f width %.3f strength %.1f\n",
		       with_off ? " + laser-off frame" : "", res.found, res.ambiguous, res.u, res.v, res.width,
		       res.strength);
		assert_true(res.found && !res.ambiguous);
		assert_true(hypot(res.u - 140.35, res.v - 101.8) < 0.15);
		assert_true(fabs(res.width - 2.2) < 0.2);
	}
	/* the same frame as white light (the channels' sum): the glint (3 x 140 DN
	 * against the spot's 1.6 x 150) is the spot found; the laser's colour is
	 * what tells them apart */
	lc_spot_result res;
	assert_int_equal(lc_spot_detect(&img, NULL, &res, &dg), 0);
	printf("as white: found %d ambiguous %d at %.3f %.3f%s%s\n", res.found, res.ambiguous, res.u, res.v,
	       res.why[0] ? ": " : "", res.why);
	assert_true(res.found && hypot(res.u - 250, res.v - 60) < 0.5);
	lc_canvas_free(&cv);
	lc_image_free(&img);
	lc_image_free(&off);
}

int main(void)
{
	base_seed = seed_from_env(clock_seed());
	const char *quick = getenv("LASERCAL_SAN_QUICK");
	if (quick && !strcmp(quick, "1"))
		TRIALS = 100, RATIO_MAX = 1.25;
	const char *trials = getenv("LC_SPOT_TRIALS"); /* more, to measure the ratios (doc/detection.md) */
	if (trials && atoi(trials) > 0)
		TRIALS = atoi(trials);
	printf("LC_SEED=%llu\n", (unsigned long long)base_seed);
	const struct CMUnitTest tests[] = {
		CASE("accuracy: sigma 1-5, A/N 10-100, elliptical, edge, clipped core within 1.15x CRB", test_accuracy, NULL),
		CASE("noise only: no spot", test_no_spot, NULL),
		CASE("two spots: ambiguous when comparable", test_two_spots, NULL),
		CASE("a stripe is no spot", test_stripe_is_no_spot, NULL),
		CASE("a green spot in RGB, with and without the laser-off frame", test_colour, NULL),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
