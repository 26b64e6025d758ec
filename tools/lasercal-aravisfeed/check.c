/* lasercal-aravisfeed check -c CONFIG: the aravis driver (lasercald's own
 * code, through the registry) against a camera, printing "ok"/"FAIL" lines
 * and the numbers the e2e tests assert on:
 *   setting NAME = VALUE   what the camera reports for each configured
 *                          setting after the driver set it (--show NAME
 *                          for a feature of features:);
 *   frames                 --frames N captures with not_before = now: each
 *                          exposed at or after its not_before, frame ids
 *                          increasing; --ramp: each frame is byte for byte
 *                          the test pattern of Aravis's fake camera for its
 *                          frame id ((x + y + id) mod 255 for Mono8, mod
 *                          65535 for Mono16), so a frame patched together from
 *                          lost packets cannot pass;
 *   fresh                  --idle S (free running): after idling S s, the
 *                          frame delivered was made after the idling (its
 *                          id is at least S x rate / 2 newer);
 *   stats / rate           the driver's counters, frames/s and CPU time per
 *                          frame (this process: the driver and Aravis's
 *                          receiver thread).
 * --try CONFIG...: only open each (an open error per line, see try_open).
 * Exit 0 when every check passed, 1 when one failed, else the exit code of
 * the driver's error (3: the camera is gone or timed out). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <time.h>

#include "../../drivers/camera/aravis_sys.h"
#include "feed.h"
#include "lasercal/config.h"
#include "lasercal/driver.h"
#include "lasercal/log.h"
#include "lasercal/world_feed.h"

#define MAX_SHOW 16

static int fails;
#define check(...) lc_feed_check(&fails, __VA_ARGS__)

static double now_s(void)
{
	struct timespec ts;
	clock_gettime(CLOCK_MONOTONIC, &ts);
	return ts.tv_sec + ts.tv_nsec * 1e-9;
}

static double cpu_s(void)
{
	struct rusage ru;
	getrusage(RUSAGE_SELF, &ru);
	return ru.ru_utime.tv_sec + ru.ru_stime.tv_sec + (ru.ru_utime.tv_usec + ru.ru_stime.tv_usec) * 1e-6;
}

/* Pixels that differ from the fake camera's pattern for frame `id`. */
static long ramp_errors(const lc_image *im, uint64_t id)
{
	long bad = 0;
	for (int y = 0; y < im->height; y++)
		for (int x = 0; x < im->width; x++) {
			unsigned got = (unsigned)lc_image_get(im, x, y);
			if (im->bits == 8)
				bad += got != (x + y + id) % 255;
			else /* Aravis 0.8.26's fake Mono16 is big-endian: PFNC says little */
				bad += ((got >> 8) | (got & 0xff) << 8) != (x + y + id) % 65535;
		}
	return bad;
}

/* --try CONFIG...: open each, print "try CONFIG: exit N: MESSAGE" (the exit
 * code lasercald --capture gives for it), close: the open errors of many
 * configurations in one process. */
static int try_open(int n, char **configs)
{
	for (int i = 0; i < n; i++) {
		lc_config cfg;
		lc_diag diag = { "" };
		void *st = NULL;
		int rc = lc_config_load(configs[i], &cfg, &diag), loaded = rc == 0;
		const lc_camera_ops *ops = loaded ? lc_camera_driver(cfg.camera.name) : NULL;
		if (loaded && !ops)
			rc = lc_fail(&diag, LC_EINVAL, "camera driver '%s' is not compiled in", cfg.camera.name);
		if (ops) {
			lc_driver_env env;
			lc_config_driver_env(&cfg, &cfg.camera, &env);
			rc = ops->open(&env, &st, &diag);
			if (rc == 0)
				ops->close(st);
		}
		printf("try %s: exit %d: %s\n", configs[i], lc_exit_code(lc_driver_error(rc)),
		       rc == 0 ? "opened" : diag.msg);
		if (loaded)
			lc_config_free(&cfg);
	}
	return 0;
}

int check_main(int argc, char **argv)
{
	const char *config = NULL, *show[MAX_SHOW];
	int frames = 10, ramp = 0, n_show = 0;
	double idle = 0;
	if (argc >= 2 && !strcmp(argv[1], "--try")) {
		lc_log_level = LC_LOG_ERR;
		return try_open(argc - 2, argv + 2);
	}
	for (int i = 1; i < argc; i++) {
		const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
		if (!strcmp(a, "--ramp")) {
			ramp = 1;
			continue;
		}
		if (!v)
			goto usage;
		if (!strcmp(a, "-c")) config = v;
		else if (!strcmp(a, "--frames")) frames = atoi(v);
		else if (!strcmp(a, "--idle")) idle = atof(v);
		else if (!strcmp(a, "--show") && n_show < MAX_SHOW) show[n_show++] = v;
		else goto usage;
		i++;
	}
	if (!config || frames < 1 || idle < 0)
		goto usage;
	lc_log_level = LC_LOG_WARN;
	lc_config cfg;
	lc_diag diag = { "" };
	if (lc_config_load(config, &cfg, &diag) < 0) {
		fprintf(stderr, "lasercal-aravisfeed: %s\n", diag.msg);
		return LC_EXIT_USAGE;
	}
	const lc_camera_ops *ops = lc_camera_driver(cfg.camera.name);
	if (!ops || strcmp(ops->name, "aravis")) {
		fprintf(stderr, "lasercal-aravisfeed: %s: camera driver '%s'; the check needs aravis\n", config,
			cfg.camera.name);
		return LC_EXIT_USAGE;
	}
	lc_driver_env env;
	lc_config_driver_env(&cfg, &cfg.camera, &env);
	void *st;
	int rc = ops->open(&env, &st, &diag);
	if (rc < 0) {
		printf("open: %s\n", diag.msg);
		return lc_exit_code(lc_driver_error(rc));
	}
	int w, h;
	ops->frame_size(st, &w, &h);
	printf("format: %s %dx%d, %s\n", lc_aravis_pixel_format(st), w, h, lc_aravis_mode(st));
	static const char *const standard[] = { "exposure_us", "gain", "black_level", "frame_rate", "packet_size",
						"packet_delay_ns" };
	for (size_t i = 0; i < sizeof standard / sizeof standard[0]; i++) {
		double v;
		if (lc_aravis_setting_value(st, standard[i], &v) == 0)
			printf("setting %s = %g\n", standard[i], v);
	}
	for (int i = 0; i < n_show; i++) {
		double v;
		if (lc_aravis_setting_value(st, show[i], &v) == 0)
			printf("setting %s = %g\n", show[i], v);
		else
			check(0, "feature %s was configured and read back", show[i]);
	}

	lc_frame fr;
	uint64_t prev = 0;
	int ordered = 1, fresh = 1, got = 0;
	long ramp_bad = 0;
	int ramp_frames = 0;
	double t0 = now_s(), c0 = cpu_s();
	for (int i = 0; i < frames; i++) {
		double nb = now_s();
		if ((rc = ops->capture(st, nb, &fr, &diag)) < 0)
			break;
		got++;
		fresh &= fr.timestamp >= nb;
		/* block ids run 1..65535 and wrap */
		if (i > 0 && !(fr.sequence > prev || (prev > 65000 && fr.sequence < 1000)))
			ordered = 0;
		prev = fr.sequence;
		if (ramp) {
			long bad = ramp_errors(&fr.image, fr.sequence);
			ramp_bad += bad;
			ramp_frames += bad == 0;
		}
	}
	double dt = now_s() - t0, dc = cpu_s() - c0;
	lc_aravis_stats s;
	lc_aravis_get_stats(st, &s);
	printf("stats: captured %llu incomplete %llu bad %llu stale %llu retriggers %llu timeouts %llu missing_packets %llu resend_requests %llu resent_packets %llu\n",
	       (unsigned long long)s.captured, (unsigned long long)s.incomplete, (unsigned long long)s.bad,
	       (unsigned long long)s.stale, (unsigned long long)s.retriggers, (unsigned long long)s.timeouts,
	       (unsigned long long)s.stream.missing_packets, (unsigned long long)s.stream.resend_requests,
	       (unsigned long long)s.stream.resent_packets);
	printf("rate: %d frames in %.3f s: %.1f frames/s, %.3f ms CPU per frame\n", got, dt, got / dt,
	       got ? 1e3 * dc / got : 0.0);
	if (rc < 0) {
		printf("capture: %s\n", diag.msg);
		ops->close(st);
		lc_config_free(&cfg);
		return lc_exit_code(lc_driver_error(rc));
	}
	check(got == frames, "%d of %d captures delivered a frame", got, frames);
	check(fresh, "every frame exposed at or after the capture was asked for");
	check(ordered, "frame ids increase from capture to capture");
	if (ramp)
		check(ramp_frames == got, "%d of %d frames are the camera's test pattern for their frame id (%ld pixels differ)",
		      ramp_frames, got, ramp_bad);

	if (idle > 0) {
		double fps = 0;
		if (lc_aravis_setting_value(st, "frame_rate", &fps) < 0 || fps <= 0)
			fps = 25; /* Aravis's fake camera */
		struct timespec ts = { (time_t)idle, (long)((idle - floor(idle)) * 1e9) };
		nanosleep(&ts, NULL);
		double nb = now_s();
		if ((rc = ops->capture(st, nb, &fr, &diag)) < 0) {
			printf("capture: %s\n", diag.msg);
			ops->close(st);
			return lc_exit_code(lc_driver_error(rc));
		}
		uint64_t ahead = fr.sequence >= prev ? fr.sequence - prev : fr.sequence + 65535 - prev;
		printf("fresh: after idling %.2f s the frame delivered is %llu frames newer (%.0f frames/s), %.1f ms after the request\n",
		       idle, (unsigned long long)ahead, fps, (now_s() - nb) * 1e3);
		check((double)ahead >= idle * fps / 2 && fr.timestamp >= nb,
		      "after idling, a frame made after the request, not one queued before (%llu frames newer)",
		      (unsigned long long)ahead);
	}
	ops->close(st);
	lc_config_free(&cfg);
	return fails ? 1 : 0;
usage:
	fputs("usage: lasercal-aravisfeed check -c CONFIG [--frames N] [--ramp] [--idle S] [--show FEATURE]...\n"
	      "       lasercal-aravisfeed check --try CONFIG...\n",
	      stderr);
	return LC_EXIT_USAGE;
}
