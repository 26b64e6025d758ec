/* The aravis camera driver over a fake camera (a scripted lc_aravis_sys):
 * the error paths Aravis's simulator cannot produce on demand, and the
 * pixel conversions exactly. Options: each key checked without a camera
 * (--check-config), messages naming FILE:LINE and the key. Open: the camera
 * found by ID, serial number or address (or not, listing what answered);
 * settings set, read back, a clamped one warned about and reported as
 * clamped, a refused one an error naming the camera and the config line, no
 * answer a link error; features typed by the camera's description; GigE
 * Vision options refused on another transport; a pixel format the driver
 * cannot read. Capture: software trigger (the frame after the trigger;
 * incomplete frames retried up to `retries`, then an error; a frame whose
 * leader was lost is still the trigger's answer; a complete frame from
 * before the trigger dropped), free running (frames exposed before
 * not_before dropped), no frame (a timeout while the camera answers, "gone"
 * when it does not or Aravis lost control; then the driver does not wait
 * for the dead camera at close), a late frame of an unanswered trigger
 * kept out of the next capture. Conversions: Mono10/12/16 little-endian and
 * clamped, Bayer and RGB/BGR luma. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "../../drivers/camera/aravis_pixels.h"
#include "../../drivers/camera/aravis_sys.h"
#include "lasercal/config.h"
#include "lasercal/driver.h"
#include "lasercal/log.h"
#include "test_util.h"

/* ------------------------------------------------------ the fake camera --- */

#define MAX_FEAT 24
#define MAX_BUFS 16

typedef struct fake_feature {
	const char *name;
	lc_arv_feature_kind kind;
	double v, lo, hi;        /* numbers are clamped to [lo, hi] */
	char s[64];
	int set_rc, get_rc;      /* forced results (0: normal) */
} fake_feature;

typedef struct fake_buffer {
	int status;
	int w, h;
	uint32_t pf;
	int after_trigger;       /* available once this many triggers were sent (0: at once) */
	int stamp;               /* 0: arrives at its trigger; 1: 1 s before it; 2: no stamp (leader lost) */
	int used;
	const uint8_t *data;
	size_t size;
	uint64_t id;
} fake_buffer;

static struct fake {
	lc_arv_device_info devs[4];
	int n_devs, list_calls;
	int open_rc;
	char opened[128];
	int gv, lost;
	fake_feature feat[MAX_FEAT];
	int n_feat;
	char pf_name[32];
	uint32_t pf;
	int x, y, w, h;
	int region_get_rc;       /* probe: LC_ARV_ELINK = the camera no longer answers */
	char trigger[32];
	int triggers, trigger_rc;
	int stream_opened, started, stops, close_stop;
	fake_buffer bufs[MAX_BUFS];
	int n_bufs, popped, pushed;
	double last_trigger_real; /* CLOCK_REALTIME s of the last trigger */
	int packet_size, packet_delay_ns;
} F;

static uint8_t frame_mono8[64 * 48];

static double real_now(void)
{
	struct timespec ts;
	clock_gettime(CLOCK_REALTIME, &ts);
	return ts.tv_sec + ts.tv_nsec * 1e-9;
}

static void fake_reset(void)
{
	memset(&F, 0, sizeof F);
	F.n_devs = 2;
	snprintf(F.devs[0].id, sizeof F.devs[0].id, "Acme-Cam-1234");
	snprintf(F.devs[0].serial, sizeof F.devs[0].serial, "1234");
	snprintf(F.devs[0].address, sizeof F.devs[0].address, "192.168.1.20");
	snprintf(F.devs[1].id, sizeof F.devs[1].id, "Acme-Cam-5678");
	snprintf(F.devs[1].serial, sizeof F.devs[1].serial, "5678");
	snprintf(F.devs[1].address, sizeof F.devs[1].address, "192.168.1.21");
	F.gv = 1;
	snprintf(F.pf_name, sizeof F.pf_name, "Mono8");
	F.pf = 0x01080001u;
	F.w = 64;
	F.h = 48;
	F.packet_size = 1500;
	static const fake_feature std[] = {
		{ "ExposureTime", LC_ARV_FEATURE_FLOAT, 10000, 10, 1e6, "", 0, 0 },
		{ "Gain", LC_ARV_FEATURE_FLOAT, 0, 0, 24, "", 0, 0 },
		{ "BlackLevel", LC_ARV_FEATURE_FLOAT, 0, 0, 100, "", 0, 0 },
		{ "AcquisitionFrameRate", LC_ARV_FEATURE_FLOAT, 30, 1, 100, "", 0, 0 },
		{ "Width", LC_ARV_FEATURE_INTEGER, 64, 2, 4096, "", 0, 0 },
		{ "ReverseX", LC_ARV_FEATURE_BOOLEAN, 0, 0, 1, "", 0, 0 },
		{ "TriggerActivation", LC_ARV_FEATURE_ENUMERATION, 0, 0, 0, "RisingEdge", 0, 0 },
		{ "AcquisitionStart", LC_ARV_FEATURE_COMMAND, 0, 0, 0, "", 0, 0 },
	};
	for (size_t i = 0; i < sizeof std / sizeof std[0]; i++)
		F.feat[F.n_feat++] = std[i];
	for (size_t i = 0; i < sizeof frame_mono8; i++)
		frame_mono8[i] = (uint8_t)(i * 7);
}

static fake_feature *feature(const char *name)
{
	for (int i = 0; i < F.n_feat; i++)
		if (!strcmp(F.feat[i].name, name))
			return &F.feat[i];
	return NULL;
}

static int nope(lc_arv_error *err, int rc, const char *what)
{
	snprintf(err->msg, sizeof err->msg, "%s: fake says no", what);
	return rc;
}

/* A queued frame of the current format, available after `after` triggers. */
static void queue_frame(int status, int after, int stamp)
{
	fake_buffer *b = &F.bufs[F.n_bufs++];
	memset(b, 0, sizeof *b);
	b->status = status;
	b->w = F.w;
	b->h = F.h;
	b->pf = F.pf;
	b->after_trigger = after;
	b->stamp = stamp;
	b->data = frame_mono8;
	b->size = sizeof frame_mono8;
	b->id = (uint64_t)F.n_bufs;
}

static int f_list(lc_arv_device_info *out, int max, int *n, lc_arv_error *err)
{
	(void)err;
	F.list_calls++;
	*n = F.n_devs < max ? F.n_devs : max;
	memcpy(out, F.devs, (size_t)*n * sizeof *out);
	return 0;
}

static int f_open(const char *id, void **cam, lc_arv_error *err)
{
	if (F.open_rc)
		return nope(err, F.open_rc, "open");
	snprintf(F.opened, sizeof F.opened, "%s", id);
	*cam = &F;
	return 0;
}

static void f_close(void *cam, int stop)
{
	(void)cam;
	F.close_stop = stop;
}

static int f_info(void *cam, lc_arv_device_info *d, lc_arv_error *err)
{
	(void)cam;
	(void)err;
	memset(d, 0, sizeof *d);
	snprintf(d->vendor, sizeof d->vendor, "Acme");
	snprintf(d->model, sizeof d->model, "Cam");
	snprintf(d->serial, sizeof d->serial, "1234");
	snprintf(d->address, sizeof d->address, "192.168.1.20");
	snprintf(d->protocol, sizeof d->protocol, F.gv ? "GigEVision" : "USB3Vision");
	return 0;
}

static int f_is_gv(void *cam) { (void)cam; return F.gv; }
static int f_control_lost(void *cam) { (void)cam; return F.lost; }

static lc_arv_feature_kind f_kind(void *cam, const char *name)
{
	(void)cam;
	fake_feature *f = feature(name);
	return f ? f->kind : LC_ARV_FEATURE_NONE;
}

static int set_num(const char *name, double v, lc_arv_error *err)
{
	fake_feature *f = feature(name);
	if (!f)
		return nope(err, LC_ARV_ENOTFOUND, name);
	if (f->set_rc)
		return nope(err, f->set_rc, name);
	f->v = v < f->lo ? f->lo : v > f->hi ? f->hi : v;
	return 0;
}

static int get_num(const char *name, double *v, lc_arv_error *err)
{
	fake_feature *f = feature(name);
	if (!f)
		return nope(err, LC_ARV_ENOTFOUND, name);
	if (f->get_rc)
		return nope(err, f->get_rc, name);
	*v = f->v;
	return 0;
}

static int f_set_integer(void *cam, const char *n, int64_t v, lc_arv_error *e) { (void)cam; return set_num(n, (double)v, e); }
static int f_get_integer(void *cam, const char *n, int64_t *v, lc_arv_error *e)
{
	(void)cam;
	double d = 0;
	int rc = get_num(n, &d, e);
	*v = (int64_t)d;
	return rc;
}
static int f_set_float(void *cam, const char *n, double v, lc_arv_error *e) { (void)cam; return set_num(n, v, e); }
static int f_get_float(void *cam, const char *n, double *v, lc_arv_error *e) { (void)cam; return get_num(n, v, e); }
static int f_set_boolean(void *cam, const char *n, int v, lc_arv_error *e) { (void)cam; return set_num(n, v, e); }
static int f_get_boolean(void *cam, const char *n, int *v, lc_arv_error *e)
{
	(void)cam;
	double d = 0;
	int rc = get_num(n, &d, e);
	*v = (int)d;
	return rc;
}
static int f_set_string(void *cam, const char *n, const char *v, lc_arv_error *e)
{
	(void)cam;
	fake_feature *f = feature(n);
	if (!f)
		return nope(e, LC_ARV_ENOTFOUND, n);
	if (strcmp(v, "RisingEdge") && strcmp(v, "FallingEdge"))
		return nope(e, LC_ARV_ENOTFOUND, v);
	snprintf(f->s, sizeof f->s, "%s", v);
	return 0;
}
static int f_get_string(void *cam, const char *n, char *out, size_t len, lc_arv_error *e)
{
	(void)cam;
	fake_feature *f = feature(n);
	if (!f)
		return nope(e, LC_ARV_ENOTFOUND, n);
	snprintf(out, len, "%s", f->s);
	return 0;
}
static int f_execute(void *cam, const char *n, lc_arv_error *e) { (void)cam; (void)n; (void)e; return 0; }

#define STD(fn, name)                                                                                \
	static int f_set_##fn(void *cam, double v, lc_arv_error *e) { (void)cam; return set_num(name, v, e); } \
	static int f_get_##fn(void *cam, double *v, lc_arv_error *e) { (void)cam; return get_num(name, v, e); }
STD(exposure, "ExposureTime")
STD(gain, "Gain")
STD(black, "BlackLevel")
STD(rate, "AcquisitionFrameRate")

static int f_set_pixel_format(void *cam, const char *name, lc_arv_error *err)
{
	(void)cam;
	const lc_arv_format *f = lc_arv_format_by_name(name);
	if (!f || !strcmp(name, "Mono16")) /* this camera has no Mono16 */
		return nope(err, LC_ARV_ENOTFOUND, name);
	snprintf(F.pf_name, sizeof F.pf_name, "%s", name);
	F.pf = f->code;
	return 0;
}

static int f_get_pixel_format(void *cam, uint32_t *code, char *name, size_t len, lc_arv_error *err)
{
	(void)cam;
	(void)err;
	*code = F.pf;
	snprintf(name, len, "%s", F.pf_name);
	return 0;
}

static int f_set_region(void *cam, int x, int y, int w, int h, lc_arv_error *err)
{
	(void)cam;
	if (w > 2048 || h > 2048)
		return nope(err, LC_ARV_EREFUSED, "Width");
	F.x = x < 0 ? 0 : x;
	F.y = y < 0 ? 0 : y;
	F.w = w & ~1; /* increments of 2 */
	F.h = h;
	return 0;
}

static int f_get_region(void *cam, int *x, int *y, int *w, int *h, lc_arv_error *err)
{
	(void)cam;
	if (F.region_get_rc)
		return nope(err, F.region_get_rc, "OffsetX");
	*x = F.x;
	*y = F.y;
	*w = F.w;
	*h = F.h;
	return 0;
}

static int f_set_trigger(void *cam, const char *source, lc_arv_error *err)
{
	(void)cam;
	if (strcmp(source, "Software") && strcmp(source, "Line0") && strcmp(source, "Line1"))
		return nope(err, LC_ARV_ENOTFOUND, source);
	snprintf(F.trigger, sizeof F.trigger, "%s", source);
	return 0;
}

static int f_clear_triggers(void *cam, lc_arv_error *err) { (void)cam; (void)err; F.trigger[0] = 0; return 0; }

static int f_software_trigger(void *cam, lc_arv_error *err)
{
	(void)cam;
	if (F.trigger_rc)
		return nope(err, F.trigger_rc, "TriggerSoftware");
	F.triggers++;
	F.last_trigger_real = real_now();
	return 0;
}

static int f_payload(void *cam, size_t *bytes, lc_arv_error *err)
{
	(void)cam;
	(void)err;
	const lc_arv_format *f = lc_arv_format_by_code(F.pf);
	*bytes = (size_t)F.w * (size_t)F.h * (size_t)(f ? f->bytes_per_pixel : 1);
	return 0;
}

static int f_set_psize(void *cam, int b, lc_arv_error *e) { (void)cam; (void)e; F.packet_size = b & ~3; return 0; }
static int f_auto_psize(void *cam, int *b, lc_arv_error *e) { (void)cam; (void)e; F.packet_size = 8996; *b = 8996; return 0; }
static int f_get_psize(void *cam, int *b, lc_arv_error *e) { (void)cam; (void)e; *b = F.packet_size; return 0; }
static int f_set_delay(void *cam, int64_t ns, lc_arv_error *e) { (void)cam; (void)e; F.packet_delay_ns = (int)ns; return 0; }
static int f_get_delay(void *cam, int64_t *ns, lc_arv_error *e) { (void)cam; (void)e; *ns = F.packet_delay_ns; return 0; }

static int f_stream_open(void *cam, const lc_arv_stream_cfg *cfg, lc_arv_error *err)
{
	(void)cam;
	(void)cfg;
	(void)err;
	F.stream_opened = 1;
	return 0;
}

static int f_start(void *cam, lc_arv_error *err) { (void)cam; (void)err; F.started = 1; return 0; }
static int f_stop(void *cam, lc_arv_error *err) { (void)cam; (void)err; F.stops++; return 0; }

/* The first unused frame available now (never waits). */
static int f_pop(void *cam, uint64_t timeout_us, void **buf)
{
	(void)cam;
	(void)timeout_us;
	for (int i = 0; i < F.n_bufs; i++)
		if (!F.bufs[i].used && F.triggers >= F.bufs[i].after_trigger) {
			F.bufs[i].used = 1;
			F.popped++;
			*buf = &F.bufs[i];
			return 1;
		}
	return 0;
}

static void f_buffer_info(void *buf, lc_arv_buffer_info *bi)
{
	const fake_buffer *b = buf;
	memset(bi, 0, sizeof *bi);
	bi->status = b->status;
	bi->frame_id = b->id;
	double t = b->after_trigger ? F.last_trigger_real + 0.002 : real_now() - 0.5;
	if (b->stamp == 1)
		t = F.last_trigger_real - 1.0;
	bi->system_ns = b->stamp == 2 ? 0 : (int64_t)(t * 1e9);
	if (b->status != LC_ARV_BUF_OK)
		return;
	bi->data = b->data;
	bi->size = b->size;
	bi->width = b->w;
	bi->height = b->h;
	bi->pixel_format = b->pf;
}

static void f_push(void *cam, void *buf) { (void)cam; (void)buf; F.pushed++; }
static void f_stream_stats(void *cam, lc_arv_stream_stats *st) { (void)cam; memset(st, 0, sizeof *st); st->missing_packets = 7; }

static const lc_aravis_sys fake_sys = {
	.list = f_list, .open = f_open, .close = f_close, .info = f_info, .is_gv = f_is_gv,
	.control_lost = f_control_lost, .feature_kind = f_kind, .set_integer = f_set_integer,
	.get_integer = f_get_integer, .set_float = f_set_float, .get_float = f_get_float,
	.set_boolean = f_set_boolean, .get_boolean = f_get_boolean, .set_string = f_set_string,
	.get_string = f_get_string, .execute = f_execute, .set_exposure_us = f_set_exposure,
	.get_exposure_us = f_get_exposure, .set_gain = f_set_gain, .get_gain = f_get_gain,
	.set_black_level = f_set_black, .get_black_level = f_get_black, .set_frame_rate = f_set_rate,
	.get_frame_rate = f_get_rate, .set_pixel_format = f_set_pixel_format,
	.get_pixel_format = f_get_pixel_format, .set_region = f_set_region, .get_region = f_get_region,
	.set_trigger = f_set_trigger, .clear_triggers = f_clear_triggers,
	.software_trigger = f_software_trigger, .payload = f_payload, .gv_set_packet_size = f_set_psize,
	.gv_auto_packet_size = f_auto_psize, .gv_get_packet_size = f_get_psize,
	.gv_set_packet_delay_ns = f_set_delay, .gv_get_packet_delay_ns = f_get_delay,
	.stream_open = f_stream_open, .start = f_start, .stop = f_stop, .pop = f_pop,
	.buffer_info = f_buffer_info, .push = f_push, .stream_stats = f_stream_stats,
};

/* ------------------------------------------------------------- helpers --- */

#define CAM(opts) "camera:\n  driver: aravis\n  options:\n    device: Acme-Cam-1234\n" opts

static int open_text(const char *text, void **st, lc_diag *diag)
{
	lc_yaml_doc doc;
	lc_diag d = { { 0 } };
	int rc = lc_yaml_load_buffer_limited(&doc, "test.yaml", (const unsigned char *)text, strlen(text), &lc_yaml_limits_config, &d);
	if (rc)
		print_error("%s\n", d.msg);
	assert_int_equal(rc, 0);
	lc_driver_env env = { .doc = &doc, .config_path = "test.yaml" };
	env.options = lc_config_section_options(&doc, "camera", NULL);
	*st = NULL;
	memset(diag, 0, sizeof *diag);
	rc = lc_aravis_open_with(&env, &fake_sys, st, diag);
	lc_yaml_doc_free(&doc);
	return rc;
}

static int check_text(const char *text, lc_diag *diag)
{
	lc_yaml_doc doc;
	assert_int_equal(lc_yaml_load_buffer_limited(&doc, "test.yaml", (const unsigned char *)text, strlen(text), &lc_yaml_limits_config, NULL), 0);
	lc_driver_env env = { .doc = &doc, .config_path = "test.yaml" };
	env.options = lc_config_section_options(&doc, "camera", NULL);
	memset(diag, 0, sizeof *diag);
	int rc = lc_camera_driver("aravis")->check_options(&env, diag);
	lc_yaml_doc_free(&doc);
	return rc;
}

static void *must_open(const char *text)
{
	void *st;
	lc_diag diag;
	int rc = open_text(text, &st, &diag);
	if (rc)
		print_error("open: %s\n", diag.msg);
	assert_int_equal(rc, 0);
	return st;
}

/* A function, not a macro: GCC 12 at -O2 under -fsanitize sees a path on
 * which a table's string is NULL and fails the build on the '%s'. */
static void assert_msg_in(const char *msg, const char *want)
{
	const char *m = msg ? msg : "(null)", *w = want ? want : "(null)";
	if (!want || !strstr(m, w))
		print_error("message '%s' lacks '%s'\n", m, w);
	assert_non_null(want);
	assert_non_null(strstr(m, w));
}
#define assert_msg(diag, s) assert_msg_in((diag).msg, (s))

static double mono_now(void)
{
	struct timespec ts;
	clock_gettime(CLOCK_MONOTONIC, &ts);
	return ts.tv_sec + ts.tv_nsec * 1e-9;
}

/* ------------------------------------------------------------- options --- */

static void test_options(void **state)
{
	(void)state;
	lc_diag d;
	assert_int_equal(check_text(CAM("    size: [640, 480]\n    offset: [8, 4]\n    pixel_format: BayerRG12\n"
					"    exposure_us: 800\n    gain: 2.5\n    black_level: 4\n    frame_rate: 20\n"
					"    trigger: hardware\n    trigger_source: Line1\n    packet_size: auto\n"
					"    packet_delay_ns: 2000\n    packet_resend: false\n    packet_timeout_ms: 5\n"
					"    frame_retention_ms: 50\n    buffers: 8\n    timeout: 0.5\n    retries: 5\n"
					"    latency: 0.02\n    features:\n      ReverseX: true\n      TriggerActivation: FallingEdge\n"),
				    &d),
			 0);
	static const struct {
		const char *opts, *msg;
	} bad[] = {
		{ "    zoom: 2\n", "zoom" },
		{ "    pixel_format: YUV422\n", "test.yaml:5: key 'camera.options.pixel_format': 'YUV422' is not supported (Mono8" },
		{ "    trigger: sometimes\n", "'sometimes' is not one of software, hardware, free_running" },
		{ "    trigger_source: Line1\n", "test.yaml:5: key 'camera.options.trigger_source' needs trigger: hardware" },
		{ "    packet_size: 100\n", "(or auto)" },
		{ "    packet_delay_ns: 1.5\n", "not a whole number" },
		{ "    offset: [0, 0]\n", "needs 'camera.options.size'" },
		{ "    size: [1, 480]\n", "is not a size in pixels" },
		{ "    buffers: 1\n", "buffers" },
		{ "    features: [ExposureTime]\n", "expected a mapping of GenICam feature names" },
		{ "    features:\n      2Fast: 1\n", "not a GenICam feature name" },
		{ "    features:\n      Gain: [1, 2]\n", "key 'camera.options.features.Gain': expected a number, true/false" },
	};
	for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
		char text[512];
		snprintf(text, sizeof text, CAM("%s"), bad[i].opts);
		int rc = check_text(text, &d);
		if (rc != LC_EINVAL)
			print_error("%s: %d: %s\n", bad[i].opts, rc, d.msg);
		assert_int_equal(rc, LC_EINVAL);
		assert_msg(d, bad[i].msg);
	}
	assert_int_equal(check_text("camera:\n  driver: aravis\n  options:\n    size: [8, 8]\n", &d), LC_EINVAL);
	assert_msg(d, "missing key 'camera.options.device'");
}

/* ---------------------------------------------------------------- open --- */

static void test_open_finds_the_camera(void **state)
{
	(void)state;
	static const char *const names[] = { "Acme-Cam-5678", "5678", "192.168.1.21" };
	for (int i = 0; i < 3; i++) {
		fake_reset();
		char text[256];
		snprintf(text, sizeof text, "camera:\n  driver: aravis\n  options:\n    device: %s\n", names[i]);
		void *st = must_open(text);
		/* an IP address is opened as is, the rest by the ID listed */
		assert_string_equal(F.opened, i == 2 ? "192.168.1.21" : "Acme-Cam-5678");
		assert_int_equal(F.list_calls, i == 2 ? 0 : 1);
		assert_true(F.started);
		assert_string_equal(F.trigger, "Software"); /* the default */
		lc_camera_driver("aravis")->close(st);
		assert_int_equal(F.close_stop, 1);
	}
	fake_reset();
	void *st;
	lc_diag d;
	assert_int_equal(open_text("camera:\n  driver: aravis\n  options:\n    device: LC99\n", &st, &d), LC_ELINK);
	assert_null(st);
	assert_msg(d, "aravis camera 'LC99' (test.yaml:4): not found; cameras seen: Acme-Cam-1234 (serial 1234, 192.168.1.20), Acme-Cam-5678");
	F.n_devs = 0;
	assert_int_equal(open_text("camera:\n  driver: aravis\n  options:\n    device: LC99\n", &st, &d), LC_ELINK);
	assert_msg(d, "no camera answers");
	fake_reset();
	F.open_rc = LC_ARV_ELINK;
	assert_int_equal(open_text(CAM(""), &st, &d), LC_ELINK);
	assert_msg(d, "aravis camera 'Acme-Cam-1234': cannot open Acme-Cam-1234");
}

static void test_open_settings(void **state)
{
	(void)state;
	fake_reset();
	void *st = must_open(CAM("    size: [640, 480]\n    exposure_us: 5\n    gain: 3\n    frame_rate: 25\n"
				 "    packet_size: 9001\n    packet_delay_ns: 3000\n"
				 "    features:\n      Width: 640\n      ReverseX: true\n      TriggerActivation: FallingEdge\n"));
	double v;
	/* 5 us is below the camera's 10: clamped, and reported as set */
	assert_int_equal(lc_aravis_setting_value(st, "exposure_us", &v), 0);
	assert_true(v == 10);
	assert_int_equal(lc_aravis_setting_value(st, "gain", &v), 0);
	assert_true(v == 3);
	assert_int_equal(lc_aravis_setting_value(st, "frame_rate", &v), 0);
	assert_true(v == 25);
	assert_int_equal(lc_aravis_setting_value(st, "packet_size", &v), 0);
	assert_true(v == 9000);
	assert_int_equal(lc_aravis_setting_value(st, "packet_delay_ns", &v), 0);
	assert_true(v == 3000);
	assert_int_equal(lc_aravis_setting_value(st, "ReverseX", &v), 0);
	assert_true(v == 1);
	assert_int_equal(lc_aravis_setting_value(st, "black_level", &v), LC_EINVAL); /* not configured */
	assert_string_equal(feature("TriggerActivation")->s, "FallingEdge");
	int w, h;
	lc_camera_driver("aravis")->frame_size(st, &w, &h);
	assert_int_equal(w, 640);
	assert_int_equal(h, 480);
	lc_camera_driver("aravis")->close(st);

	static const struct {
		const char *opts, *msg;
		int rc;
	} bad[] = {
		{ "    size: [641, 480]\n", "asked region 641x480, the camera set 640x480", LC_EINVAL },
		{ "    size: [4000, 4000]\n", "region 4000x4000 at (0, 0) refused (test.yaml:5)", LC_EINVAL },
		{ "    pixel_format: Mono16\n", "pixel format Mono16 refused (test.yaml:5)", LC_EINVAL },
		{ "    features:\n      Shutter: 3\n", "no feature Shutter (test.yaml:6)", LC_EINVAL },
		{ "    features:\n      Width: wide\n", "feature Width is an integer, not 'wide'", LC_EINVAL },
		{ "    features:\n      ReverseX: maybe\n", "feature ReverseX is a boolean", LC_EINVAL },
		{ "    features:\n      AcquisitionStart: 1\n", "feature AcquisitionStart is a command", LC_EINVAL },
		{ "    features:\n      TriggerActivation: AnyEdge\n", "feature TriggerActivation = AnyEdge refused", LC_EINVAL },
		{ "    trigger: hardware\n    trigger_source: Line7\n", "hardware trigger on Line7 refused (test.yaml:6)", LC_EINVAL },
	};
	for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
		fake_reset();
		char text[512];
		snprintf(text, sizeof text, CAM("%s"), bad[i].opts);
		lc_diag d;
		assert_int_equal(open_text(text, &st, &d), bad[i].rc);
		assert_msg(d, "aravis camera 'Acme-Cam-1234' (Acme Cam, serial 1234, 192.168.1.20)");
		assert_msg(d, bad[i].msg);
	}
	/* refused by the camera, and no answer */
	fake_reset();
	feature("Gain")->set_rc = LC_ARV_EREFUSED;
	lc_diag d;
	assert_int_equal(open_text(CAM("    gain: 3\n"), &st, &d), LC_EINVAL);
	assert_msg(d, "gain 3 refused (test.yaml:5)");
	fake_reset();
	feature("ExposureTime")->set_rc = LC_ARV_ELINK;
	assert_int_equal(open_text(CAM("    exposure_us: 300\n"), &st, &d), LC_ELINK);
	assert_msg(d, "no answer: exposure_us 300 us refused");
	/* a GigE Vision option on a USB3 Vision camera */
	fake_reset();
	F.gv = 0;
	assert_int_equal(open_text(CAM("    packet_resend: false\n"), &st, &d), LC_EINVAL);
	assert_msg(d, "key 'camera.options.packet_resend' (test.yaml:5) is for GigE Vision cameras");
	/* a format the driver does not read (YUV422_8, 0x02100032) */
	fake_reset();
	F.pf = 0x02100032u;
	snprintf(F.pf_name, sizeof F.pf_name, "YUV422_8");
	assert_int_equal(open_text(CAM(""), &st, &d), LC_EINVAL);
	assert_msg(d, "delivers YUV422_8 (0x02100032), which this driver does not handle; set camera.options.pixel_format");
}

/* ------------------------------------------------------------- capture --- */

static void test_software_trigger(void **state)
{
	(void)state;
	fake_reset();
	const lc_camera_ops *ops = lc_camera_driver("aravis");
	void *st = must_open(CAM("    retries: 2\n"));
	lc_frame fr;
	lc_diag d;
	/* a complete frame from before the trigger, then the trigger's */
	queue_frame(LC_ARV_BUF_OK, 0, 0);
	queue_frame(LC_ARV_BUF_OK, 1, 0);
	double nb = mono_now();
	assert_int_equal(ops->capture(st, nb, &fr, &d), 0);
	assert_int_equal(F.triggers, 1);
	assert_true(fr.timestamp >= nb);
	assert_int_equal((int)fr.sequence, 2);
	assert_int_equal(lc_image_get(&fr.image, 5, 1), (uint8_t)((64 + 5) * 7));
	lc_aravis_stats s;
	lc_aravis_get_stats(st, &s);
	assert_int_equal((int)s.stale, 1);
	assert_int_equal((int)s.captured, 1);
	assert_int_equal(F.pushed, F.popped); /* every buffer went back */

	/* incomplete twice (the second without a leader: no stamp), then whole */
	queue_frame(LC_ARV_BUF_INCOMPLETE, 2, 0);
	queue_frame(LC_ARV_BUF_INCOMPLETE, 3, 2);
	queue_frame(LC_ARV_BUF_OK, 4, 0);
	assert_int_equal(ops->capture(st, mono_now(), &fr, &d), 0);
	assert_int_equal(F.triggers, 4);
	lc_aravis_get_stats(st, &s);
	assert_int_equal((int)s.incomplete, 2);
	assert_int_equal((int)s.retriggers, 2);
	assert_int_equal((int)fr.sequence, 5);

	/* three in a row with retries 2: an error naming the camera */
	for (int k = 5; k <= 7; k++)
		queue_frame(LC_ARV_BUF_INCOMPLETE, k, 0);
	assert_int_equal(ops->capture(st, mono_now(), &fr, &d), LC_EIO);
	assert_msg(d, "aravis camera 'Acme-Cam-1234' (Acme Cam, serial 1234, 192.168.1.20): 3 unusable frames in a row");
	assert_msg(d, "7 packets missing");
	assert_msg(d, "packet_resend, a smaller packet_size or a packet_delay_ns may help");

	/* a frame of another size is dropped and retried like an incomplete one */
	queue_frame(LC_ARV_BUF_OK, 8, 0);
	F.bufs[F.n_bufs - 1].w = 32;
	queue_frame(LC_ARV_BUF_OK, 9, 0);
	assert_int_equal(ops->capture(st, mono_now(), &fr, &d), 0);
	lc_aravis_get_stats(st, &s);
	assert_int_equal((int)s.bad, 1);
	ops->close(st);
}

static void test_no_frame(void **state)
{
	(void)state;
	const lc_camera_ops *ops = lc_camera_driver("aravis");
	lc_frame fr;
	lc_diag d;
	/* the camera answers: a timeout */
	fake_reset();
	void *st = must_open(CAM("    timeout: 0.05\n"));
	assert_int_equal(ops->capture(st, mono_now(), &fr, &d), LC_ETIMEOUT);
	assert_msg(d, "no frame within");
	assert_msg(d, "of the software trigger (software trigger; timeout)");
	/* the unanswered trigger's frame comes late: the next capture drops it */
	queue_frame(LC_ARV_BUF_OK, 1, 1);
	queue_frame(LC_ARV_BUF_OK, 2, 0);
	assert_int_equal(ops->capture(st, mono_now(), &fr, &d), 0);
	assert_int_equal((int)fr.sequence, 2);
	lc_aravis_stats s;
	lc_aravis_get_stats(st, &s);
	assert_int_equal((int)s.stale, 1);
	assert_int_equal((int)s.timeouts, 1);
	/* it stops answering */
	F.region_get_rc = LC_ARV_ELINK;
	assert_int_equal(ops->capture(st, mono_now(), &fr, &d), LC_ELINK);
	assert_msg(d, "aravis camera 'Acme-Cam-1234' (Acme Cam, serial 1234, 192.168.1.20): the camera is gone: no frame within");
	ops->close(st);
	assert_int_equal(F.close_stop, 0); /* no stop command to a camera that does not answer */

	fake_reset();
	st = must_open(CAM(""));
	F.trigger_rc = LC_ARV_ELINK;
	assert_int_equal(ops->capture(st, mono_now(), &fr, &d), LC_ELINK);
	assert_msg(d, "the camera is gone: no answer to TriggerSoftware");
	ops->close(st);
	fake_reset();
	st = must_open(CAM(""));
	F.lost = 1;
	assert_int_equal(ops->capture(st, mono_now(), &fr, &d), LC_ELINK);
	assert_msg(d, "Aravis reports the control of the device lost");
	ops->close(st);
	/* a hardware trigger that never comes */
	fake_reset();
	st = must_open(CAM("    trigger: hardware\n    timeout: 0.05\n"));
	assert_string_equal(F.trigger, "Line0");
	assert_int_equal(ops->capture(st, mono_now(), &fr, &d), LC_ETIMEOUT);
	assert_msg(d, ": no trigger pulse? (hardware trigger on Line0; timeout)");
	assert_int_equal(F.triggers, 0);
	ops->close(st);
}

static void test_free_running(void **state)
{
	(void)state;
	fake_reset();
	const lc_camera_ops *ops = lc_camera_driver("aravis");
	/* exposure 10 ms, latency one frame at 30 fps */
	void *st = must_open(CAM("    trigger: free_running\n    timeout: 0.05\n"));
	assert_string_equal(F.trigger, "");
	lc_frame fr;
	lc_diag d;
	/* arrived 0.5 s ago: exposed before not_before = now, dropped */
	queue_frame(LC_ARV_BUF_OK, 0, 0);
	assert_int_equal(ops->capture(st, mono_now(), &fr, &d), LC_ETIMEOUT);
	assert_msg(d, "while free running (free running; timeout)");
	lc_aravis_stats s;
	lc_aravis_get_stats(st, &s);
	assert_int_equal((int)s.stale, 1);
	assert_int_equal(F.triggers, 0);
	/* the same age with not_before 1 s ago: fresh enough, stamped with the
	 * arrival less exposure and latency */
	queue_frame(LC_ARV_BUF_INCOMPLETE, 0, 2); /* no stamp: incomplete, not stale */
	queue_frame(LC_ARV_BUF_OK, 0, 0);
	double nb = mono_now() - 1.0;
	assert_int_equal(ops->capture(st, nb, &fr, &d), 0);
	assert_true(fr.timestamp >= nb);
	assert_true(fr.timestamp < mono_now() - 0.5 - 0.01 - 1.0 / 30 + 0.01);
	lc_aravis_get_stats(st, &s);
	assert_int_equal((int)s.incomplete, 1);
	assert_int_equal((int)s.stale, 1);
	ops->close(st);
}

/* ---------------------------------------------------------- conversions --- */

static void convert(const char *fmt, const uint8_t *src, size_t row, int w, int h, lc_image *out)
{
	const lc_arv_format *f = lc_arv_format_by_name(fmt);
	assert_non_null(f);
	assert_int_equal(lc_image_alloc(out, w, h, f->bits, f->maxval, NULL), 0);
	lc_arv_convert(f, src, row, out);
}

static void test_conversions(void **state)
{
	(void)state;
	lc_image im;
	/* Mono12: little-endian, values above 4095 clamped */
	const uint8_t m12[] = { 0x34, 0x02, 0xff, 0x0f, 0x00, 0x10, 0xff, 0xff };
	convert("Mono12", m12, 8, 4, 1, &im);
	assert_int_equal(im.bits, 16);
	assert_int_equal(im.maxval, 4095);
	assert_int_equal(lc_image_get(&im, 0, 0), 0x234);
	assert_int_equal(lc_image_get(&im, 1, 0), 4095);
	assert_int_equal(lc_image_get(&im, 2, 0), 4095);
	assert_int_equal(lc_image_get(&im, 3, 0), 4095);
	lc_image_free(&im);
	convert("Mono10", m12, 8, 4, 1, &im);
	assert_int_equal(im.maxval, 1023);
	assert_int_equal(lc_image_get(&im, 0, 0), 0x234);
	assert_int_equal(lc_image_get(&im, 1, 0), 1023);
	lc_image_free(&im);
	/* RGB8 and BGR8: Rec. 601 luma, rounded; the alias name too */
	const uint8_t rgb[] = { 255, 0, 0, 0, 255, 0, 0, 0, 255, 10, 20, 30 };
	convert("RGB8Packed", rgb, 12, 4, 1, &im);
	assert_int_equal(lc_image_get(&im, 0, 0), 76);  /* 0.299 * 255 */
	assert_int_equal(lc_image_get(&im, 1, 0), 150); /* 0.587 * 255 */
	assert_int_equal(lc_image_get(&im, 2, 0), 29);  /* 0.114 * 255 */
	assert_int_equal(lc_image_get(&im, 3, 0), 18);  /* 2.99 + 11.74 + 3.42 */
	lc_image_free(&im);
	convert("BGR8", rgb, 12, 4, 1, &im);
	assert_int_equal(lc_image_get(&im, 0, 0), 29);
	lc_image_free(&im);
	/* Bayer: a flat grey mosaic is that grey everywhere (borders too) */
	uint8_t flat[6 * 4];
	memset(flat, 90, sizeof flat);
	static const char *const cfa[] = { "BayerRG8", "BayerGR8", "BayerGB8", "BayerBG8" };
	for (int k = 0; k < 4; k++) {
		convert(cfa[k], flat, 6, 6, 4, &im);
		for (int y = 0; y < 4; y++)
			for (int x = 0; x < 6; x++)
				assert_int_equal(lc_image_get(&im, x, y), 90);
		lc_image_free(&im);
	}
	/* RGGB with R = 200, G = 100, B = 40 everywhere: the luma of that colour
	 * at every site, whichever colour the site samples */
	uint8_t mos[6 * 4];
	for (int y = 0; y < 4; y++)
		for (int x = 0; x < 6; x++)
			mos[y * 6 + x] = (y & 1) == 0 ? ((x & 1) == 0 ? 200 : 100) : ((x & 1) == 0 ? 100 : 40);
	convert("BayerRG8", mos, 6, 6, 4, &im);
	int want = (299 * 200 + 587 * 100 + 114 * 40 + 500) / 1000; /* 123 */
	for (int y = 0; y < 4; y++)
		for (int x = 0; x < 6; x++)
			assert_int_equal(lc_image_get(&im, x, y), want);
	lc_image_free(&im);
	/* a random RGGB mosaic: at every interior site, the bilinear estimate of
	 * the two missing colours (edge neighbours for green at a red or blue
	 * site, diagonals for the other; the row's or column's neighbours at a
	 * green site), then the luma, in quarter units */
	uint8_t rnd[8 * 6];
	uint64_t z = 12345;
	for (int i = 0; i < 48; i++) {
		z = z * 6364136223846793005ull + 1442695040888963407ull;
		rnd[i] = (uint8_t)(z >> 56);
	}
	convert("BayerRG8", rnd, 8, 8, 6, &im);
#define M(x, y) ((long)rnd[(y) * 8 + (x)])
	for (int y = 1; y < 5; y++)
		for (int x = 1; x < 7; x++) {
			long r4, g4, b4, edges = M(x - 1, y) + M(x + 1, y) + M(x, y - 1) + M(x, y + 1);
			long diag = M(x - 1, y - 1) + M(x + 1, y - 1) + M(x - 1, y + 1) + M(x + 1, y + 1);
			long row2 = 2 * (M(x - 1, y) + M(x + 1, y)), col2 = 2 * (M(x, y - 1) + M(x, y + 1));
			int red_row = (y & 1) == 0;
			if ((y & 1) == 0 && (x & 1) == 0) { /* red site */
				r4 = 4 * M(x, y), g4 = edges, b4 = diag;
			} else if ((y & 1) == 1 && (x & 1) == 1) { /* blue site */
				b4 = 4 * M(x, y), g4 = edges, r4 = diag;
			} else { /* green: red along the row in red rows, along the column in blue rows */
				g4 = 4 * M(x, y);
				r4 = red_row ? row2 : col2;
				b4 = red_row ? col2 : row2;
			}
			long luma = (299 * r4 + 587 * g4 + 114 * b4 + 2000) / 4000;
			if (lc_image_get(&im, x, y) != luma)
				print_error("BayerRG8 (%d, %d): %d, expected %ld\n", x, y, lc_image_get(&im, x, y), luma);
			assert_int_equal(lc_image_get(&im, x, y), luma);
		}
#undef M
	lc_image_free(&im);
	/* 16-bit Bayer: the same in 12 bits */
	uint8_t mos16[6 * 4 * 2];
	for (int i = 0; i < 24; i++) {
		unsigned v = mos[i] * 16u;
		mos16[2 * i] = (uint8_t)(v & 0xff);
		mos16[2 * i + 1] = (uint8_t)(v >> 8);
	}
	convert("BayerRG12", mos16, 12, 6, 4, &im);
	assert_int_equal(im.maxval, 4095);
	int want16 = (299 * 3200 + 587 * 1600 + 114 * 640 + 500) / 1000;
	assert_int_equal(lc_image_get(&im, 3, 2), want16);
	lc_image_free(&im);
	assert_null(lc_arv_format_by_name("Mono12Packed"));
	assert_non_null(lc_arv_format_by_code(0x0110000du)); /* BayerRG10 */
}

int main(void)
{
	lc_log_level = LC_LOG_ERR;
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_options),
		cmocka_unit_test(test_open_finds_the_camera),
		cmocka_unit_test(test_open_settings),
		cmocka_unit_test(test_software_trigger),
		cmocka_unit_test(test_no_frame),
		cmocka_unit_test(test_free_running),
		cmocka_unit_test(test_conversions),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
