/* Camera "v4l2": a Video4Linux2 capture device, memory-mapped streaming.
 *
 * Open: resolve the path (stable /dev/v4l/by-id/... names are symlinks),
 * QUERYCAP (capture + streaming), S_FMT with a check of what the device
 * accepted, S_PARM for the frame interval, the configured controls (looked up
 * by name, set, read back and logged), REQBUFS/QUERYBUF/mmap/QBUF, STREAMON.
 * Streaming runs from open to close, so capture(not_before) dequeues and
 * requeues every frame exposed before not_before and returns the first one
 * after it (the fresh-frame contract of lc_camera_ops.capture).
 *
 * Pixel formats: GREY, YUYV and UYVY (luma, 8-bit), Y10/Y12/Y16 (16-bit
 * images, maxval 1023/4095/65535), and MJPG/JPEG when configured (decoded to
 * 8-bit grey through OpenCV, v4l2_mjpeg.cpp; a frame that is not a whole JPEG
 * of the negotiated size is a corrupt frame).
 *
 * Options (camera.options): device (required), size [w, h], pixel_format,
 * fps, buffers (2..32, default 4), timeout (s per frame, default 2),
 * controls {name: value} with the device's control names lower-cased and
 * non-alphanumerics as '_' ("Exposure, Auto" -> exposure_auto), applied in
 * the order written (put exposure_auto before exposure_time_absolute). */
#include <endian.h>
#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <time.h>

#include <linux/videodev2.h>

#include "lasercal/clock.h"
#include "lasercal/config.h"
#include "lasercal/driver.h"
#include "lasercal/log.h"
#include "v4l2_mjpeg.h"
#include "v4l2_sys.h"

#define OPT_PATH "camera.options"
#define MIN_BUFFERS 2
#define MAX_BUFFERS 32
#define MAX_CONTROLS 16
#define NAME_MAX_LEN 64

typedef struct v4l2_control_cfg {
	char name[NAME_MAX_LEN];
	int64_t value;     /* asked */
	int64_t accepted;  /* read back */
	int line;          /* in the config, for messages */
} v4l2_control_cfg;

typedef struct v4l2_opts {
	char device[PATH_MAX];
	int width, height;         /* 0: the device's current size */
	uint32_t fourcc;           /* 0: the current format if supported, else the first accepted */
	double fps;                /* 0: leave the device's interval */
	int buffers;
	double timeout;
	v4l2_control_cfg ctrl[MAX_CONTROLS];
	int n_ctrl;
	char config[256];          /* the config file, for messages about controls */
} v4l2_opts;

typedef struct v4l2_buffer_map {
	void *start;
	size_t length;
} v4l2_buffer_map;

typedef struct v4l2_camera {
	const lc_v4l2_sys *sys;
	v4l2_opts o;
	char name[2 * PATH_MAX + 8];  /* "PATH" or "PATH (-> RESOLVED)", for messages */
	int fd;
	uint32_t fourcc;
	int width, height;
	uint32_t bytesperline, min_bytes;
	double interval;           /* s, from G_PARM; 0 if unknown */
	int ts_monotonic;          /* as QUERYBUF said at open: only for the warning */
	v4l2_buffer_map *bufs;
	unsigned n_bufs;
	int streaming;
	lc_image img;
	lc_v4l2_stats stats;
} v4l2_camera;

static const char *const v4l2_keys[] = {
	"device", "size", "pixel_format", "fps", "buffers", "timeout", "controls", NULL,
};

typedef struct v4l2_format_desc {
	const char *name;
	uint32_t fourcc;
	int bits, maxval;
	int bytes_per_pixel;       /* 0: compressed (JPEG), used only when configured */
} v4l2_format_desc;

/* Also the order tried when the config names no format (raw ones only). */
static const v4l2_format_desc formats[] = {
	{ "GREY", V4L2_PIX_FMT_GREY, 8, 255, 1 },
	{ "Y16", V4L2_PIX_FMT_Y16, 16, 65535, 2 },
	{ "Y12", V4L2_PIX_FMT_Y12, 16, 4095, 2 },
	{ "Y10", V4L2_PIX_FMT_Y10, 16, 1023, 2 },
	{ "YUYV", V4L2_PIX_FMT_YUYV, 8, 255, 2 },
	{ "UYVY", V4L2_PIX_FMT_UYVY, 8, 255, 2 },
	{ "MJPG", V4L2_PIX_FMT_MJPEG, 8, 255, 0 },
	{ "JPEG", V4L2_PIX_FMT_JPEG, 8, 255, 0 },
};
#define N_FORMATS (sizeof formats / sizeof formats[0])

static const v4l2_format_desc *format_of(uint32_t fourcc)
{
	for (size_t i = 0; i < N_FORMATS; i++)
		if (formats[i].fourcc == fourcc)
			return &formats[i];
	return NULL;
}

/* Printable fourcc, for messages: "YUYV". */
static const char *fourcc_str(uint32_t f, char buf[8])
{
	for (int i = 0; i < 4; i++) {
		char ch = (char)((f >> (8 * i)) & 0xff);
		buf[i] = ch >= 32 && ch < 127 ? ch : '?';
	}
	buf[4] = 0;
	for (int i = 3; i > 0 && buf[i] == ' '; i--)
		buf[i] = 0;
	return buf;
}

/* "Exposure Time, Absolute" -> "exposure_time_absolute". */
static void control_key(const char *in, char *out, size_t n)
{
	size_t k = 0;
	int sep = 0;
	for (const char *p = in; *p && k + 1 < n; p++) {
		char ch = *p;
		int alnum = (ch >= 'a' && ch <= 'z') || (ch >= '0' && ch <= '9') || (ch >= 'A' && ch <= 'Z');
		if (!alnum) {
			sep = k > 0;
			continue;
		}
		if (sep && k + 2 < n)
			out[k++] = '_';
		sep = 0;
		out[k++] = ch >= 'A' && ch <= 'Z' ? (char)(ch - 'A' + 'a') : ch;
	}
	out[k] = 0;
}

/* ------------------------------------------------------------ options --- */

static int parse_opts(const lc_driver_env *env, v4l2_opts *o, lc_diag *diag)
{
	memset(o, 0, sizeof *o);
	o->buffers = 4;
	o->timeout = 2.0;
	lc_yaml_doc *d = env->doc;
	yaml_node_t *m = env->options;
	LC_TRY(lc_config_check_keys(d, m, OPT_PATH, v4l2_keys, diag));

	const char *dev = NULL;
	int rc = lc_config_opt_string(d, m, OPT_PATH, "device", &dev, diag);
	LC_TRY(rc);
	if (rc == 0) {
		if (m)
			return lc_fail(diag, LC_EINVAL, "%s:%d: missing key '" OPT_PATH ".device'", d->file,
				       lc_yaml_line(m));
		return lc_fail(diag, LC_EINVAL, "%s: camera driver v4l2 needs key '" OPT_PATH ".device'",
			       env->config_path ? env->config_path : "(config)");
	}
	if (strlen(dev) >= sizeof o->device)
		return lc_fail(diag, LC_EINVAL, "%s:%d: key '" OPT_PATH ".device': path too long", d->file,
			       lc_yaml_line(lc_yaml_map_get(d, m, "device")));
	snprintf(o->device, sizeof o->device, "%s", dev);
	snprintf(o->config, sizeof o->config, "%s", d->file ? d->file : "(config)");

	yaml_node_t *sz = lc_yaml_map_get(d, m, "size");
	if (sz) {
		double wh[2];
		LC_TRY(lc_yaml_get_doubles(d, sz, "key '" OPT_PATH ".size'", LC_YAML_FINITE, wh, 2, diag));
		if (wh[0] < 1 || wh[1] < 1 || wh[0] > LC_IMAGE_MAX_SIDE || wh[1] > LC_IMAGE_MAX_SIDE ||
		    wh[0] != floor(wh[0]) || wh[1] != floor(wh[1]))
			return lc_fail(diag, LC_EINVAL,
				       "%s:%d: key '" OPT_PATH ".size': [%g, %g] is not a size in pixels (1..%d)",
				       d->file, lc_yaml_line(sz), wh[0], wh[1], LC_IMAGE_MAX_SIDE);
		o->width = (int)wh[0];
		o->height = (int)wh[1];
	}

	const char *pf = NULL;
	LC_TRY(lc_config_opt_string(d, m, OPT_PATH, "pixel_format", &pf, diag));
	if (pf) {
		for (size_t i = 0; i < N_FORMATS; i++)
			if (!strcmp(pf, formats[i].name))
				o->fourcc = formats[i].fourcc;
		if (!strcmp(pf, "MJPEG"))
			o->fourcc = V4L2_PIX_FMT_MJPEG;
		if (!o->fourcc)
			return lc_fail(diag, LC_EINVAL,
				       "%s:%d: key '" OPT_PATH ".pixel_format': '%.20s' is not supported (GREY, Y10, Y12, Y16, YUYV, UYVY, MJPG or MJPEG, JPEG)",
				       d->file, lc_yaml_line(lc_yaml_map_get(d, m, "pixel_format")), pf);
	}
	LC_TRY(lc_config_opt_double(d, m, OPT_PATH, "fps", 0.01, 10000, &o->fps, diag));
	LC_TRY(lc_config_opt_int(d, m, OPT_PATH, "buffers", MIN_BUFFERS, MAX_BUFFERS, &o->buffers, diag));
	LC_TRY(lc_config_opt_double(d, m, OPT_PATH, "timeout", 0.001, 600, &o->timeout, diag));

	yaml_node_t *cm = lc_yaml_map_get(d, m, "controls");
	if (cm && !lc_yaml_is_null(cm)) {
		if (cm->type != YAML_MAPPING_NODE)
			return lc_fail(diag, LC_EINVAL,
				       "%s:%d: key '" OPT_PATH ".controls': expected a mapping of control names to integers, got %s",
				       d->file, lc_yaml_line(cm), lc_yaml_kind(cm));
		LC_TRY(lc_yaml_check_map(d, cm, "key '" OPT_PATH ".controls'", diag));
		for (yaml_node_pair_t *p = cm->data.mapping.pairs.start; p < cm->data.mapping.pairs.top; p++) {
			yaml_node_t *k = yaml_document_get_node(&d->doc, p->key);
			yaml_node_t *v = yaml_document_get_node(&d->doc, p->value);
			const char *key = (const char *)k->data.scalar.value;
			if (o->n_ctrl == MAX_CONTROLS)
				return lc_fail(diag, LC_EINVAL, "%s:%d: key '" OPT_PATH ".controls': more than %d controls",
					       d->file, lc_yaml_line(k), MAX_CONTROLS);
			if (strlen(key) >= NAME_MAX_LEN)
				return lc_fail(diag, LC_EINVAL, "%s:%d: key '" OPT_PATH ".controls.%.40s...': name too long",
					       d->file, lc_yaml_line(k), key);
			char ctx[128];
			snprintf(ctx, sizeof ctx, "key '" OPT_PATH ".controls.%s'", key);
			int val;
			LC_TRY(lc_yaml_get_int(d, v, ctx, &val, diag));
			v4l2_control_cfg *c = &o->ctrl[o->n_ctrl++];
			snprintf(c->name, sizeof c->name, "%s", key);
			c->value = val;
			c->line = lc_yaml_line(k);
		}
	}
	return 0;
}

static int v4l2_check_options(const lc_driver_env *env, lc_diag *diag)
{
	v4l2_opts *o = malloc(sizeof *o);
	if (!o)
		return lc_fail(diag, LC_ENOMEM, "v4l2 camera: out of memory");
	int rc = parse_opts(env, o, diag);
	free(o);
	return rc;
}

/* ------------------------------------------------------------- device --- */

static int xioctl(v4l2_camera *c, unsigned long req, void *arg)
{
	int rc;
	do
		rc = c->sys->ioctl(c->fd, req, arg);
	while (rc < 0 && errno == EINTR);
	return rc;
}

/* An ioctl failure during setup as an lc error: a vanished device is a link
 * error, anything else an I/O error; both name the device and the step. */
static int dev_fail(v4l2_camera *c, lc_diag *diag, const char *what)
{
	int e = errno;
	if (e == ENODEV)
		return lc_fail(diag, LC_ELINK, "%s: %s: device lost (%s)", c->name, what, strerror(e));
	return lc_fail(diag, LC_EIO, "%s: %s: %s", c->name, what, strerror(e));
}

static int query_caps(v4l2_camera *c, lc_diag *diag)
{
	struct v4l2_capability cap;
	memset(&cap, 0, sizeof cap);
	if (xioctl(c, VIDIOC_QUERYCAP, &cap) < 0) {
		if (errno == ENOTTY || errno == EINVAL)
			return lc_fail(diag, LC_EINVAL, "%s: not a V4L2 device (VIDIOC_QUERYCAP: %s)", c->name,
				       strerror(errno));
		return dev_fail(c, diag, "VIDIOC_QUERYCAP");
	}
	uint32_t caps = cap.capabilities & V4L2_CAP_DEVICE_CAPS ? cap.device_caps : cap.capabilities;
	if (!(caps & V4L2_CAP_VIDEO_CAPTURE))
		return lc_fail(diag, LC_EINVAL, "%s: '%.32s' (%.16s) is not a single-planar video capture device",
			       c->name, (const char *)cap.card, (const char *)cap.driver);
	if (!(caps & V4L2_CAP_STREAMING))
		return lc_fail(diag, LC_EINVAL, "%s: '%.32s' (%.16s) does not support streaming I/O", c->name,
			       (const char *)cap.card, (const char *)cap.driver);
	LC_LOG(LC_LOG_INFO, "%s: '%.32s', driver %.16s, bus %.32s", c->name, (const char *)cap.card,
	       (const char *)cap.driver, (const char *)cap.bus_info);
	return 0;
}

/* S_FMT, then insist on what was asked: a silently different size or format
 * would calibrate the wrong camera model. */
static int try_format(v4l2_camera *c, uint32_t fourcc, int w, int h, int strict, lc_diag *diag)
{
	struct v4l2_format f;
	memset(&f, 0, sizeof f);
	f.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
	f.fmt.pix.width = (uint32_t)w;
	f.fmt.pix.height = (uint32_t)h;
	f.fmt.pix.pixelformat = fourcc;
	f.fmt.pix.field = V4L2_FIELD_NONE;
	if (xioctl(c, VIDIOC_S_FMT, &f) < 0)
		return dev_fail(c, diag, "VIDIOC_S_FMT");
	char a[8], g[8];
	if (f.fmt.pix.pixelformat != fourcc || f.fmt.pix.width != (uint32_t)w ||
	    f.fmt.pix.height != (uint32_t)h) {
		if (!strict)
			return 1;
		return lc_fail(diag, LC_EINVAL, "%s: format refused: asked %dx%d %s, the device gave %ux%u %s",
			       c->name, w, h, fourcc_str(fourcc, a), f.fmt.pix.width, f.fmt.pix.height,
			       fourcc_str(f.fmt.pix.pixelformat, g));
	}
	if (f.fmt.pix.field != V4L2_FIELD_NONE && f.fmt.pix.field != V4L2_FIELD_ANY)
		return lc_fail(diag, LC_EINVAL, "%s: %dx%d %s is interlaced (field %u); a progressive format is needed",
			       c->name, w, h, fourcc_str(fourcc, a), f.fmt.pix.field);
	const v4l2_format_desc *fd = format_of(fourcc);
	if (!fd->bytes_per_pixel) {
		/* JPEG: any length; an empty frame is short, the decoder judges the rest */
		c->fourcc = fourcc;
		c->width = w;
		c->height = h;
		c->bytesperline = 0;
		c->min_bytes = 1;
		return 0;
	}
	uint32_t row = (uint32_t)w * (uint32_t)fd->bytes_per_pixel;
	uint32_t bpl = f.fmt.pix.bytesperline ? f.fmt.pix.bytesperline : row;
	if (bpl < row)
		return lc_fail(diag, LC_EDATA, "%s: bytesperline %u is less than a row of %dx%d %s (%u)", c->name,
			       bpl, w, h, fourcc_str(fourcc, a), row);
	c->fourcc = fourcc;
	c->width = w;
	c->height = h;
	c->bytesperline = bpl;
	/* the last row need not be padded */
	c->min_bytes = bpl * (uint32_t)(h - 1) + row;
	return 0;
}

static int negotiate_format(v4l2_camera *c, lc_diag *diag)
{
	struct v4l2_format cur;
	memset(&cur, 0, sizeof cur);
	cur.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
	if (xioctl(c, VIDIOC_G_FMT, &cur) < 0)
		return dev_fail(c, diag, "VIDIOC_G_FMT");
	int w = c->o.width ? c->o.width : (int)cur.fmt.pix.width;
	int h = c->o.height ? c->o.height : (int)cur.fmt.pix.height;
	if (w < 1 || h < 1 || w > LC_IMAGE_MAX_SIDE || h > LC_IMAGE_MAX_SIDE)
		return lc_fail(diag, LC_EDATA, "%s: current size %dx%d; set " OPT_PATH ".size", c->name, w, h);
	if (c->o.fourcc)
		return try_format(c, c->o.fourcc, w, h, 1, diag);
	const v4l2_format_desc *cf = format_of(cur.fmt.pix.pixelformat);
	if (cf && cf->bytes_per_pixel)
		return try_format(c, cur.fmt.pix.pixelformat, w, h, 1, diag);
	for (size_t i = 0; i < N_FORMATS && formats[i].bytes_per_pixel; i++) {
		int rc = try_format(c, formats[i].fourcc, w, h, 0, diag);
		if (rc <= 0)
			return rc;
	}
	char g[8];
	return lc_fail(diag, LC_EINVAL, "%s: none of GREY, Y16, Y12, Y10, YUYV, UYVY at %dx%d (current format %s); set " OPT_PATH ".pixel_format and size",
		       c->name, w, h, fourcc_str(cur.fmt.pix.pixelformat, g));
}

static int set_interval(v4l2_camera *c, lc_diag *diag)
{
	struct v4l2_streamparm p;
	memset(&p, 0, sizeof p);
	p.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
	int have = xioctl(c, VIDIOC_G_PARM, &p) == 0;
	if (c->o.fps > 0) {
		if (!have || !(p.parm.capture.capability & V4L2_CAP_TIMEPERFRAME))
			return lc_fail(diag, LC_EINVAL, "%s: the device cannot set its frame interval (" OPT_PATH ".fps %g)",
				       c->name, c->o.fps);
		p.parm.capture.timeperframe.numerator = 1000;
		p.parm.capture.timeperframe.denominator = (uint32_t)lround(c->o.fps * 1000);
		if (xioctl(c, VIDIOC_S_PARM, &p) < 0)
			return dev_fail(c, diag, "VIDIOC_S_PARM");
		have = 1;
	}
	struct v4l2_fract t = p.parm.capture.timeperframe;
	c->interval = have && t.numerator && t.denominator ? (double)t.numerator / t.denominator : 0;
	if (c->o.fps > 0) {
		double got = c->interval > 0 ? 1 / c->interval : 0;
		if (fabs(got - c->o.fps) > 0.01 * c->o.fps)
			LC_LOG(LC_LOG_WARN, "%s: asked %g fps, the device runs at %g fps", c->name, c->o.fps, got);
	}
	return 0;
}

/* Look a control up by its config name over the device's whole list. */
static int find_control(v4l2_camera *c, const char *name, struct v4l2_query_ext_ctrl *out)
{
	struct v4l2_query_ext_ctrl q;
	memset(&q, 0, sizeof q);
	q.id = V4L2_CTRL_FLAG_NEXT_CTRL;
	while (xioctl(c, VIDIOC_QUERY_EXT_CTRL, &q) == 0) {
		char key[NAME_MAX_LEN];
		control_key(q.name, key, sizeof key);
		if (!(q.flags & V4L2_CTRL_FLAG_DISABLED) && q.type != V4L2_CTRL_TYPE_CTRL_CLASS &&
		    !strcmp(key, name)) {
			*out = q;
			return 0;
		}
		q.id |= V4L2_CTRL_FLAG_NEXT_CTRL;
	}
	if (errno != ENOTTY)
		return -1;
	/* drivers older than QUERY_EXT_CTRL */
	struct v4l2_queryctrl o;
	memset(&o, 0, sizeof o);
	o.id = V4L2_CTRL_FLAG_NEXT_CTRL;
	while (xioctl(c, VIDIOC_QUERYCTRL, &o) == 0) {
		char key[NAME_MAX_LEN];
		control_key((const char *)o.name, key, sizeof key);
		if (!(o.flags & V4L2_CTRL_FLAG_DISABLED) && o.type != V4L2_CTRL_TYPE_CTRL_CLASS &&
		    !strcmp(key, name)) {
			memset(out, 0, sizeof *out);
			out->id = o.id;
			out->type = o.type;
			out->minimum = o.minimum;
			out->maximum = o.maximum;
			out->flags = o.flags;
			snprintf(out->name, sizeof out->name, "%s", (const char *)o.name);
			return 0;
		}
		o.id |= V4L2_CTRL_FLAG_NEXT_CTRL;
	}
	return -1;
}

static int set_controls(v4l2_camera *c, lc_diag *diag)
{
	for (int i = 0; i < c->o.n_ctrl; i++) {
		v4l2_control_cfg *k = &c->o.ctrl[i];
		struct v4l2_query_ext_ctrl q;
		if (find_control(c, k->name, &q) < 0) {
			if (errno == ENODEV)
				return dev_fail(c, diag, "VIDIOC_QUERY_EXT_CTRL");
			return lc_fail(diag, LC_EINVAL, "%s: no control '%s' (%s:%d: key '" OPT_PATH ".controls.%s')",
				       c->name, k->name, c->o.config, k->line, k->name);
		}
		if (q.type != V4L2_CTRL_TYPE_INTEGER && q.type != V4L2_CTRL_TYPE_BOOLEAN &&
		    q.type != V4L2_CTRL_TYPE_MENU && q.type != V4L2_CTRL_TYPE_INTEGER_MENU)
			return lc_fail(diag, LC_EINVAL, "%s: control '%s' (%s) is not an integer, boolean or menu control",
				       c->name, k->name, q.name);
		if (q.flags & (V4L2_CTRL_FLAG_READ_ONLY | V4L2_CTRL_FLAG_GRABBED))
			return lc_fail(diag, LC_EINVAL, "%s: control '%s' is %s", c->name, k->name,
				       q.flags & V4L2_CTRL_FLAG_READ_ONLY ? "read-only" : "grabbed by another user");
		if (k->value < q.minimum || k->value > q.maximum)
			LC_LOG(LC_LOG_WARN, "%s: control '%s' = %lld is outside %lld..%lld", c->name, k->name,
			       (long long)k->value, (long long)q.minimum, (long long)q.maximum);
		struct v4l2_control s = { .id = q.id, .value = (int32_t)k->value };
		if (xioctl(c, VIDIOC_S_CTRL, &s) < 0) {
			if (errno == ENODEV)
				return dev_fail(c, diag, "VIDIOC_S_CTRL");
			return lc_fail(diag, LC_EINVAL, "%s: control '%s' = %lld refused (range %lld..%lld): %s",
				       c->name, k->name, (long long)k->value, (long long)q.minimum,
				       (long long)q.maximum, strerror(errno));
		}
		struct v4l2_control g = { .id = q.id };
		if (xioctl(c, VIDIOC_G_CTRL, &g) < 0)
			return dev_fail(c, diag, "VIDIOC_G_CTRL");
		k->accepted = g.value;
		if (k->accepted != k->value)
			LC_LOG(LC_LOG_WARN, "%s: control '%s': asked %lld, the device set %lld", c->name, k->name,
			       (long long)k->value, (long long)k->accepted);
		else
			LC_LOG(LC_LOG_INFO, "%s: control '%s' = %lld", c->name, k->name, (long long)k->accepted);
	}
	return 0;
}

static int start_streaming(v4l2_camera *c, lc_diag *diag)
{
	struct v4l2_requestbuffers rb;
	memset(&rb, 0, sizeof rb);
	rb.count = (uint32_t)c->o.buffers;
	rb.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
	rb.memory = V4L2_MEMORY_MMAP;
	if (xioctl(c, VIDIOC_REQBUFS, &rb) < 0)
		return dev_fail(c, diag, "VIDIOC_REQBUFS (memory-mapped streaming)");
	if (rb.count < MIN_BUFFERS)
		return lc_fail(diag, LC_EIO, "%s: asked %d buffers, the device gave %u", c->name, c->o.buffers,
			       rb.count);
	if (rb.count != (uint32_t)c->o.buffers)
		LC_LOG(LC_LOG_INFO, "%s: asked %d buffers, the device gave %u", c->name, c->o.buffers, rb.count);
	c->bufs = calloc(rb.count, sizeof *c->bufs);
	if (!c->bufs)
		return lc_fail(diag, LC_ENOMEM, "v4l2 camera: out of memory");
	c->n_bufs = rb.count;
	for (unsigned i = 0; i < c->n_bufs; i++) {
		struct v4l2_buffer b;
		memset(&b, 0, sizeof b);
		b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
		b.memory = V4L2_MEMORY_MMAP;
		b.index = i;
		if (xioctl(c, VIDIOC_QUERYBUF, &b) < 0)
			return dev_fail(c, diag, "VIDIOC_QUERYBUF");
		if (b.length < c->min_bytes)
			return lc_fail(diag, LC_EIO, "%s: buffer %u holds %u bytes, a frame needs %u", c->name, i,
				       b.length, c->min_bytes);
		void *p = c->sys->mmap(NULL, b.length, PROT_READ | PROT_WRITE, MAP_SHARED, c->fd, b.m.offset);
		if (p == MAP_FAILED)
			return dev_fail(c, diag, "mmap");
		c->bufs[i].start = p;
		c->bufs[i].length = b.length;
		if (i == 0)
			c->ts_monotonic = (b.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) == V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC;
		if (xioctl(c, VIDIOC_QBUF, &b) < 0)
			return dev_fail(c, diag, "VIDIOC_QBUF");
	}
	if (!c->ts_monotonic)
		LC_LOG(LC_LOG_WARN, "%s: buffer timestamps are not CLOCK_MONOTONIC: the dequeue time stands in for the exposure time",
		       c->name);
	int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
	if (xioctl(c, VIDIOC_STREAMON, &type) < 0)
		return dev_fail(c, diag, "VIDIOC_STREAMON");
	c->streaming = 1;
	return 0;
}

static void v4l2_close(void *state)
{
	v4l2_camera *c = state;
	if (!c)
		return;
	if (c->streaming) {
		int type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
		xioctl(c, VIDIOC_STREAMOFF, &type);
	}
	for (unsigned i = 0; i < c->n_bufs; i++)
		if (c->bufs[i].start)
			c->sys->munmap(c->bufs[i].start, c->bufs[i].length);
	free(c->bufs);
	if (c->fd >= 0)
		c->sys->close(c->fd);
	lc_image_free(&c->img);
	free(c);
}

int lc_v4l2_open_with(const lc_driver_env *env, const lc_v4l2_sys *sys, void **state, lc_diag *diag)
{
	*state = NULL;
	v4l2_camera *c = calloc(1, sizeof *c);
	if (!c)
		return lc_fail(diag, LC_ENOMEM, "v4l2 camera: out of memory");
	c->sys = sys;
	c->fd = -1;
	int rc = parse_opts(env, &c->o, diag);
	if (rc < 0)
		goto fail;
	/* name both the configured link and the node it points at */
	char real[PATH_MAX];
	const char *path = c->o.device;
	if (realpath(c->o.device, real)) {
		path = real;
		if (strcmp(real, c->o.device))
			snprintf(c->name, sizeof c->name, "%s (-> %s)", c->o.device, real);
	}
	if (!c->name[0])
		snprintf(c->name, sizeof c->name, "%s", c->o.device);
	c->fd = sys->open(path, O_RDWR | O_NONBLOCK | O_CLOEXEC);
	if (c->fd < 0) {
		rc = lc_fail(diag, errno == EACCES ? LC_EIO : LC_ELINK, "%s: cannot open the camera: %s", c->name,
			     strerror(errno));
		goto fail;
	}
	if ((rc = query_caps(c, diag)) < 0 || (rc = negotiate_format(c, diag)) < 0 ||
	    (rc = set_interval(c, diag)) < 0 || (rc = set_controls(c, diag)) < 0)
		goto fail;
	const v4l2_format_desc *fd = format_of(c->fourcc);
	if ((rc = lc_image_alloc(&c->img, c->width, c->height, fd->bits, fd->maxval, diag)) < 0 ||
	    (rc = start_streaming(c, diag)) < 0)
		goto fail;
	char f[8];
	LC_LOG(LC_LOG_INFO, "%s: streaming %dx%d %s, %u buffers, %g fps", c->name, c->width, c->height,
	       fourcc_str(c->fourcc, f), c->n_bufs, c->interval > 0 ? 1 / c->interval : 0.0);
	*state = c;
	return 0;
fail:
	v4l2_close(c);
	return rc;
}

static int v4l2_open(const lc_driver_env *env, void **state, lc_diag *diag)
{
	return lc_v4l2_open_with(env, &lc_v4l2_sys_real, state, diag);
}

static void v4l2_frame_size(void *state, int *width, int *height)
{
	const v4l2_camera *c = state;
	*width = c->width;
	*height = c->height;
}

/* ------------------------------------------------------------ capture --- */

/* Device bytes -> the lc_image (luma only for the packed YUV formats, JPEG
 * decoded). 0, or LC_EDATA with the reason in why (a corrupt frame). */
static int convert(v4l2_camera *c, const uint8_t *src, size_t bytesused, char *why, size_t why_len)
{
	lc_image *im = &c->img;
	if (c->fourcc == V4L2_PIX_FMT_MJPEG || c->fourcc == V4L2_PIX_FMT_JPEG)
		return lc_v4l2_mjpeg_decode(src, bytesused, (uint8_t *)im->data, im->stride, c->width, c->height,
					    why, why_len);
	for (int y = 0; y < c->height; y++) {
		const uint8_t *s = src + (size_t)y * c->bytesperline;
		switch (c->fourcc) {
		case V4L2_PIX_FMT_GREY:
			memcpy((uint8_t *)im->data + (size_t)y * im->stride, s, (size_t)c->width);
			break;
		case V4L2_PIX_FMT_YUYV:
		case V4L2_PIX_FMT_UYVY: {
			uint8_t *d = (uint8_t *)im->data + (size_t)y * im->stride;
			const uint8_t *l = s + (c->fourcc == V4L2_PIX_FMT_UYVY);
			for (int x = 0; x < c->width; x++)
				d[x] = l[2 * x];
			break;
		}
		default: { /* Y10/Y12/Y16: little-endian 16-bit, value in the low bits */
			uint16_t *d = (uint16_t *)im->data + (size_t)y * im->stride;
			uint16_t mx = (uint16_t)im->maxval;
			for (int x = 0; x < c->width; x++) {
				uint16_t v;
				memcpy(&v, s + 2 * x, 2);
				v = le16toh(v);
				d[x] = v > mx ? mx : v;
			}
			break;
		}
		}
	}
	return 0;
}

static int requeue(v4l2_camera *c, struct v4l2_buffer *b, lc_diag *diag)
{
	if (xioctl(c, VIDIOC_QBUF, b) < 0)
		return errno == ENODEV ? lc_fail(diag, LC_ELINK, "%s: device lost (VIDIOC_QBUF: %s)", c->name,
						 strerror(errno))
				       : lc_fail(diag, LC_EIO, "%s: VIDIOC_QBUF: %s", c->name, strerror(errno));
	return 0;
}

static int v4l2_capture(void *state, double not_before, lc_frame *frame, lc_diag *diag)
{
	v4l2_camera *c = state;
	double start = lc_monotonic_s();
	/* every stale frame needs time to pass: allow the wait to not_before too */
	double deadline = (not_before > start ? not_before : start) + c->o.timeout;
	/* a device that only ever returns errors must not keep us here forever */
	unsigned errors = 0, max_errors = 4 * c->n_bufs + 8;
	for (;;) {
		double left = deadline - lc_monotonic_s();
		if (left <= 0)
			return lc_fail(diag, LC_ETIMEOUT, "%s: no fresh frame within %.3g s (timeout)", c->name,
				       deadline - start);
		struct pollfd pfd = { .fd = c->fd, .events = POLLIN };
		int n = c->sys->poll(&pfd, 1, (int)ceil(left * 1000));
		if (n < 0) {
			if (errno == EINTR)
				continue;
			return lc_fail(diag, LC_EIO, "%s: poll: %s", c->name, strerror(errno));
		}
		if (n == 0)
			return lc_fail(diag, LC_ETIMEOUT, "%s: no frame within %.3g s (timeout)", c->name,
				       lc_monotonic_s() - start);
		struct v4l2_buffer b;
		memset(&b, 0, sizeof b);
		b.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
		b.memory = V4L2_MEMORY_MMAP;
		if (xioctl(c, VIDIOC_DQBUF, &b) < 0) {
			int e = errno;
			if (e == EAGAIN) {
				/* woken by an error, not a frame: polling again would spin */
				if (pfd.revents & (POLLHUP | POLLNVAL))
					return lc_fail(diag, LC_ELINK, "%s: device lost (poll revents 0x%x)", c->name,
						       (unsigned)pfd.revents);
				if (pfd.revents & POLLERR)
					return lc_fail(diag, LC_EIO, "%s: the device reports an error and has no frame (poll revents 0x%x)",
						       c->name, (unsigned)pfd.revents);
				continue;
			}
			if (e == ENODEV)
				return lc_fail(diag, LC_ELINK, "%s: device lost (VIDIOC_DQBUF: %s)", c->name,
					       strerror(e));
			if (e == EIO && ++errors <= max_errors) {
				/* transient (signal loss): the frame is gone, try the next */
				c->stats.dropped_corrupt++;
				LC_LOG(LC_LOG_WARN, "%s: VIDIOC_DQBUF: %s; frame dropped", c->name, strerror(e));
				continue;
			}
			return lc_fail(diag, LC_EIO, "%s: VIDIOC_DQBUF: %s%s", c->name, strerror(e),
				       e == EIO ? " (repeatedly)" : "");
		}
		double t_deq = lc_monotonic_s();
		if (b.index >= c->n_bufs)
			return lc_fail(diag, LC_EIO, "%s: VIDIOC_DQBUF returned buffer %u of %u", c->name, b.index,
				       c->n_bufs);
		/* why a frame is corrupt; checked again after decoding (JPEG) */
		char why[160] = "";
		if (b.flags & V4L2_BUF_FLAG_ERROR)
			snprintf(why, sizeof why, "flagged corrupt by the driver");
		else if (b.bytesused < c->min_bytes)
			snprintf(why, sizeof why, "%u bytes, %u expected", b.bytesused, c->min_bytes);
		/* the kind of stamp is per buffer (vivid switches it by a control) */
		int mono = (b.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) == V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC;
		int eof = (b.flags & V4L2_BUF_FLAG_TSTAMP_SRC_MASK) == V4L2_BUF_FLAG_TSTAMP_SRC_EOF;
		double ts = mono ? b.timestamp.tv_sec + b.timestamp.tv_usec * 1e-6 : t_deq;
		/* an end-of-frame stamp: the exposure began up to a frame earlier */
		double exposed = mono && eof ? ts - c->interval : ts;
		/* QBUF writes the struct back (sequence, stamp cleared): keep them first */
		uint32_t sequence = b.sequence;
		if (!why[0] && exposed < not_before) {
			c->stats.dropped_stale++;
			LC_TRY(requeue(c, &b, diag));
			continue;
		}
		if (!why[0]) {
			const v4l2_buffer_map *m = &c->bufs[b.index];
			size_t used = b.bytesused < m->length ? b.bytesused : m->length;
			convert(c, (const uint8_t *)m->start, used, why, sizeof why);
		}
		if (why[0]) {
			c->stats.dropped_corrupt++;
			LC_LOG(LC_LOG_WARN, "%s: frame %u: %s; dropped", c->name, sequence, why);
			LC_TRY(requeue(c, &b, diag));
			if (++errors > max_errors)
				return lc_fail(diag, LC_EIO, "%s: %u corrupt frames in a row (the last: %s)", c->name,
					       errors, why);
			continue;
		}
		LC_TRY(requeue(c, &b, diag));
		c->stats.captured++;
		frame->image = c->img;
		frame->image.owned = 0; /* the driver's buffer: the caller must not free it */
		frame->timestamp = exposed;
		frame->sequence = sequence;
		return 0;
	}
}

/* --------------------------------------------------------- test hooks --- */

void lc_v4l2_get_stats(void *state, lc_v4l2_stats *st)
{
	*st = ((const v4l2_camera *)state)->stats;
}

int lc_v4l2_control_value(void *state, const char *name, int64_t *value)
{
	const v4l2_camera *c = state;
	for (int i = 0; i < c->o.n_ctrl; i++)
		if (!strcmp(c->o.ctrl[i].name, name)) {
			*value = c->o.ctrl[i].accepted;
			return 0;
		}
	return LC_EINVAL;
}

void lc_v4l2_format(void *state, uint32_t *fourcc, double *interval_s)
{
	const v4l2_camera *c = state;
	*fourcc = c->fourcc;
	*interval_s = c->interval;
}

const lc_camera_ops lc_camera_v4l2_ops = {
	.name = "v4l2",
	.open = v4l2_open,
	.frame_size = v4l2_frame_size,
	.capture = v4l2_capture,
	.close = v4l2_close,
	.check_options = v4l2_check_options,
};
