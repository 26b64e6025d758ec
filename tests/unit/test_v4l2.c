/* v4l2 camera driver over a fake device: the syscall table (v4l2_sys.h)
 * points at an in-memory V4L2 device that implements the ioctls the driver
 * uses, buffers in malloc'ed memory and a script of what each DQBUF returns.
 * Cases: GREY / Y16 / Y12 / YUYV / UYVY frames arrive intact (luma taken from
 * the packed YUV formats, padded rows), a format or size the device changes
 * is refused naming both, controls looked up by name, clamped values reported,
 * missing controls named, DQBUF EIO and corrupt frames dropped and counted,
 * ENODEV mid-stream -> LC_ELINK, poll POLLERR / POLLHUP without a frame ->
 * LC_EIO / LC_ELINK (no spinning), poll timeout -> LC_ETIMEOUT, frames exposed
 * before not_before dropped, bad options with file:line, a regular file and a
 * missing path named; a real /dev/video* capture device if there is one. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>

#include <errno.h>
#include <fcntl.h>
#include <glob.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <time.h>
#include <unistd.h>

#include <linux/videodev2.h>

#include "../../drivers/camera/v4l2_sys.h"
#include "lasercal/config.h"
#include "lasercal/driver.h"
#include "lasercal/log.h"

extern const lc_camera_ops lc_camera_v4l2_ops;

static double now_s(void)
{
	struct timespec ts;
	clock_gettime(CLOCK_MONOTONIC, &ts);
	return ts.tv_sec + ts.tv_nsec * 1e-9;
}

/* ------------------------------------------------------- fake device --- */

#define FAKE_PATH "/fake/video0"
#define FAKE_FD 42
#define FAKE_MAX_BUFS 32

typedef struct fake_ctrl {
	uint32_t id;
	const char *name;
	uint32_t type;
	int64_t min, max, value;
	uint32_t flags;
} fake_ctrl;

/* One DQBUF: an errno, or a frame with these flags, bytes missing and age
 * (its timestamp is now - age). */
typedef struct fake_event {
	int err;
	uint32_t flags;
	uint32_t short_by;
	double age;
} fake_event;

static struct fake {
	uint32_t caps;
	uint32_t fourcc;
	int w, h;
	uint32_t pad;             /* bytes of padding per row */
	int force_w, force_h;     /* S_FMT answers this size when set */
	uint32_t force_fourcc;    /* ... and this format */
	uint32_t accept_only;     /* S_FMT refuses other formats (answers the current one) */
	fake_ctrl ctrl[8];
	int n_ctrl;
	unsigned n_bufs;
	size_t buf_len;
	uint8_t *mem[FAKE_MAX_BUFS];
	int queued[FAKE_MAX_BUFS];
	unsigned qorder[FAKE_MAX_BUFS], qhead, qcount;
	int streaming, fds, mapped;
	uint32_t tsflags;
	uint32_t seq;
	fake_event ev[64];
	int n_ev, next_ev;
	double fps;
	int fixed_rate;           /* no V4L2_CAP_TIMEPERFRAME */
	unsigned max_bufs;        /* REQBUFS grants at most this many (0: 32) */
} F;

static void fake_reset(void)
{
	for (unsigned i = 0; i < FAKE_MAX_BUFS; i++)
		free(F.mem[i]);
	memset(&F, 0, sizeof F);
	F.caps = V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_STREAMING;
	F.fourcc = V4L2_PIX_FMT_GREY;
	F.w = 64;
	F.h = 48;
	F.tsflags = V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC | V4L2_BUF_FLAG_TSTAMP_SRC_SOE;
	F.fps = 30;
	const fake_ctrl c[] = {
		{ V4L2_CID_EXPOSURE_AUTO, "Auto Exposure", V4L2_CTRL_TYPE_MENU, 0, 3, 3, 0 },
		{ V4L2_CID_EXPOSURE_ABSOLUTE, "Exposure Time, Absolute", V4L2_CTRL_TYPE_INTEGER, 1, 50, 10, 0 },
		{ V4L2_CID_GAIN, "Gain", V4L2_CTRL_TYPE_INTEGER, 0, 100, 20, 0 },
	};
	memcpy(F.ctrl, c, sizeof c);
	F.n_ctrl = 3;
}

static void fake_script(const fake_event *ev, int n)
{
	memcpy(F.ev, ev, (size_t)n * sizeof *ev);
	F.n_ev = n;
	F.next_ev = 0;
}

static int bpp(uint32_t f)
{
	return f == V4L2_PIX_FMT_GREY ? 1 : 2;
}

static uint32_t bytesperline(void)
{
	return (uint32_t)(F.w * bpp(F.fourcc)) + F.pad;
}

/* The true luma of pixel (x, y) of frame seq. */
static unsigned pattern(int x, int y, uint32_t seq)
{
	switch (F.fourcc) {
	case V4L2_PIX_FMT_Y16:
		return (unsigned)(x * 937 + y * 1201 + seq * 7) & 0xffff;
	case V4L2_PIX_FMT_Y12:
		return (unsigned)(x * 37 + y * 101 + seq * 7) & 0x0fff;
	case V4L2_PIX_FMT_Y10:
		return (unsigned)(x * 37 + y * 101 + seq * 7) & 0x03ff;
	default:
		return (unsigned)(x + 3 * y + seq) & 0xff;
	}
}

static void fill(uint8_t *p, uint32_t seq)
{
	uint32_t bpl = bytesperline();
	memset(p, 0xee, F.buf_len); /* padding and anything unused */
	for (int y = 0; y < F.h; y++) {
		uint8_t *r = p + (size_t)y * bpl;
		for (int x = 0; x < F.w; x++) {
			unsigned v = pattern(x, y, seq);
			switch (F.fourcc) {
			case V4L2_PIX_FMT_GREY:
				r[x] = (uint8_t)v;
				break;
			case V4L2_PIX_FMT_YUYV: /* chroma bytes that no luma value here has */
				r[2 * x] = (uint8_t)v;
				r[2 * x + 1] = x & 1 ? 0x3c : 0xc3;
				break;
			case V4L2_PIX_FMT_UYVY:
				r[2 * x] = x & 1 ? 0x3c : 0xc3;
				r[2 * x + 1] = (uint8_t)v;
				break;
			default: /* little-endian 16-bit */
				r[2 * x] = (uint8_t)(v & 0xff);
				r[2 * x + 1] = (uint8_t)(v >> 8);
				break;
			}
		}
	}
}

static int fail_errno(int e)
{
	errno = e;
	return -1;
}

static int fake_open(const char *path, int flags)
{
	(void)flags;
	if (strcmp(path, FAKE_PATH))
		return fail_errno(ENOENT);
	F.fds++;
	return FAKE_FD;
}

static int fake_close(int fd)
{
	assert_int_equal(fd, FAKE_FD);
	F.fds--;
	return 0;
}

static void fill_pix(struct v4l2_pix_format *p)
{
	p->width = (uint32_t)F.w;
	p->height = (uint32_t)F.h;
	p->pixelformat = F.fourcc;
	p->field = V4L2_FIELD_NONE;
	p->bytesperline = bytesperline();
	p->sizeimage = p->bytesperline * (uint32_t)F.h;
}

static int fake_ctrl_index(uint32_t id)
{
	for (int i = 0; i < F.n_ctrl; i++)
		if (F.ctrl[i].id == id)
			return i;
	return -1;
}

static int fake_ioctl(int fd, unsigned long req, void *arg)
{
	assert_int_equal(fd, FAKE_FD);
	switch (req) {
	case VIDIOC_QUERYCAP: {
		struct v4l2_capability *c = arg;
		memset(c, 0, sizeof *c);
		snprintf((char *)c->driver, sizeof c->driver, "fake");
		snprintf((char *)c->card, sizeof c->card, "Fake Camera");
		c->capabilities = F.caps | V4L2_CAP_DEVICE_CAPS;
		c->device_caps = F.caps;
		return 0;
	}
	case VIDIOC_G_FMT: {
		struct v4l2_format *f = arg;
		fill_pix(&f->fmt.pix);
		return 0;
	}
	case VIDIOC_S_FMT: {
		struct v4l2_format *f = arg;
		if (F.streaming)
			return fail_errno(EBUSY);
		/* like a real driver: adjust, never refuse */
		F.w = F.force_w ? F.force_w : (int)f->fmt.pix.width;
		F.h = F.force_h ? F.force_h : (int)f->fmt.pix.height;
		if (F.force_fourcc)
			F.fourcc = F.force_fourcc;
		else if (!F.accept_only || f->fmt.pix.pixelformat == F.accept_only)
			F.fourcc = f->fmt.pix.pixelformat;
		fill_pix(&f->fmt.pix);
		return 0;
	}
	case VIDIOC_G_PARM:
	case VIDIOC_S_PARM: {
		struct v4l2_streamparm *p = arg;
		if (req == VIDIOC_S_PARM && p->parm.capture.timeperframe.numerator)
			F.fps = (double)p->parm.capture.timeperframe.denominator /
				p->parm.capture.timeperframe.numerator;
		if (F.fps > 60) /* the fake's sensor limit */
			F.fps = 60;
		memset(&p->parm, 0, sizeof p->parm);
		p->parm.capture.capability = F.fixed_rate ? 0 : V4L2_CAP_TIMEPERFRAME;
		p->parm.capture.timeperframe.numerator = 1000;
		p->parm.capture.timeperframe.denominator = (uint32_t)(F.fps * 1000 + 0.5);
		return 0;
	}
	case VIDIOC_QUERY_EXT_CTRL: {
		struct v4l2_query_ext_ctrl *q = arg;
		int i = -1;
		if (q->id & V4L2_CTRL_FLAG_NEXT_CTRL) {
			uint32_t after = q->id & ~(V4L2_CTRL_FLAG_NEXT_CTRL | V4L2_CTRL_FLAG_NEXT_COMPOUND);
			for (int k = 0; k < F.n_ctrl; k++)
				if (F.ctrl[k].id > after && (i < 0 || F.ctrl[k].id < F.ctrl[i].id))
					i = k;
		} else {
			i = fake_ctrl_index(q->id);
		}
		if (i < 0)
			return fail_errno(EINVAL);
		memset(q, 0, sizeof *q);
		q->id = F.ctrl[i].id;
		q->type = F.ctrl[i].type;
		snprintf(q->name, sizeof q->name, "%s", F.ctrl[i].name);
		q->minimum = F.ctrl[i].min;
		q->maximum = F.ctrl[i].max;
		q->flags = F.ctrl[i].flags;
		q->step = 1;
		return 0;
	}
	case VIDIOC_S_CTRL:
	case VIDIOC_G_CTRL: {
		struct v4l2_control *c = arg;
		int i = fake_ctrl_index(c->id);
		if (i < 0)
			return fail_errno(EINVAL);
		if (req == VIDIOC_S_CTRL) {
			int64_t v = c->value;
			F.ctrl[i].value = v < F.ctrl[i].min ? F.ctrl[i].min : v > F.ctrl[i].max ? F.ctrl[i].max : v;
		}
		c->value = (int32_t)F.ctrl[i].value;
		return 0;
	}
	case VIDIOC_REQBUFS: {
		struct v4l2_requestbuffers *r = arg;
		assert_int_equal(r->memory, V4L2_MEMORY_MMAP);
		if (r->count > FAKE_MAX_BUFS)
			r->count = FAKE_MAX_BUFS;
		if (F.max_bufs && r->count > F.max_bufs)
			r->count = F.max_bufs;
		for (unsigned i = 0; i < FAKE_MAX_BUFS; i++) {
			free(F.mem[i]);
			F.mem[i] = NULL;
			F.queued[i] = 0;
		}
		F.n_bufs = r->count;
		F.buf_len = bytesperline() * (size_t)F.h;
		for (unsigned i = 0; i < F.n_bufs; i++)
			assert_non_null(F.mem[i] = malloc(F.buf_len));
		F.qhead = F.qcount = 0;
		return 0;
	}
	case VIDIOC_QUERYBUF: {
		struct v4l2_buffer *b = arg;
		if (b->index >= F.n_bufs)
			return fail_errno(EINVAL);
		b->length = (uint32_t)F.buf_len;
		b->m.offset = b->index * 4096;
		b->flags = F.tsflags;
		return 0;
	}
	case VIDIOC_QBUF: {
		struct v4l2_buffer *b = arg;
		if (b->index >= F.n_bufs || F.queued[b->index])
			return fail_errno(EINVAL);
		F.queued[b->index] = 1;
		F.qorder[(F.qhead + F.qcount++) % FAKE_MAX_BUFS] = b->index;
		/* like vb2: the struct comes back describing a queued, empty buffer */
		b->sequence = 0;
		b->bytesused = 0;
		memset(&b->timestamp, 0, sizeof b->timestamp);
		b->flags = F.tsflags | V4L2_BUF_FLAG_QUEUED;
		return 0;
	}
	case VIDIOC_DQBUF: {
		struct v4l2_buffer *b = arg;
		if (!F.streaming || F.next_ev >= F.n_ev || !F.qcount)
			return fail_errno(EAGAIN);
		const fake_event *e = &F.ev[F.next_ev++];
		if (e->err == EPIPE || e->err == ESHUTDOWN)
			return fail_errno(EAGAIN);
		if (e->err)
			return fail_errno(e->err);
		unsigned i = F.qorder[F.qhead];
		F.qhead = (F.qhead + 1) % FAKE_MAX_BUFS;
		F.qcount--;
		F.queued[i] = 0;
		fill(F.mem[i], F.seq);
		b->index = i;
		b->bytesused = (uint32_t)F.buf_len - e->short_by;
		b->flags = F.tsflags | e->flags;
		b->sequence = F.seq++;
		double t = now_s() - e->age;
		b->timestamp.tv_sec = (time_t)t;
		b->timestamp.tv_usec = (suseconds_t)((t - (double)(time_t)t) * 1e6);
		return 0;
	}
	case VIDIOC_STREAMON:
		F.streaming = 1;
		return 0;
	case VIDIOC_STREAMOFF:
		F.streaming = 0;
		return 0;
	default:
		return fail_errno(ENOTTY);
	}
}

static void *fake_mmap(void *addr, size_t len, int prot, int flags, int fd, off_t off)
{
	(void)addr, (void)prot, (void)flags;
	assert_int_equal(fd, FAKE_FD);
	unsigned i = (unsigned)(off / 4096);
	if (i >= F.n_bufs || len != F.buf_len) {
		errno = EINVAL;
		return MAP_FAILED;
	}
	F.mapped++;
	return F.mem[i];
}

static int fake_munmap(void *addr, size_t len)
{
	(void)addr, (void)len;
	F.mapped--;
	return 0;
}

/* Nothing sleeps: a frame is ready exactly when the script has one left. */
static int fake_poll(struct pollfd *fds, nfds_t n, int timeout_ms)
{
	(void)n, (void)timeout_ms;
	if (F.next_ev < F.n_ev && F.qcount) {
		int e = F.ev[F.next_ev].err;
		/* EPIPE / ESHUTDOWN in the script: woken with POLLERR / POLLHUP, no frame */
		fds[0].revents = e == EPIPE ? POLLERR : e == ESHUTDOWN ? POLLHUP : POLLIN;
		return 1;
	}
	fds[0].revents = 0;
	return 0;
}

static const lc_v4l2_sys fake_sys = {
	.open = fake_open,
	.close = fake_close,
	.ioctl = fake_ioctl,
	.mmap = fake_mmap,
	.munmap = fake_munmap,
	.poll = fake_poll,
};

/* ------------------------------------------------------------ helpers --- */

static void make_env(lc_yaml_doc *doc, const char *text, lc_driver_env *env)
{
	lc_diag diag = { { 0 } };
	int rc = lc_yaml_load_buffer(doc, "test.yaml", (const unsigned char *)text, strlen(text), &diag);
	if (rc)
		print_error("%s\n", diag.msg);
	assert_int_equal(rc, 0);
	memset(env, 0, sizeof *env);
	env->doc = doc;
	env->options = lc_config_section_options(doc, "camera", NULL);
	env->config_path = "test.yaml";
}

/* Open with options `opts` (YAML lines indented 4); rc returned, diag kept. */
static int open_cam(const lc_v4l2_sys *sys, const char *opts, void **st, lc_diag *diag)
{
	char text[2048];
	snprintf(text, sizeof text, "camera:\n  driver: v4l2\n  options:\n%s", opts);
	lc_yaml_doc doc;
	lc_driver_env env;
	make_env(&doc, text, &env);
	memset(diag, 0, sizeof *diag);
	*st = NULL;
	int rc = lc_v4l2_open_with(&env, sys, st, diag);
	lc_yaml_doc_free(&doc); /* the driver keeps no pointer into the document */
	return rc;
}

static void *open_ok(const char *opts)
{
	void *st;
	lc_diag diag;
	int rc = open_cam(&fake_sys, opts, &st, &diag);
	if (rc)
		print_error("open: %s\n", diag.msg);
	assert_int_equal(rc, 0);
	assert_non_null(st);
	return st;
}

static void close_and_check(void *st)
{
	lc_camera_v4l2_ops.close(st);
	/* STREAMOFF, every buffer unmapped, the fd closed */
	assert_int_equal(F.streaming, 0);
	assert_int_equal(F.mapped, 0);
	assert_int_equal(F.fds, 0);
}

static void expect_msg(const lc_diag *diag, const char *want)
{
	if (!strstr(diag->msg, want))
		print_error("message \"%s\" lacks \"%s\"\n", diag->msg, want);
	assert_non_null(strstr(diag->msg, want));
}

#define DEV "    device: " FAKE_PATH "\n"

/* -------------------------------------------------------- happy paths --- */

static const struct format_case {
	const char *desc;
	const char *opt;     /* pixel_format value */
	uint32_t fourcc;
	int bits, maxval;
	uint32_t pad;
} format_cases[] = {
	{ "GREY 8-bit", "GREY", V4L2_PIX_FMT_GREY, 8, 255, 0 },
	{ "GREY, padded rows", "GREY", V4L2_PIX_FMT_GREY, 8, 255, 16 },
	{ "Y16 -> 16-bit, maxval 65535", "Y16", V4L2_PIX_FMT_Y16, 16, 65535, 0 },
	{ "Y12 -> 16-bit, maxval 4095", "Y12", V4L2_PIX_FMT_Y12, 16, 4095, 8 },
	{ "Y10 -> 16-bit, maxval 1023", "Y10", V4L2_PIX_FMT_Y10, 16, 1023, 0 },
	{ "YUYV -> luma", "YUYV", V4L2_PIX_FMT_YUYV, 8, 255, 0 },
	{ "UYVY -> luma, padded rows", "UYVY", V4L2_PIX_FMT_UYVY, 8, 255, 32 },
};

static void test_formats(void **state)
{
	(void)state;
	for (size_t k = 0; k < sizeof format_cases / sizeof format_cases[0]; k++) {
		const struct format_case *fc = &format_cases[k];
		print_message("case: %s\n", fc->desc);
		fake_reset();
		F.pad = fc->pad;
		char opts[256];
		snprintf(opts, sizeof opts, DEV "    size: [40, 30]\n    pixel_format: %s\n    buffers: 3\n",
			 fc->opt);
		void *st = open_ok(opts);
		assert_int_equal(F.n_bufs, 3);
		assert_int_equal(F.qcount, 3);
		assert_true(F.streaming);
		int w, h;
		lc_camera_v4l2_ops.frame_size(st, &w, &h);
		assert_int_equal(w, 40);
		assert_int_equal(h, 30);
		const fake_event ev[] = { { 0 }, { 0 }, { 0 }, { 0 }, { 0 } };
		fake_script(ev, 5);
		/* more captures than buffers: every buffer goes back to the device */
		for (uint32_t s = 0; s < 5; s++) {
			lc_frame fr;
			lc_diag diag = { { 0 } };
			double t0 = now_s();
			int rc = lc_camera_v4l2_ops.capture(st, t0 - 1, &fr, &diag);
			if (rc)
				print_error("%s\n", diag.msg);
			assert_int_equal(rc, 0);
			assert_int_equal(fr.sequence, s);
			assert_true(fr.timestamp >= t0 - 0.01 && fr.timestamp <= now_s());
			assert_int_equal(fr.image.width, 40);
			assert_int_equal(fr.image.height, 30);
			assert_int_equal(fr.image.bits, fc->bits);
			assert_int_equal(fr.image.maxval, fc->maxval);
			assert_int_equal(fr.image.owned, 0);
			for (int y = 0; y < 30; y++)
				for (int x = 0; x < 40; x++)
					if ((unsigned)lc_image_get(&fr.image, x, y) != pattern(x, y, s)) {
						print_error("%s: frame %u (%d, %d) = %d, want %u\n", fc->desc, s, x,
							    y, lc_image_get(&fr.image, x, y), pattern(x, y, s));
						fail();
					}
			assert_int_equal(F.qcount, 3);
		}
		lc_v4l2_stats stats;
		lc_v4l2_get_stats(st, &stats);
		assert_int_equal(stats.captured, 5);
		assert_int_equal(stats.dropped_stale, 0);
		assert_int_equal(stats.dropped_corrupt, 0);
		close_and_check(st);
	}
}

static void test_defaults_and_interval(void **state)
{
	(void)state;
	/* no size, no format: the device's current ones, when supported */
	fake_reset();
	F.fourcc = V4L2_PIX_FMT_YUYV;
	void *st = open_ok(DEV "    fps: 15\n");
	int w, h;
	lc_camera_v4l2_ops.frame_size(st, &w, &h);
	assert_int_equal(w, 64);
	assert_int_equal(h, 48);
	uint32_t fourcc;
	double iv;
	lc_v4l2_format(st, &fourcc, &iv);
	assert_int_equal(fourcc, V4L2_PIX_FMT_YUYV);
	assert_float_equal(iv, 1 / 15.0, 1e-9);
	close_and_check(st);

	/* a current format we cannot use: the first of ours the device takes */
	fake_reset();
	F.fourcc = V4L2_PIX_FMT_MJPEG;
	F.accept_only = V4L2_PIX_FMT_UYVY;
	st = open_ok(DEV "    fps: 200\n"); /* more than the device can: a warning, its rate kept */
	lc_v4l2_format(st, &fourcc, &iv);
	assert_int_equal(fourcc, V4L2_PIX_FMT_UYVY);
	assert_float_equal(iv, 1 / 60.0, 1e-9);
	close_and_check(st);
}

/* ------------------------------------------------------- open errors --- */

static void setup_force_size(void)
{
	F.force_w = 640;
	F.force_h = 480;
}
static void setup_force_yuyv(void)
{
	F.force_fourcc = V4L2_PIX_FMT_YUYV;
}
static void setup_output_only(void)
{
	F.caps = V4L2_CAP_VIDEO_OUTPUT | V4L2_CAP_STREAMING;
}
static void setup_read_only_io(void)
{
	F.caps = V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_READWRITE;
}

static void setup_fixed_rate(void)
{
	F.fixed_rate = 1;
}
static void setup_one_buffer(void)
{
	F.max_bufs = 1;
}
static void setup_read_only_gain(void)
{
	F.ctrl[2].flags = V4L2_CTRL_FLAG_READ_ONLY;
}

static const struct open_case {
	const char *desc;
	void (*setup)(void);
	const char *opts;
	int rc;
	const char *msg[3];
} open_cases[] = {
	{ "size changed by the device", setup_force_size, DEV "    size: [1280, 1024]\n    pixel_format: Y16\n", LC_EINVAL,
	  { FAKE_PATH ": format refused", "asked 1280x1024 Y16", "gave 640x480 Y16" } },
	{ "format changed by the device", setup_force_yuyv, DEV "    size: [640, 480]\n    pixel_format: GREY\n", LC_EINVAL,
	  { FAKE_PATH ": format refused", "asked 640x480 GREY", "gave 640x480 YUYV" } },
	{ "not a capture device", setup_output_only, DEV, LC_EINVAL, { FAKE_PATH, "not a single-planar video capture device", "Fake Camera" } },
	{ "no streaming I/O", setup_read_only_io, DEV, LC_EINVAL, { FAKE_PATH, "does not support streaming" } },
	{ "control missing", NULL, DEV "    controls:\n      gain: 3\n      white_balance_temperature: 5000\n",
	  LC_EINVAL, { FAKE_PATH ": no control 'white_balance_temperature'", "test.yaml:7: key 'camera.options.controls.white_balance_temperature'" } },
	{ "no device key", NULL, "    buffers: 4\n", LC_EINVAL, { "test.yaml:4", "missing key 'camera.options.device'" } },
	{ "unknown key", NULL, DEV "    exposure: 3\n", LC_EINVAL, { "test.yaml:5", "unknown key 'camera.options.exposure'" } },
	{ "one buffer", NULL, DEV "    buffers: 1\n", LC_EINVAL, { "test.yaml:5", "camera.options.buffers", "out of range [2, 32]" } },
	{ "33 buffers", NULL, DEV "    buffers: 33\n", LC_EINVAL, { "test.yaml:5", "camera.options.buffers" } },
	{ "MJPEG not supported", NULL, DEV "    pixel_format: MJPG\n", LC_EINVAL, { "test.yaml:5", "pixel_format", "'MJPG' is not supported" } },
	{ "bad size", NULL, DEV "    size: [640]\n", LC_EINVAL, { "test.yaml:5", "camera.options.size" } },
	{ "control not an integer", NULL, DEV "    controls:\n      gain: high\n", LC_EINVAL, { "test.yaml:6", "camera.options.controls.gain" } },
	{ "fps on a fixed-rate device", setup_fixed_rate, DEV "    fps: 30\n", LC_EINVAL, { FAKE_PATH ": the device cannot set its frame interval" } },
	{ "device grants one buffer", setup_one_buffer, DEV, LC_EIO, { FAKE_PATH ": asked 4 buffers, the device gave 1" } },
	{ "read-only control", setup_read_only_gain, DEV "    controls: {gain: 3}\n", LC_EINVAL, { FAKE_PATH ": control 'gain' is read-only" } },
	{ "wrong path", NULL, "    device: /fake/video9\n", LC_ELINK, { "/fake/video9: cannot open the camera" } },
};

static void test_open_errors(void **state)
{
	(void)state;
	for (size_t k = 0; k < sizeof open_cases / sizeof open_cases[0]; k++) {
		const struct open_case *oc = &open_cases[k];
		print_message("case: %s\n", oc->desc);
		fake_reset();
		if (oc->setup)
			oc->setup();
		void *st;
		lc_diag diag;
		int rc = open_cam(&fake_sys, oc->opts, &st, &diag);
		if (rc != oc->rc)
			print_error("%s: rc %d (%s), want %d\n", oc->desc, rc, diag.msg, oc->rc);
		assert_int_equal(rc, oc->rc);
		assert_null(st);
		for (int i = 0; i < 3 && oc->msg[i]; i++)
			expect_msg(&diag, oc->msg[i]);
		/* nothing left open or mapped */
		assert_int_equal(F.fds, 0);
		assert_int_equal(F.mapped, 0);
	}
}

static void test_check_options(void **state)
{
	(void)state;
	const char *text = "camera:\n  driver: v4l2\n  options:\n" DEV "    buffers: 40\n";
	lc_yaml_doc doc;
	lc_driver_env env;
	make_env(&doc, text, &env);
	lc_diag diag = { { 0 } };
	assert_int_equal(lc_camera_v4l2_ops.check_options(&env, &diag), LC_EINVAL);
	expect_msg(&diag, "test.yaml:5");
	lc_yaml_doc_free(&doc);

	text = "camera:\n  driver: v4l2\n  options:\n" DEV
	       "    size: [1280, 1024]\n    pixel_format: Y16\n    fps: 30\n    buffers: 4\n    timeout: 1.5\n"
	       "    controls: {exposure_auto: 1, exposure_time_absolute: 80, gain: 0}\n";
	make_env(&doc, text, &env);
	int rc = lc_camera_v4l2_ops.check_options(&env, &diag);
	if (rc)
		print_error("%s\n", diag.msg);
	assert_int_equal(rc, 0);
	lc_yaml_doc_free(&doc);
}

/* The shipped example cell's camera options are valid for this driver. */
static void test_example_config(void **state)
{
	(void)state;
	lc_yaml_doc doc;
	lc_diag diag = { { 0 } };
	if (lc_yaml_load_file(&doc, "config/lasercald.yaml", &diag) < 0) {
		print_message("config/lasercald.yaml not found from here: skipped\n");
		skip();
	}
	const char *driver = NULL;
	lc_driver_env env = { .doc = &doc, .config_path = "config/lasercald.yaml" };
	env.options = lc_config_section_options(&doc, "camera", &driver);
	assert_non_null(driver);
	assert_string_equal(driver, "v4l2");
	int rc = lc_camera_v4l2_ops.check_options(&env, &diag);
	if (rc)
		print_error("%s\n", diag.msg);
	assert_int_equal(rc, 0);
	lc_yaml_doc_free(&doc);
}

/* ----------------------------------------------------------- controls --- */

static void test_controls(void **state)
{
	(void)state;
	fake_reset();
	/* in config order: auto exposure off first; 80 is beyond the device's 50 */
	void *st = open_ok(DEV "    controls:\n      auto_exposure: 1\n      exposure_time_absolute: 80\n      gain: 7\n");
	assert_int_equal(F.ctrl[0].value, 1);
	assert_int_equal(F.ctrl[1].value, 50);
	assert_int_equal(F.ctrl[2].value, 7);
	int64_t v;
	assert_int_equal(lc_v4l2_control_value(st, "exposure_time_absolute", &v), 0);
	assert_int_equal(v, 50); /* clamped: what the device reports, not what was asked */
	assert_int_equal(lc_v4l2_control_value(st, "gain", &v), 0);
	assert_int_equal(v, 7);
	assert_int_equal(lc_v4l2_control_value(st, "auto_exposure", &v), 0);
	assert_int_equal(v, 1);
	assert_int_equal(lc_v4l2_control_value(st, "brightness", &v), LC_EINVAL);
	close_and_check(st);
}

/* ------------------------------------------------------------ capture --- */

#define STALE(age) { 0, 0, 0, (age) }
#define FRESH { 0, 0, 0, 0 }

static const struct capture_case {
	const char *desc;
	fake_event ev[8];
	int n_ev;
	int rc;                  /* of the first capture */
	uint32_t sequence;       /* of the frame delivered */
	uint64_t stale, corrupt;
	const char *msg;
} capture_cases[] = {
	{ "stale frames before not_before dropped", { STALE(5), STALE(4), STALE(3), STALE(2.5), FRESH }, 5, 0, 4, 4, 0, NULL },
	{ "DQBUF EIO retried, frame dropped", { { EIO, 0, 0, 0 }, { EIO, 0, 0, 0 }, FRESH }, 3, 0, 0, 0, 2, NULL },
	{ "V4L2_BUF_FLAG_ERROR dropped", { { 0, V4L2_BUF_FLAG_ERROR, 0, 0 }, FRESH }, 2, 0, 1, 0, 1, NULL },
	{ "short frame dropped", { { 0, 0, 100, 0 }, { 0, 0, 1, 0 }, FRESH }, 3, 0, 2, 0, 2, NULL },
	{ "stale and corrupt mixed", { STALE(9), { 0, V4L2_BUF_FLAG_ERROR, 0, 0 }, STALE(3), FRESH }, 4, 0, 3, 2, 1, NULL },
	{ "ENODEV mid-stream", { STALE(4), { ENODEV, 0, 0, 0 } }, 2, LC_ELINK, 0, 1, 0, FAKE_PATH ": device lost" },
	{ "poll timeout", { { 0 } }, 0, LC_ETIMEOUT, 0, 0, 0, FAKE_PATH ": no frame within" },
	{ "only stale frames, then none", { STALE(5), STALE(4) }, 2, LC_ETIMEOUT, 0, 2, 0, FAKE_PATH },
	{ "poll POLLERR without a frame", { { EPIPE, 0, 0, 0 }, FRESH }, 2, LC_EIO, 0, 0, 0, FAKE_PATH ": the device reports an error" },
	{ "poll POLLHUP without a frame", { STALE(3), { ESHUTDOWN, 0, 0, 0 }, FRESH }, 3, LC_ELINK, 0, 1, 0, FAKE_PATH ": device lost" },
	{ "DQBUF EINVAL is an I/O error", { { EINVAL, 0, 0, 0 } }, 1, LC_EIO, 0, 0, 0, FAKE_PATH ": VIDIOC_DQBUF" },
};

static void test_capture_cases(void **state)
{
	(void)state;
	for (size_t k = 0; k < sizeof capture_cases / sizeof capture_cases[0]; k++) {
		const struct capture_case *cc = &capture_cases[k];
		print_message("case: %s\n", cc->desc);
		fake_reset();
		void *st = open_ok(DEV "    pixel_format: GREY\n    buffers: 4\n    timeout: 0.2\n");
		fake_script(cc->ev, cc->n_ev);
		lc_frame fr;
		lc_diag diag = { { 0 } };
		double not_before = now_s() - 1.0;
		int rc = lc_camera_v4l2_ops.capture(st, not_before, &fr, &diag);
		if (rc != cc->rc)
			print_error("%s: rc %d (%s), want %d\n", cc->desc, rc, diag.msg, cc->rc);
		assert_int_equal(rc, cc->rc);
		if (rc == 0) {
			assert_int_equal(fr.sequence, cc->sequence);
			assert_true(fr.timestamp >= not_before);
			assert_int_equal(lc_image_get(&fr.image, 5, 7), (int)pattern(5, 7, cc->sequence));
		} else {
			expect_msg(&diag, cc->msg);
		}
		lc_v4l2_stats s;
		lc_v4l2_get_stats(st, &s);
		assert_int_equal(s.captured, rc == 0);
		assert_int_equal(s.dropped_stale, cc->stale);
		assert_int_equal(s.dropped_corrupt, cc->corrupt);
		if (rc == 0 || rc == LC_ETIMEOUT)
			assert_int_equal(F.qcount, 4); /* every buffer requeued */
		close_and_check(st);
	}
}

/* A frame whose end-of-frame stamp is just after not_before began before it. */
static void test_eof_timestamps(void **state)
{
	(void)state;
	fake_reset();
	F.tsflags = V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC | V4L2_BUF_FLAG_TSTAMP_SRC_EOF;
	void *st = open_ok(DEV "    fps: 10\n");
	/* not_before = now - 1; a frame stamped 0.95 s ago was exposed from ~1.05 s ago */
	const fake_event ev[] = { STALE(0.95), FRESH };
	fake_script(ev, 2);
	lc_frame fr;
	lc_diag diag = { { 0 } };
	double not_before = now_s() - 1.0;
	assert_int_equal(lc_camera_v4l2_ops.capture(st, not_before, &fr, &diag), 0);
	assert_int_equal(fr.sequence, 1);
	assert_true(fr.timestamp >= not_before);
	close_and_check(st);
}

/* ----------------------------------------------- real files and devices --- */

static void test_not_a_device(void **state)
{
	(void)state;
	char dir[] = "/tmp/test_v4l2_XXXXXX";
	assert_non_null(mkdtemp(dir));
	char file[64], link[80];
	snprintf(file, sizeof file, "%s/video0", dir);
	snprintf(link, sizeof link, "%s/by-id-camera", dir);
	FILE *f = fopen(file, "w");
	assert_non_null(f);
	fputs("not a camera\n", f);
	fclose(f);
	assert_int_equal(symlink(file, link), 0);

	char opts[256];
	void *st;
	lc_diag diag;
	snprintf(opts, sizeof opts, "    device: %s\n", file);
	assert_int_equal(open_cam(&lc_v4l2_sys_real, opts, &st, &diag), LC_EINVAL);
	expect_msg(&diag, file);
	expect_msg(&diag, "not a V4L2 device");

	/* through a stable name: both the link and the node it resolves to named */
	snprintf(opts, sizeof opts, "    device: %s\n", link);
	assert_int_equal(open_cam(&lc_v4l2_sys_real, opts, &st, &diag), LC_EINVAL);
	char want[200];
	snprintf(want, sizeof want, "%s (-> %s): not a V4L2 device", link, file);
	expect_msg(&diag, want);

	/* a character device, but not a V4L2 one */
	assert_int_equal(open_cam(&lc_v4l2_sys_real, "    device: /dev/null\n", &st, &diag), LC_EINVAL);
	expect_msg(&diag, "/dev/null: not a V4L2 device");

	snprintf(opts, sizeof opts, "    device: %s/missing\n", dir);
	assert_int_equal(open_cam(&lc_v4l2_sys_real, opts, &st, &diag), LC_ELINK);
	expect_msg(&diag, "/missing: cannot open the camera");

	unlink(link);
	unlink(file);
	rmdir(dir);
}

/* A real capture device if this machine has one; skipped otherwise. */
static void test_hardware(void **state)
{
	(void)state;
	glob_t g;
	const char *found = NULL;
	if (glob("/dev/video*", 0, NULL, &g) == 0) {
		for (size_t i = 0; i < g.gl_pathc && !found; i++) {
			int fd = open(g.gl_pathv[i], O_RDWR | O_NONBLOCK);
			if (fd < 0)
				continue;
			struct v4l2_capability cap;
			memset(&cap, 0, sizeof cap);
			if (ioctl(fd, VIDIOC_QUERYCAP, &cap) == 0) {
				uint32_t c = cap.capabilities & V4L2_CAP_DEVICE_CAPS ? cap.device_caps : cap.capabilities;
				if ((c & V4L2_CAP_VIDEO_CAPTURE) && (c & V4L2_CAP_STREAMING))
					found = g.gl_pathv[i];
			}
			close(fd);
		}
	}
	if (!found) {
		globfree(&g);
		print_message("no V4L2 capture device: skipped\n");
		skip();
	}
	char opts[256];
	snprintf(opts, sizeof opts, "    device: %s\n    timeout: 5\n", found);
	void *st;
	lc_diag diag;
	int rc = open_cam(&lc_v4l2_sys_real, opts, &st, &diag);
	globfree(&g);
	if (rc)
		print_error("%s\n", diag.msg);
	assert_int_equal(rc, 0);
	lc_frame fr;
	double t0 = now_s();
	rc = lc_camera_v4l2_ops.capture(st, t0, &fr, &diag);
	if (rc)
		print_error("%s\n", diag.msg);
	assert_int_equal(rc, 0);
	assert_true(fr.timestamp >= t0);
	assert_true(fr.image.width > 0 && fr.image.height > 0);
	lc_camera_v4l2_ops.close(st);
}

static int teardown(void **state)
{
	(void)state;
	fake_reset();
	return 0;
}

int main(void)
{
	lc_log_level = LC_LOG_WARN;
	const struct CMUnitTest tests[] = {
		cmocka_unit_test_teardown(test_formats, teardown),
		cmocka_unit_test_teardown(test_defaults_and_interval, teardown),
		cmocka_unit_test_teardown(test_open_errors, teardown),
		cmocka_unit_test(test_check_options),
		cmocka_unit_test(test_example_config),
		cmocka_unit_test_teardown(test_controls, teardown),
		cmocka_unit_test_teardown(test_capture_cases, teardown),
		cmocka_unit_test_teardown(test_eof_timestamps, teardown),
		cmocka_unit_test(test_not_a_device),
		cmocka_unit_test(test_hardware),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
