/* lasercal-v4l2feed feed: set up vivid's output -> capture loopback (capture
 * input HDMI, output HDMI, both 640x480p59.94 DV timings, YUYV) and keep the
 * video output queue full: every buffer the output device hands back is
 * refilled with the current frame and queued again at once (an empty output
 * queue makes vivid's capture show its test pattern instead of our frame).
 *
 * --pattern SEED: frame id k shows test-A scene k mod FEED_SCENES, stamped.
 * --world CONFIG --monitor TTY: a render thread asks the emulated arm's
 * monitor port ("S") for its pose and laser state, tells them to the sim
 * camera driver of CONFIG as a run would (its hub: the simulated cell with
 * the true cell and the arm's positioning error), with the working plane of
 * the nearest plan pose in place, renders, and swaps the frame in as the
 * current one. The feeder never talks to
 * lasercald: only to the arm's read-only port and to the video device. */
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <poll.h>
#include <pthread.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <termios.h>
#include <unistd.h>

#include <linux/v4l2-dv-timings.h>
#include <linux/videodev2.h>

#include "feed.h"
#include "lasercal/config.h"
#include "lasercal/driver.h"
#include "lasercal/link.h"
#include "lasercal/plan.h"

#define MAX_OUT_BUFS 16

typedef struct world {
	lc_config cfg;
	const lc_camera_ops *ops;
	lc_driver_hub *hub;   /* the sim camera's run: where the arm's state is told */
	void *cam;
	lc_plan plan;
	int tty;
	pthread_t thread;
	uint64_t renders;
	double render_max_s, render_sum_s;
} world;

typedef struct feeder {
	int w, h;
	/* the current frame's luma (w x h), under lock */
	pthread_mutex_t lock;
	uint8_t *luma;
	int have_luma;
	uint64_t gen, shown_gen;   /* frames published / the newest one the output has shown */
	uint64_t buf_gen[MAX_OUT_BUFS];
	/* --pattern */
	uint64_t seed;
	feed_scene scenes[FEED_SCENES];
	int pattern;
	world *wd;
} feeder;

static volatile sig_atomic_t quit;
static void on_signal(int sig) { (void)sig; quit = 1; }

static int xioctl(int fd, unsigned long req, void *arg)
{
	int rc;
	do
		rc = ioctl(fd, req, arg);
	while (rc < 0 && errno == EINTR);
	return rc;
}

static int fail(const char *dev, const char *what)
{
	fprintf(stderr, "lasercal-v4l2feed: %s: %s: %s\n", dev, what, strerror(errno));
	return -1;
}

static const struct v4l2_dv_timings timings_640x480 = V4L2_DV_BT_CEA_640X480P59_94;

/* Capture side of the loop: input `input` (vivid: 3 = HDMI) at 640x480p.
 * The format and the controls are lasercald's (its camera config). */
static int setup_capture(const char *dev, int input)
{
	int fd = open(dev, O_RDWR | O_CLOEXEC);
	if (fd < 0)
		return fail(dev, "open");
	struct v4l2_dv_timings t = timings_640x480;
	int rc = 0;
	if (xioctl(fd, VIDIOC_S_INPUT, &input) < 0)
		rc = fail(dev, "VIDIOC_S_INPUT");
	else if (xioctl(fd, VIDIOC_S_DV_TIMINGS, &t) < 0)
		rc = fail(dev, "VIDIOC_S_DV_TIMINGS (capture)");
	close(fd);
	return rc;
}

typedef struct out_dev {
	const char *name;
	int fd;
	void *buf[MAX_OUT_BUFS];
	size_t len[MAX_OUT_BUFS];
	unsigned n;
	uint32_t bpl;
} out_dev;

static int setup_output(out_dev *o, int output, int w, int h, unsigned nbuf)
{
	o->fd = open(o->name, O_RDWR | O_NONBLOCK | O_CLOEXEC);
	if (o->fd < 0)
		return fail(o->name, "open");
	struct v4l2_dv_timings t = timings_640x480;
	if (xioctl(o->fd, VIDIOC_S_OUTPUT, &output) < 0)
		return fail(o->name, "VIDIOC_S_OUTPUT");
	if (xioctl(o->fd, VIDIOC_S_DV_TIMINGS, &t) < 0)
		return fail(o->name, "VIDIOC_S_DV_TIMINGS (output)");
	struct v4l2_format f;
	memset(&f, 0, sizeof f);
	f.type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
	f.fmt.pix.width = (uint32_t)w;
	f.fmt.pix.height = (uint32_t)h;
	f.fmt.pix.pixelformat = V4L2_PIX_FMT_YUYV;
	f.fmt.pix.field = V4L2_FIELD_NONE;
	if (xioctl(o->fd, VIDIOC_S_FMT, &f) < 0)
		return fail(o->name, "VIDIOC_S_FMT (output)");
	if (f.fmt.pix.width != (uint32_t)w || f.fmt.pix.height != (uint32_t)h ||
	    f.fmt.pix.pixelformat != V4L2_PIX_FMT_YUYV) {
		fprintf(stderr, "lasercal-v4l2feed: %s: output format %dx%d YUYV refused (got %ux%u)\n", o->name, w,
			h, f.fmt.pix.width, f.fmt.pix.height);
		return -1;
	}
	o->bpl = f.fmt.pix.bytesperline ? f.fmt.pix.bytesperline : (uint32_t)(2 * w);
	struct v4l2_requestbuffers rb = { .count = nbuf, .type = V4L2_BUF_TYPE_VIDEO_OUTPUT,
					  .memory = V4L2_MEMORY_MMAP };
	if (xioctl(o->fd, VIDIOC_REQBUFS, &rb) < 0)
		return fail(o->name, "VIDIOC_REQBUFS (output)");
	if (rb.count < 2 || rb.count > MAX_OUT_BUFS) {
		fprintf(stderr, "lasercal-v4l2feed: %s: %u output buffers\n", o->name, rb.count);
		return -1;
	}
	o->n = rb.count;
	for (unsigned i = 0; i < o->n; i++) {
		struct v4l2_buffer b = { .index = i, .type = V4L2_BUF_TYPE_VIDEO_OUTPUT, .memory = V4L2_MEMORY_MMAP };
		if (xioctl(o->fd, VIDIOC_QUERYBUF, &b) < 0)
			return fail(o->name, "VIDIOC_QUERYBUF");
		o->buf[i] = mmap(NULL, b.length, PROT_READ | PROT_WRITE, MAP_SHARED, o->fd, b.m.offset);
		if (o->buf[i] == MAP_FAILED)
			return fail(o->name, "mmap");
		o->len[i] = b.length;
	}
	return 0;
}

/* One YUYV frame from the current luma (chroma neutral), then the stamp. */
static void fill(feeder *fd, out_dev *o, unsigned idx, uint32_t id, int stamp)
{
	uint8_t *dst = o->buf[idx];
	const uint8_t *src = NULL;
	if (fd->pattern) {
		src = fd->scenes[id % FEED_SCENES].img.data;
	} else {
		pthread_mutex_lock(&fd->lock);
		src = fd->have_luma ? fd->luma : NULL;
		fd->buf_gen[idx] = fd->gen;
	}
	for (int y = 0; y < fd->h; y++) {
		uint8_t *d = dst + (size_t)y * o->bpl;
		const uint8_t *s = src ? src + (size_t)y * (size_t)fd->w : NULL;
		for (int x = 0; x < fd->w; x++) {
			d[2 * x] = s ? s[x] : 12;
			d[2 * x + 1] = 128;
		}
	}
	if (!fd->pattern)
		pthread_mutex_unlock(&fd->lock);
	if (stamp) {
		feed_stamp st = { .id = id, .queued = feed_now() };
		feed_stamp_write(dst, o->bpl, 2, fd->w, &st);
	}
}

static int queue(out_dev *o, unsigned idx)
{
	struct v4l2_buffer b = { .index = idx, .type = V4L2_BUF_TYPE_VIDEO_OUTPUT, .memory = V4L2_MEMORY_MMAP,
				 .bytesused = (uint32_t)o->len[idx], .field = V4L2_FIELD_NONE };
	if (xioctl(o->fd, VIDIOC_QBUF, &b) < 0)
		return fail(o->name, "VIDIOC_QBUF (output)");
	return 0;
}

/* ------------------------------------------------------------ --world --- */

static int tty_open(const char *path)
{
	int fd = open(path, O_RDWR | O_NOCTTY | O_CLOEXEC);
	if (fd < 0)
		return fail(path, "open");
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
	double end = feed_now() + 1.0;
	while (n < sizeof line - 1) {
		int left = (int)ceil((end - feed_now()) * 1000);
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

/* The working plane in place: the one of the nearest pose of the plan. */
static int plane_at(const lc_plan *plan, const lc_rigid *T)
{
	double best = INFINITY;
	int plane = 0;
	for (size_t i = 0; i < plan->n; i++) {
		const lc_rigid *P = &plan->poses[i].hand;
		double d = 0;
		for (int k = 0; k < 3; k++)
			d += (P->t[k] - T->t[k]) * (P->t[k] - T->t[k]);
		for (int k = 0; k < 9; k++) /* 100 mm per unit of rotation */
			d += 1e4 * (P->R[k] - T->R[k]) * (P->R[k] - T->R[k]);
		if (d < best)
			best = d, plane = plan->poses[i].plane;
	}
	return plane;
}

/* Render the scene at hand pose p with the laser on or off into slot. */
static int world_render(feeder *fd, const double p[6], int laser, uint8_t *slot)
{
	world *wd = fd->wd;
	/* not a plan pose (-1): the arm's error is drawn per new pose seen */
	lc_run_position pos = { .pose = -1, .settled = 1, .laser_on = laser };
	lc_staubli_to_rigid(p, &pos.flange);
	pos.plane = plane_at(&wd->plan, &pos.flange);
	lc_driver_hub_tell(wd->hub, &pos);
	lc_frame fr;
	lc_diag diag = { "" };
	double t0 = feed_now();
	if (wd->ops->capture(wd->cam, 0, &fr, &diag) < 0) {
		fprintf(stderr, "lasercal-v4l2feed: render: %s\n", diag.msg);
		return -1;
	}
	for (int y = 0; y < fd->h; y++)
		memcpy(slot + (size_t)y * (size_t)fd->w, lc_image_row8(&fr.image, y), (size_t)fd->w);
	double dt = feed_now() - t0;
	wd->renders++;
	wd->render_sum_s += dt;
	wd->render_max_s = fmax(wd->render_max_s, dt);
	return 0;
}

/* The arm is rendered at rest only (a render takes longer under TCG than a
 * poll; frames taken in motion are never used, and the emulator's settle
 * time leaves the render time to finish), with the laser in its state first,
 * then in the other, so that a laser switch shows at once. */
static void *world_thread(void *arg)
{
	feeder *fd = arg;
	world *wd = fd->wd;
	size_t npx = (size_t)fd->w * (size_t)fd->h;
	uint8_t *slot[2] = { malloc(npx), malloc(npx) };
	if (!slot[0] || !slot[1]) {
		fprintf(stderr, "lasercal-v4l2feed: out of memory\n");
		quit = 1;
		return NULL;
	}
	double rest[6] = { NAN }, prev[6] = { NAN };
	int valid[2] = { 0, 0 }, shown = -1, warned = 0;
	while (!quit) {
		double p[6], t_s;
		int laser, moving;
		if (monitor_ask(wd->tty, &t_s, p, &laser, &moving) < 0) {
			if (!warned++)
				fprintf(stderr, "lasercal-v4l2feed: no answer from the arm's monitor port\n");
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
			if (world_render(fd, p, todo, slot[todo]) == 0)
				valid[todo] = 1;
			/* the other laser state too before the arm counts as at rest,
			 * so that a laser switch shows at once */
			if (todo == laser && !valid[!laser] && world_render(fd, p, !laser, slot[!laser]) == 0)
				valid[!laser] = 1;
			if (todo == laser)
				todo = -2;
		}
		if (todo == -2 && valid[laser]) {
			pthread_mutex_lock(&fd->lock);
			memcpy(fd->luma, slot[laser], npx);
			fd->have_luma = 1;
			uint64_t g = ++fd->gen;
			pthread_mutex_unlock(&fd->lock);
			shown = laser;
			/* tell the world's arm once the output has shown the frame (the
			 * emulator's --monitor-gate): its buffer came back dequeued */
			for (double end = feed_now() + 2.0; !quit && feed_now() < end;) {
				pthread_mutex_lock(&fd->lock);
				int done = fd->shown_gen >= g;
				pthread_mutex_unlock(&fd->lock);
				if (done) {
					char ack[48];
					int len = snprintf(ack, sizeof ack, "R %.4f\n", t_s);
					if (write(wd->tty, ack, (size_t)len) != len)
						fprintf(stderr, "lasercal-v4l2feed: monitor port: short write\n");
					break;
				}
				struct timespec ts = { 0, 2 * 1000 * 1000 };
				nanosleep(&ts, NULL);
			}
		} else if (todo == -1) {
			struct timespec ts = { 0, 10 * 1000 * 1000 };
			nanosleep(&ts, NULL);
		}
	}
	free(slot[0]);
	free(slot[1]);
	return NULL;
}

static int world_open(world *wd, const char *config, const char *tty, int *w, int *h)
{
	lc_diag diag = { "" };
	if (lc_config_load(config, &wd->cfg, &diag) < 0) {
		fprintf(stderr, "lasercal-v4l2feed: %s\n", diag.msg);
		return -1;
	}
	wd->ops = lc_camera_driver(wd->cfg.camera.name);
	if (!wd->ops || strcmp(wd->ops->name, "sim")) {
		fprintf(stderr, "lasercal-v4l2feed: %s: the world needs a rendering camera (driver sim), not '%s'\n",
			config, wd->cfg.camera.name);
		return -1;
	}
	if (!(wd->hub = lc_driver_hub_new())) {
		fprintf(stderr, "lasercal-v4l2feed: out of memory\n");
		return -1;
	}
	lc_driver_env env;
	lc_config_driver_env(&wd->cfg, &wd->cfg.camera, &env);
	env.hub = wd->hub;
	if (wd->ops->open(&env, &wd->cam, &diag) < 0 || lc_plan_build(&wd->cfg, &wd->plan, &diag) < 0) {
		fprintf(stderr, "lasercal-v4l2feed: %s\n", diag.msg);
		return -1;
	}
	wd->ops->frame_size(wd->cam, w, h);
	wd->tty = tty_open(tty);
	return wd->tty < 0 ? -1 : 0;
}

/* ---------------------------------------------------------------- main --- */

int feed_main(int argc, char **argv)
{
	const char *out = "/dev/video1", *cap = "/dev/video0", *world_cfg = NULL, *mon = NULL, *ready = NULL;
	int input = 3, output = 1, have_seed = 0;
	unsigned nbuf = 3;
	feeder fd = { .w = 640, .h = 480, .lock = PTHREAD_MUTEX_INITIALIZER };
	for (int i = 1; i < argc; i++) {
		const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
		if (!v)
			goto usage;
		if (!strcmp(a, "--out")) out = v;
		else if (!strcmp(a, "--cap")) cap = v;
		else if (!strcmp(a, "--pattern")) fd.seed = strtoull(v, NULL, 0), have_seed = 1;
		else if (!strcmp(a, "--world")) world_cfg = v;
		else if (!strcmp(a, "--monitor")) mon = v;
		else if (!strcmp(a, "--input")) input = atoi(v);
		else if (!strcmp(a, "--output")) output = atoi(v);
		else if (!strcmp(a, "--buffers")) nbuf = (unsigned)atoi(v);
		else if (!strcmp(a, "--ready")) ready = v;
		else goto usage;
		i++;
	}
	if (have_seed == !!world_cfg || !world_cfg != !mon)
		goto usage;
	signal(SIGPIPE, SIG_IGN);
	struct sigaction sa = { .sa_handler = on_signal };
	sigaction(SIGTERM, &sa, NULL);
	sigaction(SIGINT, &sa, NULL);

	world wd;
	memset(&wd, 0, sizeof wd);
	if (have_seed) {
		fd.pattern = 1;
		for (int k = 0; k < FEED_SCENES; k++) {
			lc_diag diag = { "" };
			if (feed_scene_render(fd.seed, k, fd.w, fd.h, &fd.scenes[k], &diag) < 0) {
				fprintf(stderr, "lasercal-v4l2feed: %s\n", diag.msg);
				return 1;
			}
		}
	} else {
		int w, h;
		if (world_open(&wd, world_cfg, mon, &w, &h) < 0)
			return 1;
		if (w != fd.w || h != fd.h) {
			fprintf(stderr, "lasercal-v4l2feed: %s: the true camera is %dx%d; the loop runs at %dx%d\n",
				world_cfg, w, h, fd.w, fd.h);
			return 1;
		}
		fd.wd = &wd;
		fd.luma = calloc((size_t)fd.w * (size_t)fd.h, 1);
		if (!fd.luma)
			return 1;
	}
	out_dev o = { .name = out, .fd = -1 };
	if (setup_capture(cap, input) < 0 || setup_output(&o, output, fd.w, fd.h, nbuf) < 0)
		return 1;
	if (!fd.pattern && pthread_create(&wd.thread, NULL, world_thread, &fd) != 0) {
		fprintf(stderr, "lasercal-v4l2feed: cannot start the render thread\n");
		return 1;
	}
	uint32_t id = 0;
	for (unsigned i = 0; i < o.n; i++) {
		fill(&fd, &o, i, id++, fd.pattern);
		if (queue(&o, i) < 0)
			return 1;
	}
	int type = V4L2_BUF_TYPE_VIDEO_OUTPUT;
	if (xioctl(o.fd, VIDIOC_STREAMON, &type) < 0)
		return fail(out, "VIDIOC_STREAMON (output)"), 1;
	fprintf(stderr, "lasercal-v4l2feed: feeding %s (%u buffers, %dx%d YUYV, %s) looped to %s input %d\n", out,
		o.n, fd.w, fd.h, fd.pattern ? "test pattern" : "the cell at the arm's pose", cap, input);
	if (ready) {
		FILE *f = fopen(ready, "w");
		if (f)
			fclose(f);
	}
	double t0 = feed_now();
	int rc = 0;
	while (!quit) {
		struct pollfd p = { .fd = o.fd, .events = POLLOUT };
		int n = poll(&p, 1, 1000);
		if (n <= 0)
			continue;
		struct v4l2_buffer b = { .type = V4L2_BUF_TYPE_VIDEO_OUTPUT, .memory = V4L2_MEMORY_MMAP };
		if (xioctl(o.fd, VIDIOC_DQBUF, &b) < 0) {
			if (errno == EAGAIN)
				continue;
			rc = fail(out, "VIDIOC_DQBUF (output)");
			break;
		}
		if (!fd.pattern) {
			pthread_mutex_lock(&fd.lock);
			if (fd.buf_gen[b.index] > fd.shown_gen)
				fd.shown_gen = fd.buf_gen[b.index];
			pthread_mutex_unlock(&fd.lock);
		}
		fill(&fd, &o, b.index, id++, fd.pattern);
		if (queue(&o, b.index) < 0) {
			rc = -1;
			break;
		}
	}
	double dt = feed_now() - t0;
	fprintf(stderr, "lasercal-v4l2feed: %u frames in %.1f s (%.1f fps)", id, dt, dt > 0 ? id / dt : 0.0);
	if (!fd.pattern) {
		pthread_join(wd.thread, NULL);
		fprintf(stderr, ", %llu scenes rendered (%.3f s each, at most %.3f s)", (unsigned long long)wd.renders,
			wd.renders ? wd.render_sum_s / (double)wd.renders : 0.0, wd.render_max_s);
	}
	fputc('\n', stderr);
	xioctl(o.fd, VIDIOC_STREAMOFF, &type);
	return rc < 0;
usage:
	fputs("usage: lasercal-v4l2feed feed --out DEV --cap DEV (--pattern SEED | --world CONFIG --monitor TTY)\n"
	      "         [--input N] [--output N] [--buffers N] [--ready FILE]\n",
	      stderr);
	return LC_EXIT_USAGE;
}
