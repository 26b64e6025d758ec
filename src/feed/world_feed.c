/* The test world's camera shared by the feeders (lasercal/world_feed.h):
 * the monitor-port client, the render thread, the score of a result. */
#include "lasercal/world_feed.h"

#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <poll.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include "lasercal/calibrate.h"
#include "lasercal/config.h"
#include "lasercal/driver.h"
#include "lasercal/link.h"
#include "lasercal/plan.h"
#include "lasercal/result.h"

struct lc_world_feed {
	lc_config cfg;
	const lc_camera_ops *ops;
	void *cam;
	lc_driver_hub *hub;      /* the sim camera's run: where the arm's state is told */
	lc_plan plan;
	int tty, w, h, ack_on_publish;
	pthread_t thread;
	int started;
	volatile int stop, failed;
	/* the current frame's luma (w x h), under lock */
	pthread_mutex_t lock;
	uint8_t *luma;
	uint64_t gen, shown_gen; /* frames published / the newest one shown */
	/* render statistics (the thread's) */
	uint64_t renders;
	double render_max_s, render_sum_s;
};

static double now_s(void)
{
	struct timespec ts;
	clock_gettime(CLOCK_MONOTONIC, &ts);
	return ts.tv_sec + ts.tv_nsec * 1e-9;
}

static void sleep_ms(long ms)
{
	struct timespec ts = { ms / 1000, (ms % 1000) * 1000000L };
	nanosleep(&ts, NULL);
}

static int tty_open(const char *path, lc_diag *diag)
{
	int fd = open(path, O_RDWR | O_NOCTTY | O_CLOEXEC);
	if (fd < 0)
		return lc_fail(diag, LC_EIO, "%s: cannot open the monitor port: %s", path, strerror(errno));
	struct termios tio;
	if (tcgetattr(fd, &tio) == 0) {
		cfmakeraw(&tio);
		tio.c_cflag |= CLOCAL | CREAD;
		cfsetispeed(&tio, B115200);
		cfsetospeed(&tio, B115200);
		tcsetattr(fd, TCSANOW, &tio);
	}
	tcflush(fd, TCIOFLUSH);
	return fd;
}

/* Ask the monitor port; 0 with the reply parsed, -1 on timeout or garbage. */
static int monitor_ask(int tty, double *t, double xyz[6], int *laser, int *moving)
{
	if (write(tty, "S\n", 2) != 2)
		return -1;
	char line[200];
	size_t n = 0;
	double end = now_s() + 1.0;
	while (n < sizeof line - 1) {
		int left = (int)ceil((end - now_s()) * 1000);
		struct pollfd p = { .fd = tty, .events = POLLIN };
		if (left <= 0 || poll(&p, 1, left) <= 0)
			return -1;
		ssize_t r = read(tty, line + n, 1);
		if (r <= 0)
			continue;
		if (line[n] == '\n')
			break;
		n += (size_t)r;
	}
	line[n] = 0;
	if (sscanf(line, "S %lf %lf %lf %lf %lf %lf %lf %d %d", t, &xyz[0], &xyz[1], &xyz[2], &xyz[3], &xyz[4],
		   &xyz[5], laser, moving) != 9)
		return -1;
	return 0;
}

/* The plan pose nearest to T (100 mm per unit of rotation), its distance. */
static size_t nearest_pose(const lc_plan *plan, const lc_rigid *T, double *dist)
{
	double best = INFINITY;
	size_t at = 0;
	for (size_t i = 0; i < plan->n; i++) {
		const lc_rigid *P = &plan->poses[i].hand;
		double d = 0;
		for (int k = 0; k < 3; k++)
			d += (P->t[k] - T->t[k]) * (P->t[k] - T->t[k]);
		for (int k = 0; k < 9; k++)
			d += 1e4 * (P->R[k] - T->R[k]) * (P->R[k] - T->R[k]);
		if (d < best)
			best = d, at = i;
	}
	*dist = sqrt(best);
	return at;
}

/* Render the scene at hand pose p with the laser on or off into slot, told
 * to the sim camera's hub as a run tells it: at a plan pose (the link rounds
 * poses to 0.001 mm: within 0.1 mm), that pose's index, which the arm's
 * error is keyed on, as in an in-process run; elsewhere -1 (an error drawn
 * per new pose seen). */
static int render(lc_world_feed *w, const double p[6], int laser, uint8_t *slot)
{
	lc_run_position pos = { .pose = -1, .settled = 1, .laser_on = laser };
	lc_staubli_to_rigid(p, &pos.flange);
	double dist = INFINITY;
	size_t at = w->plan.n ? nearest_pose(&w->plan, &pos.flange, &dist) : 0;
	pos.plane = w->plan.n ? w->plan.poses[at].plane : 0;
	if (dist < 0.1)
		pos.pose = (long)at;
	lc_driver_hub_tell(w->hub, &pos);
	lc_frame fr;
	lc_diag diag = { "" };
	double t0 = now_s();
	if (w->ops->capture(w->cam, 0, &fr, &diag) < 0) {
		fprintf(stderr, "world feed: render: %s\n", diag.msg);
		return -1;
	}
	for (int y = 0; y < w->h; y++)
		memcpy(slot + (size_t)y * (size_t)w->w, lc_image_row8(&fr.image, y), (size_t)w->w);
	double dt = now_s() - t0;
	w->renders++;
	w->render_sum_s += dt;
	w->render_max_s = fmax(w->render_max_s, dt);
	return 0;
}

static void ack(lc_world_feed *w, double t_s)
{
	char line[48];
	int len = snprintf(line, sizeof line, "R %.4f\n", t_s);
	if (write(w->tty, line, (size_t)len) != len)
		fprintf(stderr, "world feed: monitor port: short write\n");
}

/* The arm is rendered at rest only (a render can take longer than a poll;
 * frames taken in motion are never used, and the emulator's settle time
 * leaves the render time to finish), with the laser in its state first,
 * then in the other, so that a laser switch shows at once. */
static void *world_thread(void *arg)
{
	lc_world_feed *w = arg;
	size_t npx = (size_t)w->w * (size_t)w->h;
	uint8_t *slot[2] = { malloc(npx), malloc(npx) };
	if (!slot[0] || !slot[1]) {
		fprintf(stderr, "world feed: out of memory\n");
		w->failed = 1;
		free(slot[0]);
		free(slot[1]);
		return NULL;
	}
	double rest[6] = { NAN }, prev[6] = { NAN };
	int valid[2] = { 0, 0 }, shown = -1, warned = 0;
	while (!w->stop) {
		double p[6], t_s;
		int laser, moving;
		if (monitor_ask(w->tty, &t_s, p, &laser, &moving) < 0) {
			if (!warned++)
				fprintf(stderr, "world feed: no answer from the arm's monitor port\n");
			continue;
		}
		laser = !!laser;
		int in_motion = memcmp(p, prev, sizeof p) != 0;
		memcpy(prev, p, sizeof p);
		if (!in_motion && memcmp(p, rest, sizeof p)) {
			memcpy(rest, p, sizeof p);
			valid[0] = valid[1] = 0;
			shown = -1;
		}
		int todo = in_motion ? -1 : !valid[laser] ? laser : shown != laser ? -2 : !valid[!laser] ? !laser : -1;
		if (todo >= 0) {
			if (render(w, p, todo, slot[todo]) == 0)
				valid[todo] = 1;
			/* the other laser state too before the arm counts as at rest,
			 * so that a laser switch shows at once */
			if (todo == laser && !valid[!laser] && render(w, p, !laser, slot[!laser]) == 0)
				valid[!laser] = 1;
			if (todo == laser)
				todo = -2;
		}
		if (todo == -2 && valid[laser]) {
			pthread_mutex_lock(&w->lock);
			memcpy(w->luma, slot[laser], npx);
			uint64_t g = ++w->gen;
			if (w->ack_on_publish)
				w->shown_gen = g;
			pthread_mutex_unlock(&w->lock);
			shown = laser;
			/* tell the world's arm once the camera path has shown it */
			for (double end = now_s() + 2.0; !w->stop && now_s() < end; sleep_ms(2)) {
				pthread_mutex_lock(&w->lock);
				int done = w->shown_gen >= g;
				pthread_mutex_unlock(&w->lock);
				if (done) {
					ack(w, t_s);
					break;
				}
			}
		} else if (todo == -1) {
			sleep_ms(10);
		}
	}
	free(slot[0]);
	free(slot[1]);
	return NULL;
}

int lc_world_feed_open(const char *config, const char *tty, int ack_on_publish, lc_world_feed **out,
		       lc_diag *diag)
{
	*out = NULL;
	lc_world_feed *w = calloc(1, sizeof *w);
	if (!w)
		return lc_fail(diag, LC_ENOMEM, "world feed: out of memory");
	w->tty = -1;
	w->ack_on_publish = ack_on_publish;
	pthread_mutex_init(&w->lock, NULL);
	int rc = lc_config_load(config, &w->cfg, diag);
	if (rc < 0) {
		free(w);
		return rc;
	}
	w->ops = lc_camera_driver(w->cfg.camera.name);
	if (!w->ops) {
		rc = lc_fail(diag, LC_EINVAL, "%s: camera driver '%s' is not compiled in", config, w->cfg.camera.name);
		goto fail;
	}
	if (!(w->hub = lc_driver_hub_new())) {
		rc = lc_fail(diag, LC_ENOMEM, "world feed: out of memory");
		goto fail;
	}
	lc_driver_env env;
	lc_config_driver_env(&w->cfg, &w->cfg.camera, &env);
	env.hub = w->hub;
	if ((rc = w->ops->open(&env, &w->cam, diag)) < 0 || (rc = lc_plan_build(&w->cfg, &w->plan, diag)) < 0)
		goto fail;
	/* a camera that renders the true cell leaves it in the hub */
	if (!lc_driver_hub_reference(w->hub)) {
		rc = lc_fail(diag, LC_EINVAL, "%s: the world needs a camera that renders the true cell (driver sim), not '%s'",
			     config, w->cfg.camera.name);
		goto fail;
	}
	w->ops->frame_size(w->cam, &w->w, &w->h);
	if (!(w->luma = calloc((size_t)w->w * (size_t)w->h, 1))) {
		rc = lc_fail(diag, LC_ENOMEM, "world feed: out of memory");
		goto fail;
	}
	if ((w->tty = tty_open(tty, diag)) < 0) {
		rc = w->tty;
		goto fail;
	}
	*out = w;
	return 0;
fail:
	lc_world_feed_close(w, NULL);
	return rc;
}

void lc_world_feed_size(const lc_world_feed *w, int *width, int *height)
{
	*width = w->w;
	*height = w->h;
}

int lc_world_feed_start(lc_world_feed *w, lc_diag *diag)
{
	if (pthread_create(&w->thread, NULL, world_thread, w) != 0)
		return lc_fail(diag, LC_ENOMEM, "world feed: cannot start the render thread");
	w->started = 1;
	return 0;
}

uint64_t lc_world_feed_copy(lc_world_feed *w, uint8_t *dst, size_t row_bytes, int step)
{
	pthread_mutex_lock(&w->lock);
	uint64_t g = w->gen;
	for (int y = 0; g && y < w->h; y++) {
		const uint8_t *s = w->luma + (size_t)y * (size_t)w->w;
		uint8_t *d = dst + (size_t)y * row_bytes;
		if (step == 1)
			memcpy(d, s, (size_t)w->w);
		else
			for (int x = 0; x < w->w; x++)
				d[(size_t)x * (size_t)step] = s[x];
	}
	pthread_mutex_unlock(&w->lock);
	return g;
}

void lc_world_feed_shown(lc_world_feed *w, uint64_t gen)
{
	pthread_mutex_lock(&w->lock);
	if (gen > w->shown_gen)
		w->shown_gen = gen;
	pthread_mutex_unlock(&w->lock);
}

int lc_world_feed_failed(const lc_world_feed *w)
{
	return w->failed;
}

void lc_world_feed_close(lc_world_feed *w, FILE *report)
{
	if (!w)
		return;
	if (w->started) {
		w->stop = 1;
		pthread_join(w->thread, NULL);
	}
	if (report)
		fprintf(report, "%llu scenes rendered (%.3f s each, at most %.3f s)", (unsigned long long)w->renders,
			w->renders ? w->render_sum_s / (double)w->renders : 0.0, w->render_max_s);
	if (w->tty >= 0)
		close(w->tty);
	if (w->cam)
		w->ops->close(w->cam);
	lc_driver_hub_free(w->hub);
	lc_plan_free(&w->plan);
	lc_config_free(&w->cfg);
	free(w->luma);
	pthread_mutex_destroy(&w->lock);
	free(w);
}

int lc_world_feed_score(const char *result, const char *world_config, FILE *out, const char *prog)
{
	lc_diag diag = { "" };
	lc_solution sol;
	lc_config cfg;
	if (lc_result_read(result, &sol, &diag) < 0 || lc_config_load(world_config, &cfg, &diag) < 0) {
		fprintf(stderr, "%s: %s\n", prog, diag.msg);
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
		fprintf(stderr, "%s: %s: no true cell (camera driver sim needed) %s\n", prog, world_config, diag.msg);
		if (st)
			ops->close(st);
		lc_driver_hub_free(env.hub);
		lc_config_free(&cfg);
		return LC_EXIT_USAGE;
	}
	lc_cell truth = *ref;
	fprintf(out, "positioning error of back-projected points (estimated vs true cell):\n");
	for (int p = 0; p < truth.n_planes; p++) {
		double mean, max;
		if (lc_positioning_error(&sol.refined, &truth, p, &mean, &max) < 0) {
			fprintf(out, "  plane %d: no error (the planes do not match)\n", p);
			continue;
		}
		fprintf(out, "  plane %d: mean %.4f mm, max %.4f mm\n", p, mean, max);
	}
	fprintf(out, "camera: fu %.2f (true %.2f), u0 %.2f (%.2f), v0 %.2f (%.2f), t_BC %.2f %.2f %.2f (%.2f %.2f %.2f)\n",
		sol.refined.camera.fu, truth.camera.fu, sol.refined.camera.u0, truth.camera.u0, sol.refined.camera.v0,
		truth.camera.v0, sol.refined.camera_in_base.t[0], sol.refined.camera_in_base.t[1],
		sol.refined.camera_in_base.t[2], truth.camera_in_base.t[0], truth.camera_in_base.t[1],
		truth.camera_in_base.t[2]);
	ops->close(st);
	lc_driver_hub_free(env.hub);
	lc_config_free(&cfg);
	return LC_EXIT_OK;
}

void lc_feed_check(int *fails, int ok, const char *fmt, ...)
{
	va_list ap;
	va_start(ap, fmt);
	printf("%s - ", ok ? "ok  " : "FAIL");
	vprintf(fmt, ap);
	putchar('\n');
	va_end(ap);
	fflush(stdout);
	*fails += !ok;
}
