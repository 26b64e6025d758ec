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
 * Options: man/lasercald.yaml.5, "camera: driver aravis". This file: the
 * options, open and close, the ops table; aravis_setup.c the settings;
 * aravis_capture.c the capture. */
#include <ctype.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "aravis_internal.h"
#include "lasercal/config.h"
#include "lasercal/log.h"

#define MIN_BUFFERS 2
#define MAX_BUFFERS 64

static const char *const trigger_names[] = { "software", "hardware", "free_running" };

static const char *const aravis_keys[] = {
	"device", "size", "offset", "pixel_format", "exposure_us", "gain", "black_level", "frame_rate",
	"trigger", "trigger_source", "packet_size", "packet_delay_ns", "packet_resend", "packet_timeout_ms",
	"frame_retention_ms", "buffers", "timeout", "retries", "latency", "features", NULL,
};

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
		rc = lc_arv_open_device(c, diag);
	if (rc == 0)
		rc = lc_arv_configure(c, diag);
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
			rc = lc_arv_fail(c, diag, st, &err, "starting the acquisition");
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
		if (c->has_val[i] && !strcmp(name, lc_arv_value_names[i])) {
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
	.capture = lc_arv_capture,
	.close = aravis_close,
	.check_options = aravis_check_options,
	.describe = aravis_describe,
};
