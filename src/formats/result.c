/* Result file, version 1 (contract: doc/formats.md): atomic writer, reader, summary. */
#include "lasercal/result.h"

#include <errno.h>
#include <fcntl.h>
#include <libgen.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "lasercal/log.h"
#include "lasercal/model.h"
#include "lasercal/yaml_util.h"

/* ---------------------------------------------------------------- writer */

static void put_num(FILE *f, int ind, const char *key, double v)
{
	char b[LC_YAML_NUM_MAX];
	fprintf(f, "%*s%s: %s\n", ind, "", key, lc_yaml_fmt_double(b, v));
}

static void put_vec(FILE *f, int ind, const char *key, const double *v, size_t n)
{
	fprintf(f, "%*s%s: ", ind, "", key);
	lc_yaml_put_doubles(f, v, n);
	fputc('\n', f);
}

static void put_camera(FILE *f, int ind, const lc_camera *c)
{
	fprintf(f, "%*simage_size: [%d, %d]\n", ind, "", c->width, c->height);
	put_num(f, ind, "fu", c->fu);
	put_num(f, ind, "fv", c->fv);
	put_num(f, ind, "skew", c->skew);
	put_num(f, ind, "u0", c->u0);
	put_num(f, ind, "v0", c->v0);
	put_num(f, ind, "k1", c->k1);
	put_num(f, ind, "k2", c->k2);
	put_num(f, ind, "p1", c->p1);
	put_num(f, ind, "p2", c->p2);
	/* extension (doc/formats.md): the lens model; k3 only for opencv */
	const char *model = lc_camera_model_name(c->model);
	fprintf(f, "%*smodel: %s\n", ind, "", model ? model : "paper");
	if (c->model == LC_CAMERA_OPENCV)
		put_num(f, ind, "k3", c->k3);
}

static void put_planes(FILE *f, int ind, int n, const double (*a)[3])
{
	if (n <= 0) {
		fprintf(f, "%*sworking_planes: []\n", ind, "");
		return;
	}
	fprintf(f, "%*sworking_planes:\n", ind, "");
	for (int i = 0; i < n; i++) {
		fprintf(f, "%*s  - a: ", ind, "");
		lc_yaml_put_doubles(f, a[i], 3);
		fputc('\n', f);
	}
}

/* camera, camera_in_base, laser_in_hand, working_planes of one cell. */
/* laser: the result's kind (the closed form's cell may be empty). */
static void put_cell(FILE *f, int ind, const lc_cell *c, int laser)
{
	double zyx[3];
	lc_rot_to_zyx_deg(c->camera_in_base.R, zyx);
	fprintf(f, "%*scamera:\n", ind, "");
	put_camera(f, ind + 2, &c->camera);
	fprintf(f, "%*scamera_in_base:\n", ind, "");
	put_vec(f, ind + 2, "R", c->camera_in_base.R, 9);
	put_vec(f, ind + 2, "t", c->camera_in_base.t, 3);
	put_vec(f, ind + 2, "zyx_deg", zyx, 3);
	fprintf(f, "%*slaser_in_hand:\n", ind, "");
	if (laser == LC_LASER_POINT) { /* the ray (doc/formats.md) */
		put_vec(f, ind + 2, "point", c->laser_point, 3);
		put_vec(f, ind + 2, "direction", c->laser_dir, 3);
	} else {
		put_vec(f, ind + 2, "a", c->laser_a, 3);
	}
	put_planes(f, ind, c->n_planes, (const double (*)[3])c->plane_a);
}

static void put_sigma(FILE *f, int n_planes, int laser, int opencv, const lc_cell_sigma *s)
{
	fputs("sigma:\n  camera:\n", f);
	put_num(f, 4, "fu", s->fu);
	put_num(f, 4, "fv", s->fv);
	put_num(f, 4, "skew", s->skew);
	put_num(f, 4, "u0", s->u0);
	put_num(f, 4, "v0", s->v0);
	put_num(f, 4, "k1", s->k1);
	put_num(f, 4, "k2", s->k2);
	put_num(f, 4, "p1", s->p1);
	put_num(f, 4, "p2", s->p2);
	if (opencv)
		put_num(f, 4, "k3", s->k3);
	fputs("  camera_in_base:\n", f);
	put_vec(f, 4, "zyx_deg", s->camera_zyx_deg, 3);
	put_vec(f, 4, "t", s->camera_t, 3);
	fputs("  laser_in_hand:\n", f);
	if (laser == LC_LASER_POINT) {
		put_vec(f, 4, "point", s->laser_point, 3);
		put_vec(f, 4, "direction", s->laser_dir, 3);
	} else {
		put_vec(f, 4, "a", s->laser_a, 3);
	}
	put_planes(f, 2, n_planes, (const double (*)[3])s->plane_a);
	/* extension (doc/formats.md): predicted 1-sigma positioning error per plane */
	put_vec(f, 2, "positioning_mm", s->positioning_mm, (size_t)n_planes);
}

/* extension (doc/formats.md): the samples left out of the estimate */
static void put_rejected(FILE *f, const lc_solution *sol)
{
	size_t n = sol->n_rejected < LC_MAX_REJECTED ? sol->n_rejected : LC_MAX_REJECTED;
	if (n == 0) {
		fputs("  rejected: []\n", f);
		return;
	}
	fputs("  rejected:\n", f);
	for (size_t i = 0; i < n; i++) {
		const lc_rejected_sample *r = &sol->rejected[i];
		char reason[sizeof r->reason + 1], b[LC_YAML_NUM_MAX];
		snprintf(reason, sizeof reason, "%.*s", (int)sizeof r->reason, r->reason);
		fprintf(f, "    - {sample: %d, reason: ", r->sample);
		lc_yaml_put_string(f, reason);
		fprintf(f, ", rms_px: %s}\n", lc_yaml_fmt_double(b, r->rms_px));
	}
	if (sol->n_rejected > n)
		fprintf(f, "  rejected_count: %zu   # the list holds the first %zu\n", sol->n_rejected, n);
}

static void put_result(FILE *f, const lc_solution *sol)
{
	char created[32];
	time_t now = time(NULL);
	struct tm tm;
	gmtime_r(&now, &tm);
	strftime(created, sizeof created, "%Y-%m-%dT%H:%M:%SZ", &tm);

	fprintf(f, "lasercal_result: 1\nsoftware: lasercald %s\ncreated: %s\n", LC_VERSION, created);
	if (sol->refined.laser == LC_LASER_POINT)
		fputs("laser: point\n", f); /* absent: line (doc/formats.md) */
	put_cell(f, 0, &sol->refined, sol->refined.laser);
	int np = sol->refined.n_planes;
	if (np < 0)
		np = 0;
	if (np > LC_MAX_PLANES)
		np = LC_MAX_PLANES;
	put_sigma(f, np, sol->refined.laser, sol->refined.camera.model == LC_CAMERA_OPENCV, &sol->sigma);
	fprintf(f, "fit:\n  converged: %s\n", sol->converged ? "true" : "false");
	put_num(f, 2, "rms_px", sol->rms_px);
	fprintf(f, "  samples: %zu\n  points: %zu\n", sol->samples, sol->points);
	/* extensions (doc/formats.md): how the fit was reached */
	char start[sizeof sol->start + 1];
	snprintf(start, sizeof start, "%.*s", (int)sizeof sol->start, sol->start);
	fputs("  start: ", f);
	lc_yaml_put_string(f, start);
	fprintf(f, "\n  starts_tried: %d\n  iterations: %d\n", sol->starts_tried, sol->iterations);
	put_num(f, 2, "cost", sol->cost);
	put_num(f, 2, "seconds", sol->seconds);
	/* extensions (doc/formats.md): which estimator produced the result */
	if (sol->estimator[0]) {
		char est[sizeof sol->estimator + 1];
		snprintf(est, sizeof est, "%.*s", (int)sizeof sol->estimator, sol->estimator);
		fputs("  estimator: ", f);
		lc_yaml_put_string(f, est);
		fputc('\n', f);
		const double hs[2] = { sol->hand_sigma_mm, sol->hand_sigma_deg };
		put_vec(f, 2, "hand_sigma", hs, 2);
		put_num(f, 2, "pixel_sigma", sol->pixel_sigma);
		if (!isnan(sol->pixel_sigma))
			fprintf(f, "  pixel_sigma_source: %s\n",
				sol->pixel_sigma_estimated == 2 ? "detector" : sol->pixel_sigma_estimated ? "data" : "given");
		fprintf(f, "  robust_loss: %s\n", sol->robust_loss ? "cauchy" : "none");
		static const char *const src[3] = { "none", "configured", "estimated" };
		fprintf(f, "  hand_sigma_source: %s\n", src[sol->hand_sigma_source >= 0 && sol->hand_sigma_source <= 2 ?
								  sol->hand_sigma_source : 0]);
		if (!isnan(sol->hand_sigma_est_mm)) {
			const double he[2] = { sol->hand_sigma_est_mm, sol->hand_sigma_est_deg };
			put_vec(f, 2, "hand_sigma_estimated", he, 2);
		}
	}
	fprintf(f, "  points_trimmed: %zu\n", sol->points_trimmed);
	put_rejected(f, sol);
	if (!sol->converged && sol->failure[0]) {
		char why[sizeof sol->failure + 1];
		snprintf(why, sizeof why, "%.*s", (int)sizeof sol->failure, sol->failure);
		fputs("  failure: ", f);
		lc_yaml_put_string(f, why);
		fputc('\n', f);
	}
	fputs("closed_form:\n", f);
	put_cell(f, 2, &sol->closed_form, sol->refined.laser);
}

static int fsync_dir_of(const char *path)
{
	char *copy = strdup(path);
	if (!copy)
		return -1;
	int fd = open(dirname(copy), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
	free(copy);
	if (fd < 0)
		return -1;
	int rc = fsync(fd);
	close(fd);
	return rc;
}

int lc_result_write(const char *path, const lc_solution *sol, int keep_prev, lc_diag *diag)
{
	if (!path || !*path || !sol)
		return lc_fail(diag, LC_EINVAL, "result: no path or solution");
	if (sol->refined.n_planes < 0 || sol->refined.n_planes > LC_MAX_PLANES ||
	    sol->closed_form.n_planes < 0 || sol->closed_form.n_planes > LC_MAX_PLANES)
		return lc_fail(diag, LC_EINVAL, "%s: bad number of working planes %d", path,
			       sol->refined.n_planes);
	size_t len = strlen(path);
	char *tmp = malloc(len + 8), *prev = malloc(len + 8);
	if (!tmp || !prev) {
		free(tmp);
		free(prev);
		return lc_fail(diag, LC_ENOMEM, "out of memory");
	}
	snprintf(tmp, len + 8, "%s.tmp", path);
	snprintf(prev, len + 8, "%s.prev", path);

	int rc = 0, fd = open(tmp, O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
	FILE *f = fd < 0 ? NULL : fdopen(fd, "w");
	if (!f) {
		rc = lc_fail(diag, LC_EIO, "%s: cannot create %s: %s", path, tmp, strerror(errno));
		if (fd >= 0) {
			close(fd);
			unlink(tmp);
		}
		goto out;
	}
	put_result(f, sol);
	int bad = ferror(f) || fflush(f) != 0 || fsync(fileno(f)) != 0;
	int e = errno;
	if (fclose(f) != 0 && !bad) {
		bad = 1;
		e = errno;
	}
	if (bad) {
		rc = lc_fail(diag, LC_EIO, "%s: writing %s failed: %s", path, tmp, strerror(e ? e : EIO));
		unlink(tmp);
		goto out;
	}
	if (keep_prev && access(path, F_OK) == 0) {
		/* A hard link keeps PATH in place until the rename replaces it; rename
		 * is the fallback on filesystems without hard links. */
		if (unlink(prev) != 0 && errno != ENOENT) {
			rc = lc_fail(diag, LC_EIO, "%s: cannot remove %s: %s", path, prev, strerror(errno));
			unlink(tmp);
			goto out;
		}
		if (link(path, prev) != 0 && rename(path, prev) != 0) {
			rc = lc_fail(diag, LC_EIO, "%s: cannot keep the previous result as %s: %s", path,
				     prev, strerror(errno));
			unlink(tmp);
			goto out;
		}
	}
	if (rename(tmp, path) != 0) {
		rc = lc_fail(diag, LC_EIO, "%s: cannot rename %s into place: %s", path, tmp,
			     strerror(errno));
		unlink(tmp);
		goto out;
	}
	if (fsync_dir_of(path) != 0)
		LC_LOG(LC_LOG_WARN, "%s: fsync of the directory failed: %s", path, strerror(errno));
out:
	free(tmp);
	free(prev);
	return rc;
}

int lc_result_unconverged_path(const char *path, char *out, size_t size)
{
	size_t len = strlen(path), base = len;
	const char *ext = "";
	if (len > 5 && strcmp(path + len - 5, ".yaml") == 0)
		base = len - 5, ext = ".yaml";
	else if (len > 4 && strcmp(path + len - 4, ".yml") == 0)
		base = len - 4, ext = ".yml";
	int n = snprintf(out, size, "%.*s.unconverged%s", (int)base, path, ext);
	return n < 0 || (size_t)n >= size ? LC_EINVAL : 0;
}

/* ---------------------------------------------------------------- reader */

typedef struct reader {
	lc_yaml_doc doc;
	lc_diag *diag;
	int laser;  /* the file's `laser` (LC_LASER_LINE when absent) */
} reader;

/* The value of `key` in map; missing -> error naming the dotted path. */
static int need(reader *r, yaml_node_t *map, const char *path, const char *key, yaml_node_t **out)
{
	*out = lc_yaml_map_get(&r->doc, map, key);
	if (*out)
		return 0;
	return lc_yaml_fail(&r->doc, map, NULL, r->diag, "missing key '%s%s%s'", path,
			    *path ? "." : "", key);
}

static int need_map(reader *r, yaml_node_t *map, const char *path, const char *key,
		    yaml_node_t **out)
{
	char ctx[128];
	LC_TRY(need(r, map, path, key, out));
	snprintf(ctx, sizeof ctx, "key '%s%s%s'", path, *path ? "." : "", key);
	return lc_yaml_check_map(&r->doc, *out, ctx, r->diag);
}

static int get_num(reader *r, yaml_node_t *map, const char *path, const char *key, int flags,
		   double *out)
{
	yaml_node_t *n;
	char ctx[128];
	LC_TRY(need(r, map, path, key, &n));
	snprintf(ctx, sizeof ctx, "key '%s.%s'", path, key);
	return lc_yaml_get_double(&r->doc, n, ctx, flags, out, r->diag);
}

static int get_vec(reader *r, yaml_node_t *map, const char *path, const char *key, int flags,
		   double *out, size_t count)
{
	yaml_node_t *n;
	char ctx[128];
	LC_TRY(need(r, map, path, key, &n));
	snprintf(ctx, sizeof ctx, "key '%s.%s'", path, key);
	return lc_yaml_get_doubles(&r->doc, n, ctx, flags, out, count, r->diag);
}

static int get_int(reader *r, yaml_node_t *map, const char *path, const char *key, int *out)
{
	yaml_node_t *n;
	char ctx[128];
	LC_TRY(need(r, map, path, key, &n));
	snprintf(ctx, sizeof ctx, "key '%s.%s'", path, key);
	return lc_yaml_get_int(&r->doc, n, ctx, out, r->diag);
}

static int get_count(reader *r, yaml_node_t *map, const char *path, const char *key, size_t *out)
{
	int v;
	LC_TRY(get_int(r, map, path, key, &v));
	if (v < 0)
		return lc_yaml_fail(&r->doc, lc_yaml_map_get(&r->doc, map, key), NULL, r->diag,
				    "key '%s.%s': %d is negative", path, key, v);
	*out = (size_t)v;
	return 0;
}

/* The nine camera numbers, shared by camera and sigma.camera. */
static int read_camera_numbers(reader *r, yaml_node_t *m, const char *path, int flags,
			       double *v[9])
{
	static const char *const keys[9] = { "fu", "fv", "skew", "u0", "v0", "k1", "k2", "p1", "p2" };
	for (int i = 0; i < 9; i++)
		LC_TRY(get_num(r, m, path, keys[i], flags, v[i]));
	return 0;
}

/* The extension camera.model (absent: the paper's, as results before it) and
 * the opencv model's k3. */
static int read_camera_model(reader *r, yaml_node_t *m, const char *path, lc_camera *c)
{
	yaml_node_t *n = lc_yaml_map_get(&r->doc, m, "model");
	c->model = LC_CAMERA_PAPER;
	c->k3 = 0;
	if (!n)
		return 0;
	char ctx[128];
	const char *name;
	snprintf(ctx, sizeof ctx, "key '%s.model'", path);
	LC_TRY(lc_yaml_get_string(&r->doc, n, ctx, &name, r->diag));
	int model = lc_camera_model_from_name(name);
	if (model < 0)
		return lc_yaml_fail(&r->doc, n, ctx, r->diag, "'%s' is not a camera model (paper or opencv)",
				    name);
	c->model = model;
	if (model == LC_CAMERA_OPENCV) {
		LC_TRY(get_num(r, m, path, "k3", LC_YAML_FINITE, &c->k3));
		if (c->skew != 0)
			return lc_yaml_fail(&r->doc, n, ctx, r->diag,
					    "the opencv model has no skew, but %s.skew is %g", path, c->skew);
	}
	return 0;
}

static int read_planes(reader *r, yaml_node_t *parent, const char *path, int flags, int *n_out,
		       double (*a)[3])
{
	yaml_node_t *n;
	char key[128], ctx[160];
	LC_TRY(need(r, parent, path, "working_planes", &n));
	snprintf(key, sizeof key, "%s%sworking_planes", path, *path ? "." : "");
	if (n->type != YAML_SEQUENCE_NODE)
		return lc_yaml_fail(&r->doc, n, NULL, r->diag, "key '%s': expected a list, got %s", key,
				    lc_yaml_kind(n));
	size_t np = lc_yaml_seq_len(n);
	if (np > LC_MAX_PLANES)
		return lc_yaml_fail(&r->doc, n, NULL, r->diag, "key '%s': %zu planes, at most %d", key, np,
				    LC_MAX_PLANES);
	for (size_t i = 0; i < np; i++) {
		yaml_node_t *item = lc_yaml_seq_at(&r->doc, n, i);
		snprintf(ctx, sizeof ctx, "key '%s[%zu]'", key, i);
		LC_TRY(lc_yaml_check_map(&r->doc, item, ctx, r->diag));
		snprintf(ctx, sizeof ctx, "%s[%zu]", key, i);
		LC_TRY(get_vec(r, item, ctx, "a", flags, a[i], 3));
	}
	*n_out = (int)np;
	return 0;
}

/* camera, camera_in_base, laser_in_hand, working_planes under parent. */
static int read_cell(reader *r, yaml_node_t *parent, const char *path, lc_cell *c)
{
	yaml_node_t *m, *n;
	char p[96], ctx[128];
	snprintf(p, sizeof p, "%s%scamera", path, *path ? "." : "");
	LC_TRY(need_map(r, parent, path, "camera", &m));
	LC_TRY(need(r, m, p, "image_size", &n));
	snprintf(ctx, sizeof ctx, "key '%s.image_size'", p);
	if (n->type != YAML_SEQUENCE_NODE || lc_yaml_seq_len(n) != 2)
		return lc_yaml_fail(&r->doc, n, ctx, r->diag, "expected [width, height], got %s",
				    lc_yaml_kind(n));
	LC_TRY(lc_yaml_get_int(&r->doc, lc_yaml_seq_at(&r->doc, n, 0), ctx, &c->camera.width, r->diag));
	LC_TRY(lc_yaml_get_int(&r->doc, lc_yaml_seq_at(&r->doc, n, 1), ctx, &c->camera.height, r->diag));
	double *cam[9] = { &c->camera.fu, &c->camera.fv, &c->camera.skew, &c->camera.u0, &c->camera.v0,
			   &c->camera.k1, &c->camera.k2, &c->camera.p1, &c->camera.p2 };
	LC_TRY(read_camera_numbers(r, m, p, LC_YAML_FINITE, cam));
	LC_TRY(read_camera_model(r, m, p, &c->camera));

	snprintf(p, sizeof p, "%s%scamera_in_base", path, *path ? "." : "");
	LC_TRY(need_map(r, parent, path, "camera_in_base", &m));
	LC_TRY(get_vec(r, m, p, "R", LC_YAML_FINITE, c->camera_in_base.R, 9));
	const double *R = c->camera_in_base.R;
	double det = R[0] * (R[4] * R[8] - R[5] * R[7]) - R[1] * (R[3] * R[8] - R[5] * R[6]) +
		     R[2] * (R[3] * R[7] - R[4] * R[6]);
	double orth = lc_rot_orthonormality_error(R);
	/* only the refined pose must be a rotation: an initial estimate is
	 * recorded as the solver found it */
	if (!*path && (orth > 1e-6 || det < 0))
		return lc_yaml_fail(&r->doc, lc_yaml_map_get(&r->doc, m, "R"), NULL, r->diag,
				    "key '%s.R': not a rotation (|R R^T - I| = %.3g, det = %.6f)", p,
				    orth, det);
	LC_TRY(get_vec(r, m, p, "t", LC_YAML_FINITE, c->camera_in_base.t, 3));
	/* zyx_deg is derived from R for people; R is what is read. */

	snprintf(p, sizeof p, "%s%slaser_in_hand", path, *path ? "." : "");
	LC_TRY(need_map(r, parent, path, "laser_in_hand", &m));
	if (r->laser == LC_LASER_POINT) {
		c->laser = LC_LASER_POINT;
		LC_TRY(get_vec(r, m, p, "point", LC_YAML_FINITE, c->laser_point, 3));
		LC_TRY(get_vec(r, m, p, "direction", LC_YAML_FINITE, c->laser_dir, 3));
		if (lc_point_ray_normalize(c->laser_point, c->laser_dir) < 0 && !*path)
			return lc_yaml_fail(&r->doc, lc_yaml_map_get(&r->doc, m, "direction"), NULL, r->diag,
					    "key '%s.direction': the zero vector", p);
	} else {
		LC_TRY(get_vec(r, m, p, "a", LC_YAML_FINITE, c->laser_a, 3));
	}

	return read_planes(r, parent, path, LC_YAML_FINITE, &c->n_planes, c->plane_a);
}

static int read_sigma(reader *r, yaml_node_t *m, lc_cell_sigma *s)
{
	yaml_node_t *n;
	double *cam[9] = { &s->fu, &s->fv, &s->skew, &s->u0, &s->v0, &s->k1, &s->k2, &s->p1, &s->p2 };
	LC_TRY(need_map(r, m, "sigma", "camera", &n));
	LC_TRY(read_camera_numbers(r, n, "sigma.camera", LC_YAML_ALLOW_NAN, cam));
	s->k3 = NAN; /* written for the opencv model only */
	if (lc_yaml_map_get(&r->doc, n, "k3"))
		LC_TRY(get_num(r, n, "sigma.camera", "k3", LC_YAML_ALLOW_NAN, &s->k3));
	LC_TRY(need_map(r, m, "sigma", "camera_in_base", &n));
	LC_TRY(get_vec(r, n, "sigma.camera_in_base", "zyx_deg", LC_YAML_ALLOW_NAN, s->camera_zyx_deg, 3));
	LC_TRY(get_vec(r, n, "sigma.camera_in_base", "t", LC_YAML_ALLOW_NAN, s->camera_t, 3));
	LC_TRY(need_map(r, m, "sigma", "laser_in_hand", &n));
	if (r->laser == LC_LASER_POINT) {
		LC_TRY(get_vec(r, n, "sigma.laser_in_hand", "point", LC_YAML_ALLOW_NAN, s->laser_point, 3));
		LC_TRY(get_vec(r, n, "sigma.laser_in_hand", "direction", LC_YAML_ALLOW_NAN, s->laser_dir, 3));
	} else {
		LC_TRY(get_vec(r, n, "sigma.laser_in_hand", "a", LC_YAML_ALLOW_NAN, s->laser_a, 3));
	}
	int np;
	LC_TRY(read_planes(r, m, "sigma", LC_YAML_ALLOW_NAN, &np, s->plane_a));
	/* extension: optional, one number per plane */
	if (lc_yaml_map_get(&r->doc, m, "positioning_mm"))
		LC_TRY(get_vec(r, m, "sigma", "positioning_mm", LC_YAML_ALLOW_NAN, s->positioning_mm, (size_t)np));
	return 0;
}

/* fit.rejected: a list of {sample, reason, rms_px}. */
static int read_rejected(reader *r, yaml_node_t *n, lc_solution *sol)
{
	if (n->type != YAML_SEQUENCE_NODE)
		return lc_yaml_fail(&r->doc, n, "key 'fit.rejected'", r->diag, "expected a list, got %s", lc_yaml_kind(n));
	size_t len = lc_yaml_seq_len(n);
	for (size_t i = 0; i < len; i++) {
		yaml_node_t *item = lc_yaml_seq_at(&r->doc, n, i), *v;
		char ctx[64];
		snprintf(ctx, sizeof ctx, "key 'fit.rejected[%zu]'", i);
		LC_TRY(lc_yaml_check_map(&r->doc, item, ctx, r->diag));
		snprintf(ctx, sizeof ctx, "fit.rejected[%zu]", i);
		lc_rejected_sample x;
		memset(&x, 0, sizeof x);
		LC_TRY(get_int(r, item, ctx, "sample", &x.sample));
		if (x.sample < 0)
			return lc_yaml_fail(&r->doc, lc_yaml_map_get(&r->doc, item, "sample"), NULL, r->diag,
					    "key '%s.sample': %d is negative", ctx, x.sample);
		if ((v = lc_yaml_map_get(&r->doc, item, "reason"))) {
			const char *st;
			char c2[80];
			snprintf(c2, sizeof c2, "key '%s.reason'", ctx);
			LC_TRY(lc_yaml_get_string(&r->doc, v, c2, &st, r->diag));
			snprintf(x.reason, sizeof x.reason, "%s", st);
		}
		x.rms_px = NAN;
		if (lc_yaml_map_get(&r->doc, item, "rms_px"))
			LC_TRY(get_num(r, item, ctx, "rms_px", LC_YAML_ALLOW_NAN, &x.rms_px));
		x.direction = -1;
		if (sol->n_rejected < LC_MAX_REJECTED)
			sol->rejected[sol->n_rejected] = x;
		sol->n_rejected++;
	}
	return 0;
}

static int read_fit(reader *r, yaml_node_t *m, lc_solution *sol)
{
	yaml_node_t *n;
	LC_TRY(need(r, m, "fit", "converged", &n));
	LC_TRY(lc_yaml_get_bool(&r->doc, n, "key 'fit.converged'", &sol->converged, r->diag));
	LC_TRY(get_num(r, m, "fit", "rms_px", LC_YAML_ALLOW_NAN, &sol->rms_px));
	LC_TRY(get_count(r, m, "fit", "samples", &sol->samples));
	LC_TRY(get_count(r, m, "fit", "points", &sol->points));
	/* extensions: optional */
	if ((n = lc_yaml_map_get(&r->doc, m, "start"))) {
		const char *st;
		LC_TRY(lc_yaml_get_string(&r->doc, n, "key 'fit.start'", &st, r->diag));
		snprintf(sol->start, sizeof sol->start, "%s", st);
	}
	if (lc_yaml_map_get(&r->doc, m, "starts_tried"))
		LC_TRY(get_int(r, m, "fit", "starts_tried", &sol->starts_tried));
	if (lc_yaml_map_get(&r->doc, m, "iterations"))
		LC_TRY(get_int(r, m, "fit", "iterations", &sol->iterations));
	if (lc_yaml_map_get(&r->doc, m, "cost"))
		LC_TRY(get_num(r, m, "fit", "cost", LC_YAML_ALLOW_NAN, &sol->cost));
	if (lc_yaml_map_get(&r->doc, m, "seconds"))
		LC_TRY(get_num(r, m, "fit", "seconds", LC_YAML_ALLOW_NAN, &sol->seconds));
	sol->pixel_sigma = NAN;
	if ((n = lc_yaml_map_get(&r->doc, m, "estimator"))) {
		const char *st;
		LC_TRY(lc_yaml_get_string(&r->doc, n, "key 'fit.estimator'", &st, r->diag));
		snprintf(sol->estimator, sizeof sol->estimator, "%s", st);
	}
	if (lc_yaml_map_get(&r->doc, m, "hand_sigma")) {
		double hs[2];
		LC_TRY(get_vec(r, m, "fit", "hand_sigma", LC_YAML_FINITE, hs, 2));
		sol->hand_sigma_mm = hs[0], sol->hand_sigma_deg = hs[1];
	}
	if (lc_yaml_map_get(&r->doc, m, "pixel_sigma"))
		LC_TRY(get_num(r, m, "fit", "pixel_sigma", LC_YAML_ALLOW_NAN, &sol->pixel_sigma));
	if ((n = lc_yaml_map_get(&r->doc, m, "pixel_sigma_source"))) {
		const char *st;
		LC_TRY(lc_yaml_get_string(&r->doc, n, "key 'fit.pixel_sigma_source'", &st, r->diag));
		sol->pixel_sigma_estimated = !strcmp(st, "detector") ? 2 : !strcmp(st, "data");
	}
	if ((n = lc_yaml_map_get(&r->doc, m, "robust_loss"))) {
		const char *st;
		LC_TRY(lc_yaml_get_string(&r->doc, n, "key 'fit.robust_loss'", &st, r->diag));
		sol->robust_loss = strcmp(st, "none") != 0;
	}
	if ((n = lc_yaml_map_get(&r->doc, m, "hand_sigma_source"))) {
		const char *st;
		LC_TRY(lc_yaml_get_string(&r->doc, n, "key 'fit.hand_sigma_source'", &st, r->diag));
		sol->hand_sigma_source = !strcmp(st, "configured") ? 1 : !strcmp(st, "estimated") ? 2 : 0;
	}
	sol->hand_sigma_est_mm = sol->hand_sigma_est_deg = NAN;
	if (lc_yaml_map_get(&r->doc, m, "hand_sigma_estimated")) {
		double he[2];
		LC_TRY(get_vec(r, m, "fit", "hand_sigma_estimated", LC_YAML_ALLOW_NAN, he, 2));
		sol->hand_sigma_est_mm = he[0], sol->hand_sigma_est_deg = he[1];
	}
	if (lc_yaml_map_get(&r->doc, m, "points_trimmed"))
		LC_TRY(get_count(r, m, "fit", "points_trimmed", &sol->points_trimmed));
	if ((n = lc_yaml_map_get(&r->doc, m, "rejected")))
		LC_TRY(read_rejected(r, n, sol));
	if (lc_yaml_map_get(&r->doc, m, "rejected_count")) {
		size_t c;
		LC_TRY(get_count(r, m, "fit", "rejected_count", &c));
		if (c > sol->n_rejected)
			sol->n_rejected = c;
	}
	if ((n = lc_yaml_map_get(&r->doc, m, "failure"))) {
		const char *st;
		LC_TRY(lc_yaml_get_string(&r->doc, n, "key 'fit.failure'", &st, r->diag));
		snprintf(sol->failure, sizeof sol->failure, "%s", st);
	}
	return 0;
}

static void sigma_nan(lc_cell_sigma *s)
{
	double *v = (double *)s;
	for (size_t i = 0; i < sizeof *s / sizeof *v; i++)
		v[i] = NAN;
}

static int read_result(reader *r, lc_solution *sol)
{
	yaml_node_t *root = lc_yaml_root(&r->doc), *n;
	if (!root || root->type != YAML_MAPPING_NODE)
		return lc_yaml_fail(&r->doc, root, NULL, r->diag,
				    "expected a mapping with 'lasercal_result: 1' at the top, got %s",
				    lc_yaml_kind(root));
	LC_TRY(lc_yaml_check_map(&r->doc, root, "top level", r->diag));
	int version;
	if (!(n = lc_yaml_map_get(&r->doc, root, "lasercal_result")))
		return lc_yaml_fail(&r->doc, root, NULL, r->diag,
				    "missing key 'lasercal_result' (not a lasercal result?)");
	LC_TRY(lc_yaml_get_int(&r->doc, n, "key 'lasercal_result'", &version, r->diag));
	if (version != 1)
		return lc_yaml_fail(&r->doc, n, "key 'lasercal_result'", r->diag,
				    "version %d is not supported (this reader knows version 1)", version);
	if ((n = lc_yaml_map_get(&r->doc, root, "laser"))) { /* absent: line */
		const char *laser;
		LC_TRY(lc_yaml_get_string(&r->doc, n, "key 'laser'", &laser, r->diag));
		if (strcmp(laser, "point") == 0)
			r->laser = LC_LASER_POINT;
		else if (strcmp(laser, "line") != 0)
			return lc_yaml_fail(&r->doc, n, "key 'laser'", r->diag, "'%.40s': expected line or point",
					    laser);
	}
	LC_TRY(read_cell(r, root, "", &sol->refined));

	/* sigma, fit and closed_form are always written, but a hand-made truth
	 * file may leave them out */
	sigma_nan(&sol->sigma);
	if (lc_yaml_map_get(&r->doc, root, "sigma")) {
		LC_TRY(need_map(r, root, "", "sigma", &n));
		LC_TRY(read_sigma(r, n, &sol->sigma));
	}
	sol->rms_px = NAN;
	sol->hand_sigma_est_mm = sol->hand_sigma_est_deg = NAN;
	if (lc_yaml_map_get(&r->doc, root, "fit")) {
		LC_TRY(need_map(r, root, "", "fit", &n));
		LC_TRY(read_fit(r, n, sol));
	}
	if (lc_yaml_map_get(&r->doc, root, "closed_form")) {
		LC_TRY(need_map(r, root, "", "closed_form", &n));
		LC_TRY(read_cell(r, n, "closed_form", &sol->closed_form));
	}
	return 0;
}

int lc_result_read(const char *path, lc_solution *sol, lc_diag *diag)
{
	memset(sol, 0, sizeof *sol);
	reader r = { .diag = diag };
	LC_TRY(lc_yaml_load_file_limited(&r.doc, path, &lc_yaml_limits_result, diag));
	int rc = read_result(&r, sol);
	lc_yaml_doc_free(&r.doc);
	if (rc < 0)
		memset(sol, 0, sizeof *sol);
	return rc;
}

/* ---------------------------------------------------------------- summary */

static void cell_fmt(char *buf, size_t size, double v)
{
	if (isnan(v))
		snprintf(buf, size, "%14s", "-");
	else
		snprintf(buf, size, "%14.6g", v);
}

static void row(FILE *out, const char *name, double cf, double ref, double sig, const double *truth,
		int angle)
{
	char a[32], b[32], c[32];
	cell_fmt(a, sizeof a, cf);
	cell_fmt(b, sizeof b, ref);
	cell_fmt(c, sizeof c, sig);
	fprintf(out, "  %-22s%s%s%s", name, a, b, c);
	if (truth) {
		double err = ref - *truth;
		if (angle) /* wrap to (-180, 180] */
			err = err - 360 * ceil((err - 180) / 360);
		char t[32], e[32];
		cell_fmt(t, sizeof t, *truth);
		cell_fmt(e, sizeof e, err);
		fprintf(out, "%s%s", t, e);
	}
	fputc('\n', out);
}

static double dist3(const double a[3], const double b[3])
{
	double d0 = a[0] - b[0], d1 = a[1] - b[1], d2 = a[2] - b[2];
	return sqrt(d0 * d0 + d1 * d1 + d2 * d2);
}

void lc_result_print_summary(FILE *out, const lc_solution *sol, const lc_cell *truth)
{
	const lc_cell *cf = &sol->closed_form, *rf = &sol->refined;
	const lc_cell_sigma *sg = &sol->sigma;
	char start[sizeof sol->start + 1];
	snprintf(start, sizeof start, "%.*s", (int)sizeof sol->start, sol->start);

	fprintf(out, "fit: %s, rms %.4g px, %zu samples, %zu points, start \"%s\"",
		sol->converged ? "converged" : "NOT converged", sol->rms_px, sol->samples, sol->points,
		start[0] ? start : "?");
	if (sol->starts_tried || sol->iterations || sol->seconds > 0)
		fprintf(out, " (%d starts tried, %d iterations, cost %.4g, %.2f s)", sol->starts_tried,
			sol->iterations, sol->cost, sol->seconds);
	fputc('\n', out);
	if (!sol->converged && sol->failure[0])
		fprintf(out, "NOT converged: %.*s\n", (int)sizeof sol->failure, sol->failure);
	if (sol->estimator[0]) {
		static const char *const hsrc[3] = { "none", "configured", "estimated from the data" };
		int hs = sol->hand_sigma_source >= 0 && sol->hand_sigma_source <= 2 ? sol->hand_sigma_source : 0;
		fprintf(out, "estimator: %.*s, hand sigma %.3g mm %.3g deg (%s)", (int)sizeof sol->estimator,
			sol->estimator, sol->hand_sigma_mm, sol->hand_sigma_deg, hsrc[hs]);
		if (hs == 1 && !isnan(sol->hand_sigma_est_mm))
			fprintf(out, " [the data say %.3g mm %.3g deg]", sol->hand_sigma_est_mm, sol->hand_sigma_est_deg);
		else if (hs == 2 && sol->hand_sigma_mm == 0 && sol->hand_sigma_deg == 0 && !isnan(sol->hand_sigma_est_mm))
			fprintf(out, " [%.3g mm %.3g deg: negligible]", sol->hand_sigma_est_mm, sol->hand_sigma_est_deg);
		if (!isnan(sol->pixel_sigma))
			fprintf(out, ", pixel sigma %.3g px (%s)", sol->pixel_sigma,
				sol->pixel_sigma_estimated == 2 ? "median of the detector's" :
				sol->pixel_sigma_estimated ? "from the data" : "given");
		fprintf(out, "%s\n", sol->robust_loss ? ", Cauchy loss" : "");
	}
	if (sol->n_rejected || sol->points_trimmed) {
		fprintf(out, "left out: %zu sample%s, %zu point%s off their stripe's curve\n", sol->n_rejected,
			sol->n_rejected == 1 ? "" : "s", sol->points_trimmed, sol->points_trimmed == 1 ? "" : "s");
		size_t shown = sol->n_rejected < LC_MAX_REJECTED ? sol->n_rejected : LC_MAX_REJECTED;
		for (size_t i = 0; i < shown; i++) {
			const lc_rejected_sample *r = &sol->rejected[i];
			fprintf(out, "  sample %d (plane %d, group %d, direction %d, step %d%s%.*s): %.*s, rms %.3g px\n",
				r->sample, r->plane, r->group, r->direction, r->step, r->image[0] ? ", " : "",
				(int)sizeof r->image, r->image, (int)sizeof r->reason, r->reason, r->rms_px);
		}
		if (sol->n_rejected > shown)
			fprintf(out, "  ... and %zu more\n", sol->n_rejected - shown);
	}

	if (rf->camera.model != cf->camera.model)
		fprintf(out, "camera model: %s (the closed form: %s; distortion coefficients of the two differ in meaning)\n",
			lc_camera_model_name(rf->camera.model) ? lc_camera_model_name(rf->camera.model) : "?",
			lc_camera_model_name(cf->camera.model) ? lc_camera_model_name(cf->camera.model) : "?");
	else if (rf->camera.model == LC_CAMERA_OPENCV)
		fputs("camera model: opencv\n", out);
	fprintf(out, "  %-22s%14s%14s%14s", "parameter", "closed form", "refined", "sigma");
	if (truth)
		fprintf(out, "%14s%14s", "true", "error");
	fputc('\n', out);

	const lc_camera *c0 = &cf->camera, *c1 = &rf->camera, *ct = truth ? &truth->camera : NULL;
#define CAM_ROW(field, label) row(out, label, c0->field, c1->field, sg->field, ct ? &ct->field : NULL, 0)
	CAM_ROW(fu, "fu [px]");
	CAM_ROW(fv, "fv [px]");
	CAM_ROW(skew, "skew");
	CAM_ROW(u0, "u0 [px]");
	CAM_ROW(v0, "v0 [px]");
	CAM_ROW(k1, "k1");
	CAM_ROW(k2, "k2");
	CAM_ROW(p1, "p1");
	CAM_ROW(p2, "p2");
	if (c1->model == LC_CAMERA_OPENCV || (ct && ct->model == LC_CAMERA_OPENCV))
		CAM_ROW(k3, "k3");
#undef CAM_ROW

	double z0[3], z1[3], zt[3];
	lc_rot_to_zyx_deg(cf->camera_in_base.R, z0);
	lc_rot_to_zyx_deg(rf->camera_in_base.R, z1);
	if (truth)
		lc_rot_to_zyx_deg(truth->camera_in_base.R, zt);
	static const char *const zyx_names[3] = { "camera theta [deg]", "camera phi [deg]",
						  "camera varphi [deg]" };
	static const char *const t_names[3] = { "camera tx [mm]", "camera ty [mm]", "camera tz [mm]" };
	for (int i = 0; i < 3; i++)
		row(out, zyx_names[i], z0[i], z1[i], sg->camera_zyx_deg[i], truth ? &zt[i] : NULL, 1);
	for (int i = 0; i < 3; i++)
		row(out, t_names[i], cf->camera_in_base.t[i], rf->camera_in_base.t[i], sg->camera_t[i],
		    truth ? &truth->camera_in_base.t[i] : NULL, 0);
	const int point = rf->laser == LC_LASER_POINT;
	for (int i = 0; point && i < 6; i++) {
		char name[32];
		snprintf(name, sizeof name, i < 3 ? "laser point %c [mm]" : "laser dir %c", "xyz"[i % 3]);
		const double *c = i < 3 ? cf->laser_point : cf->laser_dir, *r = i < 3 ? rf->laser_point : rf->laser_dir;
		const double *g = i < 3 ? sg->laser_point : sg->laser_dir;
		const double *t = truth && truth->laser == LC_LASER_POINT ? i < 3 ? truth->laser_point : truth->laser_dir : NULL;
		row(out, name, c[i % 3], r[i % 3], g[i % 3], t ? &t[i % 3] : NULL, 0);
	}
	for (int i = 0; !point && i < 3; i++) {
		char name[32];
		snprintf(name, sizeof name, "laser a%c [mm]", "xyz"[i]);
		row(out, name, cf->laser_a[i], rf->laser_a[i], sg->laser_a[i],
		    truth ? &truth->laser_a[i] : NULL, 0);
	}
	int np = rf->n_planes < 0 ? 0 : rf->n_planes > LC_MAX_PLANES ? LC_MAX_PLANES : rf->n_planes;
	for (int p = 0; p < np; p++)
		for (int i = 0; i < 3; i++) {
			char name[32];
			snprintf(name, sizeof name, "plane %d a%c [mm]", p, "xyz"[i]);
			row(out, name, p < cf->n_planes ? cf->plane_a[p][i] : NAN, rf->plane_a[p][i],
			    sg->plane_a[p][i], truth && p < truth->n_planes ? &truth->plane_a[p][i] : NULL,
			    0);
		}

	{
		int any = 0;
		for (int p = 0; p < np; p++)
			any |= !isnan(sg->positioning_mm[p]);
		if (any) {
			fputs("positioning error (predicted 1 sigma, RMS over the image):", out);
			for (int p = 0; p < np; p++)
				fprintf(out, "%s plane %d %.3g mm", p ? "," : "", p, sg->positioning_mm[p]);
			fputc('\n', out);
		}
	}
	if (truth) {
		/* the figures the paper reports: where the camera is, how it is turned */
		double Rt[9], D[9];
		for (int i = 0; i < 3; i++)
			for (int j = 0; j < 3; j++)
				Rt[3 * i + j] = truth->camera_in_base.R[3 * j + i];
		lc_mat3_mul(Rt, rf->camera_in_base.R, D);
		double cang = (D[0] + D[4] + D[8] - 1) / 2;
		cang = cang > 1 ? 1 : cang < -1 ? -1 : cang;
		if (point && truth->laser == LC_LASER_POINT) {
			double dc = lc_vec3_dot(rf->laser_dir, truth->laser_dir);
			dc = dc > 1 ? 1 : dc < -1 ? -1 : dc;
			fprintf(out, "camera position error %.4g mm, rotation error %.4g deg, laser point error %.4g mm, direction error %.4g deg\n",
				dist3(rf->camera_in_base.t, truth->camera_in_base.t), acos(cang) * 180 / M_PI,
				dist3(rf->laser_point, truth->laser_point), acos(dc) * 180 / M_PI);
		} else {
			fprintf(out, "camera position error %.4g mm, rotation error %.4g deg, laser plane error %.4g mm\n",
				dist3(rf->camera_in_base.t, truth->camera_in_base.t), acos(cang) * 180 / M_PI,
				dist3(rf->laser_a, truth->laser_a));
		}
	}
}
