/* Result file, version 1 (DESIGN.md contract): atomic writer, reader, summary. */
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
static void put_cell(FILE *f, int ind, const lc_cell *c)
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
	put_vec(f, ind + 2, "a", c->laser_a, 3);
	put_planes(f, ind, c->n_planes, (const double (*)[3])c->plane_a);
}

static void put_sigma(FILE *f, int n_planes, const lc_cell_sigma *s)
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
	fputs("  camera_in_base:\n", f);
	put_vec(f, 4, "zyx_deg", s->camera_zyx_deg, 3);
	put_vec(f, 4, "t", s->camera_t, 3);
	fputs("  laser_in_hand:\n", f);
	put_vec(f, 4, "a", s->laser_a, 3);
	put_planes(f, 2, n_planes, (const double (*)[3])s->plane_a);
}

static void put_result(FILE *f, const lc_solution *sol)
{
	char created[32];
	time_t now = time(NULL);
	struct tm tm;
	gmtime_r(&now, &tm);
	strftime(created, sizeof created, "%Y-%m-%dT%H:%M:%SZ", &tm);

	fprintf(f, "lasercal_result: 1\nsoftware: lasercald %s\ncreated: %s\n", LC_VERSION, created);
	put_cell(f, 0, &sol->refined);
	int np = sol->refined.n_planes;
	if (np < 0)
		np = 0;
	if (np > LC_MAX_PLANES)
		np = LC_MAX_PLANES;
	put_sigma(f, np, &sol->sigma);
	fprintf(f, "fit:\n  converged: %s\n", sol->converged ? "true" : "false");
	put_num(f, 2, "rms_px", sol->rms_px);
	fprintf(f, "  samples: %zu\n  points: %zu\n", sol->samples, sol->points);
	/* extensions (README): how the fit was reached */
	char start[sizeof sol->start + 1];
	snprintf(start, sizeof start, "%.*s", (int)sizeof sol->start, sol->start);
	fputs("  start: ", f);
	lc_yaml_put_string(f, start);
	fprintf(f, "\n  starts_tried: %d\n  iterations: %d\n", sol->starts_tried, sol->iterations);
	put_num(f, 2, "cost", sol->cost);
	put_num(f, 2, "seconds", sol->seconds);
	fputs("closed_form:\n", f);
	put_cell(f, 2, &sol->closed_form);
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

/* ---------------------------------------------------------------- reader */

int lc_result_read(const char *path, lc_solution *sol, lc_diag *diag)
{
	memset(sol, 0, sizeof *sol);
	return lc_fail(diag, LC_EINTERNAL, "%s: the result reader is not implemented yet", path);
}

/* ---------------------------------------------------------------- summary */

void lc_result_print_summary(FILE *out, const lc_solution *sol, const lc_cell *truth)
{
	fprintf(out, "converged: %s, rms %.3f px, %zu samples, %zu points, start %s\n",
		sol->converged ? "yes" : "no", sol->rms_px, sol->samples, sol->points, sol->start);
}
