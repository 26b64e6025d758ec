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
 * missing path named; MJPEG frames (JPEGs encoded in the test) decoded with
 * the stripe where it was rendered, truncated / garbage / wrong-size JPEGs
 * dropped as corrupt frames; a real /dev/video* capture device if there is one. */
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

#include "../../drivers/camera/v4l2_mjpeg.h"
#include "../../drivers/camera/v4l2_sys.h"
#include "lasercal/config.h"
#include "lasercal/driver.h"
#include "lasercal/log.h"
#include "lasercal/render.h"
#include "lasercal/stripe.h"
#include "test_util.h"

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

/* Bytes a compressed (JPEG) frame carries. */
typedef struct fake_blob {
	const uint8_t *p;
	size_t n;
} fake_blob;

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
	const fake_blob *blob[64]; /* what the JPEG frame of event i carries (NULL: jpeg) */
	int n_ev, next_ev;
	double fps;
	int fixed_rate;           /* no V4L2_CAP_TIMEPERFRAME */
	unsigned max_bufs;        /* REQBUFS grants at most this many (0: 32) */
	int no_ext_ctrl;          /* an old driver: VIDIOC_QUERYCTRL only */
	int qbuf_enodev;          /* QBUF while streaming fails with ENODEV (unplugged) */
	fake_blob jpeg;           /* the frame of JPEG formats when the event names none */
	uint32_t jpeg_pad;        /* zero bytes a JPEG frame's bytesused includes after it */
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
		{ V4L2_CID_AUTO_WHITE_BALANCE, "White Balance, Automatic", V4L2_CTRL_TYPE_BOOLEAN, 0, 1, 1, 0 },
		{ V4L2_CID_WHITE_BALANCE_TEMPERATURE, "White Balance Temperature", V4L2_CTRL_TYPE_INTEGER, 2800, 6500, 4600, 0 },
	};
	memcpy(F.ctrl, c, sizeof c);
	F.n_ctrl = 5;
}

static void fake_script(const fake_event *ev, int n)
{
	memcpy(F.ev, ev, (size_t)n * sizeof *ev);
	memset(F.blob, 0, sizeof F.blob);
	F.n_ev = n;
	F.next_ev = 0;
}

static int is_jpeg(uint32_t f)
{
	return f == V4L2_PIX_FMT_MJPEG || f == V4L2_PIX_FMT_JPEG;
}

static int bpp(uint32_t f)
{
	return f == V4L2_PIX_FMT_GREY ? 1 : 2;
}

/* 0 for JPEG, like a real driver */
static uint32_t bytesperline(void)
{
	return is_jpeg(F.fourcc) ? 0 : (uint32_t)(F.w * bpp(F.fourcc)) + F.pad;
}

/* Buffer size: a JPEG frame gets room for twice the raw 8-bit frame. */
static size_t frame_bytes(void)
{
	return is_jpeg(F.fourcc) ? 2 * (size_t)F.w * (size_t)F.h + 4096 : bytesperline() * (size_t)F.h;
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
	p->sizeimage = (uint32_t)frame_bytes();
}

static int fake_ctrl_index(uint32_t id)
{
	for (int i = 0; i < F.n_ctrl; i++)
		if (F.ctrl[i].id == id)
			return i;
	return -1;
}

/* The control a QUERYCTRL / QUERY_EXT_CTRL for id means: that id, or with
 * V4L2_CTRL_FLAG_NEXT_CTRL the next one after it; -1 if none. */
static int fake_ctrl_query(uint32_t id)
{
	if (!(id & V4L2_CTRL_FLAG_NEXT_CTRL))
		return fake_ctrl_index(id);
	uint32_t after = id & ~(V4L2_CTRL_FLAG_NEXT_CTRL | V4L2_CTRL_FLAG_NEXT_COMPOUND);
	int i = -1;
	for (int k = 0; k < F.n_ctrl; k++)
		if (F.ctrl[k].id > after && (i < 0 || F.ctrl[k].id < F.ctrl[i].id))
			i = k;
	return i;
}

/* Fill the answer q (v4l2_queryctrl or v4l2_query_ext_ctrl, whose range
 * fields are of type T) with control i. */
#define DESCRIBE_CTRL(q, i, T)                                                   \
	do {                                                                     \
		memset((q), 0, sizeof *(q));                                     \
		(q)->id = F.ctrl[i].id;                                          \
		(q)->type = F.ctrl[i].type;                                      \
		snprintf((char *)(q)->name, sizeof (q)->name, "%s", F.ctrl[i].name); \
		(q)->minimum = (T)F.ctrl[i].min;                                 \
		(q)->maximum = (T)F.ctrl[i].max;                                 \
		(q)->flags = F.ctrl[i].flags;                                    \
		(q)->step = 1;                                                   \
	} while (0)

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
	case VIDIOC_QUERYCTRL: {
		struct v4l2_queryctrl *q = arg;
		int i = fake_ctrl_query(q->id);
		if (i < 0)
			return fail_errno(EINVAL);
		DESCRIBE_CTRL(q, i, int32_t);
		return 0;
	}
	case VIDIOC_QUERY_EXT_CTRL: {
		struct v4l2_query_ext_ctrl *q = arg;
		if (F.no_ext_ctrl)
			return fail_errno(ENOTTY);
		int i = fake_ctrl_query(q->id);
		if (i < 0)
			return fail_errno(EINVAL);
		DESCRIBE_CTRL(q, i, int64_t);
		return 0;
	}
	case VIDIOC_S_CTRL:
	case VIDIOC_G_CTRL: {
		struct v4l2_control *c = arg;
		int i = fake_ctrl_index(c->id);
		if (i < 0)
			return fail_errno(EINVAL);
		if (req == VIDIOC_S_CTRL) {
			/* like drivers that take no manual white balance while the automatic one runs */
			int awb = fake_ctrl_index(V4L2_CID_AUTO_WHITE_BALANCE);
			if (c->id == V4L2_CID_WHITE_BALANCE_TEMPERATURE && awb >= 0 && F.ctrl[awb].value)
				return fail_errno(EBUSY);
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
		F.buf_len = frame_bytes();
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
		if (F.streaming && F.qbuf_enodev)
			return fail_errno(ENODEV);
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
		b->index = i;
		if (is_jpeg(F.fourcc)) {
			const fake_blob *bl = F.blob[F.next_ev - 1] ? F.blob[F.next_ev - 1] : &F.jpeg;
			assert_true(bl->n + F.jpeg_pad <= F.buf_len);
			memset(F.mem[i], 0, F.buf_len);
			memcpy(F.mem[i], bl->p, bl->n);
			b->bytesused = (uint32_t)(bl->n + F.jpeg_pad) - e->short_by;
		} else {
			fill(F.mem[i], F.seq);
			b->bytesused = (uint32_t)F.buf_len - e->short_by;
		}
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
	int rc = lc_yaml_load_buffer_limited(doc, "test.yaml", (const unsigned char *)text, strlen(text), &lc_yaml_limits_config, &diag);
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
	{ "control missing", NULL, DEV "    controls:\n      gain: 3\n      focus_absolute: 50\n",
	  LC_EINVAL, { FAKE_PATH ": no control 'focus_absolute'", "test.yaml:7: key 'camera.options.controls.focus_absolute'" } },
	{ "manual white balance before the automatic one is off", NULL, DEV "    controls:\n      white_balance_temperature: 5000\n      white_balance_automatic: 0\n",
	  LC_EINVAL, { FAKE_PATH ": control 'white_balance_temperature' = 5000 refused (range 2800..6500)", "busy" } },
	{ "no device key", NULL, "    buffers: 4\n", LC_EINVAL, { "test.yaml:4", "missing key 'camera.options.device'" } },
	{ "unknown key", NULL, DEV "    exposure: 3\n", LC_EINVAL, { "test.yaml:5", "unknown key 'camera.options.exposure'" } },
	{ "one buffer", NULL, DEV "    buffers: 1\n", LC_EINVAL, { "test.yaml:5", "camera.options.buffers", "out of range [2, 32]" } },
	{ "33 buffers", NULL, DEV "    buffers: 33\n", LC_EINVAL, { "test.yaml:5", "camera.options.buffers" } },
	{ "H264 not supported", NULL, DEV "    pixel_format: H264\n", LC_EINVAL, { "test.yaml:5", "pixel_format", "'H264' is not supported" } },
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
	if (lc_yaml_load_file_limited(&doc, "config/lasercald.yaml", &lc_yaml_limits_config, &diag) < 0) {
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

	/* white balance: the automatic one off first, then the temperature */
	fake_reset();
	st = open_ok(DEV "    controls: {white_balance_automatic: 0, white_balance_temperature: 5000}\n");
	assert_int_equal(F.ctrl[3].value, 0);
	assert_int_equal(F.ctrl[4].value, 5000);
	assert_int_equal(lc_v4l2_control_value(st, "white_balance_temperature", &v), 0);
	assert_int_equal(v, 5000);
	close_and_check(st);

	/* a driver without VIDIOC_QUERY_EXT_CTRL: found through VIDIOC_QUERYCTRL */
	fake_reset();
	F.no_ext_ctrl = 1;
	st = open_ok(DEV "    controls: {auto_exposure: 1, exposure_time_absolute: 80, gain: 9}\n");
	assert_int_equal(F.ctrl[0].value, 1);
	assert_int_equal(F.ctrl[1].value, 50);
	assert_int_equal(F.ctrl[2].value, 9);
	assert_int_equal(lc_v4l2_control_value(st, "exposure_time_absolute", &v), 0);
	assert_int_equal(v, 50);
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

/* Unplugged between DQBUF and QBUF: a lost device, not an I/O error. */
static void test_enodev_on_requeue(void **state)
{
	(void)state;
	fake_reset();
	void *st = open_ok(DEV "    timeout: 0.2\n");
	const fake_event ev[] = { STALE(3), FRESH };
	fake_script(ev, 2);
	F.qbuf_enodev = 1;
	lc_frame fr;
	lc_diag diag = { { 0 } };
	assert_int_equal(lc_camera_v4l2_ops.capture(st, now_s() - 1, &fr, &diag), LC_ELINK);
	expect_msg(&diag, FAKE_PATH ": device lost (VIDIOC_QBUF");
	F.qbuf_enodev = 0;
	lc_camera_v4l2_ops.close(st);
	assert_int_equal(F.mapped, 0);
	assert_int_equal(F.fds, 0);
}

/* -------------------------------------------------------------- MJPEG --- */

#define JW 160
#define JH 120
#define MJPEG_OPTS DEV "    size: [160, 120]\n    pixel_format: MJPEG\n    buffers: 2\n    timeout: 0.2\n"

/* A laser stripe along *pl (the line through (cx, JH/2) at angle_deg) over
 * a flat background, with noise: an 8-bit w x h frame. */
static void render_stripe(lc_image *img, lc_polyline *pl, int w, int h, double cx, double angle_deg,
			  uint64_t seed)
{
	lc_canvas cv;
	assert_int_equal(lc_canvas_init(&cv, w, h, NULL), 0);
	lc_canvas_background(&cv, 20, 0, 0);
	memset(pl, 0, sizeof *pl);
	assert_int_equal(lc_render_line(pl, w, h, cx, h / 2.0, angle_deg), 0);
	lc_canvas_stripe(&cv, pl, 2.0, 150);
	lc_render_opts ro = { .noise = 2, .seed = seed };
	assert_int_equal(lc_image_alloc(img, w, h, 8, 0, NULL), 0);
	assert_int_equal(lc_render_finish(&cv, &ro, img, NULL), 0);
	lc_canvas_free(&cv);
}

static fake_blob encode_jpeg(const lc_image *img, int quality)
{
	uint8_t *p;
	size_t n;
	assert_int_equal(lc_v4l2_jpeg_encode(img->data, img->stride, img->width, img->height, quality, &p, &n), 0);
	assert_true(n > 4 && p[0] == 0xff && p[1] == 0xd8);
	return (fake_blob){ p, n };
}

/* max and mean |got - want| over the frame */
static void frame_diff(const lc_image *got, const lc_image *want, int *max_d, double *mean_d)
{
	assert_int_equal(got->width, want->width);
	assert_int_equal(got->height, want->height);
	double sum = 0;
	*max_d = 0;
	for (int y = 0; y < want->height; y++)
		for (int x = 0; x < want->width; x++) {
			int d = abs(lc_image_get(got, x, y) - lc_image_get(want, x, y));
			*max_d = d > *max_d ? d : *max_d;
			sum += d;
		}
	*mean_d = sum / ((double)want->width * want->height);
}

/* RMS and max distance of the detected centres to the rendered line. */
static size_t stripe_error(const lc_image *img, const lc_polyline *pl, double *rms, double *max_e)
{
	lc_stripe_result res = { 0 };
	assert_int_equal(lc_stripe_detect_once(img, NULL, &res, NULL), 0);
	double sq = 0;
	*max_e = 0;
	for (size_t i = 0; i < res.n; i++) {
		double e = lc_polyline_distance(pl, res.pts[i].u, res.pts[i].v, NULL);
		sq += e * e;
		*max_e = e > *max_e ? e : *max_e;
	}
	*rms = res.n ? sqrt(sq / (double)res.n) : INFINITY;
	size_t n = res.n;
	lc_stripe_result_free(&res);
	return n;
}

/* The seed of a test's random frames ($LC_SEED, else the clock), printed. */
static uint64_t random_seed(lc_render_rng *rng)
{
	uint64_t seed = seed_from_env(clock_seed());
	print_message("seed %llu (set LC_SEED to replay)\n", (unsigned long long)seed);
	lc_render_rng_seed(rng, seed);
	return seed;
}

/* Good frames through the driver (zero padding after EOI, as UVC drivers
 * send): decoded to 8-bit grey close to what was encoded, and the stripe
 * found where it was rendered, over many random stripes. */
static void test_mjpeg_frames(void **state)
{
	(void)state;
	lc_render_rng rng;
	uint64_t seed = random_seed(&rng);
	fake_reset();
	F.fourcc = V4L2_PIX_FMT_MJPEG;
	F.jpeg_pad = 300;
	void *st = open_ok(MJPEG_OPTS);
	uint32_t fourcc;
	double iv;
	lc_v4l2_format(st, &fourcc, &iv);
	assert_int_equal(fourcc, V4L2_PIX_FMT_MJPEG);
	enum { TRIALS = 20 };
	double rms_raw[TRIALS], rms_jpg[TRIALS], worst = 0, worst_mean = 0;
	int worst_px = 0;
	for (int t = 0; t < TRIALS; t++) {
		double cx = 40 + 80 * lc_render_rng_uniform(&rng);
		double ang = 60 + 60 * lc_render_rng_uniform(&rng);
		lc_image src;
		lc_polyline pl;
		render_stripe(&src, &pl, JW, JH, cx, ang, seed + (uint64_t)t);
		F.jpeg = encode_jpeg(&src, 90);
		const fake_event ev[] = { FRESH };
		fake_script(ev, 1);
		lc_frame fr;
		lc_diag diag = { { 0 } };
		int rc = lc_camera_v4l2_ops.capture(st, now_s() - 1, &fr, &diag);
		if (rc)
			print_error("%s\n", diag.msg);
		assert_int_equal(rc, 0);
		assert_int_equal(fr.image.bits, 8);
		assert_int_equal(fr.image.maxval, 255);
		int max_d;
		double mean_d;
		frame_diff(&fr.image, &src, &max_d, &mean_d);
		worst_px = max_d > worst_px ? max_d : worst_px;
		worst_mean = fmax(worst_mean, mean_d);
		/* quality 90 on a smooth stripe: a few DN at most */
		assert_true(max_d <= 24);
		assert_true(mean_d <= 2.0);
		double max_raw, max_jpg;
		size_t n_raw = stripe_error(&src, &pl, &rms_raw[t], &max_raw);
		size_t n_jpg = stripe_error(&fr.image, &pl, &rms_jpg[t], &max_jpg);
		if (n_jpg < n_raw * 9 / 10 || rms_jpg[t] > 0.15 || max_jpg > 0.6)
			print_error("trial %d (cx %.2f, %.1f deg): %zu points, RMS %.3f max %.3f px (raw frame: %zu, %.3f, %.3f)\n",
				    t, cx, ang, n_jpg, rms_jpg[t], max_jpg, n_raw, rms_raw[t], max_raw);
		assert_true(n_jpg >= 80 && n_jpg >= n_raw * 9 / 10);
		assert_true(rms_jpg[t] <= 0.15);
		assert_true(max_jpg <= 0.6);
		worst = fmax(worst, max_jpg);
		free((void *)F.jpeg.p);
		lc_image_free(&src);
		lc_polyline_free(&pl);
	}
	double m_raw = 0, m_jpg = 0, s_jpg = 0;
	for (int t = 0; t < TRIALS; t++) {
		m_raw += rms_raw[t] / TRIALS;
		m_jpg += rms_jpg[t] / TRIALS;
	}
	for (int t = 0; t < TRIALS; t++)
		s_jpg += (rms_jpg[t] - m_jpg) * (rms_jpg[t] - m_jpg) / (TRIALS - 1);
	print_message("%d stripes: centre RMS %.3f +- %.3f px after JPEG q90 (raw frame %.3f), worst point %.3f px; pixels off by <= %d DN, mean <= %.2f DN\n",
		      TRIALS, m_jpg, sqrt(s_jpg), m_raw, worst, worst_px, worst_mean);
	lc_v4l2_stats s;
	lc_v4l2_get_stats(st, &s);
	assert_int_equal(s.captured, TRIALS);
	assert_int_equal(s.dropped_corrupt, 0);
	close_and_check(st);

	/* the JPEG fourcc too, and a frame with no padding */
	fake_reset();
	F.fourcc = V4L2_PIX_FMT_JPEG;
	lc_image src;
	lc_polyline pl;
	render_stripe(&src, &pl, JW, JH, 80, 90, seed);
	F.jpeg = encode_jpeg(&src, 75);
	st = open_ok(DEV "    size: [160, 120]\n    pixel_format: JPEG\n");
	lc_v4l2_format(st, &fourcc, &iv);
	assert_int_equal(fourcc, V4L2_PIX_FMT_JPEG);
	const fake_event ev[] = { FRESH };
	fake_script(ev, 1);
	lc_frame fr;
	lc_diag diag = { { 0 } };
	assert_int_equal(lc_camera_v4l2_ops.capture(st, now_s() - 1, &fr, &diag), 0);
	int max_d;
	double mean_d;
	frame_diff(&fr.image, &src, &max_d, &mean_d);
	assert_true(mean_d <= 3.0);
	close_and_check(st);
	free((void *)F.jpeg.p);
	lc_image_free(&src);
	lc_polyline_free(&pl);
}

/* Bad JPEG frames are corrupt frames: one is dropped and counted and the
 * next good frame delivered; a stream of nothing else ends in LC_EIO naming
 * the device and the reason. */
static void test_mjpeg_corrupt(void **state)
{
	(void)state;
	lc_render_rng rng;
	uint64_t seed = random_seed(&rng);
	lc_image src, small;
	lc_polyline pl, pl2;
	render_stripe(&src, &pl, JW, JH, 70, 80, seed);
	render_stripe(&small, &pl2, JW / 2, JH / 2, 40, 80, seed + 1);
	fake_blob good = encode_jpeg(&src, 90);
	fake_blob wrong_size = encode_jpeg(&small, 90);
	fake_blob truncated = { good.p, good.n / 2 };
	uint8_t garbage[3000], marked[1200];
	for (size_t i = 0; i < sizeof garbage; i++)
		garbage[i] = (uint8_t)(lc_render_rng_uniform(&rng) * 256);
	garbage[0] = 0x47; /* anything but the SOI's 0xff */
	/* SOI ... EOI around bytes that are no JPEG segment */
	memset(marked, 0x55, sizeof marked);
	marked[0] = 0xff, marked[1] = 0xd8;
	marked[sizeof marked - 2] = 0xff, marked[sizeof marked - 1] = 0xd9;
	const struct {
		const char *desc;
		fake_blob blob;
		const char *why;
	} cases[] = {
		{ "truncated JPEG", truncated, "truncated JPEG (no EOI marker)" },
		{ "random bytes", { garbage, sizeof garbage }, "not a JPEG (no SOI marker)" },
		{ "SOI and EOI around garbage", { marked, sizeof marked }, "undecodable JPEG" },
		{ "JPEG of another size", wrong_size, "the JPEG is 80x60, the negotiated size 160x120" },
		{ "empty frame", { good.p, 0 }, "0 bytes, 1 expected" },
	};
	for (size_t k = 0; k < sizeof cases / sizeof cases[0]; k++) {
		print_message("case: %s\n", cases[k].desc);
		fake_reset();
		F.fourcc = V4L2_PIX_FMT_MJPEG;
		F.jpeg = good;
		void *st = open_ok(MJPEG_OPTS);
		fake_event ev[64];
		memset(ev, 0, sizeof ev);
		fake_script(ev, 2); /* bad, then good */
		F.blob[0] = &cases[k].blob;
		lc_frame fr;
		lc_diag diag = { { 0 } };
		int rc = lc_camera_v4l2_ops.capture(st, now_s() - 1, &fr, &diag);
		if (rc)
			print_error("%s\n", diag.msg);
		assert_int_equal(rc, 0);
		assert_int_equal(fr.sequence, 1);
		int max_d;
		double mean_d;
		frame_diff(&fr.image, &src, &max_d, &mean_d);
		assert_true(mean_d <= 2.0);
		lc_v4l2_stats s;
		lc_v4l2_get_stats(st, &s);
		assert_int_equal(s.dropped_corrupt, 1);
		assert_int_equal(s.dropped_stale, 0);

		/* only bad frames: 4 * buffers + 8 tolerated, then an error */
		const int n_bad = 4 * 2 + 8 + 1;
		fake_script(ev, n_bad + 1);
		for (int i = 0; i < n_bad; i++)
			F.blob[i] = &cases[k].blob;
		rc = lc_camera_v4l2_ops.capture(st, now_s() - 1, &fr, &diag);
		assert_int_equal(rc, LC_EIO);
		expect_msg(&diag, FAKE_PATH ": 17 corrupt frames in a row");
		expect_msg(&diag, cases[k].why);
		assert_int_equal(F.qcount, 2); /* every buffer requeued */
		close_and_check(st);
	}
	free((void *)good.p);
	free((void *)wrong_size.p);
	lc_image_free(&src);
	lc_image_free(&small);
	lc_polyline_free(&pl);
	lc_polyline_free(&pl2);
}

/* The decoder alone: its answers without a device. */
static void test_mjpeg_decode(void **state)
{
	(void)state;
	lc_image src;
	lc_polyline pl;
	render_stripe(&src, &pl, JW, JH, 90, 100, 7);
	fake_blob b = encode_jpeg(&src, 95);
	/* into a padded destination: rows land at the stride, padding untouched */
	size_t stride = JW + 24;
	uint8_t *out = malloc(stride * JH);
	assert_non_null(out);
	memset(out, 0xab, stride * JH);
	char why[128];
	assert_int_equal(lc_v4l2_mjpeg_decode(b.p, b.n, out, stride, JW, JH, why, sizeof why), 0);
	assert_string_equal(why, "");
	lc_image got;
	assert_int_equal(lc_image_wrap(&got, out, JW, JH, stride, 8, 255, NULL), 0);
	int max_d;
	double mean_d;
	frame_diff(&got, &src, &max_d, &mean_d);
	assert_true(mean_d <= 1.5);
	for (int y = 0; y < JH; y++)
		for (size_t x = JW; x < stride; x++)
			assert_int_equal(out[(size_t)y * stride + x], 0xab);
	/* the negotiated size is checked in both directions */
	assert_int_equal(lc_v4l2_mjpeg_decode(b.p, b.n, out, stride, JW - 1, JH, why, sizeof why), LC_EDATA);
	assert_non_null(strstr(why, "the JPEG is 160x120, the negotiated size 159x120"));
	assert_int_equal(lc_v4l2_mjpeg_decode(b.p, b.n, out, stride, JW, JH + 8, why, sizeof why), LC_EDATA);
	assert_non_null(strstr(why, "the negotiated size 160x128"));
	/* every cut short of the EOI is truncated */
	for (size_t n = 4; n < b.n; n += 97) {
		assert_int_equal(lc_v4l2_mjpeg_decode(b.p, n, out, stride, JW, JH, why, sizeof why), LC_EDATA);
		if (!strstr(why, "truncated") && !strstr(why, "undecodable"))
			print_error("cut at %zu of %zu: \"%s\"\n", n, b.n, why);
		assert_true(strstr(why, "truncated") || strstr(why, "undecodable"));
	}
	assert_int_equal(lc_v4l2_mjpeg_decode(b.p, 3, out, stride, JW, JH, why, sizeof why), LC_EDATA);
	assert_non_null(strstr(why, "not a JPEG"));
	free(out);
	free((void *)b.p);
	lc_image_free(&src);
	lc_polyline_free(&pl);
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
		cmocka_unit_test_teardown(test_enodev_on_requeue, teardown),
		cmocka_unit_test_teardown(test_capture_cases, teardown),
		cmocka_unit_test_teardown(test_eof_timestamps, teardown),
		cmocka_unit_test(test_mjpeg_decode),
		cmocka_unit_test_teardown(test_mjpeg_frames, teardown),
		cmocka_unit_test_teardown(test_mjpeg_corrupt, teardown),
		cmocka_unit_test(test_not_a_device),
		cmocka_unit_test(test_hardware),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
