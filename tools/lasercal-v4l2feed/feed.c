/* lasercal-v4l2feed feed: set up vivid's output -> capture loopback (capture
 * input HDMI, output HDMI, both 640x480p59.94 DV timings, YUYV) and keep the
 * video output queue full: every buffer the output device hands back is
 * refilled with the current frame and queued again at once (an empty output
 * queue makes vivid's capture show its test pattern instead of our frame).
 *
 * --pattern SEED: frame id k shows test-A scene k mod FEED_SCENES, stamped.
 * --world CONFIG --monitor TTY: the simulated cell at the pose the emulated
 * arm reports on its monitor port (lasercal/world_feed.h); a frame counts as
 * shown once the output device hands its buffer back. */
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <linux/v4l2-dv-timings.h>
#include <linux/videodev2.h>

#include "feed.h"
#include "lasercal/world_feed.h"

#define MAX_OUT_BUFS 16

typedef struct feeder {
	int w, h;
	uint64_t buf_gen[MAX_OUT_BUFS]; /* --world: the frame generation each output buffer holds */
	/* --pattern */
	uint64_t seed;
	feed_scene scenes[FEED_SCENES];
	int pattern;
	lc_world_feed *wd;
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
	const uint8_t *src = fd->pattern ? fd->scenes[id % FEED_SCENES].img.data : NULL;
	for (int y = 0; y < fd->h; y++) {
		uint8_t *d = dst + (size_t)y * o->bpl;
		const uint8_t *s = src ? src + (size_t)y * (size_t)fd->w : NULL;
		for (int x = 0; x < fd->w; x++) {
			d[2 * x] = s ? s[x] : 12;
			d[2 * x + 1] = 128;
		}
	}
	if (!fd->pattern)
		fd->buf_gen[idx] = lc_world_feed_copy(fd->wd, dst, o->bpl, 2);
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

/* ---------------------------------------------------------------- main --- */

int feed_main(int argc, char **argv)
{
	const char *out = "/dev/video1", *cap = "/dev/video0", *world_cfg = NULL, *mon = NULL, *ready = NULL;
	int input = 3, output = 1, have_seed = 0;
	unsigned nbuf = 3;
	feeder fd = { .w = 640, .h = 480 };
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
		lc_diag diag = { "" };
		if (lc_world_feed_open(world_cfg, mon, 0, &fd.wd, &diag) < 0) {
			fprintf(stderr, "lasercal-v4l2feed: %s\n", diag.msg);
			return 1;
		}
		lc_world_feed_size(fd.wd, &w, &h);
		if (w != fd.w || h != fd.h) {
			fprintf(stderr, "lasercal-v4l2feed: %s: the true camera is %dx%d; the loop runs at %dx%d\n",
				world_cfg, w, h, fd.w, fd.h);
			return 1;
		}
	}
	out_dev o = { .name = out, .fd = -1 };
	if (setup_capture(cap, input) < 0 || setup_output(&o, output, fd.w, fd.h, nbuf) < 0)
		return 1;
	lc_diag why = { "" };
	if (!fd.pattern && lc_world_feed_start(fd.wd, &why) < 0) {
		fprintf(stderr, "lasercal-v4l2feed: %s\n", why.msg);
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
	while (!quit && !(fd.wd && lc_world_feed_failed(fd.wd))) {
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
		if (!fd.pattern) /* the output has shown what this buffer held */
			lc_world_feed_shown(fd.wd, fd.buf_gen[b.index]);
		fill(&fd, &o, b.index, id++, fd.pattern);
		if (queue(&o, b.index) < 0) {
			rc = -1;
			break;
		}
	}
	double dt = feed_now() - t0;
	fprintf(stderr, "lasercal-v4l2feed: %u frames in %.1f s (%.1f fps)", id, dt, dt > 0 ? id / dt : 0.0);
	if (!fd.pattern) {
		fputs(", ", stderr);
		lc_world_feed_close(fd.wd, stderr);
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
