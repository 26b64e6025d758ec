/* Simulated drivers: the sim robot moves and reads back what it was told,
 * takes the time a move takes when asked, refuses bad poses, is stopped from
 * another thread in the middle of a wait and refuses moves after it; the sim camera
 * renders the stripe where the model puts it (the detector agrees with the
 * projected true line to sub-pixel) and a point laser's spot where the ray
 * meets the plane (the spot detector agrees), nothing with the laser off, respects
 * not_before, applies the hand-pose error once per pose; the robot and the
 * camera of one run share one simulated cell (src/sim/world.c), two runs at
 * once have two; the files camera replays frames in name order. The scene is
 * set as the run loop sets it: through the run's hub (lc_driver_hub_tell), or
 * by the sim robot's moves. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>

#include <ftw.h>
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "lasercal/clock.h"
#include "lasercal/config.h"
#include "lasercal/driver.h"
#include "lasercal/image.h"
#include "lasercal/render.h"
#include "lasercal/sim_world.h"
#include "lasercal/spot.h"
#include "lasercal/stripe.h"
#include "lasercal/synth.h"
#include "test_util.h"

/* A configuration document (its errors are LC_EINVAL); env->options = the section's options. */
static void make_env(lc_yaml_doc *doc, const char *text, const char *section, lc_driver_env *env)
{
	lc_diag diag = { { 0 } };
	int rc = lc_yaml_load_buffer_limited(doc, "test.yaml", (const unsigned char *)text, strlen(text), &lc_yaml_limits_config, &diag);
	if (rc)
		print_error("%s\n", diag.msg);
	assert_int_equal(rc, 0);
	memset(env, 0, sizeof *env);
	env->doc = doc;
	env->options = lc_config_section_options(doc, section, NULL);
	env->config_path = "test.yaml";
}

/* A sim camera joining the run of hub (NULL: on its own). */
static void *open_camera_in(lc_driver_hub *hub, const char *text, lc_diag *diag_out)
{
	lc_yaml_doc doc;
	lc_driver_env env;
	make_env(&doc, text, "camera", &env);
	env.hub = hub;
	void *st = NULL;
	lc_diag diag = { { 0 } };
	int rc = lc_camera_driver("sim")->open(&env, &st, &diag);
	lc_yaml_doc_free(&doc); /* the driver keeps no pointer into the document */
	if (diag_out)
		*diag_out = diag;
	if (rc) {
		if (!diag_out)
			print_error("open: %s\n", diag.msg);
		return NULL;
	}
	return st;
}

static void *open_camera(const char *text, lc_diag *diag_out)
{
	return open_camera_in(NULL, text, diag_out);
}

static void *open_robot_in(lc_driver_hub *hub, const char *text)
{
	lc_yaml_doc doc;
	lc_driver_env env;
	make_env(&doc, text, "robot", &env);
	env.hub = hub;
	void *r = NULL;
	lc_diag diag = { { 0 } };
	int rc = lc_robot_driver("sim")->open(&env, &r, &diag);
	lc_yaml_doc_free(&doc);
	if (rc)
		print_error("robot open: %s\n", diag.msg);
	assert_int_equal(rc, 0);
	return r;
}

/* The run's scene as the run loop says it: plane in place, the pose read
 * back (not a plan pose: the world counts new poses), the laser. */
static void tell_scene(lc_driver_hub *hub, int plane, const double R[9], const double t[3], int laser)
{
	lc_run_position pos = { .pose = -1, .plane = plane, .settled = 1, .laser_on = laser };
	memcpy(pos.flange.R, R, sizeof pos.flange.R);
	memcpy(pos.flange.t, t, sizeof pos.flange.t);
	lc_driver_hub_tell(hub, &pos);
}

/* The true cell the run's sim camera brought (the hub's reference cell). */
static lc_cell hub_truth(const lc_driver_hub *hub)
{
	const lc_cell *ref = lc_driver_hub_reference(hub);
	assert_non_null(ref);
	return *ref;
}

/* The simulated cell's scene now (the true hand, the laser). */
static lc_sim_scene world_scene(const lc_driver_hub *hub)
{
	lc_sim_world *w = lc_sim_world_find(hub);
	assert_non_null(w);
	lc_sim_scene sc;
	lc_sim_world_scene(w, &sc);
	return sc;
}

#define CAM_SIM(extra)                 \
	"camera:\n"                    \
	"  driver: sim\n"              \
	"  options:\n"                 \
	"    cell: paper-sim\n"        \
	"    camera: {k1: -0.15, k2: 0.05}\n" \
	extra

/* ------------------------------------------------------------ robot --- */

static void test_robot_moves_and_reads_back(void **state)
{
	(void)state;
	const lc_robot_ops *ops = lc_robot_driver("sim");
	assert_non_null(ops);
	lc_yaml_doc doc;
	lc_driver_env env;
	make_env(&doc, "robot:\n  driver: sim\n  options:\n    hand_noise_mm: 0.02\n    hand_noise_deg: 0.005\n",
		 "robot", &env);
	lc_driver_hub *hub = lc_driver_hub_new();
	assert_non_null(hub);
	env.hub = hub;
	void *r;
	lc_diag diag = { { 0 } };
	assert_int_equal(ops->open(&env, &r, &diag), 0);
	lc_yaml_doc_free(&doc);

	lc_rigid p = { { 0, 1, 0, 1, 0, 0, 0, 0, -1 }, { 512.25, 140.5, 230.125 } }, back;
	assert_int_equal(ops->move(r, &p, 100, &diag), 0);
	assert_int_equal(ops->wait_settled(r, 1.0, &diag), 0);
	assert_int_equal(ops->read_pose(r, &back, &diag), 0);
	assert_memory_equal(&p, &back, sizeof p); /* exactly what was commanded */

	assert_int_equal(ops->laser(r, 1, &diag), 0);
	assert_int_equal(world_scene(hub).laser_on, 1);
	double mm, deg;
	lc_sim_world_arm_noise(lc_sim_world_find(hub), &mm, &deg);
	assert_true(mm == 0.02 && deg == 0.005);

	/* refused: NaN, not a rotation, bad speed; the pose stays */
	lc_rigid bad = p;
	bad.t[1] = NAN;
	assert_int_equal(ops->move(r, &bad, 100, &diag), LC_EINVAL);
	bad = p;
	bad.R[0] = 2;
	assert_int_equal(ops->move(r, &bad, 100, &diag), LC_EINVAL);
	bad = p;
	bad.R[4] = INFINITY;
	assert_int_equal(ops->move(r, &bad, 100, &diag), LC_EINVAL);
	assert_int_equal(ops->move(r, &p, -5, &diag), LC_EINVAL);
	assert_int_equal(ops->move(r, &p, NAN, &diag), LC_EINVAL);
	assert_int_equal(ops->read_pose(r, &back, &diag), 0);
	assert_memory_equal(&p, &back, sizeof p);

	assert_int_equal(ops->stop(r), 0);
	assert_int_equal(world_scene(hub).laser_on, 0);
	ops->close(r);
	lc_driver_hub_free(hub);
}

static void test_robot_motion_time(void **state)
{
	(void)state;
	const lc_robot_ops *ops = lc_robot_driver("sim");
	lc_yaml_doc doc;
	lc_driver_env env;
	make_env(&doc, "robot:\n  driver: sim\n  options:\n    motion_time: true\n    settle_s: 0.02\n",
		 "robot", &env);
	void *r;
	lc_diag diag = { { 0 } };
	assert_int_equal(ops->open(&env, &r, &diag), 0);
	lc_yaml_doc_free(&doc);
	lc_rigid a, mid, b;
	assert_int_equal(ops->read_pose(r, &a, &diag), 0);
	b = a;
	b.t[0] += 40; /* 40 mm at 400 mm/s: 0.1 s + 0.02..0.024 s settling */
	double t0 = lc_monotonic_s();
	assert_int_equal(ops->move(r, &b, 400, &diag), 0);
	struct timespec ts = { 0, 50 * 1000 * 1000 };
	nanosleep(&ts, NULL);
	assert_int_equal(ops->read_pose(r, &mid, &diag), 0);
	/* under way, when the machine let us look while it moves (a loaded
	 * machine may oversleep past the 0.1 s move) */
	if (lc_monotonic_s() - t0 < 0.08)
		assert_true(mid.t[0] > a.t[0] + 5 && mid.t[0] < b.t[0] - 5);
	/* a timeout shorter than the move */
	assert_int_equal(ops->wait_settled(r, 0.01, &diag), LC_ETIMEOUT);
	assert_non_null(strstr(diag.msg, "not settled"));
	assert_int_equal(ops->wait_settled(r, 5, &diag), 0);
	double dt = lc_monotonic_s() - t0;
	assert_true(dt >= 0.119 && dt < 0.5);
	assert_int_equal(ops->read_pose(r, &mid, &diag), 0);
	assert_memory_equal(&mid, &b, sizeof b);

	/* stop during a move: the arm stays where it was */
	lc_rigid c = b;
	c.t[1] += 400; /* 1 s */
	assert_int_equal(ops->move(r, &c, 400, &diag), 0);
	nanosleep(&ts, NULL);
	assert_int_equal(ops->stop(r), 0);
	lc_rigid s1, s2;
	assert_int_equal(ops->read_pose(r, &s1, &diag), 0);
	assert_int_equal(ops->wait_settled(r, 1, &diag), 0);
	assert_int_equal(ops->read_pose(r, &s2, &diag), 0);
	assert_memory_equal(&s1, &s2, sizeof s1);
	assert_true(s1.t[1] > b.t[1] && s1.t[1] < c.t[1] - 100);
	ops->close(r);
}

typedef struct stopper {
	const lc_robot_ops *ops;
	void *r;
	int rc;
} stopper;

static void *stop_soon(void *arg)
{
	stopper *st = arg;
	struct timespec ts = { 0, 50 * 1000 * 1000 };
	nanosleep(&ts, NULL);
	st->rc = st->ops->stop(st->r);
	return NULL;
}

/* stop() from another thread (the run's stop watcher) while the run's thread
 * waits for a 2 s move to settle: the wait ends LC_EABORTED with the arm
 * halted part way, and from then on moves and laser on are refused (laser
 * off, read_pose and wait_settled still work). */
static void test_robot_stop_from_another_thread(void **state)
{
	(void)state;
	const lc_robot_ops *ops = lc_robot_driver("sim");
	lc_yaml_doc doc;
	lc_driver_env env;
	make_env(&doc, "robot:\n  driver: sim\n  options:\n    motion_time: true\n    settle_s: 0.02\n",
		 "robot", &env);
	void *r;
	lc_diag diag = { { 0 } };
	assert_int_equal(ops->open(&env, &r, &diag), 0);
	lc_yaml_doc_free(&doc);
	lc_rigid a, b, here, later;
	assert_int_equal(ops->read_pose(r, &a, &diag), 0);
	b = a;
	b.t[1] += 800; /* 2 s at 400 mm/s */
	assert_int_equal(ops->move(r, &b, 400, &diag), 0);
	stopper st = { ops, r, 1 };
	pthread_t th;
	assert_int_equal(pthread_create(&th, NULL, stop_soon, &st), 0);
	assert_int_equal(ops->wait_settled(r, 10, &diag), LC_EABORTED);
	assert_non_null(strstr(diag.msg, "stopped"));
	pthread_join(th, NULL);
	assert_int_equal(st.rc, 0);
	assert_int_equal(ops->read_pose(r, &here, &diag), 0);
	assert_true(here.t[1] < b.t[1] - 100); /* halted part way, not at the target */
	assert_int_equal(ops->move(r, &a, 400, &diag), LC_EABORTED);
	assert_int_equal(ops->laser(r, 1, &diag), LC_EABORTED);
	assert_int_equal(ops->laser(r, 0, &diag), 0);
	assert_int_equal(ops->wait_settled(r, 1, &diag), 0);
	assert_int_equal(ops->read_pose(r, &later, &diag), 0);
	assert_memory_equal(&here, &later, sizeof here); /* at rest */
	ops->close(r);
}

static void test_robot_bad_options(void **state)
{
	(void)state;
	const lc_robot_ops *ops = lc_robot_driver("sim");
	lc_yaml_doc doc;
	lc_driver_env env;
	make_env(&doc, "robot:\n  driver: sim\n  options:\n    settle: 1\n", "robot", &env);
	void *r = (void *)1;
	lc_diag diag = { { 0 } };
	assert_int_equal(ops->open(&env, &r, &diag), LC_EINVAL);
	assert_null(r);
	assert_non_null(strstr(diag.msg, "test.yaml:4: unknown key 'robot.options.settle'"));
	assert_int_equal(ops->check_options(&env, &diag), LC_EINVAL);
	lc_yaml_doc_free(&doc);
}

/* ----------------------------------------------------------- camera --- */

/* Distances of the detected centres from the true stripe's image. */
static void stripe_errors(const lc_cell *truth, int plane, const lc_rigid *hand,
			  const lc_stripe_result *res, double *mean, double *max)
{
	double p0[3], dir[3];
	assert_int_equal(lc_stripe_line_base(truth, plane, hand->R, hand->t, p0, dir), 0);
	lc_polyline pl = { 0 };
	assert_int_equal(lc_render_base_line(&pl, truth, p0, dir, 0.25, 20), 0);
	double sum = 0, worst = 0;
	for (size_t i = 0; i < res->n; i++) {
		double d = lc_polyline_distance(&pl, res->pts[i].u, res->pts[i].v, NULL);
		sum += d;
		worst = fmax(worst, d);
	}
	*mean = res->n ? sum / res->n : INFINITY;
	*max = worst;
	lc_polyline_free(&pl);
}

static void test_camera_stripe_where_the_model_says(void **state)
{
	(void)state;
	lc_driver_hub *hub = lc_driver_hub_new();
	void *cam = open_camera_in(hub, CAM_SIM("    noise: 0.5\n    seed: 7\n"), NULL);
	assert_non_null(cam);
	const lc_camera_ops *ops = lc_camera_driver("sim");
	lc_cell truth = hub_truth(hub);
	assert_true(truth.camera.k1 == -0.15 && truth.camera.k2 == 0.05 && truth.camera.fu == 1000);
	int w, h;
	ops->frame_size(cam, &w, &h);
	assert_int_equal(w, 640);
	assert_int_equal(h, 480);

	lc_plan plan = { 0 };
	lc_diag diag = { { 0 } };
	assert_int_equal(lc_plan_design(&truth, NULL, &plan, &diag), 0);
	const lc_sample *smp = plan.poses;
	const size_t n = plan.n;
	lc_stripe_detector *det = lc_stripe_detector_create();
	assert_non_null(det);
	lc_stripe_opts so;
	lc_stripe_opts_default(&so);
	double worst_mean = 0, worst_max = 0;
	/* every 7th pose: all planes, groups and directions appear */
	for (size_t i = 0; i < n; i += 7) {
		tell_scene(hub, smp[i].plane, smp[i].hand.R, smp[i].hand.t, 1);
		lc_sim_scene sc = world_scene(hub);
		assert_true(sc.have_arm);
		lc_rigid th = sc.true_hand, hand = smp[i].hand;
		assert_memory_equal(&th, &hand, sizeof th); /* no hand noise configured */
		lc_frame fr;
		assert_int_equal(ops->capture(cam, 0, &fr, &diag), 0);
		assert_int_equal(fr.image.width, 640);
		assert_int_equal(fr.image.bits, 8);
		lc_stripe_result res = { 0 };
		assert_int_equal(lc_stripe_detect(det, &fr.image, &so, &res, &diag), 0);
		double mean, max;
		stripe_errors(&truth, smp[i].plane, &th, &res, &mean, &max);
		if (res.n < 250 || mean > 0.02 || max > 0.1)
			print_error("pose %zu: %zu centres, mean %.4f px, max %.4f px\n", i, res.n, mean, max);
		assert_true(res.n >= 250);
		worst_mean = fmax(worst_mean, mean);
		worst_max = fmax(worst_max, max);
		lc_stripe_result_free(&res);
	}
	print_message("sim camera vs projected truth at noise 0.5 DN: worst mean %.4f px, worst max %.4f px\n",
		      worst_mean, worst_max);
	assert_true(worst_mean < 0.02);
	assert_true(worst_max < 0.1);

	/* laser off: background only, no stripe */
	tell_scene(hub, smp[0].plane, smp[0].hand.R, smp[0].hand.t, 0);
	lc_frame fr;
	assert_int_equal(ops->capture(cam, 0, &fr, &diag), 0);
	lc_stripe_result res = { 0 };
	assert_int_equal(lc_stripe_detect(det, &fr.image, &so, &res, &diag), 0);
	assert_int_equal(res.n, 0);
	int maxv = 0;
	for (int y = 0; y < fr.image.height; y++)
		for (int x = 0; x < fr.image.width; x++)
			maxv = lc_image_get(&fr.image, x, y) > maxv ? lc_image_get(&fr.image, x, y) : maxv;
	assert_true(maxv < 12 + 6 * 0.5 + 1); /* background 12 DN + noise */
	lc_stripe_result_free(&res);

	lc_stripe_detector_free(det);
	lc_plan_free(&plan);
	ops->close(cam);
	lc_driver_hub_free(hub);
}

/* A point laser's cell: the sim camera renders the spot where the true ray
 * meets the plane; the spot detector finds it there. */
static void test_camera_spot_where_the_model_says(void **state)
{
	(void)state;
	lc_driver_hub *hub = lc_driver_hub_new();
	void *cam = open_camera_in(hub,
				   "camera:\n  driver: sim\n  options:\n    cell: paper-sim-point\n"
				   "    noise: 1.5\n    seed: 9\n    spot_sigma: 2.5\n",
				   NULL);
	assert_non_null(cam);
	const lc_camera_ops *ops = lc_camera_driver("sim");
	lc_cell truth = hub_truth(hub);
	assert_int_equal(truth.laser, LC_LASER_POINT);
	lc_plan plan = { 0 };
	lc_diag diag = { { 0 } };
	assert_int_equal(lc_plan_design(&truth, NULL, &plan, &diag), 0);
	double worst = 0, sum2 = 0, sd2 = 0;
	int n = 0;
	for (size_t i = 0; i < plan.n; i += 5) {
		const lc_sample *smp = &plan.poses[i];
		tell_scene(hub, smp->plane, smp->hand.R, smp->hand.t, 1);
		lc_sim_scene sc = world_scene(hub);
		double uv[2];
		assert_int_equal(lc_spot_image_point(&truth, smp->plane, sc.true_hand.R, sc.true_hand.t, 0, uv), 0);
		lc_frame fr;
		assert_int_equal(ops->capture(cam, 0, &fr, &diag), 0);
		lc_spot_result res;
		assert_int_equal(lc_spot_detect(&fr.image, NULL, &res, &diag), 0);
		if (!res.found || res.ambiguous)
			print_error("pose %zu: found %d ambiguous %d: %s\n", i, res.found, res.ambiguous, res.why);
		assert_true(res.found && !res.ambiguous);
		double e = hypot(res.u - uv[0], res.v - uv[1]);
		worst = fmax(worst, e);
		sum2 += e * e;
		sd2 += res.sigma_u * res.sigma_u + res.sigma_v * res.sigma_v;
		n++;
		assert_true(fabs(res.width - 2.5) < 0.15);
		assert_true(fabs(res.strength - 180) < 10); /* the default exposure */
	}
	print_message("sim camera spots vs the true ray: %d poses, RMS %.4f px (fit sd %.4f px), worst %.4f px\n", n,
		      sqrt(sum2 / n), sqrt(sd2 / n), worst);
	assert_true(n >= 10);
	assert_true(worst < 0.1);
	/* laser off: no spot */
	tell_scene(hub, plan.poses[0].plane, plan.poses[0].hand.R, plan.poses[0].hand.t, 0);
	lc_frame fr;
	assert_int_equal(ops->capture(cam, 0, &fr, &diag), 0);
	lc_spot_result res;
	assert_int_equal(lc_spot_detect(&fr.image, NULL, &res, &diag), 0);
	assert_false(res.found);
	lc_plan_free(&plan);
	ops->close(cam);
	lc_driver_hub_free(hub);
}

static void test_camera_not_before(void **state)
{
	(void)state;
	void *cam = open_camera(CAM_SIM(""), NULL);
	assert_non_null(cam);
	const lc_camera_ops *ops = lc_camera_driver("sim");
	lc_diag diag = { { 0 } };
	lc_frame fr;
	double t0 = lc_monotonic_s(), nb = t0 + 0.08;
	assert_int_equal(ops->capture(cam, nb, &fr, &diag), 0);
	assert_true(fr.timestamp >= nb);
	assert_true(lc_monotonic_s() - t0 >= 0.08);
	uint64_t seq = fr.sequence;
	/* a not_before in the past: at once, later timestamp, next sequence */
	double last = fr.timestamp;
	assert_int_equal(ops->capture(cam, t0, &fr, &diag), 0);
	assert_true(fr.timestamp >= last);
	assert_int_equal(fr.sequence, seq + 1);
	ops->close(cam);
}

static void scene_at(lc_driver_hub *hub, const lc_sample *s, int laser)
{
	tell_scene(hub, s->plane, s->hand.R, s->hand.t, laser);
}

static void test_two_cameras_independent(void **state)
{
	(void)state;
	const lc_camera_ops *ops = lc_camera_driver("sim");
	const char *ta = CAM_SIM("    seed: 11\n    hand_noise_mm: 0.3\n");
	const char *tb = "camera:\n  driver: sim\n  options:\n    cell: paper-real\n    seed: 12\n    bits: 16\n    exposure: 3000\n    background: 200\n    noise: 8\n";
	/* three runs: three hubs, three simulated cells */
	lc_driver_hub *ha = lc_driver_hub_new(), *hb = lc_driver_hub_new(), *ha2 = lc_driver_hub_new();
	void *a = open_camera_in(ha, ta, NULL), *b = open_camera_in(hb, tb, NULL), *a2 = open_camera_in(ha2, ta, NULL);
	assert_non_null(a);
	assert_non_null(b);
	assert_non_null(a2);
	lc_cell ca = hub_truth(ha), cb = hub_truth(hb);
	int w, h;
	ops->frame_size(b, &w, &h);
	assert_int_equal(w, 1280);
	assert_int_equal(h, 1024);
	lc_plan plan_a = { 0 }, plan_b = { 0 };
	lc_diag diag = { { 0 } };
	assert_int_equal(lc_plan_design(&ca, NULL, &plan_a, &diag), 0);
	assert_int_equal(lc_plan_design(&cb, NULL, &plan_b, &diag), 0);
	const lc_sample *sa = plan_a.poses, *sb = plan_b.poses;

	/* a and b interleaved; a2 (same options as a) alone afterwards */
	size_t npix = 640 * 480;
	unsigned char *fa = malloc(3 * npix);
	assert_non_null(fa);
	uint64_t frames = 0;
	for (int k = 0; k < 3; k++) {
		scene_at(ha, &sa[10 * k], 1);
		scene_at(hb, &sb[10 * k + 1], 1);
		lc_frame f1, f2;
		assert_int_equal(ops->capture(a, 0, &f1, &diag), 0);
		assert_int_equal(ops->capture(b, 0, &f2, &diag), 0);
		frames = f1.sequence + 1;
		assert_int_equal(f2.image.bits, 16);
		memcpy(fa + k * npix, f1.image.data, npix);
		/* b's 16-bit stripe is found too */
		lc_stripe_result res = { 0 };
		assert_int_equal(lc_stripe_detect_once(&f2.image, NULL, &res, &diag), 0);
		assert_true(res.n > 300);
		double mean, max;
		lc_rigid hand_b = world_scene(hb).true_hand;
		stripe_errors(&cb, sb[10 * k + 1].plane, &hand_b, &res, &mean, &max);
		assert_true(mean < 0.1);
		lc_stripe_result_free(&res);
	}
	for (int k = 0; k < 3; k++) {
		scene_at(ha2, &sa[10 * k], 1);
		lc_frame f;
		assert_int_equal(ops->capture(a2, 0, &f, &diag), 0);
		assert_memory_equal(fa + k * npix, f.image.data, npix);
	}
	uint64_t poses = lc_sim_world_poses(lc_sim_world_find(ha));
	assert_int_equal(poses, 3);
	assert_int_equal(frames, 3);
	free(fa);
	lc_plan_free(&plan_a);
	lc_plan_free(&plan_b);
	ops->close(a);
	ops->close(b);
	ops->close(a2);
	lc_driver_hub_free(ha);
	lc_driver_hub_free(hb);
	lc_driver_hub_free(ha2);
}

static void test_camera_hand_noise(void **state)
{
	(void)state;
	const lc_camera_ops *ops = lc_camera_driver("sim");
	/* no noise key of its own: the sim robot of the same run is the arm,
	 * with its own error */
	const char *text = CAM_SIM("    seed: 3\n")
		"robot:\n  driver: sim\n  options:\n    hand_noise_mm: 0.5\n    hand_noise_deg: 0.1\n";
	lc_driver_hub *hub = lc_driver_hub_new();
	const lc_robot_ops *rops = lc_robot_driver("sim");
	void *rob = open_robot_in(hub, text);
	lc_diag rdiag = { { 0 } };
	void *cam = open_camera_in(hub, text, NULL);
	assert_non_null(cam);
	lc_cell truth = hub_truth(hub);
	lc_plan plan = { 0 };
	lc_diag diag = { { 0 } };
	assert_int_equal(lc_plan_design(&truth, NULL, &plan, &diag), 0);
	const lc_sample *s = plan.poses;
	const size_t n = plan.n;
	double sum2 = 0, ang2 = 0;
	int count = 0;
	for (size_t i = 0; i < n; i++) {
		lc_rigid pose = s[i].hand, th, again;
		assert_int_equal(rops->move(rob, &pose, 100, &rdiag), 0);
		assert_int_equal(rops->laser(rob, 1, &rdiag), 0);
		th = world_scene(hub).true_hand;
		/* the same pose again (laser off, a retry): the same true hand */
		assert_int_equal(rops->move(rob, &pose, 100, &rdiag), 0);
		assert_int_equal(rops->laser(rob, 0, &rdiag), 0);
		again = world_scene(hub).true_hand;
		assert_memory_equal(&th, &again, sizeof th);
		for (int k = 0; k < 3; k++)
			sum2 += pow(th.t[k] - s[i].hand.t[k], 2);
		double dR[9], Rt[9];
		for (int r = 0; r < 3; r++)
			for (int c = 0; c < 3; c++)
				Rt[3 * r + c] = s[i].hand.R[3 * c + r];
		lc_mat3_mul(Rt, th.R, dR);
		double ang = acos(fmin(1, (dR[0] + dR[4] + dR[8] - 1) / 2)) * 180 / M_PI;
		ang2 += ang * ang;
		count++;
	}
	double rms_mm = sqrt(sum2 / (3 * count)), rms_deg = sqrt(ang2 / (3 * count));
	print_message("hand noise: rms %.3f mm per axis, %.4f deg per axis (configured 0.5, 0.1)\n",
		      rms_mm, rms_deg);
	assert_true(rms_mm > 0.35 && rms_mm < 0.65);
	assert_true(rms_deg > 0.07 && rms_deg < 0.13);
	uint64_t poses = lc_sim_world_poses(lc_sim_world_find(hub));
	assert_int_equal(poses, n);
	lc_plan_free(&plan);
	ops->close(cam);
	rops->close(rob);
	lc_driver_hub_free(hub);
}

static void test_camera_no_stripe_poses(void **state)
{
	(void)state;
	const lc_camera_ops *ops = lc_camera_driver("sim");
	lc_driver_hub *hub = lc_driver_hub_new();
	void *cam = open_camera_in(hub, CAM_SIM("    no_stripe_poses: [1]\n"), NULL);
	assert_non_null(cam);
	lc_cell truth = hub_truth(hub);
	lc_plan plan = { 0 };
	lc_diag diag = { { 0 } };
	assert_int_equal(lc_plan_design(&truth, NULL, &plan, &diag), 0);
	const lc_sample *s = plan.poses;
	for (int i = 0; i < 3; i++) {
		scene_at(hub, &s[i], 1);
		for (int retry = 0; retry < 2; retry++) {
			lc_frame f;
			assert_int_equal(ops->capture(cam, 0, &f, &diag), 0);
			lc_stripe_result res = { 0 };
			assert_int_equal(lc_stripe_detect_once(&f.image, NULL, &res, &diag), 0);
			if (i == 1)
				assert_int_equal(res.n, 0);
			else
				assert_true(res.n > 200);
			lc_stripe_result_free(&res);
		}
	}
	lc_plan_free(&plan);
	ops->close(cam);
	lc_driver_hub_free(hub);
}

/* The run loop's steps at plan pose k: say the pose, move there, laser on. */
static void run_to(lc_driver_hub *hub, void *rob, const lc_sample *s, long k)
{
	const lc_robot_ops *rops = lc_robot_driver("sim");
	lc_run_position pos = { .pose = k, .plane = s->plane };
	lc_driver_hub_tell(hub, &pos);
	lc_rigid p = s->hand;
	lc_diag diag = { { 0 } };
	assert_int_equal(rops->move(rob, &p, 100, &diag), 0);
	assert_int_equal(rops->laser(rob, 1, &diag), 0);
}

static size_t stripe_points(void *cam)
{
	lc_frame f;
	lc_diag diag = { { 0 } };
	assert_int_equal(lc_camera_driver("sim")->capture(cam, 0, &f, &diag), 0);
	lc_stripe_result res = { 0 };
	assert_int_equal(lc_stripe_detect_once(&f.image, NULL, &res, &diag), 0);
	size_t n = res.n;
	lc_stripe_result_free(&res);
	return n;
}

/* The robot and the camera of one run meet in one simulated cell: the
 * robot's moves and laser show in that run's frames and not in another
 * run's; with the run saying its plan pose, the arm's error at pose k is the
 * same whether the run came from pose 0 or was resumed at k. */
static void test_world_of_one_run(void **state)
{
	(void)state;
	const char *text = CAM_SIM("    seed: 5\n") "robot:\n  driver: sim\n  options:\n    hand_noise_mm: 0.3\n";
	lc_driver_hub *h1 = lc_driver_hub_new(), *h2 = lc_driver_hub_new(), *h3 = lc_driver_hub_new();
	void *r1 = open_robot_in(h1, text), *c1 = open_camera_in(h1, text, NULL);
	void *c2 = open_camera_in(h2, text, NULL);
	assert_non_null(c1);
	assert_non_null(c2);
	assert_ptr_equal(lc_sim_world_find(h1), lc_sim_world_find(h1));
	assert_true(lc_sim_world_find(h1) != lc_sim_world_find(h2));
	lc_cell truth = hub_truth(h1);
	lc_plan plan = { 0 };
	lc_diag diag = { { 0 } };
	assert_int_equal(lc_plan_design(&truth, NULL, &plan, &diag), 0);
	const lc_sample *smp = plan.poses;
	for (long k = 0; k < 5; k++) {
		run_to(h1, r1, &smp[k], k);
		assert_true(stripe_points(c1) > 200);
		assert_int_equal(stripe_points(c2), 0); /* the other run's arm has not moved */
	}
	lc_rigid at4 = world_scene(h1).true_hand, commanded = smp[4].hand;
	assert_true(memcmp(&at4, &commanded, sizeof at4) != 0); /* the arm's error applies */

	/* a run resumed at pose 4 */
	void *r3 = open_robot_in(h3, text), *c3 = open_camera_in(h3, text, NULL);
	assert_non_null(c3);
	run_to(h3, r3, &smp[4], 4);
	lc_rigid again = world_scene(h3).true_hand;
	assert_memory_equal(&at4, &again, sizeof at4);

	lc_plan_free(&plan);
	const lc_camera_ops *ops = lc_camera_driver("sim");
	const lc_robot_ops *rops = lc_robot_driver("sim");
	ops->close(c1);
	ops->close(c2);
	ops->close(c3);
	/* the hub may go before the robot: the world lives until both are gone */
	lc_driver_hub_free(h1);
	rops->close(r1);
	rops->close(r3);
	lc_driver_hub_free(h2);
	lc_driver_hub_free(h3);
}

static void test_camera_bad_options(void **state)
{
	(void)state;
	lc_diag diag = { { 0 } };
	static const struct {
		const char *opts, *want;
	} cases[] = {
		{ "    expo: 3\n", "test.yaml:6: unknown key 'camera.options.expo'" },
		{ "    bits: 12\n", "test.yaml:6: key 'camera.options.bits': 12, must be 8 or 16" },
		{ "    stripe_sigma: 0\n", "test.yaml:6: key 'camera.options.stripe_sigma'" },
		{ "    no_stripe_poses: [-1]\n", "no_stripe_poses'[0]: -1 is negative" },
		{ "    camera: {k1: -50}\n", "not invertible" },
		{ "    working_planes: []\n", "test.yaml:6: key 'camera.options.working_planes': 0 planes" },
	};
	for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
		char text[512];
		snprintf(text, sizeof text, "camera:\n  driver: sim\n  options:\n    cell: paper-sim\n    noise: 1\n%s",
			 cases[i].opts);
		void *cam = open_camera(text, &diag);
		if (cam || !strstr(diag.msg, cases[i].want))
			print_error("case %zu: %s\n", i, diag.msg);
		assert_null(cam);
		assert_non_null(strstr(diag.msg, cases[i].want));
	}
	/* no cell and no nominal cell */
	void *cam = open_camera("camera:\n  driver: sim\n  options:\n    noise: 1\n", &diag);
	assert_null(cam);
	assert_non_null(strstr(diag.msg, "no nominal cell"));
}

/* ------------------------------------------------------------ files --- */

static void test_files_camera(void **state)
{
	(void)state;
	char dir[] = "/tmp/lasercal-test-files-XXXXXX";
	assert_non_null(mkdtemp(dir));
	lc_diag diag = { { 0 } };
	/* three frames, written out of name order, one PNG */
	const char *names[3] = { "b.pgm", "a.pgm", "c.png" };
	lc_image img[3];
	for (int i = 0; i < 3; i++) {
		assert_int_equal(lc_image_alloc(&img[i], 8, 4, 8, 0, &diag), 0);
		memset(img[i].data, 10 * (i + 1), 32);
		char path[256];
		snprintf(path, sizeof path, "%s/%s", dir, names[i]);
		if (i == 2)
			assert_int_equal(lc_image_write_png(path, &img[i], &diag), 0);
		else
			assert_int_equal(lc_image_write_pgm(path, &img[i], &diag), 0);
	}
	char junk[256];
	snprintf(junk, sizeof junk, "%s/notes.txt", dir);
	FILE *f = fopen(junk, "w");
	fputs("not a frame\n", f);
	fclose(f);

	const lc_camera_ops *ops = lc_camera_driver("files");
	assert_non_null(ops);
	for (int loop = 0; loop < 2; loop++) {
		char text[512];
		snprintf(text, sizeof text, "camera:\n  driver: files\n  options:\n    dir: %s\n    loop: %s\n", dir,
			 loop ? "true" : "false");
		lc_yaml_doc doc;
		lc_driver_env env;
		make_env(&doc, text, "camera", &env);
		assert_int_equal(ops->check_options(&env, &diag), 0);
		void *cam;
		assert_int_equal(ops->open(&env, &cam, &diag), 0);
		lc_yaml_doc_free(&doc);
		int w, h;
		ops->frame_size(cam, &w, &h);
		assert_int_equal(w, 8);
		assert_int_equal(h, 4);
		/* name order: a (20), b (10), c (30) */
		int want[3] = { 20, 10, 30 };
		for (int k = 0; k < 3; k++) {
			lc_frame fr;
			assert_int_equal(ops->capture(cam, 0, &fr, &diag), 0);
			assert_int_equal(lc_image_get(&fr.image, 3, 2), want[k]);
			assert_int_equal(fr.sequence, (uint64_t)k);
		}
		lc_frame fr;
		double nb = lc_monotonic_s() + 0.03;
		if (loop) {
			assert_int_equal(ops->capture(cam, nb, &fr, &diag), 0);
			assert_int_equal(lc_image_get(&fr.image, 0, 0), 20);
			assert_true(fr.timestamp >= nb);
		} else {
			assert_int_equal(ops->capture(cam, 0, &fr, &diag), LC_ELINK);
			assert_non_null(strstr(diag.msg, "replayed"));
		}
		ops->close(cam);
	}

	/* a frame of another size is an error naming it */
	lc_image big;
	assert_int_equal(lc_image_alloc(&big, 9, 4, 8, 0, &diag), 0);
	char path[256];
	snprintf(path, sizeof path, "%s/d.pgm", dir);
	assert_int_equal(lc_image_write_pgm(path, &big, &diag), 0);
	char text[512];
	snprintf(text, sizeof text, "camera:\n  driver: files\n  options:\n    dir: %s\n", dir);
	lc_yaml_doc doc;
	lc_driver_env env;
	make_env(&doc, text, "camera", &env);
	void *cam;
	assert_int_equal(ops->open(&env, &cam, &diag), 0);
	lc_frame fr;
	for (int k = 0; k < 3; k++)
		assert_int_equal(ops->capture(cam, 0, &fr, &diag), 0);
	assert_int_equal(ops->capture(cam, 0, &fr, &diag), LC_EDATA);
	assert_non_null(strstr(diag.msg, "d.pgm"));
	ops->close(cam);
	lc_yaml_doc_free(&doc);

	/* options: dir missing, unknown key, no frames */
	make_env(&doc, "camera:\n  driver: files\n  options:\n    loop: true\n", "camera", &env);
	assert_int_equal(ops->check_options(&env, &diag), LC_EINVAL);
	assert_non_null(strstr(diag.msg, "missing key 'camera.options.dir'"));
	lc_yaml_doc_free(&doc);
	make_env(&doc, "camera:\n  driver: files\n  options:\n    dir: /tmp\n    fps: 3\n", "camera", &env);
	assert_int_equal(ops->check_options(&env, &diag), LC_EINVAL);
	assert_non_null(strstr(diag.msg, "test.yaml:5: unknown key 'camera.options.fps'"));
	lc_yaml_doc_free(&doc);
	make_env(&doc, "camera:\n  driver: files\n  options:\n    dir: /nonexistent-frames\n", "camera", &env);
	assert_int_equal(ops->open(&env, &cam, &diag), LC_EIO);
	assert_non_null(strstr(diag.msg, "/nonexistent-frames"));
	lc_yaml_doc_free(&doc);

	for (int i = 0; i < 3; i++)
		lc_image_free(&img[i]);
	lc_image_free(&big);
	nftw(dir, rm_entry, 8, FTW_DEPTH | FTW_PHYS);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_robot_moves_and_reads_back),
		cmocka_unit_test(test_robot_motion_time),
		cmocka_unit_test(test_robot_stop_from_another_thread),
		cmocka_unit_test(test_robot_bad_options),
		cmocka_unit_test(test_camera_stripe_where_the_model_says),
		cmocka_unit_test(test_camera_spot_where_the_model_says),
		cmocka_unit_test(test_camera_not_before),
		cmocka_unit_test(test_two_cameras_independent),
		cmocka_unit_test(test_camera_hand_noise),
		cmocka_unit_test(test_camera_no_stripe_poses),
		cmocka_unit_test(test_world_of_one_run),
		cmocka_unit_test(test_camera_bad_options),
		cmocka_unit_test(test_files_camera),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
