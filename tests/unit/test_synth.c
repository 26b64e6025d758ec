/* Unit tests of the synthetic generator (src/sim/synth.c): the rng, the known
 * cells and the stripe observations (the plan's poses: test_plan.c). Random cases print
 * their seed; LC_SEED=N replays one. */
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

#include <unistd.h>

#include "lasercal/dataset.h"
#include "lasercal/model.h"
#include "lasercal/synth.h"

#include "test_geometry.h"
#include "test_util.h"
#define DEG (M_PI / 180.0)

static uint64_t test_seed;

/* ---------------------------------------------------------------- rng --- */

static void test_rng_reference(void **state)
{
	/* first outputs >> 11, from an independent (Python) xoshiro256** +
	 * splitmix64; lc_rng_uniform is exactly that times 2^-53 */
	static const struct {
		uint64_t seed;
		double v[3];
	} cases[] = {
		{ 0, { 5415695640260286.0, 6735350249106120.0, 927921571702396.0 } },
		{ 42, { 755370490430936.0, 3413550631330343.0, 6125286505004179.0 } },
	};
	for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
		lc_rng r;
		lc_rng_seed(&r, cases[i].seed);
		for (int j = 0; j < 3; j++) {
			double u = lc_rng_uniform(&r) * 0x1.0p53;
			if (u != cases[i].v[j])
				fail_msg("seed %llu output %d: %.0f, expected %.0f",
					 (unsigned long long)cases[i].seed, j, u, cases[i].v[j]);
		}
	}
}

static void test_rng_statistics(void **state)
{
	lc_rng a, b;
	lc_rng_seed(&a, test_seed);
	lc_rng_seed(&b, test_seed);
	const int n = 400000;
	double sum = 0, sum2 = 0, sum4 = 0, umin = 1, umax = 0;
	for (int i = 0; i < n; i++) {
		double g = lc_rng_gauss(&a);
		if (g != lc_rng_gauss(&b))
			fail_msg("seed %llu: two generators with one seed diverged at %d",
				 (unsigned long long)test_seed, i);
		sum += g;
		sum2 += g * g;
		sum4 += g * g * g * g;
		double u = lc_rng_uniform(&a);
		(void)lc_rng_uniform(&b);
		if (u < umin)
			umin = u;
		if (u > umax)
			umax = u;
		assert_true(u >= 0 && u < 1);
	}
	double mean = sum / n, var = sum2 / n - mean * mean, kurt = sum4 / n;
	print_message("    seed %llu: mean %.4f var %.4f E[g^4] %.3f, uniform in [%.2g, 1 - %.2g]\n",
		      (unsigned long long)test_seed, mean, var, kurt, umin, 1 - umax);
	/* 400000 samples: sd of the mean 0.0016, of the variance 0.0022 */
	assert_true(fabs(mean) < 0.01);
	assert_true(fabs(var - 1) < 0.015);
	assert_true(fabs(kurt - 3) < 0.1);
	/* another seed gives another stream */
	lc_rng c;
	lc_rng_seed(&c, test_seed + 1);
	lc_rng_seed(&a, test_seed);
	int same = 0;
	for (int i = 0; i < 100; i++)
		same += lc_rng_uniform(&a) == lc_rng_uniform(&c);
	assert_true(same < 3);
}

/* -------------------------------------------------------------- cells --- */

static void test_cell_names(void **state)
{
	lc_cell c;
	int n = 0;
	for (; lc_synth_cell_names[n]; n++)
		assert_int_equal(lc_synth_cell(lc_synth_cell_names[n], &c), 0);
	assert_int_equal(n, 2);
	assert_int_equal(lc_synth_cell("paper-simulation", &c), LC_EINVAL);
	assert_int_equal(lc_synth_cell("", &c), LC_EINVAL);
	assert_int_equal(lc_synth_cell(NULL, &c), LC_EINVAL);
}

static void test_cell_paper_sim(void **state)
{
	lc_cell c;
	assert_int_equal(lc_synth_cell("paper-sim", &c), 0);
	assert_int_equal(c.camera.width, 640);
	assert_int_equal(c.camera.height, 480);
	assert_true(c.camera.fu == 1000 && c.camera.fv == 1000 && c.camera.skew == 0);
	assert_true(c.camera.u0 == 320 && c.camera.v0 == 240);
	assert_true(c.camera.k1 == 0 && c.camera.k2 == 0 && c.camera.p1 == 0 && c.camera.p2 == 0);
	double zyx[3];
	lc_rot_to_zyx_deg(c.camera_in_base.R, zyx);
	assert_true(fabs(zyx[0] + 90) < 1e-9 && fabs(zyx[1] + 10) < 1e-9 && fabs(zyx[2] + 170) < 1e-9);
	assert_true(c.camera_in_base.t[0] == 510 && c.camera_in_base.t[1] == 151 &&
		    c.camera_in_base.t[2] == 430);
	assert_true(c.laser_a[0] == 8.73 && c.laser_a[1] == 17.48 && c.laser_a[2] == 43.65);
	assert_int_equal(c.n_planes, 3);
	assert_true(c.plane_a[1][0] == 152.41 && c.plane_a[2][2] == 29.80);
	/* the brief: the axis meets the planes ~420, 250 and 360 mm out */
	const double expect[3] = { 420, 250, 360 };
	for (int p = 0; p < 3; p++) {
		double z = axis_depth(&c, p);
		print_message("    paper-sim plane %d: %.1f mm in front of the camera\n", p, z);
		assert_true(fabs(z - expect[p]) < 15);
	}
}

static void test_cell_paper_real(void **state)
{
	lc_cell c;
	assert_int_equal(lc_synth_cell("paper-real", &c), 0);
	assert_int_equal(c.camera.width, 1280);
	assert_int_equal(c.camera.height, 1024);
	assert_true(c.camera.u0 == 548 && c.camera.v0 == 470);
	assert_true(c.camera.k1 == 0.5104 && c.camera.p2 == -0.0431 && c.camera.skew == -0.0287);
	double zyx[3];
	lc_rot_to_zyx_deg(c.camera_in_base.R, zyx);
	assert_true(fabs(zyx[0] - 152.73) < 1e-9 && fabs(zyx[1] + 21.41) < 1e-9 &&
		    fabs(zyx[2] + 152.88) < 1e-9);
	/* every plane in front of the camera, seen at a usable incidence */
	for (int p = 0; p < c.n_planes; p++) {
		double n[3], d;
		lc_plane_from_a(c.plane_a[p], n, &d);
		const double *R = c.camera_in_base.R;
		double ax[3] = { R[2], R[5], R[8] };
		double inc = acos(fabs(lc_vec3_dot(n, ax))) / DEG;
		double z = axis_depth(&c, p);
		print_message("    paper-real plane %d: %.1f mm in front, incidence %.1f deg\n", p, z, inc);
		assert_true(z > 100 && z < 1000);
		assert_true(inc < 60);
	}
	/* plane poses 10-17 deg apart, as in the paper's experiment */
	for (int i = 0; i < c.n_planes; i++)
		for (int j = i + 1; j < c.n_planes; j++) {
			double ni[3], nj[3], d;
			lc_plane_from_a(c.plane_a[i], ni, &d);
			lc_plane_from_a(c.plane_a[j], nj, &d);
			double ang = acos(lc_vec3_dot(ni, nj)) / DEG;
			print_message("    paper-real planes %d-%d: %.2f deg apart\n", i, j, ang);
			assert_true(ang > 9.5 && ang < 18);
		}
	/* the distortion is invertible across the whole image: a pixel grid
	 * comes back through undistort -> distort */
	for (int i = 0; i <= 32; i++)
		for (int j = 0; j <= 32; j++) {
			double u = 1279.0 * i / 32, v = 1023.0 * j / 32, xu[2], uv[2];
			lc_camera_undistort(&c.camera, u, v, xu);
			assert_int_equal(lc_camera_distort(&c.camera, xu, uv), 0);
			assert_true(hypot(uv[0] - u, uv[1] - v) < 1e-9);
		}
}

/* ------------------------------------------------------------ observe --- */

static void plan_default(const char *cell, lc_cell *c, lc_synth_set *d)
{
	lc_diag diag = { "" };
	assert_int_equal(lc_synth_cell(cell, c), 0);
	int rc = lc_synth_plan(c, NULL, d, &diag);
	if (rc)
		fail_msg("plan %s: %s", cell, diag.msg);
}

/* Zero noise: true pose = commanded, every point exactly on the projected
 * stripe, inside the margin, the ends on the margin, spacing even. */
static void test_observe_exact(void **state)
{
	const char *cell = *state;
	lc_cell c;
	lc_synth_set d;
	plan_default(cell, &c, &d);
	const size_t n = d.n;
	lc_synth_noise zero = { 0, 0, 0 };
	lc_diag diag = { "" };
	const int L = 60;
	assert_int_equal(lc_synth_observe(&c, &d, L, &zero, test_seed, &diag), 0);
	double W = c.camera.width - 1, H = c.camera.height - 1, m = LC_VIEW_MARGIN_PX;
	double worst = 0, spread = 0, len_min = INFINITY, len_max = 0;
	for (size_t i = 0; i < n; i++) {
		const lc_sample *x = &d.samples[i];
		const lc_rigid *tr = &d.truth[i];
		assert_memory_equal(tr->R, x->hand.R, sizeof x->hand.R);
		assert_memory_equal(tr->t, x->hand.t, sizeof x->hand.t);
		assert_int_equal(x->n_points, L);
		assert_int_equal(x->has_points, 1);
		double dmin = INFINITY, dmax = 0, len = 0;
		for (int j = 0; j < L; j++) {
			const double *uv = &x->points[2 * j];
			double e = px_off_stripe(&c, x->plane, tr->R, tr->t, uv);
			worst = fmax(worst, e);
			if (!(uv[0] >= m - 1e-9 && uv[0] <= W - m + 1e-9 && uv[1] >= m - 1e-9 &&
			      uv[1] <= H - m + 1e-9))
				fail_msg("sample %zu point %d (%.3f, %.3f) outside the margin", i, j,
					 uv[0], uv[1]);
			if (j > 0) {
				double dd = hypot(uv[0] - uv[-2], uv[1] - uv[-1]);
				dmin = fmin(dmin, dd);
				dmax = fmax(dmax, dd);
				len += dd;
			}
		}
		spread = fmax(spread, dmax / dmin);
		len_min = fmin(len_min, len);
		len_max = fmax(len_max, len);
		/* the visible segment is used to its ends */
		for (int end = 0; end < 2; end++) {
			const double *uv = &x->points[end ? 2 * (L - 1) : 0];
			double b = fmin(fmin(uv[0] - m, W - m - uv[0]), fmin(uv[1] - m, H - m - uv[1]));
			if (fabs(b) > 1e-6)
				fail_msg("sample %zu: stripe end %d is %.3g px inside the margin", i, end, b);
		}
	}
	print_message("    %s: %zu stripes of %d points, %.0f-%.0f px long; worst distance from the "
		      "projected stripe %.3g px; spacing max/min %.4f\n",
		      cell, n, L, len_min, len_max, worst, spread);
	assert_true(worst < 1e-9);
	assert_true(spread < 1.02);
	lc_synth_free(&d);
}

/* Same seed, same data (bit for bit); another seed, other data. */
static void test_observe_deterministic(void **state)
{
	lc_cell c;
	lc_synth_set a, b;
	plan_default("paper-real", &c, &a);
	plan_default("paper-real", &c, &b);
	lc_synth_noise noise = { 1, 1, 0.05 };
	lc_diag diag = { "" };
	assert_int_equal(lc_synth_observe(&c, &a, 40, &noise, test_seed, &diag), 0);
	assert_int_equal(lc_synth_observe(&c, &b, 40, &noise, test_seed, &diag), 0);
	for (size_t i = 0; i < a.n; i++) {
		const lc_sample *x = &a.samples[i], *y = &b.samples[i];
		assert_memory_equal(a.truth[i].R, b.truth[i].R, sizeof a.truth[i].R);
		assert_memory_equal(a.truth[i].t, b.truth[i].t, sizeof a.truth[i].t);
		assert_int_equal(x->n_points, y->n_points);
		assert_memory_equal(x->points, y->points, sizeof *x->points * 2 * x->n_points);
	}
	/* observing again replaces the points (no leak, same count) */
	assert_int_equal(lc_synth_observe(&c, &b, 40, &noise, test_seed + 1, &diag), 0);
	int same = 0;
	for (size_t i = 0; i < a.n; i++)
		same += memcmp(a.samples[i].points, b.samples[i].points,
			       sizeof *a.samples[i].points * 2 * a.samples[i].n_points) == 0;
	assert_int_equal(same, 0);
	lc_synth_free(&a);
	lc_synth_free(&b);
}

/* The noise has the requested size: image noise per axis, hand position per
 * axis, hand rotation from three N(0, sigma) angles (angle^2 ~ 3 sigma^2). */
static void test_observe_noise_levels(void **state)
{
	lc_cell c;
	lc_synth_set da, db;
	plan_default("paper-sim", &c, &da);
	plan_default("paper-sim", &c, &db);
	const lc_sample *a = da.samples, *b = db.samples;
	const lc_rigid *tb = db.truth;
	const size_t na = da.n, nb = db.n;
	lc_diag diag = { "" };
	lc_synth_noise clean = { 0, 0, 0 }, img = { 0.7, 0, 0 }, hand = { 0, 1.0, 0.05 };
	assert_int_equal(lc_synth_observe(&c, &da, 60, &clean, test_seed, &diag), 0);
	assert_int_equal(lc_synth_observe(&c, &db, 60, &img, test_seed, &diag), 0);
	/* with the same seed and no pose error the difference is the image noise */
	double s2 = 0, s1 = 0;
	size_t k = 0;
	for (size_t i = 0; i < na; i++)
		for (size_t j = 0; j < 2 * a[i].n_points; j++) {
			double d = b[i].points[j] - a[i].points[j];
			s1 += d;
			s2 += d * d;
			k++;
		}
	double sd = sqrt(s2 / k - (s1 / k) * (s1 / k));
	print_message("    image noise: sd %.4f px over %zu values (asked 0.7)\n", sd, k);
	assert_true(fabs(sd - 0.7) < 0.03);

	assert_int_equal(lc_synth_observe(&c, &db, 60, &hand, test_seed, &diag), 0);
	double t2 = 0, a2 = 0, off = 0;
	for (size_t i = 0; i < nb; i++) {
		for (int j = 0; j < 3; j++)
			t2 += pow(tb[i].t[j] - b[i].hand.t[j], 2);
		double dR[9], Rt[9];
		for (int r = 0; r < 3; r++)
			for (int q = 0; q < 3; q++)
				Rt[3 * r + q] = b[i].hand.R[3 * q + r];
		lc_mat3_mul(Rt, tb[i].R, dR);
		double ang = acos(fmin(1, (dR[0] + dR[4] + dR[8] - 1) / 2)) / DEG;
		a2 += ang * ang;
		assert_true(lc_rot_orthonormality_error(tb[i].R) < 1e-12);
		/* recorded poses stay commanded: identical to the clean plan's */
		assert_memory_equal(b[i].hand.R, a[i].hand.R, sizeof b[i].hand.R);
		assert_memory_equal(b[i].hand.t, a[i].hand.t, sizeof b[i].hand.t);
		for (size_t j = 0; j < b[i].n_points; j++)
			off = fmax(off, px_off_stripe(&c, b[i].plane, tb[i].R, tb[i].t, &b[i].points[2 * j]));
	}
	double sd_t = sqrt(t2 / (3 * nb)), sd_a = sqrt(a2 / (3 * nb));
	print_message("    hand noise over %zu poses: position sd %.3f mm (asked 1), rotation "
		      "sd %.4f deg per axis (asked 0.05); points on the true stripe to %.2g px\n",
		      nb, sd_t, sd_a, off);
	/* 270 and 90*3 values: a 25 % band is > 4 sd wide */
	assert_true(fabs(sd_t - 1) < 0.25);
	assert_true(fabs(sd_a - 0.05) < 0.0125);
	assert_true(off < 1e-9);
	lc_synth_free(&da);
	lc_synth_free(&db);
}

static void test_observe_bad_args(void **state)
{
	lc_cell c;
	lc_synth_set d;
	plan_default("paper-sim", &c, &d);
	lc_sample *s = d.samples;
	lc_diag diag = { "" };
	lc_synth_noise neg = { -1, 0, 0 };
	assert_int_equal(lc_synth_observe(&c, &d, 0, NULL, 1, &diag), LC_EINVAL);
	assert_int_equal(lc_synth_observe(&c, &d, 10, &neg, 1, &diag), LC_EINVAL);
	s[3].plane = 7;
	assert_int_equal(lc_synth_observe(&c, &d, 10, NULL, 1, &diag), LC_EINVAL);
	print_message("    %s\n", diag.msg);
	assert_non_null(strstr(diag.msg, "sample 3"));
	s[3].plane = 0;
	/* NULL noise means none; one point per stripe is its middle */
	assert_int_equal(lc_synth_observe(&c, &d, 1, NULL, 1, &diag), 0);
	assert_int_equal(s[0].n_points, 1);
	lc_synth_free(&d);
	assert_null(d.samples);
	assert_int_equal(d.n, 0);
	lc_synth_free(NULL);
}

/* A plan the planner refuses leaves the synthetic set empty, whatever it held. */
static void test_plan_refused(void **state)
{
	lc_cell c;
	assert_int_equal(lc_synth_cell("paper-sim", &c), 0);
	plane_behind_camera(&c, 1);
	lc_sample junk;
	lc_synth_set d = { &junk, NULL, 7 };
	lc_diag diag = { "" };
	assert_int_equal(lc_synth_plan(&c, NULL, &d, &diag), LC_EDEGENERATE);
	assert_non_null(strstr(diag.msg, "plane 1"));
	assert_null(d.samples);
	assert_null(d.truth);
	assert_int_equal(d.n, 0);
}

/* What lasercal-synth writes reads back bit for bit through the dataset
 * contract (and passes the reader's checks: orthonormal hand_R, one rotation
 * per group). */
static void test_dataset_round_trip(void **state)
{
	lc_cell c;
	lc_synth_set set;
	plan_default("paper-real", &c, &set);
	const lc_sample *s = set.samples;
	const size_t n = set.n;
	lc_synth_noise noise = { 1, 1, 0.05 };
	lc_diag diag = { "" };
	assert_int_equal(lc_synth_observe(&c, &set, 25, &noise, test_seed, &diag), 0);
	const char *tmp = getenv("TMPDIR");
	char dir[512];
	snprintf(dir, sizeof dir, "%s/test_synth.XXXXXX", tmp && *tmp ? tmp : "/tmp");
	assert_non_null(mkdtemp(dir));
	if (lc_synth_write_dataset(dir, &c, s, n, &diag) < 0)
		fail_msg("write: %s", diag.msg);
	lc_dataset ds;
	if (lc_dataset_load(dir, &ds, &diag) < 0)
		fail_msg("load %s: %s", dir, diag.msg);
	assert_int_equal(ds.n_samples, n);
	assert_int_equal(ds.image_width, 1280);
	assert_int_equal(ds.image_height, 1024);
	for (size_t i = 0; i < n; i++) {
		const lc_sample *d = &ds.samples[i];
		assert_int_equal(d->plane, s[i].plane);
		assert_int_equal(d->group, s[i].group);
		assert_int_equal(d->direction, s[i].direction);
		assert_int_equal(d->step, s[i].step);
		assert_memory_equal(d->hand.R, s[i].hand.R, sizeof d->hand.R);
		assert_memory_equal(d->hand.t, s[i].hand.t, sizeof d->hand.t);
		assert_int_equal(d->n_points, s[i].n_points);
		assert_memory_equal(d->points, s[i].points, sizeof *d->points * 2 * d->n_points);
	}
	lc_dataset_free(&ds);
	char path[600];
	snprintf(path, sizeof path, "%s/dataset.yaml", dir);
	unlink(path);
	snprintf(path, sizeof path, "%s/frames", dir);
	rmdir(path);
	rmdir(dir);
	lc_synth_free(&set);
}

int main(void)
{
	test_seed = seed_from_env(clock_seed());
	printf("test_synth: seed %llu (set LC_SEED to replay)\n", (unsigned long long)test_seed);
	const struct CMUnitTest tests[] = {
		CASE("rng: reference outputs", test_rng_reference, NULL),
		CASE("rng: determinism and Gaussian moments", test_rng_statistics, NULL),
		CASE("cells: names", test_cell_names, NULL),
		CASE("cells: paper-sim as in Section IV-A", test_cell_paper_sim, NULL),
		CASE("cells: paper-real planes in view, 10-17 deg apart, distortion invertible",
		     test_cell_paper_real, NULL),
		CASE("observe: paper-sim, zero noise is exact", test_observe_exact, (void *)"paper-sim"),
		CASE("observe: paper-real, zero noise is exact", test_observe_exact, (void *)"paper-real"),
		CASE("observe: deterministic in the seed", test_observe_deterministic, NULL),
		CASE("observe: noise levels as asked", test_observe_noise_levels, NULL),
		CASE("observe: bad arguments", test_observe_bad_args, NULL),
		CASE("plan: a refused plan leaves the set empty", test_plan_refused, NULL),
		CASE("dataset: written and loaded back bit for bit", test_dataset_round_trip, NULL),
	};
	return cmocka_run_group_tests_name("synth", tests, NULL, NULL);
}
