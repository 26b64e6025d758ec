/* A run has ended: the main thread records its outcome for status, moves
 * results/current.yaml on, and answers the clients that waited for the end. */
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <string.h>

#include "lasercal/log.h"
#include "service/service_internal.h"

/* The worker's verify has ended: keep its figures for status; the state. */
static int record_verify(svc *s, int rc)
{
	lc_verify_outcome *v = s->vout;
	s->have_last_verify = 1;
	s->last_verify = *v;
	s->last_verify.run.sol = (lc_solution){ 0 }; /* not used */
	lc_utc_stamp(s->last_verify_time, sizeof s->last_verify_time);
	snprintf(s->last_verify_report, sizeof s->last_verify_report, "%s", v->report_path);
	s->last_rms = v->stats.points ? v->stats.rms_px : NAN;
	const char *outcome = rc == 0 ? (v->drift ? "drift" : "pass") : rc == LC_EABORTED ? "aborted" : "failed";
	snprintf(s->last_verify_outcome, sizeof s->last_verify_outcome, "%s", outcome);
	snprintf(s->last_outcome, sizeof s->last_outcome, "%s", outcome);
	if (rc == 0) {
		snprintf(s->last_msg, sizeof s->last_msg, "%s", v->verdict);
		LC_LOG(rc == 0 && !v->drift ? LC_LOG_INFO : LC_LOG_WARN, "verify of %s: %s (dataset %s)", v->result_path,
		       v->verdict, v->run.dataset_dir);
		return ST_IDLE;
	}
	snprintf(s->last_msg, sizeof s->last_msg, "%s", s->run_diag.msg);
	snprintf(s->last_verify.verdict, sizeof s->last_verify.verdict, "%s: %.240s", outcome, s->run_diag.msg);
	LC_LOG(rc == LC_EABORTED ? LC_LOG_INFO : LC_LOG_ERR, "verify %s: %s", outcome, s->run_diag.msg);
	return rc == LC_EABORTED ? ST_IDLE : ST_ERROR;
}

/* The worker has ended: record the outcome, answer the abort requests. */
void svc_finish_run(svc *s)
{
	pthread_join(s->worker, NULL);
	s->worker_active = 0;
	lc_run_outcome *o = s->run_verify ? &s->vout->run : s->out;
	int rc = s->run_rc;
	s->have_last_run = 1;
	snprintf(s->last_kind, sizeof s->last_kind, "%s", s->run_verify ? "verify" : "calibrate");
	snprintf(s->last_dataset, sizeof s->last_dataset, "%s", o->dataset_dir);
	s->last_recorded = o->poses_recorded;
	s->last_seconds = o->seconds;
	s->last_rms = o->solved ? o->sol.rms_px : NAN;
	int st;
	if (s->run_verify) {
		st = record_verify(s, rc);
	} else if (rc == 0) {
		snprintf(s->last_outcome, sizeof s->last_outcome, "converged");
		snprintf(s->last_msg, sizeof s->last_msg, "result %.490s", o->result_path);
		svc_link_dataset(s, o->result_path, o->dataset_dir);
		svc_set_current(s, o->result_path);
		st = ST_IDLE;
		LC_LOG(LC_LOG_INFO, "calibration converged: rms %.3f px, %zu poses; result %s (current), dataset %s",
		       s->last_rms, o->poses_recorded, o->result_path, o->dataset_dir);
	} else if (rc == LC_EABORTED) {
		snprintf(s->last_outcome, sizeof s->last_outcome, "aborted");
		snprintf(s->last_msg, sizeof s->last_msg, "%s", s->run_diag.msg);
		st = ST_IDLE;
		LC_LOG(LC_LOG_INFO, "calibration aborted (%s); the dataset recorded so far is kept in %s",
		       s->run_diag.msg, o->dataset_dir[0] ? o->dataset_dir : "(none)");
	} else {
		snprintf(s->last_outcome, sizeof s->last_outcome, "failed");
		snprintf(s->last_msg, sizeof s->last_msg, "%s", s->run_diag.msg);
		st = ST_ERROR;
		LC_LOG(LC_LOG_ERR, "calibration failed: %s", s->run_diag.msg);
		if (o->dataset_dir[0])
			LC_LOG(LC_LOG_ERR, "the dataset recorded so far is kept in %s (lasercald --solve %s)",
			       o->dataset_dir, o->dataset_dir);
	}
	pthread_mutex_lock(&s->mu);
	s->state = st;
	s->have_prog = 0;
	s->worker_done = 0;
	pthread_mutex_unlock(&s->mu);
	for (int i = 0; i < MAX_CLIENTS; i++) {
		client *c = s->clients[i];
		if (!c || !c->wait_run_end)
			continue;
		int verify_waiter = c->wait_run_end == 2;
		c->wait_run_end = 0;
		sbuf b = { 0 };
		if (verify_waiter) {
			svc_verify_reply(s, c);
		} else {
			svc_last_run_json(s, &b);
			svc_reply_sb(c, "OK ", &b);
		}
		sb_free(&b);
		svc_client_feed_pending(s, c);
	}
	if (s->reload_pending && !s->stopping)
		svc_reload_config(s);
	svc_apply_retention(s);
}
