/* Accuracy of the stripe detector against the Cramer-Rao bound.
 *
 * Matrix: angles 0-165 deg (step 15), profile sigma 1.5-6 px, amplitude/noise
 * 10-200, straight stripes rendered with exact ground truth into 16-bit
 * 320x240 frames (16 bit so that quantisation is negligible; it is still
 * included in the bound). Per cell, PAIRS antithetic pairs of frames (the
 * second frame of a pair has every noise draw negated): the mean signed
 * perpendicular error over a pair cancels the noise to first order, which is
 * what makes a bias of 0.01 px measurable with a few frames; the RMS counts a
 * pair as one independent sample. Points closer than 3 sigma to the image
 * border are left out of the statistics (their profile is cut).
 *
 * Bound: sigma_b = sqrt(2 c / sqrt(pi)) sigma_n / a per centre
 * (shared/notes/platform-facts.md). Requirements per cell: RMS <= 1.15 sigma_b,
 * |bias| < 0.01 px, no error beyond 2 px, >= 2 points per 3 px of stripe.
 * Seeds printed; LC_SEED=N replays a run. LASERCAL_SAN_QUICK=1 (check-san)
 * renders 1 pair per cell and 2 distractor frames per cell instead of 3, and
 * widens the two bounds by sqrt(3) to 1.26 and 0.017 px to match.
 *
 * The distractor matrix (issue 16, tests/unit/detect_matrix.h): the
 * realistic scenes (edges, board margins, lamp lines, reflections, white
 * boards, clipping, bends, stripes off the target) in every input mode, a
 * few 320x240 frames per cell with a fixed seed (LC_MATRIX_SEED replays
 * another; tools/bench/bench_detect_matrix runs the large one). Required:
 * clean scenes never ambiguous, never wrong, never missed; with a laser-off
 * frame, colour or a predicted band no wrong stripe and at most one miss per
 * mode; plain grey never silently wrong (ambiguous is allowed). */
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

#include "detect_matrix.h"
#include "test_util.h"

enum { W = 320, H = 240 };
/* frames per cell: fewer under the sanitizers (LASERCAL_SAN_QUICK=1, make check-san) */
static int PAIRS = 3, FRAMES = 3;
/* Bounds per cell on RMS/CRB and |bias|. One pair (the sanitizer pass)
 * spreads both measurements sqrt(3) times as wide as three pairs, so its
 * bounds widen alike: it looks for memory errors, the claims are make test's. */
static double RATIO_MAX = 1.15, BIAS_MAX = 0.01;
static const double angles[] = { 0, 15, 30, 45, 60, 75, 90, 105, 120, 135, 150, 165 };
static const double widths[] = { 1.5, 2.5, 4, 6 };
static const double snrs[] = { 10, 30, 100, 200 };
#define NA (sizeof angles / sizeof angles[0])
#define NW (sizeof widths / sizeof widths[0])
#define NS (sizeof snrs / sizeof snrs[0])

static uint64_t base_seed;

typedef struct cell_stats {
	double rms, crb, ratio, bias, density;
	long n, outliers;
	long frames, ambiguous; /* frames flagged ambiguous (clean frames: should be none) */
} cell_stats;

static void run_cell(lc_stripe_detector *det, lc_canvas *cv, lc_image *img, double angle,
		     double c, double snr, uint64_t seed, cell_stats *st)
{
	const double A = 2000, sn = A / snr;
	lc_polyline pl = { 0 };
	lc_stripe_result res = { 0 };
	lc_diag dg = { { 0 } };
	double sum_sq = 0, sum = 0, len = 0;
	long n = 0, nout = 0;
	double m = 3 * c;
	st->frames = st->ambiguous = 0;
	for (int p = 0; p < PAIRS; p++) {
		lc_render_rng r;
		lc_render_rng_seed(&r, seed + (uint64_t)p);
		double cx = W / 2.0 + 40 * (lc_render_rng_uniform(&r) - 0.5);
		double cy = H / 2.0 + 40 * (lc_render_rng_uniform(&r) - 0.5);
		assert_int_equal(lc_render_line(&pl, W, H, cx, cy, angle), 0);
		lc_canvas_clear(cv);
		lc_canvas_background(cv, 1000 + 4 * sn, 0, 0);
		lc_canvas_stripe(cv, &pl, c, A);
		for (int anti = 0; anti < 2; anti++) {
			lc_render_opts o = { .noise = sn, .seed = seed * 7919 + (uint64_t)p, .antithetic = anti };
			assert_int_equal(lc_render_finish(cv, &o, img, &dg), 0);
			assert_int_equal(lc_stripe_detect(det, img, NULL, &res, &dg), 0);
			st->frames++;
			st->ambiguous += res.ambiguous;
			len += 0.5 * lc_polyline_length_in(&pl, m, m, W - 1 - m, H - 1 - m);
			for (size_t i = 0; i < res.n; i++) {
				double u = res.pts[i].u, v = res.pts[i].v, e;
				lc_polyline_distance(&pl, u, v, &e);
				if (fabs(e) > 2)
					nout++;
				if (u < m || v < m || u > W - 1 - m || v > H - 1 - m)
					continue;
				sum_sq += 0.5 * e * e;
				sum += 0.5 * e;
				n++;
			}
		}
	}
	st->n = n / 2;
	st->outliers = nout;
	st->rms = n ? sqrt(2 * sum_sq / n) : INFINITY;
	st->bias = n ? 2 * sum / n : INFINITY;
	st->crb = sqrt(2 * c / sqrt(M_PI)) * sqrt(sn * sn + 1.0 / 12) / A;
	st->ratio = st->rms / st->crb;
	st->density = len > 0 ? (n / 2.0) / len : 0;
	lc_polyline_free(&pl);
	lc_stripe_result_free(&res);
}

static void test_matrix(void **state)
{
	(void)state;
	lc_stripe_detector *det = lc_stripe_detector_create();
	lc_canvas cv;
	lc_image img;
	assert_non_null(det);
	assert_int_equal(lc_canvas_init(&cv, W, H, NULL), 0);
	assert_int_equal(lc_image_alloc(&img, W, H, 16, 0, NULL), 0);
	double worst_ratio = 0, worst_bias = 0, min_density = INFINITY;
	long outliers = 0, cells = 0, failed = 0, frames = 0, ambiguous = 0;
	printf("# accuracy matrix, %dx%d 16-bit, %d antithetic pairs per cell, LC_SEED=%llu\n", W, H,
	       PAIRS, (unsigned long long)base_seed);
	printf("# angle  sigma  A/N     n   rms_px   crb_px  rms/crb   bias_px  outl  pts/px\n");
	for (size_t a = 0; a < NA; a++)
		for (size_t w = 0; w < NW; w++)
			for (size_t s = 0; s < NS; s++) {
				uint64_t seed = base_seed + 1000 * (uint64_t)cells;
				cell_stats st;
				run_cell(det, &cv, &img, angles[a], widths[w], snrs[s], seed, &st);
				int ok = st.ratio <= RATIO_MAX && fabs(st.bias) < BIAS_MAX && st.outliers == 0 &&
					 st.density >= 2.0 / 3.0;
				printf("%7.1f %6.2f %5.0f %5ld %8.5f %8.5f %8.3f %+9.5f %5ld %7.3f%s\n",
				       angles[a], widths[w], snrs[s], st.n, st.rms, st.crb, st.ratio, st.bias,
				       st.outliers, st.density, ok ? "" : "  <-- FAIL");
				worst_ratio = fmax(worst_ratio, st.ratio);
				worst_bias = fmax(worst_bias, fabs(st.bias));
				min_density = fmin(min_density, st.density);
				outliers += st.outliers;
				frames += st.frames;
				ambiguous += st.ambiguous;
				failed += !ok;
				cells++;
			}
	printf("# %ld cells: worst rms/crb %.3f, worst |bias| %.5f px, outliers %ld, min density %.3f pts/px, %ld failed\n",
	       cells, worst_ratio, worst_bias, outliers, min_density, failed);
	printf("# ambiguous (plain grey, no cue: rivals from 5 %% flagged) in %ld of %ld clean frames\n", ambiguous,
	       frames);
	fflush(stdout);
	lc_image_free(&img);
	lc_canvas_free(&cv);
	lc_stripe_detector_free(det);
	assert_true(worst_ratio <= RATIO_MAX);
	assert_true(worst_bias < BIAS_MAX);
	assert_int_equal(outliers, 0);
	assert_true(min_density >= 2.0 / 3.0);
	assert_true(ambiguous * 100 <= frames); /* rare: at most 1 % of clean frames */
}

static void test_distractor_matrix(void **state)
{
	(void)state;
	const char *e = getenv("LC_MATRIX_SEED");
	uint64_t seed = e && *e ? strtoull(e, NULL, 0) : 16;
	dm_ctx c;
	assert_int_equal(dm_init(&c, 320, 240), 0);
	printf("# distractor matrix, 320x240 8-bit, %d frames per cell, LC_MATRIX_SEED=%llu\n", FRAMES,
	       (unsigned long long)seed);
	dm_print_header(stdout);
	dm_cell tot[DM_MODES];
	memset(tot, 0, sizeof tot);
	long clean_bad = 0;
	double worst_rms = 0, worst_jpeg = 0;
	for (int k = 0; k < LC_SCENE_COUNT; k++)
		for (int m = 0; m < DM_MODES; m++) {
			dm_cell cell = { 0 };
			for (int t = 0; t < FRAMES; t++)
				assert_int_equal(dm_frame(&c, k, m, seed * 1000003 + (uint64_t)(k * 7919 + m * 104729 + t), t, &cell), 0);
			dm_print_cell(stdout, k, m, &cell);
			if (k == LC_SCENE_CLEAN) {
				clean_bad += cell.ambiguous + cell.wrong + cell.miss;
				continue;
			}
			tot[m].frames += cell.frames;
			tot[m].wrong += cell.wrong;
			tot[m].silent_wrong += cell.silent_wrong;
			tot[m].miss += cell.miss;
			tot[m].ambiguous += cell.ambiguous;
			if (cell.n && m == DM_JPEG)
				worst_jpeg = fmax(worst_jpeg, sqrt(cell.sq / (double)cell.n));
			else if (cell.n)
				worst_rms = fmax(worst_rms, sqrt(cell.sq / (double)cell.n));
		}
	for (int m = 0; m < DM_MODES; m++)
		printf("# %-10s distractor scenes: %ld frames, wrong %ld (silent %ld), miss %ld, ambiguous %ld\n",
		       dm_mode_names[m], tot[m].frames, tot[m].wrong, tot[m].silent_wrong, tot[m].miss, tot[m].ambiguous);
	printf("# clean scenes ambiguous, wrong or missed: %ld; worst rms where found %.4f px (jpeg %.4f px)\n",
	       clean_bad, worst_rms, worst_jpeg);
	fflush(stdout);
	dm_free(&c);
	assert_int_equal(clean_bad, 0);
	assert_int_equal(tot[DM_GREY].silent_wrong, 0);
	for (int m = DM_GREY_OFF; m < DM_MODES; m++) {
		assert_int_equal(tot[m].wrong, 0);
		assert_true(tot[m].miss <= 1);
	}
	assert_true(worst_rms < 0.35);
	assert_true(worst_jpeg < 0.5); /* JPEG's blocks and half-resolution chroma cost accuracy */
}

/* A wide red stripe, faint in grey, crossing a brighter lamp line (seed 99's
 * fourth wide-stripe frame of bench_detect_matrix): scanned by columns the
 * steep stripe is only a fragment, and its whole, seen by rows, must count
 * as the rival; the lamp line once won this frame silently. */
static void test_crossing_lamp_line(void **state)
{
	(void)state;
	dm_ctx c;
	assert_int_equal(dm_init(&c, 1280, 720), 0);
	c.sigma_scale = 3;
	const int k = LC_SCENE_LINE, m = DM_GREY, t = 3;
	dm_cell cell = { 0 };
	assert_int_equal(dm_frame(&c, k, m, 99ull * 1000003 + (uint64_t)(k * 7919 + m * 104729 + t), t, &cell), 0);
	dm_free(&c);
	printf("# wrong %ld, silent %ld, ambiguous %ld\n", cell.wrong, cell.silent_wrong, cell.ambiguous);
	assert_int_equal(cell.frames, 1);
	assert_int_equal(cell.silent_wrong, 0);
	assert_true(cell.found == 1 || cell.ambiguous == 1);
}

int main(void)
{
	base_seed = seed_from_env(clock_seed());
	const char *quick = getenv("LASERCAL_SAN_QUICK");
	if (quick && !strcmp(quick, "1"))
		PAIRS = 1, FRAMES = 2, RATIO_MAX = 1.26, BIAS_MAX = 0.017; /* 2: a green and a red laser per cell */
	printf("LC_SEED=%llu\n", (unsigned long long)base_seed);
	const struct CMUnitTest tests[] = {
		CASE("accuracy matrix: angles 0-165, sigma 1.5-6, A/N 10-200 within 1.15x CRB", test_matrix, NULL),
		CASE("distractor matrix: realistic scenes x grey/colour/Bayer, laser-off frame, band", test_distractor_matrix, NULL),
		CASE("a faint steep stripe crossing a brighter lamp line in grey: ambiguous, not silently wrong", test_crossing_lamp_line, NULL),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
