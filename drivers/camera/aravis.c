/* Camera "aravis": an industrial camera over GigE Vision or USB3 Vision
 * through libaravis 0.8 (every libaravis call behind aravis_sys.h).
 *
 * Open: find the camera by its device ID (as arv-tool-0.8 lists it), serial
 * number or IP address; stop a running acquisition; set the pixel format,
 * the region, exposure, gain, black level and frame rate (each read back and
 * logged, a refused value an error naming the camera and the config line),
 * the trigger, the configured GenICam features in the order written, the
 * GigE Vision packet size and delay; then make the stream (packet resend,
 * its timeouts) and start acquiring.
 *
 * Capture(not_before), by mode:
 * - software trigger (default): once not_before has passed, drop whatever
 *   is queued, trigger, take the frame that comes after the trigger: fresh
 *   by construction. An incomplete frame (missing packets, also after the
 *   resends) is counted and the camera triggered again, up to `retries`.
 * - hardware trigger / free running: take the first frame whose exposure
 *   began at or after not_before, judged from its arrival (the host time of
 *   its first packet) less the exposure time less `latency`; older ones are
 *   dropped and counted, incomplete ones too (up to `retries` in a row).
 * A capture that sees no frame in `timeout` asks the camera for a register:
 * no answer (or Aravis's control-lost report) is LC_ELINK "the camera is
 * gone", naming it; an answer is LC_ETIMEOUT.
 *
 * Frames: Mono8 as is, Mono10/12/16 as 16-bit images (largest value
 * 1023/4095/65535), Bayer and RGB8/BGR8 as their luma (aravis_pixels.c).
 * Options: man/lasercald.yaml.5, "camera: driver aravis". */
#include <arpa/inet.h>
#include <ctype.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "aravis_pixels.h"
#include "aravis_sys.h"
#include "lasercal/config.h"
#include "lasercal/driver.h"
#include "lasercal/log.h"

#define OPT_PATH "camera.options"
#define MAX_FEATURES 32
#define FEATURE_LEN 64
#define MAX_DEVICES 32
#define MIN_BUFFERS 2
#define MAX_BUFFERS 64

enum trigger_mode { TRIG_SOFTWARE, TRIG_HARDWARE, TRIG_FREE };
static const char *const trigger_names[] = { "software", "hardware", "free_running" };

typedef struct feature_cfg {
	char name[FEATURE_LEN];
	char value[FEATURE_LEN]; /* as written */
	int line;
	double readback;         /* numbers and booleans */
	int numeric;
} feature_cfg;

typedef struct arv_opts {
	char device[128];
	int width, height;           /* 0: the camera's */
	int has_offset, offset_x, offset_y;
	const lc_arv_format *format; /* NULL: the camera's, if the driver handles it */
	int has_exposure, has_gain, has_black, has_rate;
	double exposure_us, gain, black_level, frame_rate;
	int trigger;
	char trigger_source[FEATURE_LEN];
	int packet_size;             /* 0: the camera's; -1: negotiated (auto) */
	int has_delay;
	int64_t packet_delay_ns;
	int has_resend, packet_resend;
	double packet_timeout_ms, frame_retention_ms; /* 0: Aravis's */
	int buffers, retries;
	double timeout, latency;     /* s; latency < 0: one frame interval */
	feature_cfg feat[MAX_FEATURES];
	int n_feat;
	char config[256];
	int line[24];                /* config lines of the keys below, for messages */
} arv_opts;

/* Indices into arv_opts.line. */
enum { L_DEVICE, L_SIZE, L_OFFSET, L_FORMAT, L_EXPOSURE, L_GAIN, L_BLACK, L_RATE, L_TRIGGER, L_SOURCE,
       L_PSIZE, L_PDELAY, L_RESEND, L_PTIMEOUT, L_RETENTION };

static const char *const aravis_keys[] = {
	"device", "size", "offset", "pixel_format", "exposure_us", "gain", "black_level", "frame_rate",
	"trigger", "trigger_source", "packet_size", "packet_delay_ns", "packet_resend", "packet_timeout_ms",
	"frame_retention_ms", "buffers", "timeout", "retries", "latency", "features", NULL,
};

typedef struct arv_camera {
	const lc_aravis_sys *sys;
	arv_opts o;
	void *cam;
	char name[400];              /* "'device' (vendor model, serial S, address)", for messages */
	const lc_arv_format *fmt;
	char fmt_name[32], mode[96];
	int width, height;
	size_t row_bytes;
	double exposure_s, latency_s;
	double set_val[6];           /* read back: exposure, gain, black level, frame rate, packet size, delay */
	int has_val[6];
	int unanswered;              /* a software trigger whose frame never came */
	int gone;                    /* the camera stopped answering */
	lc_image img;
	lc_aravis_stats stats;
} arv_camera;

enum { V_EXPOSURE, V_GAIN, V_BLACK, V_RATE, V_PSIZE, V_PDELAY };
static const char *const value_names[] = { "exposure_us", "gain", "black_level", "frame_rate", "packet_size",
					   "packet_delay_ns" };

/* ------------------------------------------------------------ options --- */

static int key_line(lc_yaml_doc *d, yaml_node_t *m, const char *key)
{
	yaml_node_t *k = lc_yaml_map_key(d, m, key);
	return k ? lc_yaml_line(k) : 0;
}

static int valid_feature_name(const char *s)
{
	if (!isalpha((unsigned char)s[0]))
		return 0;
	for (; *s; s++)
		if (!isalnum((unsigned char)*s) && *s != '_')
			return 0;
	return 1;
}

static int parse_features(lc_yaml_doc *d, yaml_node_t *fm, arv_opts *o, lc_diag *diag)
{
	if (!fm || lc_yaml_is_null(fm))
		return 0;
	if (fm->type != YAML_MAPPING_NODE)
		return lc_fail(diag, LC_EINVAL,
			       "%s:%d: key '" OPT_PATH ".features': expected a mapping of GenICam feature names to values, got %s",
			       d->file, lc_yaml_line(fm), lc_yaml_kind(fm));
	if (lc_yaml_check_map(d, fm, "key '" OPT_PATH ".features'", diag) < 0)
		return LC_EINVAL;
	for (yaml_node_pair_t *p = fm->data.mapping.pairs.start; p < fm->data.mapping.pairs.top; p++) {
		yaml_node_t *k = yaml_document_get_node(&d->doc, p->key);
		yaml_node_t *v = yaml_document_get_node(&d->doc, p->value);
		const char *key = (const char *)k->data.scalar.value;
		if (o->n_feat == MAX_FEATURES)
			return lc_fail(diag, LC_EINVAL, "%s:%d: key '" OPT_PATH ".features': more than %d features",
				       d->file, lc_yaml_line(k), MAX_FEATURES);
		if (strlen(key) >= FEATURE_LEN || !valid_feature_name(key))
			return lc_fail(diag, LC_EINVAL,
				       "%s:%d: key '" OPT_PATH ".features.%.40s': not a GenICam feature name (a letter, then letters, digits or '_', at most %d)",
				       d->file, lc_yaml_line(k), key, FEATURE_LEN - 1);
		char ctx[128];
		snprintf(ctx, sizeof ctx, "key '" OPT_PATH ".features.%s'", key);
		const char *val = NULL;
		if (!v || v->type != YAML_SCALAR_NODE || lc_yaml_is_null(v))
			return lc_fail(diag, LC_EINVAL, "%s:%d: %s: expected a number, true/false or an enumeration entry, got %s",
				       d->file, lc_yaml_line(v ? v : k), ctx, lc_yaml_kind(v));
		if (lc_yaml_get_string(d, v, ctx, &val, diag) < 0)
			return LC_EINVAL;
		if (!*val || strlen(val) >= FEATURE_LEN)
			return lc_fail(diag, LC_EINVAL, "%s:%d: %s: value empty or longer than %d characters", d->file,
				       lc_yaml_line(v), ctx, FEATURE_LEN - 1);
		feature_cfg *f = &o->feat[o->n_feat++];
		snprintf(f->name, sizeof f->name, "%s", key);
		snprintf(f->value, sizeof f->value, "%s", val);
		f->line = lc_yaml_line(k);
	}
	return 0;
}

static int parse_opts(const lc_driver_env *env, arv_opts *o, lc_diag *diag)
{
	memset(o, 0, sizeof *o);
	o->buffers = 4;
	o->retries = 3;
	o->timeout = 2.0;
	o->latency = -1;
	o->packet_resend = 1;
	lc_yaml_doc *d = env->doc;
	yaml_node_t *m = env->options;
	LC_TRY(lc_config_check_keys(d, m, OPT_PATH, aravis_keys, diag));
	snprintf(o->config, sizeof o->config, "%s", d && d->file ? d->file : "(config)");
	static const char *const line_keys[] = { "device", "size", "offset", "pixel_format", "exposure_us",
						 "gain", "black_level", "frame_rate", "trigger", "trigger_source",
						 "packet_size", "packet_delay_ns", "packet_resend", "packet_timeout_ms",
						 "frame_retention_ms" };
	for (size_t i = 0; m && i < sizeof line_keys / sizeof line_keys[0]; i++)
		o->line[i] = key_line(d, m, line_keys[i]);

	const char *dev = NULL;
	int rc = lc_config_opt_string(d, m, OPT_PATH, "device", &dev, diag);
	LC_TRY(rc);
	if (rc == 0) {
		if (m)
			return lc_fail(diag, LC_EINVAL,
				       "%s:%d: missing key '" OPT_PATH ".device' (the camera's ID as arv-tool-0.8 lists it, its serial number or IP address)",
				       d->file, lc_yaml_line(m));
		return lc_fail(diag, LC_EINVAL, "%s: camera driver aravis needs key '" OPT_PATH ".device'",
			       env->config_path ? env->config_path : "(config)");
	}
	if (strlen(dev) >= sizeof o->device)
		return lc_fail(diag, LC_EINVAL, "%s:%d: key '" OPT_PATH ".device': longer than %zu characters",
			       d->file, o->line[L_DEVICE], sizeof o->device - 1);
	snprintf(o->device, sizeof o->device, "%s", dev);

	static const char *const pair_keys[2] = { "size", "offset" };
	for (int k = 0; k < 2; k++) {
		yaml_node_t *n = lc_yaml_map_get(d, m, pair_keys[k]);
		if (!n)
			continue;
		double v[2];
		char ctx[64];
		snprintf(ctx, sizeof ctx, "key '" OPT_PATH ".%s'", pair_keys[k]);
		if (lc_yaml_get_doubles(d, n, ctx, LC_YAML_FINITE, v, 2, diag) < 0)
			return LC_EINVAL;
		double lo = k == 0 ? 2 : 0;
		if (v[0] < lo || v[1] < lo || v[0] > LC_IMAGE_MAX_SIDE || v[1] > LC_IMAGE_MAX_SIDE ||
		    v[0] != floor(v[0]) || v[1] != floor(v[1]))
			return lc_fail(diag, LC_EINVAL, "%s:%d: %s: [%g, %g] is not %s in pixels (%g..%d)", d->file,
				       lc_yaml_line(n), ctx, v[0], v[1], k == 0 ? "a size" : "an offset", lo,
				       LC_IMAGE_MAX_SIDE);
		if (k == 0) {
			o->width = (int)v[0];
			o->height = (int)v[1];
		} else {
			o->has_offset = 1;
			o->offset_x = (int)v[0];
			o->offset_y = (int)v[1];
		}
	}
	if (o->has_offset && !o->width)
		return lc_fail(diag, LC_EINVAL, "%s:%d: key '" OPT_PATH ".offset' needs '" OPT_PATH ".size' (the region)",
			       d->file, o->line[L_OFFSET]);

	const char *pf = NULL;
	LC_TRY(lc_config_opt_string(d, m, OPT_PATH, "pixel_format", &pf, diag));
	if (pf && !(o->format = lc_arv_format_by_name(pf)))
		return lc_fail(diag, LC_EINVAL, "%s:%d: key '" OPT_PATH ".pixel_format': '%.32s' is not supported (%s)",
			       d->file, o->line[L_FORMAT], pf, lc_arv_format_names());

	LC_TRY(o->has_exposure = lc_config_opt_double(d, m, OPT_PATH, "exposure_us", 0.001, 1e8, &o->exposure_us, diag));
	LC_TRY(o->has_gain = lc_config_opt_double(d, m, OPT_PATH, "gain", -1e6, 1e6, &o->gain, diag));
	LC_TRY(o->has_black = lc_config_opt_double(d, m, OPT_PATH, "black_level", -1e6, 1e6, &o->black_level, diag));
	LC_TRY(o->has_rate = lc_config_opt_double(d, m, OPT_PATH, "frame_rate", 0.001, 1e5, &o->frame_rate, diag));

	const char *trig = NULL;
	LC_TRY(lc_config_opt_string(d, m, OPT_PATH, "trigger", &trig, diag));
	if (trig) {
		o->trigger = -1;
		for (int i = 0; i < 3; i++)
			if (!strcmp(trig, trigger_names[i]))
				o->trigger = i;
		if (o->trigger < 0)
			return lc_fail(diag, LC_EINVAL,
				       "%s:%d: key '" OPT_PATH ".trigger': '%.32s' is not one of software, hardware, free_running",
				       d->file, o->line[L_TRIGGER], trig);
	}
	const char *src = NULL;
	LC_TRY(lc_config_opt_string(d, m, OPT_PATH, "trigger_source", &src, diag));
	if (src && o->trigger != TRIG_HARDWARE)
		return lc_fail(diag, LC_EINVAL, "%s:%d: key '" OPT_PATH ".trigger_source' needs trigger: hardware",
			       d->file, o->line[L_SOURCE]);
	if (src && (strlen(src) >= sizeof o->trigger_source || !valid_feature_name(src)))
		return lc_fail(diag, LC_EINVAL, "%s:%d: key '" OPT_PATH ".trigger_source': '%.40s' is not a TriggerSource entry name",
			       d->file, o->line[L_SOURCE], src);
	snprintf(o->trigger_source, sizeof o->trigger_source, "%s", src ? src : "Line0");

	yaml_node_t *ps = lc_yaml_map_get(d, m, "packet_size");
	if (ps) {
		if (ps->type == YAML_SCALAR_NODE && !strcmp((const char *)ps->data.scalar.value, "auto")) {
			o->packet_size = -1;
		} else {
			lc_diag why = { "" };
			if (lc_config_opt_int(d, m, OPT_PATH, "packet_size", 220, 65535, &o->packet_size, &why) < 0)
				return lc_fail(diag, LC_EINVAL, "%s (or auto)", why.msg);
		}
	}
	int64_t delay_max = 1000000000; /* 1 s between packets: beyond any use */
	double delay;
	LC_TRY(o->has_delay = lc_config_opt_double(d, m, OPT_PATH, "packet_delay_ns", 0, (double)delay_max, &delay, diag));
	if (o->has_delay) {
		if (delay != floor(delay))
			return lc_fail(diag, LC_EINVAL, "%s:%d: key '" OPT_PATH ".packet_delay_ns': %g is not a whole number",
				       d->file, o->line[L_PDELAY], delay);
		o->packet_delay_ns = (int64_t)delay;
	}
	LC_TRY(o->has_resend = lc_config_opt_bool(d, m, OPT_PATH, "packet_resend", &o->packet_resend, diag));
	LC_TRY(lc_config_opt_double(d, m, OPT_PATH, "packet_timeout_ms", 0.001, 10000, &o->packet_timeout_ms, diag));
	LC_TRY(lc_config_opt_double(d, m, OPT_PATH, "frame_retention_ms", 0.001, 10000, &o->frame_retention_ms, diag));
	LC_TRY(lc_config_opt_int(d, m, OPT_PATH, "buffers", MIN_BUFFERS, MAX_BUFFERS, &o->buffers, diag));
	LC_TRY(lc_config_opt_int(d, m, OPT_PATH, "retries", 0, 1000, &o->retries, diag));
	LC_TRY(lc_config_opt_double(d, m, OPT_PATH, "timeout", 0.001, 600, &o->timeout, diag));
	LC_TRY(lc_config_opt_double(d, m, OPT_PATH, "latency", 0, 60, &o->latency, diag));
	return parse_features(d, lc_yaml_map_get(d, m, "features"), o, diag);
}

static int aravis_check_options(const lc_driver_env *env, lc_diag *diag)
{
	arv_opts *o = malloc(sizeof *o);
	if (!o)
		return lc_fail(diag, LC_ENOMEM, "aravis camera: out of memory");
	int rc = parse_opts(env, o, diag);
	free(o);
	return rc;
}

/* ------------------------------------------------------------- errors --- */

/* An lc error from an lc_arv_status: no answer is a link error, a feature
 * the camera lacks or refuses a configuration error, the rest I/O. The
 * message names the camera; `fmt` says what was being done. */
static int arv_fail(arv_camera *c, lc_diag *diag, int status, const lc_arv_error *err, const char *fmt, ...)
	__attribute__((format(printf, 5, 6)));
static int arv_fail(arv_camera *c, lc_diag *diag, int status, const lc_arv_error *err, const char *fmt, ...)
{
	char what[256];
	va_list ap;
	va_start(ap, fmt);
	vsnprintf(what, sizeof what, fmt, ap);
	va_end(ap);
	int code = status == LC_ARV_ELINK ? LC_ELINK
		 : status == LC_ARV_ENOTFOUND || status == LC_ARV_EREFUSED ? LC_EINVAL
									    : LC_EIO;
	const char *cause = err && err->msg[0] ? err->msg : "failed";
	if (status == LC_ARV_ELINK) {
		c->gone = 1;
		return lc_fail(diag, code, "aravis camera %s: no answer: %s (%s)", c->name, what, cause);
	}
	return lc_fail(diag, code, "aravis camera %s: %s (%s)", c->name, what, cause);
}

/* The config line of a key, as " (FILE:LINE)" for messages, or "". */
static const char *at_line(const arv_camera *c, int line, char buf[300])
{
	if (line > 0)
		snprintf(buf, 300, " (%s:%d)", c->o.config, line);
	else
		buf[0] = 0;
	return buf;
}

/* ------------------------------------------------------------- device --- */

static int is_ip_address(const char *s)
{
	unsigned char a[16];
	return inet_pton(AF_INET, s, a) == 1 || inet_pton(AF_INET6, s, a) == 1;
}

/* The device ID to open for o.device: a listed camera whose ID, serial
 * number or address it is; an IP address is opened as is. */
static int resolve_device(arv_camera *c, char *id, size_t len, lc_diag *diag)
{
	const char *want = c->o.device;
	if (is_ip_address(want)) {
		snprintf(id, len, "%s", want);
		return 0;
	}
	lc_arv_device_info *devs = calloc(MAX_DEVICES, sizeof *devs);
	if (!devs)
		return lc_fail(diag, LC_ENOMEM, "aravis camera: out of memory");
	int n = 0;
	lc_arv_error err = { "" };
	int rc = c->sys->list(devs, MAX_DEVICES, &n, &err);
	if (rc < 0) {
		free(devs);
		return arv_fail(c, diag, rc, &err, "listing the cameras");
	}
	int found = -1, matches = 0;
	for (int i = 0; i < n; i++)
		if (!strcmp(devs[i].id, want) || !strcmp(devs[i].serial, want) || !strcmp(devs[i].address, want)) {
			if (found < 0)
				found = i;
			matches++;
		}
	if (found >= 0) {
		if (matches > 1)
			LC_LOG(LC_LOG_WARN, "aravis camera '%s': %d cameras answer to that name; opening %s (%s)", want,
			       matches, devs[found].id, devs[found].address);
		snprintf(id, len, "%s", devs[found].id);
		free(devs);
		return 0;
	}
	char seen[300] = "";
	for (int i = 0; i < n; i++) {
		size_t l = strlen(seen);
		snprintf(seen + l, sizeof seen - l, "%s%s (serial %s, %s)", i ? ", " : "", devs[i].id, devs[i].serial,
			 devs[i].address);
	}
	free(devs);
	char where[300];
	return lc_fail(diag, LC_ELINK, "aravis camera '%s'%s: not found; %s%s", want,
		       at_line(c, c->o.line[L_DEVICE], where), n ? "cameras seen: " : "no camera answers (is it powered, on this subnet, and not opened by another program?)",
		       seen);
}

static int open_device(arv_camera *c, lc_diag *diag)
{
	char id[128];
	LC_TRY(resolve_device(c, id, sizeof id, diag));
	lc_arv_error err = { "" };
	snprintf(c->name, sizeof c->name, "'%s'", c->o.device);
	int rc = c->sys->open(id, &c->cam, &err);
	if (rc < 0)
		return lc_fail(diag, LC_ELINK, "aravis camera '%s': cannot open %s: %s", c->o.device, id, err.msg);
	lc_arv_device_info info;
	rc = c->sys->info(c->cam, &info, &err);
	if (rc < 0)
		return arv_fail(c, diag, rc, &err, "reading the device information");
	snprintf(c->name, sizeof c->name, "'%s' (%s %s, serial %s%s%s)", c->o.device, info.vendor, info.model,
		 info.serial, info.address[0] ? ", " : "", info.address);
	LC_LOG(LC_LOG_INFO, "aravis camera %s: %s, opened as %s", c->name, info.protocol, id);
	return 0;
}

/* Set one of the standard settings through Aravis's helper, read it back. */
static int set_standard(arv_camera *c, int which, int (*set)(void *, double, lc_arv_error *),
			int (*get)(void *, double *, lc_arv_error *), double v, int line, const char *unit,
			lc_diag *diag)
{
	lc_arv_error err = { "" };
	char where[300];
	int rc = set(c->cam, v, &err);
	if (rc < 0)
		return arv_fail(c, diag, rc, &err, "%s %g%s refused%s", value_names[which], v, unit,
				at_line(c, line, where));
	double got = v;
	if ((rc = get(c->cam, &got, &err)) < 0)
		return arv_fail(c, diag, rc, &err, "reading %s back", value_names[which]);
	c->set_val[which] = got;
	c->has_val[which] = 1;
	if (fabs(got - v) > 1e-6 * fmax(1, fabs(v)))
		LC_LOG(LC_LOG_WARN, "aravis camera %s: %s: asked %g%s, the camera set %g%s", c->name, value_names[which],
		       v, unit, got, unit);
	else
		LC_LOG(LC_LOG_INFO, "aravis camera %s: %s = %g%s", c->name, value_names[which], got, unit);
	return 0;
}

static int set_format_and_region(arv_camera *c, lc_diag *diag)
{
	lc_arv_error err = { "" };
	char where[300];
	int rc;
	if (c->o.format) {
		rc = c->sys->set_pixel_format(c->cam, c->o.format->name, &err);
		if (rc == LC_ARV_ENOTFOUND && c->o.format->alias) /* an older camera's name of it */
			rc = c->sys->set_pixel_format(c->cam, c->o.format->alias, &err);
		if (rc < 0)
			return arv_fail(c, diag, rc, &err, "pixel format %s refused%s", c->o.format->name,
					at_line(c, c->o.line[L_FORMAT], where));
	}
	if (c->o.width) {
		int x = c->o.has_offset ? c->o.offset_x : -1, y = c->o.has_offset ? c->o.offset_y : -1;
		if (!c->o.has_offset) { /* keep the camera's offset, as far as the new size allows */
			int w, h;
			if ((rc = c->sys->get_region(c->cam, &x, &y, &w, &h, &err)) < 0)
				return arv_fail(c, diag, rc, &err, "reading the region");
		}
		rc = c->sys->set_region(c->cam, x, y, c->o.width, c->o.height, &err);
		if (rc < 0)
			return arv_fail(c, diag, rc, &err, "region %dx%d at (%d, %d) refused%s", c->o.width, c->o.height,
					x, y, at_line(c, c->o.line[L_SIZE], where));
	}
	uint32_t code = 0;
	int x, y, w, h;
	if ((rc = c->sys->get_pixel_format(c->cam, &code, c->fmt_name, sizeof c->fmt_name, &err)) < 0 ||
	    (rc = c->sys->get_region(c->cam, &x, &y, &w, &h, &err)) < 0)
		return arv_fail(c, diag, rc, &err, "reading the format back");
	c->fmt = lc_arv_format_by_code(code);
	if (!c->fmt)
		return lc_fail(diag, LC_EINVAL, "aravis camera %s: delivers %s (0x%08x), which this driver does not handle; set " OPT_PATH ".pixel_format (%s)",
			       c->name, c->fmt_name, code, lc_arv_format_names());
	if (c->o.format && c->fmt != c->o.format)
		return lc_fail(diag, LC_EINVAL, "aravis camera %s: asked pixel format %s, the camera set %s", c->name,
			       c->o.format->name, c->fmt_name);
	if (c->o.width && (w != c->o.width || h != c->o.height || (c->o.has_offset && (x != c->o.offset_x || y != c->o.offset_y))))
		return lc_fail(diag, LC_EINVAL, "aravis camera %s: asked region %dx%d%s, the camera set %dx%d at (%d, %d) (size increments?)",
			       c->name, c->o.width, c->o.height, c->o.has_offset ? " at the offset configured" : "", w, h, x, y);
	if (w < 2 || h < 2 || w > LC_IMAGE_MAX_SIDE || h > LC_IMAGE_MAX_SIDE || (long)w * h > LC_IMAGE_MAX_PIXELS)
		return lc_fail(diag, LC_EDATA, "aravis camera %s: frame size %dx%d; set " OPT_PATH ".size", c->name, w, h);
	c->width = w;
	c->height = h;
	c->row_bytes = (size_t)w * (size_t)c->fmt->bytes_per_pixel;
	LC_LOG(LC_LOG_INFO, "aravis camera %s: %dx%d at (%d, %d), %s", c->name, w, h, x, y, c->fmt_name);
	return 0;
}

static int set_trigger(arv_camera *c, lc_diag *diag)
{
	lc_arv_error err = { "" };
	char where[300];
	int rc;
	switch (c->o.trigger) {
	case TRIG_SOFTWARE:
		rc = c->sys->set_trigger(c->cam, "Software", &err);
		snprintf(c->mode, sizeof c->mode, "software trigger");
		break;
	case TRIG_HARDWARE:
		rc = c->sys->set_trigger(c->cam, c->o.trigger_source, &err);
		snprintf(c->mode, sizeof c->mode, "hardware trigger on %s", c->o.trigger_source);
		break;
	default:
		rc = c->sys->clear_triggers(c->cam, &err);
		snprintf(c->mode, sizeof c->mode, "free running");
		break;
	}
	if (rc < 0)
		return arv_fail(c, diag, rc, &err, "%s refused%s", c->mode,
				at_line(c, c->o.line[c->o.trigger == TRIG_HARDWARE ? L_SOURCE : L_TRIGGER], where));
	return 0;
}

/* The configured features, typed by the camera's description. */
static int set_features(arv_camera *c, lc_diag *diag)
{
	for (int i = 0; i < c->o.n_feat; i++) {
		feature_cfg *f = &c->o.feat[i];
		lc_arv_error err = { "" };
		char where[300], *end = NULL;
		at_line(c, f->line, where);
		lc_arv_feature_kind kind = c->sys->feature_kind(c->cam, f->name);
		int rc = 0;
		switch (kind) {
		case LC_ARV_FEATURE_INTEGER: {
			long long v = strtoll(f->value, &end, 0);
			if (end == f->value || *end)
				return lc_fail(diag, LC_EINVAL, "aravis camera %s: feature %s is an integer, not '%s'%s", c->name,
					       f->name, f->value, where);
			int64_t got = v;
			if ((rc = c->sys->set_integer(c->cam, f->name, v, &err)) == 0 &&
			    (rc = c->sys->get_integer(c->cam, f->name, &got, &err)) == 0)
				f->readback = (double)got;
			break;
		}
		case LC_ARV_FEATURE_FLOAT: {
			double v = strtod(f->value, &end);
			if (end == f->value || *end || !isfinite(v))
				return lc_fail(diag, LC_EINVAL, "aravis camera %s: feature %s is a number, not '%s'%s", c->name,
					       f->name, f->value, where);
			if ((rc = c->sys->set_float(c->cam, f->name, v, &err)) == 0)
				rc = c->sys->get_float(c->cam, f->name, &f->readback, &err);
			break;
		}
		case LC_ARV_FEATURE_BOOLEAN: {
			int v = !strcmp(f->value, "true") || !strcmp(f->value, "1") ? 1
				: !strcmp(f->value, "false") || !strcmp(f->value, "0") ? 0 : -1;
			if (v < 0)
				return lc_fail(diag, LC_EINVAL, "aravis camera %s: feature %s is a boolean, not '%s'%s", c->name,
					       f->name, f->value, where);
			int got = v;
			if ((rc = c->sys->set_boolean(c->cam, f->name, v, &err)) == 0 &&
			    (rc = c->sys->get_boolean(c->cam, f->name, &got, &err)) == 0)
				f->readback = got;
			break;
		}
		case LC_ARV_FEATURE_ENUMERATION:
		case LC_ARV_FEATURE_STRING: {
			char got[FEATURE_LEN] = "";
			if ((rc = c->sys->set_string(c->cam, f->name, f->value, &err)) == 0 &&
			    (rc = c->sys->get_string(c->cam, f->name, got, sizeof got, &err)) == 0 && strcmp(got, f->value))
				LC_LOG(LC_LOG_WARN, "aravis camera %s: feature %s: asked %s, the camera set %s", c->name, f->name,
				       f->value, got);
			else if (rc == 0)
				LC_LOG(LC_LOG_INFO, "aravis camera %s: feature %s = %s", c->name, f->name, got);
			if (rc < 0)
				return arv_fail(c, diag, rc, &err, "feature %s = %s refused%s", f->name, f->value, where);
			continue;
		}
		case LC_ARV_FEATURE_NONE:
			return lc_fail(diag, LC_EINVAL, "aravis camera %s: no feature %s%s (arv-tool-0.8 -n ID features lists them)",
				       c->name, f->name, where);
		default:
			return lc_fail(diag, LC_EINVAL, "aravis camera %s: feature %s is a %s, not a value to set%s", c->name,
				       f->name, kind == LC_ARV_FEATURE_COMMAND ? "command" : "category or register", where);
		}
		if (rc < 0)
			return arv_fail(c, diag, rc, &err, "feature %s = %s refused%s", f->name, f->value, where);
		f->numeric = 1;
		double asked = strtod(f->value, NULL);
		if (kind == LC_ARV_FEATURE_BOOLEAN)
			asked = !strcmp(f->value, "true") || !strcmp(f->value, "1");
		if (fabs(f->readback - asked) > 1e-6 * fmax(1, fabs(asked)))
			LC_LOG(LC_LOG_WARN, "aravis camera %s: feature %s: asked %s, the camera set %g", c->name, f->name,
			       f->value, f->readback);
		else
			LC_LOG(LC_LOG_INFO, "aravis camera %s: feature %s = %g", c->name, f->name, f->readback);
	}
	return 0;
}

static int set_transport(arv_camera *c, lc_diag *diag)
{
	const arv_opts *o = &c->o;
	lc_arv_error err = { "" };
	char where[300];
	int gv = c->sys->is_gv(c->cam), rc;
	static const struct { int idx; const char *key; } gv_only[] = {
		{ L_PSIZE, "packet_size" }, { L_PDELAY, "packet_delay_ns" }, { L_RESEND, "packet_resend" },
		{ L_PTIMEOUT, "packet_timeout_ms" }, { L_RETENTION, "frame_retention_ms" },
	};
	for (size_t i = 0; !gv && i < sizeof gv_only / sizeof gv_only[0]; i++)
		if (o->line[gv_only[i].idx])
			return lc_fail(diag, LC_EINVAL, "aravis camera %s: key '" OPT_PATH ".%s'%s is for GigE Vision cameras; this one is not",
				       c->name, gv_only[i].key, at_line(c, o->line[gv_only[i].idx], where));
	if (!gv)
		return 0;
	int size = 0;
	if (o->packet_size > 0)
		rc = c->sys->gv_set_packet_size(c->cam, o->packet_size, &err);
	else if (o->packet_size < 0)
		rc = c->sys->gv_auto_packet_size(c->cam, &size, &err);
	else
		rc = 0;
	if (rc < 0)
		return arv_fail(c, diag, rc, &err, "packet size %s refused%s", o->packet_size < 0 ? "negotiation" : "",
				at_line(c, o->line[L_PSIZE], where));
	if ((rc = c->sys->gv_get_packet_size(c->cam, &size, &err)) < 0)
		return arv_fail(c, diag, rc, &err, "reading the packet size");
	c->set_val[V_PSIZE] = size;
	c->has_val[V_PSIZE] = o->packet_size != 0;
	if (o->packet_size > 0 && size != o->packet_size)
		LC_LOG(LC_LOG_WARN, "aravis camera %s: packet size: asked %d bytes, the camera set %d", c->name,
		       o->packet_size, size);
	if (o->has_delay) {
		int64_t got = 0;
		if ((rc = c->sys->gv_set_packet_delay_ns(c->cam, o->packet_delay_ns, &err)) < 0)
			return arv_fail(c, diag, rc, &err, "packet delay %lld ns refused%s", (long long)o->packet_delay_ns,
					at_line(c, o->line[L_PDELAY], where));
		if ((rc = c->sys->gv_get_packet_delay_ns(c->cam, &got, &err)) < 0)
			return arv_fail(c, diag, rc, &err, "reading the packet delay");
		c->set_val[V_PDELAY] = (double)got;
		c->has_val[V_PDELAY] = 1;
		/* the camera counts in its timestamp ticks: within one of them */
		if (llabs(got - o->packet_delay_ns) > 1000)
			LC_LOG(LC_LOG_WARN, "aravis camera %s: packet delay: asked %lld ns, the camera set %lld ns", c->name,
			       (long long)o->packet_delay_ns, (long long)got);
	}
	LC_LOG(LC_LOG_INFO, "aravis camera %s: GigE Vision packets of %d bytes%s, resend %s", c->name, size,
	       o->has_delay ? ", delayed" : "", o->packet_resend ? "on" : "off");
	return 0;
}

static int configure(arv_camera *c, lc_diag *diag)
{
	const arv_opts *o = &c->o;
	lc_arv_error err = { "" };
	/* a crashed run may have left it acquiring: formats are locked then */
	c->sys->stop(c->cam, &err);
	LC_TRY(set_format_and_region(c, diag));
	if (o->has_exposure)
		LC_TRY(set_standard(c, V_EXPOSURE, c->sys->set_exposure_us, c->sys->get_exposure_us, o->exposure_us,
				    o->line[L_EXPOSURE], " us", diag));
	if (o->has_gain)
		LC_TRY(set_standard(c, V_GAIN, c->sys->set_gain, c->sys->get_gain, o->gain, o->line[L_GAIN], "", diag));
	if (o->has_black)
		LC_TRY(set_standard(c, V_BLACK, c->sys->set_black_level, c->sys->get_black_level, o->black_level,
				    o->line[L_BLACK], "", diag));
	if (o->has_rate)
		LC_TRY(set_standard(c, V_RATE, c->sys->set_frame_rate, c->sys->get_frame_rate, o->frame_rate,
				    o->line[L_RATE], " fps", diag));
	LC_TRY(set_trigger(c, diag));
	LC_TRY(set_features(c, diag));
	LC_TRY(set_transport(c, diag));

	/* what the freshness of untriggered frames is judged by */
	double us = 0, fps = 0;
	if (c->sys->get_exposure_us(c->cam, &us, &err) == 0 && us > 0)
		c->exposure_s = us * 1e-6;
	if (o->latency >= 0)
		c->latency_s = o->latency;
	else if (c->sys->get_frame_rate(c->cam, &fps, &err) == 0 && fps > 0)
		c->latency_s = 1 / fps;
	else
		c->latency_s = 0.1;
	size_t payload = 0;
	int rc = c->sys->payload(c->cam, &payload, &err);
	if (rc < 0)
		return arv_fail(c, diag, rc, &err, "reading the payload size");
	if (payload < c->row_bytes * (size_t)c->height)
		return lc_fail(diag, LC_EIO, "aravis camera %s: payload %zu bytes, a %dx%d %s frame needs %zu", c->name,
			       payload, c->width, c->height, c->fmt_name, c->row_bytes * (size_t)c->height);
	return 0;
}

static void aravis_close(void *state)
{
	arv_camera *c = state;
	if (!c)
		return;
	if (c->cam)
		c->sys->close(c->cam, !c->gone);
	lc_image_free(&c->img);
	free(c);
}

int lc_aravis_open_with(const lc_driver_env *env, const lc_aravis_sys *sys, void **state, lc_diag *diag)
{
	*state = NULL;
	arv_camera *c = calloc(1, sizeof *c);
	if (!c)
		return lc_fail(diag, LC_ENOMEM, "aravis camera: out of memory");
	c->sys = sys;
	int rc = parse_opts(env, &c->o, diag);
	if (rc == 0)
		rc = open_device(c, diag);
	if (rc == 0)
		rc = configure(c, diag);
	if (rc == 0)
		rc = lc_image_alloc(&c->img, c->width, c->height, c->fmt->bits, c->fmt->maxval, diag);
	if (rc == 0) {
		lc_arv_error err = { "" };
		lc_arv_stream_cfg sc = {
			.buffers = c->o.buffers,
			.packet_resend = c->o.packet_resend,
			.packet_timeout_us = (unsigned)lround(c->o.packet_timeout_ms * 1000),
			.frame_retention_us = (unsigned)lround(c->o.frame_retention_ms * 1000),
		};
		int st = sys->stream_open(c->cam, &sc, &err);
		if (st == 0)
			st = sys->start(c->cam, &err);
		if (st < 0)
			rc = arv_fail(c, diag, st, &err, "starting the acquisition");
	}
	if (rc < 0) {
		aravis_close(c);
		return rc;
	}
	LC_LOG(LC_LOG_INFO, "aravis camera %s: acquiring %dx%d %s, %s, %d buffers", c->name, c->width, c->height,
	       c->fmt_name, c->mode, c->o.buffers);
	*state = c;
	return 0;
}

static int aravis_open(const lc_driver_env *env, void **state, lc_diag *diag)
{
	return lc_aravis_open_with(env, &lc_aravis_sys_real, state, diag);
}

static void aravis_frame_size(void *state, int *width, int *height)
{
	const arv_camera *c = state;
	*width = c->width;
	*height = c->height;
}

/* ------------------------------------------------------------ capture --- */

static double mono_now(void)
{
	struct timespec ts;
	clock_gettime(CLOCK_MONOTONIC, &ts);
	return ts.tv_sec + ts.tv_nsec * 1e-9;
}

/* CLOCK_MONOTONIC of a CLOCK_REALTIME stamp (Aravis stamps arrivals so). */
static double mono_of_realtime_ns(int64_t ns)
{
	struct timespec r, m;
	clock_gettime(CLOCK_REALTIME, &r);
	clock_gettime(CLOCK_MONOTONIC, &m);
	double offset = (r.tv_sec - m.tv_sec) + (r.tv_nsec - m.tv_nsec) * 1e-9;
	return ns * 1e-9 - offset;
}

static void sleep_until(double t)
{
	for (double left = t - mono_now(); left > 0; left = t - mono_now()) {
		struct timespec ts = { (time_t)left, (long)((left - floor(left)) * 1e9) };
		nanosleep(&ts, NULL);
	}
}

/* The camera no longer answers: the error a run stops on. */
static int gone(arv_camera *c, lc_diag *diag, const char *what, const lc_arv_error *err)
{
	c->gone = 1;
	return lc_fail(diag, LC_ELINK, "aravis camera %s: the camera is gone: %s%s%s%s", c->name, what,
		       err && err->msg[0] ? " (" : "", err && err->msg[0] ? err->msg : "", err && err->msg[0] ? ")" : "");
}

/* No frame came: does the camera still answer? */
static int no_frame(arv_camera *c, double waited, lc_diag *diag)
{
	c->stats.timeouts++;
	if (c->sys->control_lost(c->cam))
		return gone(c, diag, "Aravis reports the control of the device lost", NULL);
	lc_arv_error err = { "" };
	int x, y, w, h;
	int rc = c->sys->get_region(c->cam, &x, &y, &w, &h, &err);
	if (rc == LC_ARV_ELINK) {
		char what[96];
		snprintf(what, sizeof what, "no frame within %.3g s and no answer to a register read", waited);
		return gone(c, diag, what, &err);
	}
	const char *hint = c->o.trigger == TRIG_HARDWARE ? ": no trigger pulse?"
			   : c->o.trigger == TRIG_FREE   ? " while free running"
							 : " of the software trigger";
	return lc_fail(diag, LC_ETIMEOUT, "aravis camera %s: no frame within %.3g s%s (%s; timeout)", c->name, waited,
		       hint, c->mode);
}

/* Give back every frame queued now (and, after a trigger that was never
 * answered, what comes within the time its frame could still take). */
static void drain(arv_camera *c)
{
	void *buf;
	double until = 0;
	if (c->unanswered)
		until = mono_now() + fmin(c->o.timeout, c->exposure_s + 2 * fmax(c->o.frame_retention_ms * 1e-3, 0.1) + 0.05);
	for (;;) {
		double left = until - mono_now();
		if (!c->sys->pop(c->cam, left > 0 ? (uint64_t)(left * 1e6) : 0, &buf))
			break;
		c->stats.stale++;
		c->sys->push(c->cam, buf);
	}
	c->unanswered = 0;
}

/* Why a popped frame cannot be used, or "" (then it is converted). */
static void check_frame(arv_camera *c, const lc_arv_buffer_info *bi, char *why, size_t len)
{
	static const char *const status[] = { "", "incomplete (missing packets)", "larger than its buffer",
					      "aborted", "not an image", "failed" };
	why[0] = 0;
	if (bi->status != LC_ARV_BUF_OK) {
		snprintf(why, len, "%s", status[bi->status >= 0 && bi->status <= LC_ARV_BUF_OTHER ? bi->status : LC_ARV_BUF_OTHER]);
		return;
	}
	size_t row = c->row_bytes + (size_t)(bi->padding_x > 0 ? bi->padding_x : 0);
	if (bi->width != c->width || bi->height != c->height || bi->pixel_format != c->fmt->code)
		snprintf(why, len, "%dx%d pixel format 0x%08x, %dx%d %s expected", bi->width, bi->height,
			 bi->pixel_format, c->width, c->height, c->fmt_name);
	else if (!bi->data || bi->size < row * (size_t)(c->height - 1) + c->row_bytes)
		snprintf(why, len, "%zu bytes, %zu expected", bi->size, row * (size_t)c->height);
}

/* Software trigger: every trigger of one capture comes after not_before, so
 * any frame they bring is fresh; only a trigger of an earlier capture that
 * was never answered could bring an older one (drain() waits it out), and a
 * complete frame that arrived before this capture's first trigger is one.
 * An incomplete frame is the answer to the last trigger whatever its stamp:
 * it is only set when the frame's leader packet came. Otherwise the frame's
 * exposure began no later than its arrival less the exposure and latency. */
static int aravis_capture(void *state, double not_before, lc_frame *frame, lc_diag *diag)
{
	arv_camera *c = state;
	if (c->sys->control_lost(c->cam))
		return gone(c, diag, "Aravis reports the control of the device lost", NULL);
	int software = c->o.trigger == TRIG_SOFTWARE;
	if (software) {
		sleep_until(not_before); /* the exposure must not begin earlier */
		drain(c);
	}
	double start = mono_now();
	double deadline = (not_before > start ? not_before : start) + c->o.timeout;
	double t_first = 0, t_trigger = 0;
	int need_trigger = software, failed = 0;
	for (;;) {
		lc_arv_error err = { "" };
		if (need_trigger) {
			t_trigger = mono_now();
			if (!t_first)
				t_first = t_trigger;
			int rc = c->sys->software_trigger(c->cam, &err);
			if (rc == LC_ARV_ELINK)
				return gone(c, diag, "no answer to TriggerSoftware", &err);
			if (rc < 0)
				return arv_fail(c, diag, rc, &err, "software trigger");
			need_trigger = 0;
			c->unanswered = 1;
			deadline = t_trigger + c->o.timeout;
		}
		double left = deadline - mono_now();
		void *buf = NULL;
		if (left <= 0 || !c->sys->pop(c->cam, (uint64_t)(left * 1e6), &buf))
			return no_frame(c, mono_now() - (software ? t_trigger : start), diag);
		lc_arv_buffer_info bi;
		c->sys->buffer_info(buf, &bi);
		double arrived = mono_of_realtime_ns(bi.system_ns);
		double exposed = software ? t_first : arrived - c->exposure_s - c->latency_s;
		int ok = bi.status == LC_ARV_BUF_OK;
		if (software ? ok && arrived < t_first : exposed < not_before && bi.system_ns > 0) {
			c->stats.stale++;
			c->sys->push(c->cam, buf);
			continue;
		}
		if (software)
			c->unanswered = 0;
		char why[160];
		check_frame(c, &bi, why, sizeof why);
		if (why[0]) {
			if (bi.status == LC_ARV_BUF_INCOMPLETE)
				c->stats.incomplete++;
			else
				c->stats.bad++;
			c->sys->push(c->cam, buf);
			if (++failed > c->o.retries) {
				lc_arv_stream_stats ss;
				c->sys->stream_stats(c->cam, &ss);
				return lc_fail(diag, LC_EIO,
					       "aravis camera %s: %d unusable frames in a row (the last: frame %llu %s); %llu packets missing, %llu resent so far%s",
					       c->name, failed, (unsigned long long)bi.frame_id, why,
					       (unsigned long long)ss.missing_packets, (unsigned long long)ss.resent_packets,
					       bi.status == LC_ARV_BUF_INCOMPLETE
						       ? " (packet_resend, a smaller packet_size or a packet_delay_ns may help)"
						       : "");
			}
			LC_LOG(LC_LOG_WARN, "aravis camera %s: frame %llu %s; dropped (%d of %d retries)", c->name,
			       (unsigned long long)bi.frame_id, why, failed, c->o.retries);
			if (software) {
				c->stats.retriggers++;
				need_trigger = 1;
			}
			continue;
		}
		lc_arv_convert(c->fmt, bi.data, c->row_bytes + (size_t)(bi.padding_x > 0 ? bi.padding_x : 0), &c->img);
		c->sys->push(c->cam, buf);
		c->stats.captured++;
		frame->image = c->img;
		frame->image.owned = 0; /* the driver's buffer: the caller must not free it */
		frame->timestamp = exposed;
		frame->sequence = bi.frame_id;
		return 0;
	}
}

/* --------------------------------------------------------- test hooks --- */

void lc_aravis_get_stats(void *state, lc_aravis_stats *st)
{
	arv_camera *c = state;
	*st = c->stats;
	c->sys->stream_stats(c->cam, &st->stream);
}

int lc_aravis_setting_value(void *state, const char *name, double *value)
{
	const arv_camera *c = state;
	for (int i = 0; i < 6; i++)
		if (c->has_val[i] && !strcmp(name, value_names[i])) {
			*value = c->set_val[i];
			return 0;
		}
	for (int i = 0; i < c->o.n_feat; i++)
		if (c->o.feat[i].numeric && !strcmp(c->o.feat[i].name, name)) {
			*value = c->o.feat[i].readback;
			return 0;
		}
	return LC_EINVAL;
}

const char *lc_aravis_pixel_format(void *state)
{
	return ((const arv_camera *)state)->fmt_name;
}

const char *lc_aravis_mode(void *state)
{
	return ((const arv_camera *)state)->mode;
}

static void aravis_describe(void *state, char *buf, size_t len)
{
	const arv_camera *c = state;
	snprintf(buf, len, "%s%s, %s, camera %s", c->fmt_name,
		 c->fmt->kind == LC_ARV_MONO ? "" : " (as its luma)", c->mode, c->name);
}

const lc_camera_ops lc_camera_aravis_ops = {
	.name = "aravis",
	.open = aravis_open,
	.frame_size = aravis_frame_size,
	.capture = aravis_capture,
	.close = aravis_close,
	.check_options = aravis_check_options,
	.describe = aravis_describe,
};
