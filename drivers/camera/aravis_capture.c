/* The aravis camera driver: capture and the fresh-frame rule (see aravis.c). */
#include <math.h>
#include <stdio.h>
#include <string.h>
#include <time.h>

#include "aravis_internal.h"
#include "lasercal/log.h"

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
int lc_arv_capture(void *state, double not_before, lc_frame *frame, lc_diag *diag)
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
				return lc_arv_fail(c, diag, rc, &err, "software trigger");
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
