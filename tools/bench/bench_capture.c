/* Capture benchmark: frames/s of the v4l2 camera driver's capture path
 * (poll, DQBUF, conversion to the lc_image, QBUF) through a fake device that
 * hands back pre-filled memory-mapped buffers at once, for GREY, YUYV and
 * MJPEG at 640x480 and 1280x1024, against a memcpy of the 8-bit frame
 * measured in the same run (the least a capture can cost), with the frames
 * the driver dropped and a check that the delivered frame is the one sent.
 * The MJPEG frames are a rendered stripe (sigma 2 px, 150 DN over 20 DN,
 * noise 2 DN) encoded at quality 85: what a UVC camera sends of this scene.
 * Then the same device as a free-running sensor (a frame every 1/fps s into
 * the oldest queued buffer, lost when none is queued, start-of-exposure
 * timestamps), 1280x1024 GREY and MJPG at 30 and 500 fps: the rate streaming
 * reaches against the nominal one with the frames lost and dropped, and the
 * fresh-frame guarantee as a run uses it (the arm moves for 0.1 s, then a
 * capture with not_before = now): the latency in frame intervals and the
 * stale frames dropped per capture.
 * Environment: LC_SEED (render noise), LC_FRAMES (frames per measurement,
 * default 200), LC_REPS (measurements, best kept, default 3). */
#include <errno.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <time.h>

#include <linux/videodev2.h>

#include "../../drivers/camera/v4l2_mjpeg.h"
#include "../../drivers/camera/v4l2_sys.h"
#include "lasercal/config.h"
#include "lasercal/log.h"
#include "lasercal/render.h"

extern const lc_camera_ops lc_camera_v4l2_ops;

static double now_s(void)
{
	struct timespec ts;
	clock_gettime(CLOCK_MONOTONIC, &ts);
	return ts.tv_sec + ts.tv_nsec * 1e-9;
}

static uint64_t env_u64(const char *name, uint64_t def)
{
	const char *v = getenv(name);
	return v && *v ? strtoull(v, NULL, 0) : def;
}

/* ------------------------------------------------ the fake device --- */

#define BENCH_FD 7
#define MAX_BUFS 8

/* One streaming device: every buffer holds the same frame bytes. */
static struct dev {
	uint32_t fourcc;
	int w, h;
	const uint8_t *frame;      /* bytes of one frame as the device sends them */
	size_t frame_len, buf_len;
	uint8_t *mem[MAX_BUFS];
	unsigned n_bufs, fifo[MAX_BUFS], head, count; /* queued buffers */
	uint32_t seq;
	int streaming;
	/* free-running sensor (fps > 0) */
	double fps, t0;            /* rate; STREAMON time */
	uint64_t next;             /* the frame being exposed */
	unsigned done[MAX_BUFS], done_head, n_done; /* filled buffers, oldest first */
	uint64_t done_frame[MAX_BUFS];
	uint64_t lost;             /* frames exposed with no buffer queued */
} D;

/* A new device sending these frame bytes (room for twice the 8-bit frame
 * when compressed). */
static void dev_reset(uint32_t fourcc, int w, int h, const uint8_t *frame, size_t len)
{
	memset(&D, 0, sizeof D);
	D.fourcc = fourcc;
	D.w = w;
	D.h = h;
	D.frame = frame;
	D.frame_len = len;
	D.buf_len = fourcc == V4L2_PIX_FMT_MJPEG ? 2 * (size_t)w * (size_t)h : len;
}

/* The sensor up to now: every frame whose exposure ended fills the oldest
 * queued buffer, or is lost. */
static void sensor_advance(void)
{
	if (D.fps <= 0 || !D.streaming)
		return;
	double now = now_s();
	while (D.t0 + (double)(D.next + 1) / D.fps <= now) {
		if (D.count) {
			unsigned i = D.fifo[D.head];
			D.head = (D.head + 1) % MAX_BUFS;
			D.count--;
			unsigned k = (D.done_head + D.n_done++) % MAX_BUFS;
			D.done[k] = i;
			D.done_frame[k] = D.next;
		} else {
			D.lost++;
		}
		D.next++;
	}
}

static int fail_errno(int e)
{
	errno = e;
	return -1;
}

static int dev_open(const char *path, int flags)
{
	(void)flags;
	return strcmp(path, "/bench/video0") ? fail_errno(ENOENT) : BENCH_FD;
}

static int dev_close(int fd)
{
	(void)fd;
	for (unsigned i = 0; i < MAX_BUFS; i++) {
		free(D.mem[i]);
		D.mem[i] = NULL;
	}
	return 0;
}

static int dev_ioctl(int fd, unsigned long req, void *arg)
{
	(void)fd;
	switch (req) {
	case VIDIOC_QUERYCAP: {
		struct v4l2_capability *c = arg;
		memset(c, 0, sizeof *c);
		snprintf((char *)c->driver, sizeof c->driver, "bench");
		snprintf((char *)c->card, sizeof c->card, "Bench Camera");
		c->capabilities = c->device_caps = V4L2_CAP_VIDEO_CAPTURE | V4L2_CAP_STREAMING;
		return 0;
	}
	case VIDIOC_G_FMT:
	case VIDIOC_S_FMT: {
		/* only the configured format: S_FMT answers it */
		struct v4l2_pix_format *p = &((struct v4l2_format *)arg)->fmt.pix;
		p->width = (uint32_t)D.w;
		p->height = (uint32_t)D.h;
		p->pixelformat = D.fourcc;
		p->field = V4L2_FIELD_NONE;
		p->bytesperline = D.fourcc == V4L2_PIX_FMT_MJPEG ? 0 : (uint32_t)(D.frame_len / (size_t)D.h);
		p->sizeimage = (uint32_t)D.buf_len;
		return 0;
	}
	case VIDIOC_REQBUFS: {
		struct v4l2_requestbuffers *r = arg;
		if (r->count > MAX_BUFS)
			r->count = MAX_BUFS;
		D.n_bufs = r->count;
		for (unsigned i = 0; i < D.n_bufs; i++) {
			free(D.mem[i]);
			if (!(D.mem[i] = malloc(D.buf_len)))
				return fail_errno(ENOMEM);
			memset(D.mem[i], 0, D.buf_len);
			memcpy(D.mem[i], D.frame, D.frame_len);
		}
		D.head = D.count = 0;
		return 0;
	}
	case VIDIOC_QUERYBUF: {
		struct v4l2_buffer *b = arg;
		b->length = (uint32_t)D.buf_len;
		b->m.offset = b->index;
		b->flags = V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC;
		return 0;
	}
	case VIDIOC_QBUF: {
		struct v4l2_buffer *b = arg;
		D.fifo[(D.head + D.count++) % MAX_BUFS] = b->index;
		return 0;
	}
	case VIDIOC_DQBUF: {
		struct v4l2_buffer *b = arg;
		if (D.fps > 0) {
			sensor_advance();
			if (!D.n_done)
				return fail_errno(EAGAIN);
			b->index = D.done[D.done_head];
			uint64_t k = D.done_frame[D.done_head];
			D.done_head = (D.done_head + 1) % MAX_BUFS;
			D.n_done--;
			b->bytesused = (uint32_t)D.frame_len;
			b->flags = V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC | V4L2_BUF_FLAG_TSTAMP_SRC_SOE;
			b->sequence = (uint32_t)k;
			double t = D.t0 + (double)k / D.fps; /* start of exposure */
			b->timestamp.tv_sec = (time_t)t;
			b->timestamp.tv_usec = (suseconds_t)((t - (double)(time_t)t) * 1e6);
			return 0;
		}
		if (!D.streaming || !D.count)
			return fail_errno(EAGAIN);
		b->index = D.fifo[D.head];
		D.head = (D.head + 1) % MAX_BUFS;
		D.count--;
		b->bytesused = (uint32_t)D.frame_len;
		b->flags = V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC;
		b->sequence = D.seq++;
		double t = now_s();
		b->timestamp.tv_sec = (time_t)t;
		b->timestamp.tv_usec = (suseconds_t)((t - (double)(time_t)t) * 1e6);
		return 0;
	}
	case VIDIOC_STREAMON:
	case VIDIOC_STREAMOFF:
		D.streaming = req == VIDIOC_STREAMON;
		D.t0 = now_s();
		return 0;
	default: /* no frame interval, no controls */
		return fail_errno(ENOTTY);
	}
}

static void *dev_mmap(void *addr, size_t len, int prot, int flags, int fd, off_t off)
{
	(void)addr, (void)len, (void)prot, (void)flags, (void)fd;
	return (size_t)off < D.n_bufs ? D.mem[off] : MAP_FAILED;
}

static int dev_munmap(void *addr, size_t len)
{
	(void)addr, (void)len;
	return 0;
}

static void sleep_s(double s)
{
	if (s <= 0)
		return;
	struct timespec ts = { (time_t)s, (long)((s - (double)(time_t)s) * 1e9) };
	nanosleep(&ts, NULL);
}

static int dev_poll(struct pollfd *fds, nfds_t n, int timeout_ms)
{
	(void)n;
	int ready = D.count > 0;
	if (D.fps > 0) {
		sensor_advance();
		if (!D.n_done && D.count) {
			/* until the frame being exposed is in a buffer, or the timeout */
			double wait = D.t0 + (double)(D.next + 1) / D.fps - now_s();
			sleep_s(fmin(wait, timeout_ms * 1e-3) + 1e-6);
			sensor_advance();
		}
		ready = D.n_done > 0;
	}
	fds[0].revents = ready ? POLLIN : 0;
	return ready;
}

static const lc_v4l2_sys bench_sys = {
	.open = dev_open, .close = dev_close, .ioctl = dev_ioctl,
	.mmap = dev_mmap, .munmap = dev_munmap, .poll = dev_poll,
};

/* ------------------------------------------------------- the bench --- */

typedef struct result {
	double fps, memcpy_fps, mean_diff;
	uint64_t captured, dropped;
} result;

/* The baseline: copy the 8-bit frame out of 4 buffers in turn, as the
 * driver reads its 4. Frames/s. */
static double memcpy_rate(const uint8_t *grey, size_t px, int frames)
{
	uint8_t *bufs[4], *copy = malloc(px);
	for (int i = 0; i < 4; i++)
		memcpy(bufs[i] = malloc(px), grey, px);
	double t0 = now_s();
	for (int i = 0; i < frames; i++) {
		memcpy(copy, bufs[i & 3], px);
		__asm__ __volatile__("" : : "r"(copy) : "memory");
	}
	double fps = frames / (now_s() - t0);
	for (int i = 0; i < 4; i++)
		free(bufs[i]);
	free(copy);
	return fps;
}

/* The driver opened on D with this pixel format (NULL on failure, said). */
static void *open_dev(const char *format)
{
	char text[512];
	snprintf(text, sizeof text,
		 "camera:\n  driver: v4l2\n  options: {device: /bench/video0, size: [%d, %d], pixel_format: %s, buffers: 4}\n",
		 D.w, D.h, format);
	lc_yaml_doc doc;
	lc_diag diag = { "" };
	if (lc_yaml_load_buffer_limited(&doc, "bench.yaml", (const unsigned char *)text, strlen(text), &lc_yaml_limits_config, &diag) < 0) {
		fprintf(stderr, "%s\n", diag.msg);
		return NULL;
	}
	lc_driver_env env = { .doc = &doc, .config_path = "bench.yaml" };
	env.options = lc_config_section_options(&doc, "camera", NULL);
	void *st;
	int rc = lc_v4l2_open_with(&env, &bench_sys, &st, &diag);
	lc_yaml_doc_free(&doc);
	if (rc < 0) {
		fprintf(stderr, "%s\n", diag.msg);
		return NULL;
	}
	return st;
}

/* Open the driver on D; reps times: the memcpy baseline, then frames
 * captures (interleaved, so that both see the same machine load); the best
 * rate of each kept. */
static int measure(const char *format, const uint8_t *grey, int frames, int reps, result *r)
{
	void *st = open_dev(format);
	if (!st)
		return -1;
	int rc = 0;
	lc_diag diag = { "" };
	r->fps = r->memcpy_fps = 0;
	lc_frame fr = { 0 };
	for (int k = 0; k < reps && rc == 0; k++) {
		r->memcpy_fps = fmax(r->memcpy_fps, memcpy_rate(grey, (size_t)D.w * (size_t)D.h, frames));
		double t0 = now_s();
		for (int i = 0; i < frames && rc == 0; i++)
			rc = lc_camera_v4l2_ops.capture(st, 0, &fr, &diag);
		double fps = frames / (now_s() - t0);
		r->fps = fps > r->fps ? fps : r->fps;
	}
	if (rc < 0) {
		fprintf(stderr, "%s\n", diag.msg);
	} else {
		double sum = 0;
		for (int y = 0; y < D.h; y++)
			for (int x = 0; x < D.w; x++)
				sum += fabs(lc_image_get(&fr.image, x, y) - (double)grey[(size_t)y * D.w + x]);
		r->mean_diff = sum / ((double)D.w * D.h);
		lc_v4l2_stats s;
		lc_v4l2_get_stats(st, &s);
		r->captured = s.captured;
		r->dropped = s.dropped_stale + s.dropped_corrupt;
	}
	lc_camera_v4l2_ops.close(st);
	return rc;
}

typedef struct sensor_result {
	const char *fmt;
	double nominal, reached;    /* frames/s */
	uint64_t lost, dropped;     /* by the device (no buffer queued); by the driver while streaming */
	double latency, stale;      /* after not_before: mean s to the frame, stale frames dropped per capture */
	double latency_max;
} sensor_result;

/* Stream for `seconds` (capture(0) back to back), then `poses` times: the
 * arm moves for 0.1 s plus a random part of a frame interval (the settle
 * time has no relation to the sensor's phase), then capture(not_before = now). */
static int sensor_run(const char *format, double fps, double seconds, int poses, lc_render_rng *rng,
		      sensor_result *r)
{
	D.fps = fps;
	void *st = open_dev(format);
	if (!st)
		return -1;
	memset(r, 0, sizeof *r);
	r->fmt = format;
	r->nominal = fps;
	lc_frame fr;
	lc_diag diag = { "" };
	int rc = 0, n = 0;
	double t0 = now_s();
	uint32_t first = 0, last = 0;
	while (rc == 0 && now_s() - t0 < seconds) {
		rc = lc_camera_v4l2_ops.capture(st, 0, &fr, &diag);
		if (rc < 0)
			break;
		if (n++ == 0)
			first = fr.sequence;
		last = fr.sequence;
	}
	lc_v4l2_stats s0;
	lc_v4l2_get_stats(st, &s0);
	/* on the sensor's clock: the frames delivered of those it made meanwhile */
	r->reached = fps * n / (double)(last - first + 1);
	r->lost = (last - first + 1) - (uint64_t)n; /* sequence numbers never delivered */
	r->dropped = s0.dropped_stale + s0.dropped_corrupt;
	for (int p = 0; p < poses && rc == 0; p++) {
		sleep_s(0.1 + lc_render_rng_uniform(rng) / fps);
		double nb = now_s();
		rc = lc_camera_v4l2_ops.capture(st, nb, &fr, &diag);
		double lat = now_s() - nb;
		r->latency += lat / poses;
		r->latency_max = fmax(r->latency_max, lat);
		if (rc == 0 && fr.timestamp < nb) {
			fprintf(stderr, "%s: a frame exposed before not_before was delivered\n", format);
			rc = -1;
		}
	}
	lc_v4l2_stats s1;
	lc_v4l2_get_stats(st, &s1);
	r->stale = (double)(s1.dropped_stale - s0.dropped_stale) / poses;
	if (rc < 0 && diag.msg[0])
		fprintf(stderr, "%s\n", diag.msg);
	lc_camera_v4l2_ops.close(st);
	D.fps = 0;
	return rc;
}

int main(void)
{
	lc_log_level = LC_LOG_WARN;
	uint64_t seed = env_u64("LC_SEED", 1);
	int frames = (int)env_u64("LC_FRAMES", 200), reps = (int)env_u64("LC_REPS", 3);
	printf("capture path of the v4l2 driver through a fake device; best of %d x %d frames; seed %llu (LC_SEED)\n",
	       reps, frames, (unsigned long long)seed);
	printf("%-10s %-5s %9s %10s %9s %11s %9s %8s %11s\n", "size", "fmt", "frame KiB", "frames/s", "Mpx/s",
	       "memcpy f/s", "x memcpy", "dropped", "mean |err|");
	static const int sizes[][2] = { { 640, 480 }, { 1280, 1024 } };
	sensor_result sr[4];
	int n_sr = 0;
	lc_render_rng rng;
	lc_render_rng_seed(&rng, seed);
	int failed = 0;
	for (size_t s = 0; s < sizeof sizes / sizeof sizes[0]; s++) {
		int w = sizes[s][0], h = sizes[s][1];
		size_t px = (size_t)w * h;
		/* the scene: a stripe over a flat background */
		lc_canvas cv;
		lc_image img;
		lc_polyline pl = { 0 };
		lc_diag diag = { "" };
		if (lc_canvas_init(&cv, w, h, &diag) < 0 || lc_image_alloc(&img, w, h, 8, 0, &diag) < 0) {
			fprintf(stderr, "%s\n", diag.msg);
			return 1;
		}
		lc_canvas_background(&cv, 20, 0, 0);
		lc_render_line(&pl, w, h, w * 0.43, h * 0.5, 80);
		lc_canvas_stripe(&cv, &pl, 2.0, 150);
		lc_render_opts ro = { .noise = 2, .seed = seed };
		lc_render_finish(&cv, &ro, &img, NULL);
		const uint8_t *grey = img.data;
		uint8_t *yuyv = malloc(2 * px);
		for (size_t i = 0; i < px; i++) {
			yuyv[2 * i] = grey[i];
			yuyv[2 * i + 1] = 128;
		}
		uint8_t *jpeg;
		size_t jpeg_len;
		if (lc_v4l2_jpeg_encode(grey, img.stride, w, h, 85, &jpeg, &jpeg_len) < 0) {
			fprintf(stderr, "JPEG encoding failed\n");
			return 1;
		}

		const struct {
			const char *name;
			uint32_t fourcc;
			const uint8_t *bytes;
			size_t len;
		} fmts[] = {
			{ "GREY", V4L2_PIX_FMT_GREY, grey, px },
			{ "YUYV", V4L2_PIX_FMT_YUYV, yuyv, 2 * px },
			{ "MJPG", V4L2_PIX_FMT_MJPEG, jpeg, jpeg_len },
		};
		for (size_t f = 0; f < sizeof fmts / sizeof fmts[0]; f++) {
			dev_reset(fmts[f].fourcc, w, h, fmts[f].bytes, fmts[f].len);
			result r = { 0 };
			if (measure(fmts[f].name, grey, frames, reps, &r) < 0) {
				failed = 1;
				continue;
			}
			char size[16];
			snprintf(size, sizeof size, "%dx%d", w, h);
			printf("%-10s %-5s %9.1f %10.1f %9.1f %11.1f %9.2f %8llu %11.3f\n", size, fmts[f].name,
			       fmts[f].len / 1024.0, r.fps, r.fps * px / 1e6, r.memcpy_fps, r.memcpy_fps / r.fps,
			       (unsigned long long)r.dropped, r.mean_diff);
			if (r.dropped || r.captured != (uint64_t)frames * reps)
				failed = 1;
		}
		/* the free-running sensor: the larger size, a raw and the compressed format */
		for (size_t f = 0; s + 1 == sizeof sizes / sizeof sizes[0] && f < sizeof fmts / sizeof fmts[0]; f++) {
			if (fmts[f].fourcc == V4L2_PIX_FMT_YUYV)
				continue;
			static const double rates[] = { 30, 500 };
			for (int k = 0; k < 2; k++) {
				dev_reset(fmts[f].fourcc, w, h, fmts[f].bytes, fmts[f].len);
				if (sensor_run(fmts[f].name, rates[k], 1.0, 10, &rng, &sr[n_sr]) < 0)
					failed = 1;
				else
					n_sr++;
			}
		}
		free(jpeg);
		free(yuyv);
		lc_image_free(&img);
		lc_polyline_free(&pl);
		lc_canvas_free(&cv);
	}
	printf("Mpx/s: megapixels delivered per second; x memcpy: how many 8-bit frame copies one capture costs;\n"
	       "mean |err|: of the delivered frame against the rendered one in DN (0 for raw formats, JPEG loss for MJPG)\n");
	printf("\nfree-running sensor, 1280x1024, 4 buffers: streaming 1 s, then 10 x (arm moves 0.1 s + U(0, 1) interval,\n"
	       "capture with not_before = now)\n");
	printf("%-5s %9s %9s %8s %8s %9s %14s %12s %10s\n", "fmt", "nominal", "reached", "reached%", "lost",
	       "dropped", "latency ms", "(intervals)", "stale/cap");
	for (int i = 0; i < n_sr; i++)
		printf("%-5s %9.0f %9.1f %7.1f%% %8llu %9llu %8.1f (max %5.1f) %6.2f %10.2f\n", sr[i].fmt, sr[i].nominal,
		       sr[i].reached, 100 * sr[i].reached / sr[i].nominal, (unsigned long long)sr[i].lost,
		       (unsigned long long)sr[i].dropped, 1e3 * sr[i].latency, 1e3 * sr[i].latency_max,
		       sr[i].latency * sr[i].nominal, sr[i].stale);
	printf("lost: frames the sensor made with no buffer queued (the driver too slow); dropped: by the driver while\n"
	       "streaming; latency: from not_before to the frame (the first exposed after it ends 1-2 intervals later,\n"
	       "1.5 on average); stale/cap: frames exposed before not_before dropped per capture\n");
	return failed;
}
