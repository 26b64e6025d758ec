/* lasercal-v4l2feed check: test A of the VM test. The camera of CONFIG (driver
 * v4l2, lasercald's own driver code) captures what `feed --pattern SEED`
 * writes to the looped output; this side recomputes every scene's ground
 * truth from SEED and checks, printing "ok"/"FAIL" lines:
 *   rate:     N frames back to back: capture rate against the device's
 *             nominal rate, frames dropped (capture sequence gaps), feeder
 *             ids repeated or skipped (output and capture run freely);
 *   accuracy: the frame's luma is the rendered scene byte for byte, and the
 *             detected stripe centres lie on the true centre curve (RMS and
 *             max distance, subpixel);
 *   fresh:    after idling (the capture queue fills with old frames),
 *             capture(not_before = now) returns a frame the feeder queued
 *             after (now - bound), while a plain capture(0) after the same
 *             idling returns an old one: the fresh-frame logic is what
 *             makes the difference. Idle times are random (--seed). */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "../../drivers/camera/v4l2_sys.h"
#include "feed.h"
#include "lasercal/calibrate.h"
#include "lasercal/config.h"
#include "lasercal/driver.h"
#include "lasercal/result.h"
#include "lasercal/stripe.h"
#include "lasercal/synth.h"

static int fails;
static void check(int ok, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static void check(int ok, const char *fmt, ...)
{
	va_list ap;
	va_start(ap, fmt);
	printf("%s - ", ok ? "ok  " : "FAIL");
	vprintf(fmt, ap);
	putchar('\n');
	va_end(ap);
	fflush(stdout);
	fails += !ok;
}

static void sleep_s(double s)
{
	struct timespec ts = { (time_t)s, (long)((s - floor(s)) * 1e9) };
	nanosleep(&ts, NULL);
}

typedef struct cam {
	const lc_camera_ops *ops;
	void *st;
	lc_frame fr;
	feed_stamp stamp;
	int stamped;
} cam;

static int grab(cam *c, double not_before)
{
	lc_diag diag = { "" };
	if (c->ops->capture(c->st, not_before, &c->fr, &diag) < 0) {
		printf("     capture: %s\n", diag.msg);
		return -1;
	}
	c->stamped = feed_stamp_read(&c->fr.image, &c->stamp) == 0;
	return 0;
}

int check_main(int argc, char **argv)
{
	const char *config = NULL;
	uint64_t seed = 0;
	int have_seed = 0, n_rate = 90, n_acc = 24, n_fresh = 6;
	double bound = 0.25;
	for (int i = 1; i + 1 < argc; i += 2) {
		const char *a = argv[i], *v = argv[i + 1];
		if (!strcmp(a, "-c")) config = v;
		else if (!strcmp(a, "--seed")) seed = strtoull(v, NULL, 0), have_seed = 1;
		else if (!strcmp(a, "--frames")) n_rate = atoi(v);
		else if (!strcmp(a, "--accuracy")) n_acc = atoi(v);
		else if (!strcmp(a, "--fresh")) n_fresh = atoi(v);
		else if (!strcmp(a, "--bound")) bound = atof(v);
		else config = NULL, i = argc;
	}
	if (!config || !have_seed || n_rate < 10 || n_acc < 1 || n_fresh < 1) {
		fputs("usage: lasercal-v4l2feed check -c CONFIG --seed SEED [--frames N>=10] [--accuracy N] [--fresh N] [--bound S]\n",
		      stderr);
		return LC_EXIT_USAGE;
	}
	lc_config cfg;
	lc_diag diag = { "" };
	if (lc_config_load(config, &cfg, &diag) < 0) {
		fprintf(stderr, "lasercal-v4l2feed: %s\n", diag.msg);
		return LC_EXIT_USAGE;
	}
	cam c = { .ops = lc_camera_driver(cfg.camera.name) };
	if (!c.ops || strcmp(c.ops->name, "v4l2")) {
		fprintf(stderr, "lasercal-v4l2feed: %s: camera driver '%s'; test A needs v4l2\n", config,
			cfg.camera.name);
		return LC_EXIT_USAGE;
	}
	lc_driver_env env;
	lc_config_driver_env(&cfg, &cfg.camera, &env);
	if (c.ops->open(&env, &c.st, &diag) < 0) {
		fprintf(stderr, "lasercal-v4l2feed: %s\n", diag.msg);
		return LC_EXIT_HW;
	}
	int w, h;
	c.ops->frame_size(c.st, &w, &h);
	uint32_t fourcc;
	double interval;
	lc_v4l2_format(c.st, &fourcc, &interval);
	int64_t loop = -1;
	lc_v4l2_control_value(c.st, "loop_video", &loop);
	check(loop == 1, "the driver set control 'loop_video' = 1 (read back %lld)", (long long)loop);
	printf("     seed %llu (LC_SEED or --seed to replay), %dx%d, nominal %.2f fps\n", (unsigned long long)seed,
	       w, h, interval > 0 ? 1 / interval : 0.0);

	feed_scene sc[FEED_SCENES];
	for (int k = 0; k < FEED_SCENES; k++)
		if (feed_scene_render(seed, k, w, h, &sc[k], &diag) < 0) {
			fprintf(stderr, "lasercal-v4l2feed: %s\n", diag.msg);
			return 1;
		}

	/* ---- rate: back to back, after the frames queued before we started */
	lc_v4l2_stats st0, st1;
	for (int i = 0; i < 6; i++)
		if (grab(&c, 0) < 0)
			return 1;
	lc_v4l2_get_stats(c.st, &st0);
	double t_first = 0, t_last = 0;
	uint64_t seq_prev = 0, dropped = 0;
	uint32_t id_prev = 0;
	int repeats = 0, skips = 0, unstamped = 0, backwards = 0;
	for (int i = 0; i < n_rate; i++) {
		if (grab(&c, 0) < 0)
			return 1;
		if (i == 0)
			t_first = c.fr.timestamp;
		else
			dropped += c.fr.sequence - seq_prev - 1;
		t_last = c.fr.timestamp;
		seq_prev = c.fr.sequence;
		if (!c.stamped) {
			unstamped++;
			continue;
		}
		if (i > 0 && c.stamp.id == id_prev)
			repeats++;
		else if (i > 0 && c.stamp.id < id_prev)
			backwards++;
		else if (i > 0)
			skips += (int)(c.stamp.id - id_prev - 1);
		id_prev = c.stamp.id;
	}
	lc_v4l2_get_stats(c.st, &st1);
	double fps = (n_rate - 1) / (t_last - t_first);
	double nominal = interval > 0 ? 1 / interval : 0;
	printf("vm capture rate: %d frames %dx%d YUYV in %.2f s: %.1f fps of the nominal %.2f fps (%.0f %%), %llu dropped (capture sequence gaps); feeder frames %d repeated, %d skipped\n",
	       n_rate, w, h, t_last - t_first, fps, nominal, nominal > 0 ? 100 * fps / nominal : 0.0,
	       (unsigned long long)dropped, repeats, skips);
	check(unstamped == 0, "every captured frame carries a valid feeder stamp (%d without)", unstamped);
	check(backwards == 0, "feeder frames never come back out of order (%d did)", backwards);
	check(st1.dropped_corrupt == st0.dropped_corrupt, "no frame flagged corrupt (%llu)",
	      (unsigned long long)(st1.dropped_corrupt - st0.dropped_corrupt));
	check(fps > 0 && nominal > 0, "a capture rate and a nominal rate were measured");

	/* ---- accuracy: every frame against its scene's ground truth */
	lc_image work;
	if (lc_image_alloc(&work, w, h, 8, 0, &diag) < 0)
		return 1;
	lc_stripe_opts so;
	lc_stripe_opts_default(&so);
	lc_stripe_result res = { 0 };
	int identical = 0, detected = 0;
	double worst_rms = 0, worst_max = 0, sum_rms = 0, sum_rms2 = 0;
	size_t min_pts = (size_t)-1;
	for (int i = 0; i < n_acc; i++) {
		if (grab(&c, 0) < 0)
			return 1;
		if (!c.stamped)
			continue;
		const feed_scene *s = &sc[c.stamp.id % FEED_SCENES];
		int same = 1;
		for (int y = 0; y < h; y++) {
			const uint8_t *a = lc_image_row8(&c.fr.image, y), *b = lc_image_row8(&s->img, y);
			memcpy((uint8_t *)work.data + (size_t)y * work.stride, y < STAMP_CLEAR ? b : a, (size_t)w);
			if (y >= STAMP_ROWS && memcmp(a, b, (size_t)w))
				same = 0;
		}
		identical += same;
		if (lc_stripe_detect_once(&work, &so, &res, &diag) < 0) {
			printf("     detect: %s\n", diag.msg);
			continue;
		}
		if (res.n == 0)
			continue;
		detected++;
		double ss = 0, mx = 0;
		for (size_t k = 0; k < res.n; k++) {
			double d = lc_polyline_distance(&s->truth, res.pts[k].u, res.pts[k].v, NULL);
			ss += d * d;
			mx = fmax(mx, d);
		}
		double rms = sqrt(ss / (double)res.n);
		sum_rms += rms;
		sum_rms2 += rms * rms;
		worst_rms = fmax(worst_rms, rms);
		worst_max = fmax(worst_max, mx);
		if (res.n < min_pts)
			min_pts = res.n;
	}
	lc_stripe_result_free(&res);
	lc_image_free(&work);
	double mean = detected ? sum_rms / detected : 0;
	double spread = detected > 1 ? sqrt(fmax(0, (sum_rms2 - detected * mean * mean) / (detected - 1))) : 0;
	check(identical == n_acc, "%d of %d frames came back byte-identical to the rendered scene (below the stamp)",
	      identical, n_acc);
	check(detected == n_acc, "a stripe detected in %d of %d frames (fewest centres: %zu)", detected, n_acc,
	      detected ? min_pts : 0);
	printf("     distance of the detected centres to the true curve: RMS %.4f px (mean over frames, spread %.4f), worst frame %.4f px, worst point %.3f px\n",
	       mean, spread, worst_rms, worst_max);
	check(detected > 0 && worst_rms < 0.05 && worst_max < 0.3,
	      "centres match the ground truth (worst RMS %.4f < 0.05 px, worst point %.3f < 0.3 px)", worst_rms,
	      worst_max);
	check(detected > 0 && min_pts >= 300, "at least 300 centres per frame (%zu)", detected ? min_pts : 0);

	/* ---- fresh frames */
	lc_rng rng;
	lc_rng_seed(&rng, seed);
	double worst_fresh = 0, best_stale = INFINITY;
	int fresh_ok = 0;
	lc_v4l2_get_stats(c.st, &st0);
	for (int i = 0; i < n_fresh; i++) {
		double idle = 0.6 + 0.6 * lc_rng_uniform(&rng);
		sleep_s(idle);
		double t0 = feed_now();
		if (grab(&c, t0) < 0)
			return 1;
		double lag = c.stamped ? t0 - c.stamp.queued : INFINITY;
		worst_fresh = fmax(worst_fresh, lag);
		fresh_ok += c.stamped && c.fr.timestamp >= t0 && lag < bound;
		/* the same idling without the guarantee */
		sleep_s(idle);
		t0 = feed_now();
		if (grab(&c, 0) < 0)
			return 1;
		double stale = c.stamped ? t0 - c.stamp.queued : INFINITY;
		best_stale = fmin(best_stale, stale);
	}
	lc_v4l2_get_stats(c.st, &st1);
	printf("     after idling 0.6-1.2 s: capture(not_before = now) returned frames queued by the feeder at most %.3f s before now; capture(0) returned frames at least %.3f s old; %llu stale frames dropped\n",
	       worst_fresh, best_stale, (unsigned long long)(st1.dropped_stale - st0.dropped_stale));
	check(fresh_ok == n_fresh, "fresh-frame guarantee: %d of %d captures after idling show a frame queued less than %.2f s before", fresh_ok, n_fresh, bound);
	check(best_stale > bound, "without it the same idling returns old frames (youngest %.3f s > %.2f s): the check can fail",
	      best_stale, bound);
	check(st1.dropped_stale > st0.dropped_stale, "the driver dropped stale frames to get there (%llu)",
	      (unsigned long long)(st1.dropped_stale - st0.dropped_stale));

	for (int k = 0; k < FEED_SCENES; k++)
		feed_scene_free(&sc[k]);
	c.ops->close(c.st);
	lc_config_free(&cfg);
	printf("%s\n", fails ? "test A FAILED" : "test A passed");
	return fails ? 1 : 0;
}

/* lasercal-v4l2feed score RESULT WORLD: the positioning error of the result's
 * refined cell against the true cell of WORLD's sim camera, per plane, as
 * lasercald prints it for a simulated camera ("  plane N: mean X mm, max Y mm"). */
int score_main(int argc, char **argv)
{
	if (argc != 3) {
		fputs("usage: lasercal-v4l2feed score RESULT WORLD_CONFIG\n", stderr);
		return LC_EXIT_USAGE;
	}
	lc_diag diag = { "" };
	lc_solution sol;
	lc_config cfg;
	if (lc_result_read(argv[1], &sol, &diag) < 0 || lc_config_load(argv[2], &cfg, &diag) < 0) {
		fprintf(stderr, "lasercal-v4l2feed: %s\n", diag.msg);
		return LC_EXIT_DATA;
	}
	const lc_camera_ops *ops = lc_camera_driver(cfg.camera.name);
	lc_driver_env env;
	lc_config_driver_env(&cfg, &cfg.camera, &env);
	env.hub = lc_driver_hub_new();
	void *st = NULL;
	const lc_cell *ref = NULL;
	/* a camera that knows the true cell (sim) leaves it in the hub */
	if (!env.hub || !ops || ops->open(&env, &st, &diag) < 0 || !(ref = lc_driver_hub_reference(env.hub))) {
		fprintf(stderr, "lasercal-v4l2feed: %s: no true cell (camera driver sim needed) %s\n", argv[2],
			diag.msg);
		return LC_EXIT_USAGE;
	}
	lc_cell truth = *ref;
	printf("positioning error of back-projected points (estimated vs true cell):\n");
	for (int p = 0; p < truth.n_planes; p++) {
		double mean, max;
		if (lc_positioning_error(&sol.refined, &truth, p, &mean, &max) < 0) {
			printf("  plane %d: no error (the planes do not match)\n", p);
			continue;
		}
		printf("  plane %d: mean %.4f mm, max %.4f mm\n", p, mean, max);
	}
	printf("camera: fu %.2f (true %.2f), u0 %.2f (%.2f), v0 %.2f (%.2f), t_BC %.2f %.2f %.2f (%.2f %.2f %.2f)\n",
	       sol.refined.camera.fu, truth.camera.fu, sol.refined.camera.u0, truth.camera.u0, sol.refined.camera.v0,
	       truth.camera.v0, sol.refined.camera_in_base.t[0], sol.refined.camera_in_base.t[1],
	       sol.refined.camera_in_base.t[2], truth.camera_in_base.t[0], truth.camera_in_base.t[1],
	       truth.camera_in_base.t[2]);
	ops->close(st);
	lc_driver_hub_free(env.hub);
	lc_config_free(&cfg);
	return 0;
}
