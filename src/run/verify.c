/* Verify: a few poses of the calibration plan recorded by the run loop, the
 * detected stripes compared with the stored calibration (issue 7). */
#include "lasercal/verify.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "lasercal/calibrate.h"
#include "lasercal/log.h"
#include "lasercal/model.h"
#include "lasercal/result.h"
#include "report/report_internal.h"

int lc_verify_plan(const lc_plan *full, const lc_verify_config *limits, lc_plane_change pc, lc_plan *out,
		   lc_diag *diag)
{
	int plane = limits->plane;
	if (plane < 0 && pc != LC_PLANE_CHANGE_STATIONS && full->n)
		plane = full->poses[full->n - 1].plane;
	size_t *cand = malloc((full->n ? full->n : 1) * sizeof *cand);
	if (!cand)
		return lc_fail(diag, LC_ENOMEM, "out of memory");
	size_t nc = 0;
	for (size_t i = 0; i < full->n; i++)
		if (plane < 0 || full->poses[i].plane == plane)
			cand[nc++] = i;
	if (nc == 0) {
		free(cand);
		return lc_fail(diag, LC_EINVAL, "key 'verify.plane': the plan has no pose on plane %d", plane);
	}
	/* Evenly spread over the candidates, first and last included: they
	 * span the plan's orientations and translations. */
	size_t n = (size_t)limits->poses < nc ? (size_t)limits->poses : nc;
	size_t *idx = malloc(n * sizeof *idx);
	if (!idx) {
		free(cand);
		return lc_fail(diag, LC_ENOMEM, "out of memory");
	}
	for (size_t k = 0; k < n; k++)
		idx[k] = cand[n == 1 ? 0 : (size_t)llround((double)k * (double)(nc - 1) / (double)(n - 1))];
	int rc = lc_plan_copy_poses(full, idx, n, out, diag);
	free(idx);
	free(cand);
	return rc;
}

/* Distance in the working plane between centre (u, v) back-projected through
 * cal and the stripe cal predicts for sample s; NaN when the ray misses. */
static double plane_distance_mm(const lc_cell *cal, const lc_sample *s, double u, double v)
{
	double X[3], p0[3], dir[3];
	if (lc_cell_backproject(cal, s->plane, u, v, X) < 0 ||
	    lc_stripe_line_base(cal, s->plane, s->hand.R, s->hand.t, p0, dir) < 0)
		return NAN;
	double w[3] = { X[0] - p0[0], X[1] - p0[1], X[2] - p0[2] };
	double c[3] = { w[1] * dir[2] - w[2] * dir[1], w[2] * dir[0] - w[0] * dir[2], w[0] * dir[1] - w[1] * dir[0] };
	return sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]);
}

int lc_verify_stats_compute(const lc_cell *cal, const lc_dataset *ds, lc_verify_stats *st, lc_diag *diag)
{
	memset(st, 0, sizeof *st);
	st->n_planes = cal->n_planes;
	for (size_t i = 0; i < ds->n_samples; i++)
		if (ds->samples[i].n_points && ds->samples[i].plane >= cal->n_planes)
			return lc_fail(diag, LC_EDATA, "%s/dataset.yaml: sample %zu: plane %d is not in the calibration (%d planes)",
				       ds->dir, i, ds->samples[i].plane, cal->n_planes);
	lc_report_residuals res;
	LC_TRY(lc_report_residuals_compute(cal, ds, &res, diag));
	double sum2_mm = 0;
	size_t n_mm = 0;
	for (size_t k = 0; k < res.n; k++) {
		double a = fabs(res.d[k]);
		if (a > st->max_px)
			st->max_px = a;
	}
	for (size_t i = 0; i < ds->n_samples; i++) {
		const lc_sample *s = &ds->samples[i];
		if (s->n_points)
			st->samples++;
		for (size_t k = 0; k < s->n_points; k++) {
			double e = plane_distance_mm(cal, s, s->points[2 * k], s->points[2 * k + 1]);
			if (!isfinite(e))
				continue;
			sum2_mm += e * e;
			n_mm++;
			if (e > st->max_mm)
				st->max_mm = e;
		}
	}
	st->points = res.n;
	st->missing = res.missing;
	st->rms_px = res.rms;
	st->rms_mm = n_mm ? sqrt(sum2_mm / (double)n_mm) : NAN;
	if (!n_mm)
		st->max_mm = NAN;
	if (!res.n)
		st->max_px = NAN;
	for (int p = 0; p < cal->n_planes && p < LC_MAX_PLANES; p++) {
		st->plane_rms_px[p] = res.plane_rms[p];
		st->plane_points[p] = res.plane_n[p];
	}
	lc_report_residuals_free(&res);
	return 0;
}

int lc_verify_judge(const lc_verify_stats *st, const lc_verify_config *limits, size_t planned, size_t recorded,
		    char *verdict, size_t len)
{
	if (2 * recorded < planned) {
		snprintf(verdict, len, "drift: only %zu of %zu poses showed a stripe", recorded, planned);
		return 1;
	}
	if (!st->points || 2 * st->missing > st->points + st->missing) {
		snprintf(verdict, len, "drift: %zu of %zu stripe centres lie where the calibration expects no stripe",
			 st->missing, st->points + st->missing);
		return 1;
	}
	if (!(st->rms_px <= limits->drift_px)) {
		snprintf(verdict, len, "drift: RMS residual %.3f px over the limit %.3f px (verify.drift_px)", st->rms_px,
			 limits->drift_px);
		return 1;
	}
	if (limits->drift_mm > 0 && !(st->rms_mm <= limits->drift_mm)) {
		snprintf(verdict, len, "drift: RMS positioning error %.3f mm over the limit %.3f mm (verify.drift_mm)",
			 st->rms_mm, limits->drift_mm);
		return 1;
	}
	if (limits->drift_mm > 0)
		snprintf(verdict, len, "pass: RMS residual %.3f px (limit %.3f), %.3f mm (limit %.3f)", st->rms_px,
			 limits->drift_px, st->rms_mm, limits->drift_mm);
	else
		snprintf(verdict, len, "pass: RMS residual %.3f px (limit %.3f)", st->rms_px, limits->drift_px);
	return 0;
}

static void yaml_num(FILE *f, const char *key, double v)
{
	if (isfinite(v))
		fprintf(f, "%s: %.6g\n", key, v);
	else
		fprintf(f, "%s: .nan\n", key);
}

int lc_verify_write(const char *path, const lc_verify_outcome *o, lc_diag *diag)
{
	char tmp[1300];
	snprintf(tmp, sizeof tmp, "%s.tmp", path);
	FILE *f = fopen(tmp, "w");
	if (!f)
		return lc_fail(diag, LC_EIO, "%s: cannot create: %s", tmp, strerror(errno));
	char stamp[32];
	lc_utc_stamp(stamp, sizeof stamp);
	const lc_verify_stats *s = &o->stats;
	fprintf(f, "lasercal_verify: 1\nsoftware: lasercald %s\ncreated: %s\n", LC_VERSION, stamp);
	fprintf(f, "outcome: %s\nverdict: \"%s\"\n", o->drift ? "drift" : "pass", o->verdict);
	fprintf(f, "result: \"%s\"\ndataset: \"%s\"\n", o->result_path, o->run.dataset_dir);
	fprintf(f, "poses: {planned: %zu, recorded: %zu, skipped: %zu}\n", o->run.poses_planned,
		o->run.poses_recorded, o->run.poses_skipped);
	fprintf(f, "limits: {drift_px: %.6g, drift_mm: %.6g}\n", o->limits.drift_px, o->limits.drift_mm);
	fprintf(f, "points: %zu\nmissing: %zu\n", s->points, s->missing);
	yaml_num(f, "rms_px", s->rms_px);
	yaml_num(f, "max_px", s->max_px);
	yaml_num(f, "rms_mm", s->rms_mm);
	yaml_num(f, "max_mm", s->max_mm);
	fprintf(f, "planes:\n");
	for (int p = 0; p < s->n_planes; p++)
		if (s->plane_points[p])
			fprintf(f, "  - {plane: %d, points: %zu, rms_px: %.6g}\n", p, s->plane_points[p],
				s->plane_rms_px[p]);
	int bad = ferror(f) || fflush(f) != 0 || fsync(fileno(f)) != 0;
	bad |= fclose(f) != 0;
	if (bad || rename(tmp, path) != 0) {
		int e = errno;
		unlink(tmp);
		return lc_fail(diag, LC_EIO, "%s: cannot write: %s", path, strerror(e));
	}
	return 0;
}

void lc_verify_print(FILE *f, const lc_verify_outcome *o)
{
	const lc_verify_stats *s = &o->stats;
	fprintf(f, "verify: %zu of %zu poses recorded, %zu skipped, %.1f s; dataset %s\n", o->run.poses_recorded,
		o->run.poses_planned, o->run.poses_skipped, o->run.seconds, o->run.dataset_dir);
	fprintf(f, "calibration: %s\n", o->result_path);
	fprintf(f, "residuals of %zu stripe centres (%zu outside the predicted stripes' image):\n", s->points,
		s->missing);
	fprintf(f, "  RMS %.3f px, max %.3f px; in the working plane RMS %.3f mm, max %.3f mm\n", s->rms_px,
		s->max_px, s->rms_mm, s->max_mm);
	for (int p = 0; p < s->n_planes; p++)
		if (s->plane_points[p])
			fprintf(f, "  plane %d: %zu centres, RMS %.3f px\n", p, s->plane_points[p], s->plane_rms_px[p]);
	fprintf(f, "%s\n", o->verdict);
}

int lc_verify_run(lc_config *cfg, const char *result_path, const char *dataset_root, const lc_run_hooks *hooks,
		  lc_verify_outcome *out, lc_diag *diag)
{
	memset(out, 0, sizeof *out);
	out->limits = cfg->verify;
	snprintf(out->result_path, sizeof out->result_path, "%s", result_path ? result_path : cfg->result_path);
	/* the check compares stripes with the calibration's (lc_verify_stats_compute) */
	if (cfg->nominal.laser == LC_LASER_POINT)
		return lc_fail(diag, LC_EINVAL, "%s: verify: not with a point laser (cell.laser: point) yet: its check "
			       "compares stripes", cfg->path);

	lc_solution *cal = calloc(1, sizeof *cal);
	if (!cal)
		return lc_fail(diag, LC_ENOMEM, "out of memory");
	lc_plan full = { 0 }, plan = { 0 };
	lc_dataset ds = { 0 };
	int rc = lc_result_read(out->result_path, cal, diag);
	if (rc < 0) {
		if (access(out->result_path, F_OK) < 0)
			rc = lc_fail(diag, LC_EDATA, "%s: no calibration to verify: %s", out->result_path,
				     strerror(errno));
		goto done;
	}
	const lc_camera *cc = &cal->refined.camera, *nc = &cfg->nominal.camera;
	if (cc->width != nc->width || cc->height != nc->height) {
		rc = lc_fail(diag, LC_EDATA, "%s: a calibration of %dx%d images, but the cell's camera gives %dx%d",
			     out->result_path, cc->width, cc->height, nc->width, nc->height);
		goto done;
	}
	/* The check's few poses come from the default shape: with plan.optimise
	 * the optimiser is not run again for them (any stripe in view checks
	 * the calibration); only when the default shape is refused is it run. */
	lc_diag dflt_why = { "" };
	if (!cfg->plan.optimise || lc_plan_build_default(cfg, &full, &dflt_why) < 0) {
		lc_plan_free(&full);
		rc = lc_plan_build(cfg, &full, diag);
	}
	if (rc < 0 || (rc = lc_verify_plan(&full, &cfg->verify, cfg->plane_change, &plan, diag)) < 0)
		goto done;
	for (size_t i = 0; i < plan.n; i++)
		if (plan.poses[i].plane >= cal->refined.n_planes) {
			rc = lc_fail(diag, LC_EDATA, "%s: the calibration has %d working planes, the check needs plane %d",
				     out->result_path, cal->refined.n_planes, plan.poses[i].plane);
			goto done;
		}

	lc_run_options opt;
	lc_run_options_default(&opt);
	opt.dataset_root = dataset_root;
	opt.plan = &plan;
	opt.record_only = 1;
	opt.write_report = 0;
	LC_LOG(LC_LOG_INFO, "verify: %zu poses against %s", plan.n, out->result_path);
	if ((rc = lc_run_calibration(cfg, &opt, hooks, &out->run, diag)) != 0)
		goto done;
	if ((rc = lc_dataset_load(out->run.dataset_dir, &ds, diag)) < 0)
		goto done;
	if ((rc = lc_verify_stats_compute(&cal->refined, &ds, &out->stats, diag)) < 0)
		goto done;
	out->drift = lc_verify_judge(&out->stats, &out->limits, out->run.poses_planned, out->run.poses_recorded,
				     out->verdict, sizeof out->verdict);
	snprintf(out->report_path, sizeof out->report_path, "%s/" LC_VERIFY_FILE, out->run.dataset_dir);
	lc_diag why = { "" };
	if (lc_verify_write(out->report_path, out, &why) < 0) {
		LC_LOG(LC_LOG_WARN, "verify: %s", why.msg);
		out->report_path[0] = 0;
	}
done:
	lc_dataset_free(&ds);
	lc_plan_free(&plan);
	lc_plan_free(&full);
	free(cal);
	return rc;
}
