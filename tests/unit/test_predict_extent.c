/* A stripe that leaves its working plane is cut at the plane's edge (issue
 * 16): cell.working_planes[i].extent in the config, the prediction cut where
 * the stripe's 3D line leaves it (lc_stripe_predict_within), and the
 * detector, given that prediction, returns no centres on the "floor" the
 * stripe continues onto (bent by 6 deg there, as bright) while the uncut
 * prediction lets the floor's first part in. LC_SEED=N replays the noise. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "lasercal/config.h"
#include "lasercal/log.h"
#include "lasercal/plan.h"
#include "lasercal/render.h"
#include "lasercal/stripe.h"

#include "test_util.h"

static uint64_t seed;

/* Centres on the floor's side of the cut at (cx, cy), the plane's stripe
 * running along (dx, dy) towards it: signed distance past the cut > 3 px. */
static size_t beyond(const lc_stripe_result *res, double cx, double cy, double dx, double dy, double *far)
{
	size_t k = 0;
	*far = 0;
	for (size_t i = 0; i < res->n; i++) {
		double t = (res->pts[i].u - cx) * dx + (res->pts[i].v - cy) * dy;
		if (t > 3)
			k++;
		if (t > *far)
			*far = t;
	}
	return k;
}

static void test_cut_at_plane_edge(void **state)
{
	(void)state;
	lc_config cfg;
	lc_diag dg = { { 0 } };
	assert_int_equal(lc_config_load_builtin(&cfg, &dg), 0);
	lc_plan plan;
	assert_int_equal(lc_plan_build(&cfg, &plan, &dg), 0);
	const lc_cell *cell = &cfg.nominal;
	const lc_sample *p = &plan.poses[0];
	int W = cell->camera.width, H = cell->camera.height;

	/* the plane ends in the middle of the visible stripe: a box bounding its
	 * surface whose face there crosses the stripe's line */
	double vp[3], vd[3], vs[2], chord;
	assert_int_equal(lc_stripe_visible_segment(cell, p->plane, p->hand.R, p->hand.t, 0, vp, vd, vs, &chord), 0);
	double sm = 0.5 * (vs[0] + vs[1]);
	double xm[3] = { vp[0] + sm * vd[0], vp[1] + sm * vd[1], vp[2] + sm * vd[2] };
	int ax = 0;
	for (int k = 1; k < 3; k++)
		if (fabs(vd[k]) > fabs(vd[ax]))
			ax = k;
	lc_plane_extent ext = { .set = 1 };
	for (int k = 0; k < 3; k++) {
		ext.min[k] = xm[k] - 5000;
		ext.max[k] = xm[k] + 5000;
	}
	/* the plane is on the side of decreasing s */
	if (vd[ax] > 0)
		ext.max[ax] = xm[ax];
	else
		ext.min[ax] = xm[ax];
	double cut[2], before[2];
	double xb[3] = { xm[0] - 40 * vd[0], xm[1] - 40 * vd[1], xm[2] - 40 * vd[2] };
	assert_int_equal(lc_project_base_point(cell, xm, cut), 0);
	assert_int_equal(lc_project_base_point(cell, xb, before), 0);
	double dx = cut[0] - before[0], dy = cut[1] - before[1], l = hypot(dx, dy);
	dx /= l;
	dy /= l;

	double *uv = NULL, *full = NULL;
	size_t n = 0, nf = 0;
	assert_int_equal(lc_stripe_predict_within(cell, p->plane, &p->hand, &ext, &uv, &n, &dg), 0);
	assert_int_equal(lc_stripe_predict_within(cell, p->plane, &p->hand, NULL, &full, &nf, &dg), 0);
	assert_true(n >= 2 && nf >= 2);
	/* one end of the cut prediction is the plane's edge, and it stays on the plane's side */
	double e0 = hypot(uv[0] - cut[0], uv[1] - cut[1]);
	double e1 = hypot(uv[2 * n - 2] - cut[0], uv[2 * n - 1] - cut[1]);
	print_message("  the cut prediction ends %.2f px from the plane's edge (%zu points; uncut %zu)\n",
		      e0 < e1 ? e0 : e1, n, nf);
	assert_true((e0 < e1 ? e0 : e1) < 1.0);
	for (size_t i = 0; i < n; i++)
		assert_true((uv[2 * i] - cut[0]) * dx + (uv[2 * i + 1] - cut[1]) * dy < 1.0);
	/* an unset extent is no cut */
	lc_plane_extent none = { 0 };
	double *uv2 = NULL;
	size_t n2 = 0;
	assert_int_equal(lc_stripe_predict_within(cell, p->plane, &p->hand, &none, &uv2, &n2, &dg), 0);
	assert_int_equal(n2, nf);
	free(uv2);

	/* the frame: the stripe on the plane up to its edge, then on the floor
	 * 6 deg away, as bright */
	lc_canvas cv;
	assert_int_equal(lc_canvas_init(&cv, W, H, &dg), 0);
	lc_canvas_background(&cv, 30, 0, 0);
	lc_polyline on = { 0 }, floor_pl = { 0 };
	for (size_t i = 0; i < n; i++)
		assert_int_equal(lc_polyline_push(&on, uv[2 * i], uv[2 * i + 1]), 0);
	double a = atan2(dy, dx) + 6 * M_PI / 180;
	assert_int_equal(lc_polyline_push(&floor_pl, cut[0], cut[1]), 0);
	assert_int_equal(lc_polyline_push(&floor_pl, cut[0] + 2000 * cos(a), cut[1] + 2000 * sin(a)), 0);
	lc_canvas_stripe(&cv, &on, 1.8, 120);
	lc_canvas_stripe(&cv, &floor_pl, 1.8, 120);
	lc_image img;
	assert_int_equal(lc_image_alloc(&img, W, H, 8, 0, &dg), 0);
	lc_render_opts ro = { .noise = 2, .seed = seed };
	assert_int_equal(lc_render_finish(&cv, &ro, &img, &dg), 0);

	lc_stripe_detector *det = lc_stripe_detector_create();
	lc_stripe_result res = { 0 };
	lc_stripe_opts o;
	double far;
	/* uncut: the floor's first part is in the band and returned with the stripe */
	lc_stripe_opts_default(&o);
	o.predict = full;
	o.predict_n = nf;
	o.predict_halfwidth = 25;
	assert_int_equal(lc_stripe_detect(det, &img, &o, &res, &dg), 0);
	size_t k = beyond(&res, cut[0], cut[1], dx, dy, &far);
	print_message("  uncut prediction: %zu centres, %zu on the floor (up to %.1f px past the edge)\n", res.n, k, far);
	assert_true(k >= 10);
	/* cut at the plane's edge: none on the floor, the plane's part found */
	o.predict = uv;
	o.predict_n = n;
	assert_int_equal(lc_stripe_detect(det, &img, &o, &res, &dg), 0);
	k = beyond(&res, cut[0], cut[1], dx, dy, &far);
	double len = lc_polyline_length_in(&on, 0, 0, W - 1, H - 1);
	print_message("  cut prediction: %zu centres, %zu on the floor; the plane's part %.0f px long\n", res.n, k, len);
	assert_int_equal(k, 0);
	assert_true((double)res.n >= 0.5 * len);
	for (size_t i = 0; i < res.n; i++)
		assert_true(lc_polyline_distance(&on, res.pts[i].u, res.pts[i].v, NULL) < 2.0);

	lc_stripe_result_free(&res);
	lc_stripe_detector_free(det);
	lc_image_free(&img);
	lc_polyline_free(&on);
	lc_polyline_free(&floor_pl);
	lc_canvas_free(&cv);
	free(uv);
	free(full);
	lc_plan_free(&plan);
	lc_config_free(&cfg);
}

/* cell.working_planes[i].extent in the config. */
static void test_config_extent(void **state)
{
	(void)state;
	const char *t = lc_config_builtin_yaml;
	const char *pl = strstr(t, "    - a: [45.0, 35.0, -160.0]");
	assert_non_null(pl);
	const char *eol = strchr(pl, '\n');
	static const struct {
		const char *extent;
		int ok;
	} cases[] = {
		{ "      extent: {min: [0, -100, -500], max: [900, 400, -100]}\n", 1 },
		{ "", 1 },
		{ "      extent: {min: [0, -100, -500], max: [900, -200, -100]}\n", 0 },
		{ "      extent: {min: [0, 0, 0]}\n", 0 },
		{ "      extent: {min: [0, 0, 0], max: [1, 1, 1], mid: [0, 0, 0]}\n", 0 },
	};
	for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
		size_t n = strlen(t) + 128;
		char *text = malloc(n);
		snprintf(text, n, "%.*s\n%s%s", (int)(eol - t), t, cases[i].extent, eol + 1);
		lc_config cfg;
		lc_diag dg = { { 0 } };
		int rc = lc_config_load_buffer("test.yaml", text, strlen(text), &cfg, &dg);
		if (cases[i].ok) {
			if (rc != 0)
				fail_msg("case %zu: %s", i, dg.msg);
			assert_int_equal(cfg.plane_extent[0].set, cases[i].extent[0] != 0);
			assert_int_equal(cfg.plane_extent[1].set, 0);
			if (cfg.plane_extent[0].set)
				assert_true(cfg.plane_extent[0].min[0] == 0 && cfg.plane_extent[0].max[2] == -100);
			lc_config_free(&cfg);
		} else {
			assert_int_equal(rc, LC_EINVAL);
			assert_non_null(strstr(dg.msg, "cell.working_planes[0].extent"));
		}
		free(text);
	}
}

int main(void)
{
	seed = seed_from_env(clock_seed());
	printf("LC_SEED=%llu\n", (unsigned long long)seed);
	lc_log_level = LC_LOG_ERR;
	const struct CMUnitTest tests[] = {
		CASE("cell.working_planes[i].extent", test_config_extent, NULL),
		CASE("a stripe that leaves the working plane is cut at the plane's edge", test_cut_at_plane_edge, NULL),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
