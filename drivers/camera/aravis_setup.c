/* The aravis camera driver: finding the camera and writing its settings,
 * each read back and logged (see aravis.c). */
#include <arpa/inet.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "aravis_internal.h"
#include "lasercal/log.h"

#define MAX_DEVICES 32

const char *const lc_arv_value_names[] = { "exposure_us", "gain", "black_level", "frame_rate", "packet_size",
					   "packet_delay_ns" };

/* ------------------------------------------------------------- errors --- */

/* An lc error from an lc_arv_status: no answer is a link error, a feature
 * the camera lacks or refuses a configuration error, the rest I/O. The
 * message names the camera; `fmt` says what was being done. */
int lc_arv_fail(arv_camera *c, lc_diag *diag, int status, const lc_arv_error *err, const char *fmt, ...)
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
const char *lc_arv_at_line(const arv_camera *c, int line, char buf[300])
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
		return lc_arv_fail(c, diag, rc, &err, "listing the cameras");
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
		       lc_arv_at_line(c, c->o.line[L_DEVICE], where), n ? "cameras seen: " : "no camera answers (is it powered, on this subnet, and not opened by another program?)",
		       seen);
}

int lc_arv_open_device(arv_camera *c, lc_diag *diag)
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
		return lc_arv_fail(c, diag, rc, &err, "reading the device information");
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
		return lc_arv_fail(c, diag, rc, &err, "%s %g%s refused%s", lc_arv_value_names[which], v, unit,
				lc_arv_at_line(c, line, where));
	double got = v;
	if ((rc = get(c->cam, &got, &err)) < 0)
		return lc_arv_fail(c, diag, rc, &err, "reading %s back", lc_arv_value_names[which]);
	c->set_val[which] = got;
	c->has_val[which] = 1;
	if (fabs(got - v) > 1e-6 * fmax(1, fabs(v)))
		LC_LOG(LC_LOG_WARN, "aravis camera %s: %s: asked %g%s, the camera set %g%s", c->name, lc_arv_value_names[which],
		       v, unit, got, unit);
	else
		LC_LOG(LC_LOG_INFO, "aravis camera %s: %s = %g%s", c->name, lc_arv_value_names[which], got, unit);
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
			return lc_arv_fail(c, diag, rc, &err, "pixel format %s refused%s", c->o.format->name,
					lc_arv_at_line(c, c->o.line[L_FORMAT], where));
	}
	if (c->o.width) {
		int x = c->o.has_offset ? c->o.offset_x : -1, y = c->o.has_offset ? c->o.offset_y : -1;
		if (!c->o.has_offset) { /* keep the camera's offset, as far as the new size allows */
			int w, h;
			if ((rc = c->sys->get_region(c->cam, &x, &y, &w, &h, &err)) < 0)
				return lc_arv_fail(c, diag, rc, &err, "reading the region");
		}
		rc = c->sys->set_region(c->cam, x, y, c->o.width, c->o.height, &err);
		if (rc < 0)
			return lc_arv_fail(c, diag, rc, &err, "region %dx%d at (%d, %d) refused%s", c->o.width, c->o.height,
					x, y, lc_arv_at_line(c, c->o.line[L_SIZE], where));
	}
	uint32_t code = 0;
	int x, y, w, h;
	if ((rc = c->sys->get_pixel_format(c->cam, &code, c->fmt_name, sizeof c->fmt_name, &err)) < 0 ||
	    (rc = c->sys->get_region(c->cam, &x, &y, &w, &h, &err)) < 0)
		return lc_arv_fail(c, diag, rc, &err, "reading the format back");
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
		return lc_arv_fail(c, diag, rc, &err, "%s refused%s", c->mode,
				lc_arv_at_line(c, c->o.line[c->o.trigger == TRIG_HARDWARE ? L_SOURCE : L_TRIGGER], where));
	return 0;
}

/* The configured features, typed by the camera's description. */
static int set_features(arv_camera *c, lc_diag *diag)
{
	for (int i = 0; i < c->o.n_feat; i++) {
		feature_cfg *f = &c->o.feat[i];
		lc_arv_error err = { "" };
		char where[300], *end = NULL;
		lc_arv_at_line(c, f->line, where);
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
				return lc_arv_fail(c, diag, rc, &err, "feature %s = %s refused%s", f->name, f->value, where);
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
			return lc_arv_fail(c, diag, rc, &err, "feature %s = %s refused%s", f->name, f->value, where);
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
				       c->name, gv_only[i].key, lc_arv_at_line(c, o->line[gv_only[i].idx], where));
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
		return lc_arv_fail(c, diag, rc, &err, "packet size %s refused%s", o->packet_size < 0 ? "negotiation" : "",
				lc_arv_at_line(c, o->line[L_PSIZE], where));
	if ((rc = c->sys->gv_get_packet_size(c->cam, &size, &err)) < 0)
		return lc_arv_fail(c, diag, rc, &err, "reading the packet size");
	c->set_val[V_PSIZE] = size;
	c->has_val[V_PSIZE] = o->packet_size != 0;
	if (o->packet_size > 0 && size != o->packet_size)
		LC_LOG(LC_LOG_WARN, "aravis camera %s: packet size: asked %d bytes, the camera set %d", c->name,
		       o->packet_size, size);
	if (o->has_delay) {
		int64_t got = 0;
		if ((rc = c->sys->gv_set_packet_delay_ns(c->cam, o->packet_delay_ns, &err)) < 0)
			return lc_arv_fail(c, diag, rc, &err, "packet delay %lld ns refused%s", (long long)o->packet_delay_ns,
					lc_arv_at_line(c, o->line[L_PDELAY], where));
		if ((rc = c->sys->gv_get_packet_delay_ns(c->cam, &got, &err)) < 0)
			return lc_arv_fail(c, diag, rc, &err, "reading the packet delay");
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

int lc_arv_configure(arv_camera *c, lc_diag *diag)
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
		return lc_arv_fail(c, diag, rc, &err, "reading the payload size");
	if (payload < c->row_bytes * (size_t)c->height)
		return lc_fail(diag, LC_EIO, "aravis camera %s: payload %zu bytes, a %dx%d %s frame needs %zu", c->name,
			       payload, c->width, c->height, c->fmt_name, c->row_bytes * (size_t)c->height);
	return 0;
}
