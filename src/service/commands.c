/* What each control-socket command does and answers (the protocol: doc/service.md). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>

#include "lasercal/clock.h"
#include "lasercal/log.h"
#include "lasercal/model.h"
#include "lasercal/result.h"
#include "service/service_internal.h"

static void status_json(svc *s, sbuf *b)
{
	pthread_mutex_lock(&s->mu);
	int busy = s->state == ST_RUNNING || s->state == ST_PAUSED;
	sb_printf(b, "{\"state\":\"%s\"", svc_state_names[s->state]);
	sb_printf(b, ",\"phase\":");
	sb_json_str(b, busy && s->have_prog ? s->phase : (busy ? "starting" : NULL));
	if (busy && s->have_prog) {
		sb_printf(b, ",\"pose\":%zu,\"poses\":%zu,\"plane\":%d", s->prog.pose, s->prog.poses, s->prog.plane);
		/* Reports come between steps, none during a move or a pause: the
		 * clock runs from the run's start as of the last report. */
		double since = lc_monotonic_s() - s->prog_t;
		sb_printf(b, ",\"elapsed_s\":");
		sb_json_num(b, s->prog.elapsed_s + since);
		sb_printf(b, ",\"eta_s\":");
		sb_json_num(b, isfinite(s->prog.eta_s) ? fmax(0, s->prog.eta_s - since) : NAN);
	} else {
		sb_printf(b, ",\"pose\":null,\"poses\":null,\"plane\":null,\"elapsed_s\":null,\"eta_s\":null");
	}
	if (s->state == ST_PAUSED)
		sb_printf(b, ",\"paused_plane\":%d", s->paused_plane);
	else
		sb_printf(b, ",\"paused_plane\":null");
	sb_printf(b, ",\"stopping\":%s", s->stopping ? "true" : "false");
	sb_printf(b, ",\"run\":");
	sb_json_str(b, busy ? (s->run_verify ? "verify" : "calibrate") : NULL);
	pthread_mutex_unlock(&s->mu);
	sb_printf(b, ",\"last_result\":");
	sb_json_str(b, s->last_result[0] ? s->last_result : NULL);
	sb_printf(b, ",\"last_run\":");
	if (s->have_last_run) {
		sb_printf(b, "{\"outcome\":\"%s\",\"message\":", s->last_outcome);
		sb_json_str(b, s->last_msg);
		sb_printf(b, ",\"dataset\":");
		sb_json_str(b, s->last_dataset[0] ? s->last_dataset : NULL);
		sb_printf(b, ",\"samples\":%zu,\"rms_px\":", s->last_recorded);
		sb_json_num(b, s->last_rms);
		sb_printf(b, ",\"seconds\":");
		sb_json_num(b, s->last_seconds);
		sb_printf(b, ",\"kind\":\"%s\"}", s->last_kind);
	} else {
		sb_printf(b, "null");
	}
	sb_printf(b, ",\"last_verify\":");
	if (s->have_last_verify)
		svc_verify_json(s, b);
	else
		sb_printf(b, "null");
	sb_printf(b, ",\"config\":");
	sb_json_str(b, s->cfg->path);
	sb_printf(b, ",\"state_dir\":");
	sb_json_str(b, s->state_dir);
	sb_printf(b, ",\"version\":\"%s\"}", LC_VERSION);
}

void svc_last_run_json(svc *s, sbuf *b)
{
	sb_printf(b, "{\"outcome\":\"%s\",\"message\":", s->last_outcome);
	sb_json_str(b, s->last_msg);
	sb_printf(b, ",\"dataset\":");
	sb_json_str(b, s->last_dataset[0] ? s->last_dataset : NULL);
	sb_printf(b, ",\"samples\":%zu,\"kind\":\"%s\"}", s->last_recorded, s->last_kind);
}

/* The current result, read back from its file (the file is the truth). */
static void cmd_result(svc *s, client *c)
{
	if (!s->last_result[0]) {
		svc_reply(c, "ER no result yet (run 'lasercalctl calibrate')");
		return;
	}
	lc_diag bad = { "" };
	if (svc_check_result_file(s->last_result, &bad) < 0) {
		svc_reply(c, "ER %s", bad.msg);
		return;
	}
	lc_solution *sol = calloc(1, sizeof *sol);
	lc_diag diag = { "" };
	if (!sol) {
		svc_reply(c, "ER out of memory");
		return;
	}
	if (lc_result_read(s->last_result, sol, &diag) < 0) {
		svc_reply(c, "ER %s", diag.msg);
		free(sol);
		return;
	}
	const lc_cell *k = &sol->refined;
	const lc_camera *cam = &k->camera;
	sbuf b = { 0 };
	struct stat st;
	char created[32] = "";
	if (stat(s->last_result, &st) == 0) {
		struct tm tm;
		gmtime_r(&st.st_mtime, &tm);
		strftime(created, sizeof created, "%Y-%m-%dT%H:%M:%SZ", &tm);
	}
	sb_printf(&b, "{\"path\":");
	sb_json_str(&b, s->last_result);
	sb_printf(&b, ",\"written\":");
	sb_json_str(&b, created[0] ? created : NULL);
	sb_printf(&b, ",\"converged\":%s,\"rms_px\":", sol->converged ? "true" : "false");
	sb_json_num(&b, sol->rms_px);
	sb_printf(&b, ",\"samples\":%d,\"points\":%d", (int)sol->samples, (int)sol->points);
	const char *model = lc_camera_model_name(cam->model);
	sb_printf(&b, ",\"camera\":{\"model\":");
	sb_json_str(&b, model ? model : "paper");
	sb_printf(&b, ",\"image_size\":[%d,%d],\"fu\":", cam->width, cam->height);
	sb_json_num(&b, cam->fu);
	sb_printf(&b, ",\"fv\":");
	sb_json_num(&b, cam->fv);
	sb_printf(&b, ",\"skew\":");
	sb_json_num(&b, cam->skew);
	sb_printf(&b, ",\"u0\":");
	sb_json_num(&b, cam->u0);
	sb_printf(&b, ",\"v0\":");
	sb_json_num(&b, cam->v0);
	sb_printf(&b, ",\"k1\":");
	sb_json_num(&b, cam->k1);
	sb_printf(&b, ",\"k2\":");
	sb_json_num(&b, cam->k2);
	sb_printf(&b, ",\"p1\":");
	sb_json_num(&b, cam->p1);
	sb_printf(&b, ",\"p2\":");
	sb_json_num(&b, cam->p2);
	sb_printf(&b, ",\"k3\":");
	sb_json_num(&b, cam->k3);
	double zyx[3];
	lc_rot_to_zyx_deg(k->camera_in_base.R, zyx);
	sb_printf(&b, "},\"camera_in_base\":{\"zyx_deg\":");
	sb_json_vec(&b, zyx, 3);
	sb_printf(&b, ",\"t\":");
	sb_json_vec(&b, k->camera_in_base.t, 3);
	sb_printf(&b, "},\"laser_in_hand\":{\"a\":");
	sb_json_vec(&b, k->laser_a, 3);
	sb_printf(&b, "},\"working_planes\":[");
	for (int p = 0; p < k->n_planes; p++) {
		sb_printf(&b, "%s{\"a\":", p ? "," : "");
		sb_json_vec(&b, k->plane_a[p], 3);
		sb_printf(&b, "}");
	}
	sb_printf(&b, "]}");
	svc_reply_sb(c, "OK ", &b);
	sb_free(&b);
	free(sol);
}

static void cmd_calibrate(svc *s, client *c)
{
	if (s->stopping) {
		svc_reply(c, "ER shutting down");
		return;
	}
	if (s->worker_active) {
		pthread_mutex_lock(&s->mu);
		int paused = s->state == ST_PAUSED;
		pthread_mutex_unlock(&s->mu);
		svc_reply(c, "ER busy: a calibration is %s (lasercalctl status)", paused ? "paused" : "running");
		return;
	}
	if (svc_pick_result_path(s) < 0) {
		svc_reply(c, "ER %s: too many results in one second", s->results_dir);
		return;
	}
	if (!s->out && !(s->out = malloc(sizeof *s->out))) {
		svc_reply(c, "ER out of memory");
		return;
	}
	s->run_verify = 0;
	if (svc_start_worker(s, c) < 0)
		return;
	LC_LOG(LC_LOG_INFO, "calibration started (configuration %s)", s->cfg->path);
	sbuf b = { 0 };
	sb_printf(&b, "{\"state\":\"running\",\"result\":");
	sb_json_str(&b, s->run_result);
	sb_printf(&b, "}");
	svc_reply_sb(c, "OK ", &b);
	sb_free(&b);
}

/* The verify of the current result; the reply waits for its end (finish_run). */
static void cmd_verify(svc *s, client *c)
{
	if (s->stopping) {
		svc_reply(c, "ER shutting down");
		return;
	}
	if (s->worker_active) {
		svc_reply(c, "ER busy: a %s is running (lasercalctl status)", s->run_verify ? "verify" : "calibration");
		return;
	}
	if (!s->last_result[0]) {
		svc_reply(c, "ER no calibration to verify (run 'lasercalctl calibrate')");
		return;
	}
	lc_diag bad = { "" };
	if (svc_check_result_file(s->last_result, &bad) < 0) {
		svc_reply(c, "ER %s", bad.msg); /* the worker must not block on it where abort cannot reach */
		return;
	}
	if (!s->vout && !(s->vout = malloc(sizeof *s->vout))) {
		svc_reply(c, "ER out of memory");
		return;
	}
	snprintf(s->verify_result, sizeof s->verify_result, "%s", s->last_result);
	s->run_verify = 1;
	if (svc_start_worker(s, c) < 0)
		return;
	LC_LOG(LC_LOG_INFO, "verify started: %d poses against %s", s->cfg->verify.poses, s->verify_result);
	c->wait_run_end = 2; /* answered by svc_finish_run() */
}

void svc_verify_json(svc *s, sbuf *b)
{
	const lc_verify_outcome *v = &s->last_verify;
	const lc_verify_stats *st = &v->stats;
	sb_printf(b, "{\"outcome\":\"%s\",\"time\":", s->last_verify_outcome);
	sb_json_str(b, s->last_verify_time);
	sb_printf(b, ",\"drift\":%s,\"verdict\":", !strcmp(s->last_verify_outcome, "drift") ? "true" : "false");
	sb_json_str(b, v->verdict);
	sb_printf(b, ",\"rms_px\":");
	sb_json_num(b, st->points ? st->rms_px : NAN);
	sb_printf(b, ",\"max_px\":");
	sb_json_num(b, st->points ? st->max_px : NAN);
	sb_printf(b, ",\"rms_mm\":");
	sb_json_num(b, st->points ? st->rms_mm : NAN);
	sb_printf(b, ",\"max_mm\":");
	sb_json_num(b, st->points ? st->max_mm : NAN);
	sb_printf(b, ",\"points\":%zu,\"poses\":%zu,\"recorded\":%zu,\"drift_px\":", st->points,
		  v->run.poses_planned, v->run.poses_recorded);
	sb_json_num(b, v->limits.drift_px);
	sb_printf(b, ",\"drift_mm\":");
	sb_json_num(b, v->limits.drift_mm);
	sb_printf(b, ",\"result\":");
	sb_json_str(b, v->result_path);
	sb_printf(b, ",\"dataset\":");
	sb_json_str(b, v->run.dataset_dir[0] ? v->run.dataset_dir : NULL);
	sb_printf(b, ",\"report\":");
	sb_json_str(b, s->last_verify_report[0] ? s->last_verify_report : NULL);
	sb_printf(b, "}");
}

void svc_verify_reply(svc *s, client *c)
{
	if (strcmp(s->last_verify_outcome, "pass") && strcmp(s->last_verify_outcome, "drift")) {
		svc_reply(c, "ER verify %s: %s", s->last_verify_outcome, s->last_msg);
		return;
	}
	sbuf b = { 0 };
	svc_verify_json(s, &b);
	svc_reply_sb(c, "OK ", &b);
	sb_free(&b);
}

void svc_handle_line(svc *s, client *c, char *line, size_t len)
{
	const char *cmd;
	char *extra, why[96];
	int rc = lc_service_parse_command(line, len, &cmd, &extra, why, sizeof why);
	if (rc < 0) {
		svc_reply(c, "ER %s", why);
		return;
	}
	if (rc == 0)
		return; /* blank line */
	if (extra) {
		svc_reply(c, "ER '%s' takes no argument", cmd);
		return;
	}
	if (!strcmp(cmd, "status")) {
		sbuf b = { 0 };
		status_json(s, &b);
		svc_reply_sb(c, "OK ", &b);
		sb_free(&b);
	} else if (!strcmp(cmd, "calibrate")) {
		cmd_calibrate(s, c);
	} else if (!strcmp(cmd, "abort")) {
		if (!s->worker_active) {
			svc_reply(c, "ER not running");
			return;
		}
		LC_LOG(LC_LOG_INFO, "abort requested on the control socket");
		svc_request_abort(s);
		c->wait_run_end = 1; /* answered by svc_finish_run() */
	} else if (!strcmp(cmd, "continue")) {
		pthread_mutex_lock(&s->mu);
		int paused = s->state == ST_PAUSED && !s->abort_req, plane = s->paused_plane;
		if (paused) {
			s->continue_req = 1;
			pthread_cond_broadcast(&s->cv);
		}
		pthread_mutex_unlock(&s->mu);
		if (paused) {
			LC_LOG(LC_LOG_INFO, "continue: the working plane is in pose %d", plane);
			svc_reply(c, "OK {\"plane\":%d}", plane);
		} else {
			svc_reply(c, "ER not paused");
		}
	} else if (!strcmp(cmd, "result")) {
		cmd_result(s, c);
	} else if (!strcmp(cmd, "verify")) {
		cmd_verify(s, c);
	} else if (!strcmp(cmd, "help")) {
		svc_reply(c, "OK {\"commands\":[\"status\",\"calibrate\",\"abort\",\"continue\",\"result\",\"verify\","
			 "\"help\",\"quit\"]}");
	} else { /* quit */
		svc_reply(c, "OK {\"bye\":true}");
		c->eof = 1;
	}
}
