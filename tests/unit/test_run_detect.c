/* What the run loop asks of the detector (issue 16), through recorded frames
 * (the files camera) and the simulated robot on the built-in cell:
 * camera.laser_color is used (a white lamp brighter than the green laser
 * does not win), the laser-off frame is captured and kept, colour frames are
 * recorded as PPM, the band around the stripe the nominal cell predicts for
 * each pose keeps a second green stripe outside it out, an ambiguous frame
 * (two comparable stripes in the band) is captured again (twice, the
 * built-in cell's capture_retries) and then skipped
 * with a warning naming the kept frame; without the band the distant stripe
 * makes the poses ambiguous. LC_SEED=N replays the noise. */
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
#include <sys/stat.h>
#include <unistd.h>

#include "lasercal/config.h"
#include "lasercal/dataset.h"
#include "lasercal/log.h"
#include "lasercal/plan.h"
#include "lasercal/render.h"
#include "lasercal/run.h"
#include "lasercal/stripe.h"

#include "test_util.h"

enum { POSES = 6 };

static uint64_t base_seed;
static char tmpdir[256];

/* The built-in cell's text with its camera section replaced by `camera`. */
static char *config_text(const char *camera)
{
	const char *t = lc_config_builtin_yaml;
	const char *c = strstr(t, "\ncamera:\n"), *r = strstr(t, "\nrobot:\n");
	assert_non_null(c);
	assert_non_null(r);
	size_t n = strlen(t) + strlen(camera) + 16;
	char *out = malloc(n);
	snprintf(out, n, "%.*s\n%s%s", (int)(c - t), t, camera, r);
	/* the laser-off frame per pose */
	char *lo = strstr(out, "laser_off_frame: false");
	assert_non_null(lo);
	memcpy(lo, "laser_off_frame: true ", 22);
	return out;
}

/* The true stripe of a pose: the nominal cell's prediction (the frames are
 * made for it); `shift` px along the image normal of its middle segment. */
static void stripe_of(const lc_cell *cell, const lc_sample *p, double shift, lc_polyline *pl)
{
	double *uv;
	size_t n;
	assert_int_equal(lc_stripe_predict(cell, p->plane, &p->hand, &uv, &n, NULL), 0);
	assert_true(n >= 2);
	size_t m = n / 2;
	double dx = uv[2 * m] - uv[2 * m - 2], dy = uv[2 * m + 1] - uv[2 * m - 1], l = hypot(dx, dy);
	pl->n = 0;
	for (size_t i = 0; i < n; i++)
		assert_int_equal(lc_polyline_push(pl, uv[2 * i] - shift * dy / l, uv[2 * i + 1] + shift * dx / l), 0);
	free(uv);
}

/* One laser-on frame: the true stripe (green), optionally a second green
 * stripe `other` px away, and a white lamp line twice as bright across the
 * frame; its laser-off frame: the lamp alone. Written as NAME.ppm. */
static void write_frames(const lc_cell *cell, const lc_sample *p, double other, int *seq, const char *dir)
{
	int W = cell->camera.width, H = cell->camera.height;
	lc_canvas cv;
	assert_int_equal(lc_canvas_init(&cv, W, H, NULL), 0);
	lc_polyline pl = { 0 }, lamp = { 0 };
	lc_canvas_background(&cv, 35, 0, 0);
	stripe_of(cell, p, 0, &pl);
	lc_canvas_stripe(&cv, &pl, 1.8, 110);
	if (other != 0) {
		stripe_of(cell, p, other, &pl);
		lc_canvas_stripe(&cv, &pl, 1.8, 105);
	}
	lc_canvas tmp;
	assert_int_equal(lc_canvas_init(&tmp, W, H, NULL), 0);
	assert_int_equal(lc_render_line(&lamp, W, H, W * 0.5, H * 0.5, 75 + 10 * p->plane), 0);
	lc_canvas_stripe(&tmp, &lamp, 2.5, 220);
	for (size_t i = 0; i < (size_t)W * H; i++)
		cv.bg[i] += tmp.laser[i];
	lc_image img;
	assert_int_equal(lc_image_alloc_channels(&img, W, H, 3, 8, 0, NULL), 0);
	for (int off = 0; off < 2; off++) {
		lc_render_opts o = { .noise = 2, .seed = base_seed + (uint64_t)*seq, .laser_rgb = { 0.25, 1, 0.35 } };
		if (off)
			memset(cv.laser, 0, (size_t)W * H * sizeof(float));
		assert_int_equal(lc_render_finish(&cv, &o, &img, NULL), 0);
		char path[600];
		snprintf(path, sizeof path, "%s/f%03d.ppm", dir, (*seq)++);
		assert_int_equal(lc_image_write_pnm(path, &img, NULL), 0);
	}
	lc_image_free(&img);
	lc_polyline_free(&pl);
	lc_polyline_free(&lamp);
	lc_canvas_free(&tmp);
	lc_canvas_free(&cv);
}

/* Run the first POSES poses of the built-in plan with recorded frames;
 * stderr (the warnings) into log. */
static int run_frames(const char *camera, int pipeline, const lc_plan *sub, lc_run_outcome *out, const char *root,
		      char *log, size_t loglen)
{
	char *text = config_text(camera);
	lc_config cfg;
	lc_diag dg = { { 0 } };
	if (lc_config_load_buffer("test.yaml", text, strlen(text), &cfg, &dg) < 0)
		fail_msg("config: %s", dg.msg);
	free(text);
	cfg.plan.pipeline = pipeline;
	lc_run_options opt;
	lc_run_options_default(&opt);
	opt.dataset_root = root;
	opt.plan = sub;
	opt.record_only = 1;
	opt.write_report = 0;
	char lp[600];
	snprintf(lp, sizeof lp, "%s/stderr", tmpdir);
	fflush(stderr);
	int se = dup(2), fe = open(lp, O_WRONLY | O_CREAT | O_TRUNC, 0600);
	dup2(fe, 2);
	memset(out, 0, sizeof *out);
	int rc = lc_run_calibration(&cfg, &opt, NULL, out, &dg);
	fflush(stderr);
	dup2(se, 2);
	close(se);
	close(fe);
	FILE *f = fopen(lp, "r");
	size_t k = fread(log, 1, loglen - 1, f);
	log[k] = 0;
	fclose(f);
	if (rc != 0)
		print_message("  run: %d %s\n", rc, dg.msg);
	lc_config_free(&cfg);
	return rc;
}

static void test_run_band_colour_ambiguity(void **state)
{
	(void)state;
	lc_config cfg;
	lc_diag dg = { { 0 } };
	assert_int_equal(lc_config_load_builtin(&cfg, &dg), 0);
	/* the scenes below are laid out for the design order's first poses (a
	 * start pose and the first direction's steps), not the run's shorter one */
	cfg.plan.order_travel = 0;
	lc_plan plan;
	assert_int_equal(lc_plan_build(&cfg, &plan, &dg), 0);
	assert_true(plan.n >= POSES);
	lc_plan sub = plan;
	sub.n = POSES;
	/* run A (band 60 px): a second stripe 130 px away everywhere, and at
	 * pose 1 another one 25 px away (inside the band), both captures */
	char dir_a[600], dir_b[600];
	snprintf(dir_a, sizeof dir_a, "%s/frames_a", tmpdir);
	snprintf(dir_b, sizeof dir_b, "%s/frames_b", tmpdir);
	mkdir(dir_a, 0755);
	mkdir(dir_b, 0755);
	int seq = 0;
	for (int i = 0; i < POSES; i++)
		for (int c = 0; c < (i == 1 ? 3 : 1); c++)
			write_frames(&cfg.nominal, &plan.poses[i], i == 1 ? 25 : 130, &seq, dir_a);
	/* run B (no band): the same scenes, each pose captured three times */
	seq = 0;
	for (int i = 0; i < POSES; i++)
		for (int c = 0; c < 3; c++)
			write_frames(&cfg.nominal, &plan.poses[i], i == 1 ? 25 : 130, &seq, dir_b);

	static char log[1 << 16];
	char cam[1400], root[600];
	lc_run_outcome out;
	snprintf(cam, sizeof cam,
		 "camera:\n  driver: files\n  laser_color: green\n  search_band_px: 60\n  options:\n    dir: %s\n", dir_a);
	snprintf(root, sizeof root, "%s/run_a", tmpdir);
	assert_int_equal(run_frames(cam, 0, &sub, &out, root, log, sizeof log), 0);
	print_message("  band 60 px: %zu recorded, %zu skipped; log:\n%s", out.poses_recorded, out.poses_skipped, log);
	assert_int_equal(out.poses_recorded, POSES - 1);
	assert_int_equal(out.poses_skipped, 1);
	assert_non_null(strstr(log, "pose 1: ambiguous stripe ("));
	assert_non_null(strstr(log, "capturing again (1 of 2)"));
	char want[1400];
	snprintf(want, sizeof want, "pose skipped, frame %s/frames/000001_ambiguous.ppm", out.dataset_dir);
	assert_non_null(strstr(log, want));
	char path[1500];
	snprintf(path, sizeof path, "%s/frames/000001_ambiguous.ppm", out.dataset_dir);
	assert_int_equal(access(path, R_OK), 0);
	/* colour frames and their laser-off frames in the dataset */
	snprintf(path, sizeof path, "%s/frames/000000.ppm", out.dataset_dir);
	assert_int_equal(access(path, R_OK), 0);
	snprintf(path, sizeof path, "%s/frames/000000_off.ppm", out.dataset_dir);
	assert_int_equal(access(path, R_OK), 0);
	/* the recorded centres are on the green stripe the cell predicts */
	lc_dataset ds;
	assert_int_equal(lc_dataset_load(out.dataset_dir, &ds, &dg), 0);
	assert_int_equal(ds.n_samples, POSES - 1);
	lc_polyline pl = { 0 };
	for (size_t s = 0; s < ds.n_samples; s++) {
		const lc_sample *sm = &ds.samples[s];
		assert_non_null(sm->background);
		size_t pose = s == 0 ? 0 : s + 1;
		stripe_of(&cfg.nominal, &plan.poses[pose], 0, &pl);
		size_t far = 0;
		for (size_t k = 0; k < sm->n_points; k++)
			far += lc_polyline_distance(&pl, sm->points[2 * k], sm->points[2 * k + 1], NULL) > 1.5;
		print_message("  sample %zu (pose %zu): %zu centres, %zu off the stripe\n", s, pose, sm->n_points, far);
		assert_true(sm->n_points > 200);
		assert_int_equal(far, 0);
	}
	lc_dataset_free(&ds);

	/* without the band the stripe 130 px away is a rival: every pose ambiguous */
	snprintf(cam, sizeof cam,
		 "camera:\n  driver: files\n  laser_color: green\n  search_band_px: 0\n  options:\n    dir: %s\n", dir_b);
	snprintf(root, sizeof root, "%s/run_b", tmpdir);
	run_frames(cam, 0, &sub, &out, root, log, sizeof log);
	print_message("  no band: %zu recorded, %zu skipped\n", out.poses_recorded, out.poses_skipped);
	assert_int_equal(out.poses_recorded, 0);
	assert_int_equal(out.poses_skipped, POSES);
	assert_non_null(strstr(log, "still ambiguous after 3 captures"));
	lc_polyline_free(&pl);
	lc_plan_free(&plan);
	lc_config_free(&cfg);
}

/* plan.pipeline: pose 1's frame, judged after the arm has left it, shows two
 * stripes in the band; the pose is visited again before the plane changes.
 * The plan: the first POSES poses of plane 0, then the first pose of plane 1;
 * the frames are replayed in the order the pipelined run must take them:
 * poses 0..5 of plane 0, pose 1 again, then plane 1's (a run that visited
 * pose 1 again after the plane change, or judged pose 0 or plane 0's last
 * pose elsewhere than at the pose, would take another pose's frames). Run C:
 * clear at the second visit, recorded; run D: still ambiguous after the
 * visit's captures, skipped as at the pose. */
static void test_run_pipeline_visits_again(void **state)
{
	(void)state;
	lc_config cfg;
	lc_diag dg = { { 0 } };
	assert_int_equal(lc_config_load_builtin(&cfg, &dg), 0);
	cfg.plan.order_travel = 0;
	lc_plan plan, sub;
	assert_int_equal(lc_plan_build(&cfg, &plan, &dg), 0);
	size_t idx[POSES + 1], other = 0;
	for (size_t k = 0; k < POSES; k++)
		idx[k] = k;
	while (other < plan.n && plan.poses[other].plane == 0)
		other++;
	assert_true(other < plan.n);
	idx[POSES] = other;
	assert_int_equal(lc_plan_copy_poses(&plan, idx, POSES + 1, &sub, &dg), 0);
	static char log[1 << 16];
	char dir[600], cam[1400], root[600], want[1400];
	lc_run_outcome out;
	for (int run = 0; run < 2; run++) {
		snprintf(dir, sizeof dir, "%s/frames_%c", tmpdir, "cd"[run]);
		mkdir(dir, 0755);
		int seq = 0;
		for (int i = 0; i < POSES; i++)
			write_frames(&cfg.nominal, &plan.poses[i], i == 1 ? 25 : 130, &seq, dir);
		for (int c = 0; c < (run ? 3 : 1); c++) /* the second visit */
			write_frames(&cfg.nominal, &plan.poses[1], run ? 25 : 130, &seq, dir);
		write_frames(&cfg.nominal, &plan.poses[other], 130, &seq, dir); /* plane 1 */
		snprintf(cam, sizeof cam,
			 "camera:\n  driver: files\n  laser_color: green\n  search_band_px: 60\n  options:\n    dir: %s\n",
			 dir);
		snprintf(root, sizeof root, "%s/run_%c", tmpdir, "cd"[run]);
		assert_int_equal(run_frames(cam, 1, &sub, &out, root, log, sizeof log), 0);
		print_message("  pipelined, %s at the second visit: %zu recorded, %zu skipped, %zu visited again\n",
			      run ? "ambiguous" : "clear", out.poses_recorded, out.poses_skipped, out.poses_revisited);
		assert_non_null(strstr(log, "pose 1 (plane 0, group 0, direction 0, step 1): an ambiguous stripe in its "
					    "frame, found after the arm had left: it is visited again"));
		assert_int_equal(out.poses_revisited, 1);
		assert_int_equal(out.poses_recorded, run ? POSES : POSES + 1);
		assert_int_equal(out.poses_skipped, run ? 1 : 0);
		/* judged while the arm moved: poses 1 to 4 (pose 0 at the pose, the
		 * first of the run; pose 5 at the pose, the last before the plane
		 * change; plane 1's at the pose, the run's last) */
		assert_int_equal(out.poses_pipelined, POSES - 2);
		/* the arm's wait booked at each visit but the run's last (no move follows) */
		assert_int_equal(out.critical_poses, POSES + 1);
		lc_dataset ds;
		assert_int_equal(lc_dataset_load(out.dataset_dir, &ds, &dg), 0);
		assert_int_equal(ds.n_samples, out.poses_recorded);
		/* plan order, pose 1 after plane 0's others when its second visit
		 * recorded it, plane 1's last */
		static const size_t order_c[] = { 0, 2, 3, 4, 5, 1, POSES }, order_d[] = { 0, 2, 3, 4, 5, POSES };
		for (size_t s = 0; s < ds.n_samples; s++) {
			const lc_sample *want_pose = &sub.poses[run ? order_d[s] : order_c[s]];
			assert_int_equal(ds.samples[s].plane, want_pose->plane);
			assert_int_equal(ds.samples[s].group, want_pose->group);
			assert_int_equal(ds.samples[s].step, want_pose->step);
			assert_int_equal(ds.samples[s].direction, want_pose->direction);
			assert_true(ds.samples[s].n_points > 200);
		}
		lc_dataset_free(&ds);
		if (run) {
			assert_non_null(strstr(log, "still ambiguous after 3 captures"));
			snprintf(want, sizeof want, "%s/frames/000001_ambiguous.ppm", out.dataset_dir);
			assert_int_equal(access(want, R_OK), 0);
		}
	}
	lc_plan_free(&sub);
	lc_plan_free(&plan);
	lc_config_free(&cfg);
}

/* camera.laser_color and camera.search_band_px in the config. */
static void test_config_keys(void **state)
{
	(void)state;
	static const struct {
		const char *lines;
		int ok, color;
		double band;
		const char *msg;
	} cases[] = {
		{ "", 1, LC_LASER_WHITE, -1, NULL },
		{ "  laser_color: red\n  search_band_px: 40\n", 1, LC_LASER_RED, 40, NULL },
		{ "  search_band_px: auto\n", 1, LC_LASER_WHITE, -1, NULL },
		{ "  search_band_px: 0\n", 1, LC_LASER_WHITE, 0, NULL },
		{ "  laser_color: purple\n", 0, 0, 0, "key 'camera.laser_color': 'purple', expected white, red, green or blue" },
		{ "  search_band_px: -3\n", 0, 0, 0, "camera.search_band_px" },
		{ "  search_bands: 3\n", 0, 0, 0, "camera.search_bands" },
	};
	for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
		char cam[600];
		snprintf(cam, sizeof cam, "camera:\n  driver: sim\n%s  options:\n    cell: paper-sim\n", cases[i].lines);
		char *text = config_text(cam);
		lc_config cfg;
		lc_diag dg = { { 0 } };
		int rc = lc_config_load_buffer("test.yaml", text, strlen(text), &cfg, &dg);
		free(text);
		print_message("  %-40s -> %d %s\n", cases[i].lines[0] ? cases[i].lines : "(none)", rc, dg.msg);
		if (cases[i].ok) {
			assert_int_equal(rc, 0);
			assert_int_equal(cfg.detect.laser_color, cases[i].color);
			assert_true(cfg.detect.search_band_px == cases[i].band);
			double want = cases[i].band < 0 ? 200 : cases[i].band; /* 640 x 480: a quarter of 800 */
			assert_float_equal(lc_config_search_band(&cfg.detect, 640, 480), want, 1e-9);
			lc_config_free(&cfg);
		} else {
			assert_int_equal(rc, LC_EINVAL);
			assert_non_null(strstr(dg.msg, cases[i].msg));
			assert_non_null(strstr(dg.msg, "test.yaml:"));
		}
	}
}

int main(void)
{
	base_seed = seed_from_env(clock_seed());
	printf("LC_SEED=%llu\n", (unsigned long long)base_seed);
	snprintf(tmpdir, sizeof tmpdir, "/tmp/lc_test_run_detect.XXXXXX");
	if (!mkdtemp(tmpdir)) {
		perror("mkdtemp");
		return 1;
	}
	lc_log_level = LC_LOG_WARN;
	const struct CMUnitTest tests[] = {
		CASE("camera.laser_color, camera.search_band_px", test_config_keys, NULL),
		CASE("run: laser colour, laser-off frames, the predicted band, ambiguous poses skipped naming the frame",
		     test_run_band_colour_ambiguity, NULL),
		CASE("run: plan.pipeline visits a pose again when its stripe, judged after the arm left, is not clear",
		     test_run_pipeline_visits_again, NULL),
	};
	int rc = cmocka_run_group_tests(tests, NULL, NULL);
	rm_tree(strdup(tmpdir));
	return rc;
}
