/* The report next to a result: builds every file in memory (OpenCV camera
 * file, ROS camera_info, pose file, overlays, residual plot), then writes
 * them all to PATH.tmp and renames them into place, so that an error leaves
 * the previous report whole. */
#include "lasercal/report.h"

#include <ctype.h>
#include <errno.h>
#include <fcntl.h>
#include <libgen.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "lasercal/log.h"
#include "lasercal/model.h"
#include "lasercal/render.h"
#include "lasercal/yaml_util.h"
#include "report/report_internal.h"

/* ------------------------------------------------------------ residuals */

int lc_report_sample_curve(const lc_cell *cell, const lc_sample *s, double margin_px,
			   lc_polyline *pl)
{
	double p0[3], dir[3];
	if (s->plane < 0 || s->plane >= cell->n_planes ||
	    lc_stripe_line_base(cell, s->plane, s->hand.R, s->hand.t, p0, dir) < 0)
		return LC_EDEGENERATE;
	return lc_render_base_line(pl, cell, p0, dir, 1.0, margin_px);
}

void lc_report_residuals_free(lc_report_residuals *r)
{
	free(r->d);
	free(r->sample);
	free(r->plane);
	memset(r, 0, sizeof *r);
}

int lc_report_residuals_compute(const lc_cell *cell, const lc_dataset *ds, lc_report_residuals *r,
				lc_diag *diag)
{
	memset(r, 0, sizeof *r);
	size_t total = 0;
	for (size_t i = 0; i < ds->n_samples; i++)
		total += ds->samples[i].n_points;
	r->n_samples = ds->n_samples;
	r->d = malloc((total ? total : 1) * sizeof *r->d);
	r->sample = malloc((total ? total : 1) * sizeof *r->sample);
	r->plane = malloc((total ? total : 1) * sizeof *r->plane);
	if (!r->d || !r->sample || !r->plane) {
		lc_report_residuals_free(r);
		return lc_fail(diag, LC_ENOMEM, "report: out of memory for %zu residuals", total);
	}
	double sum2 = 0, plane_sum2[LC_MAX_PLANES] = { 0 };
	for (size_t i = 0; i < ds->n_samples; i++) {
		const lc_sample *s = &ds->samples[i];
		if (!s->n_points)
			continue;
		lc_polyline pl = { 0 };
		/* The margin keeps the curve under centres detected at the border. */
		if (lc_report_sample_curve(cell, s, 50, &pl) < 0 || pl.n < 2) {
			r->missing += s->n_points;
			lc_polyline_free(&pl);
			continue;
		}
		for (size_t k = 0; k < s->n_points; k++) {
			double sd = 0;
			lc_polyline_distance(&pl, s->points[2 * k], s->points[2 * k + 1], &sd);
			if (!isfinite(sd)) {
				r->missing++;
				continue;
			}
			r->d[r->n] = sd;
			r->sample[r->n] = (int)i;
			r->plane[r->n] = s->plane;
			r->n++;
			sum2 += sd * sd;
			plane_sum2[s->plane] += sd * sd;
			r->plane_n[s->plane]++;
		}
		lc_polyline_free(&pl);
	}
	r->rms = r->n ? sqrt(sum2 / (double)r->n) : NAN;
	for (int p = 0; p < LC_MAX_PLANES; p++)
		r->plane_rms[p] = r->plane_n[p] ? sqrt(plane_sum2[p] / (double)r->plane_n[p]) : NAN;
	return 0;
}

/* ------------------------------------------------------------ pose */

void lc_report_quat_from_R(const double R[9], double q[4])
{
	/* Shepperd: divide by the largest of the four candidates for accuracy. */
	double tr = R[0] + R[4] + R[8];
	double w, x, y, z;
	if (tr >= R[0] && tr >= R[4] && tr >= R[8]) {
		double s = 2 * sqrt(1 + tr);
		w = s / 4;
		x = (R[7] - R[5]) / s;
		y = (R[2] - R[6]) / s;
		z = (R[3] - R[1]) / s;
	} else if (R[0] >= R[4] && R[0] >= R[8]) {
		double s = 2 * sqrt(1 + R[0] - R[4] - R[8]);
		w = (R[7] - R[5]) / s;
		x = s / 4;
		y = (R[1] + R[3]) / s;
		z = (R[2] + R[6]) / s;
	} else if (R[4] >= R[8]) {
		double s = 2 * sqrt(1 + R[4] - R[0] - R[8]);
		w = (R[2] - R[6]) / s;
		x = (R[1] + R[3]) / s;
		y = s / 4;
		z = (R[5] + R[7]) / s;
	} else {
		double s = 2 * sqrt(1 + R[8] - R[0] - R[4]);
		w = (R[3] - R[1]) / s;
		x = (R[2] + R[6]) / s;
		y = (R[5] + R[7]) / s;
		z = s / 4;
	}
	double n = sqrt(w * w + x * x + y * y + z * z);
	double sg = w < 0 ? -1 : 1; /* q and -q are the same rotation; pick w >= 0 */
	q[0] = sg * w / n;
	q[1] = sg * x / n;
	q[2] = sg * y / n;
	q[3] = sg * z / n;
}

/* R = Rx(a) Ry(b) Rz(c) (the Staubli frame's moving-axes angles), degrees,
 * b in [-90, 90]; at b = +-90 only a +- c is defined and a is set to 0. */
static void staubli_angles(const double R[9], double abc[3])
{
	const double deg = 180.0 / M_PI;
	double cb = hypot(R[0], R[1]);
	abc[1] = atan2(R[2], cb) * deg;
	if (cb > 1e-9) {
		abc[0] = atan2(-R[5], R[8]) * deg;
		abc[2] = atan2(-R[1], R[0]) * deg;
	} else {
		abc[0] = 0;
		abc[2] = atan2(R[3], R[4]) * deg;
	}
}

static void put_row(FILE *f, const char *indent, const double *v, size_t n, const char *comment)
{
	fputs(indent, f);
	lc_yaml_put_doubles(f, v, n);
	if (comment)
		fprintf(f, "   # %s", comment);
	fputc('\n', f);
}

static int close_memstream(FILE *f, char **buf, size_t *len, const char *what, lc_diag *diag)
{
	int bad = ferror(f);
	if (fclose(f) != 0 || bad || !*buf) {
		free(*buf);
		*buf = NULL;
		return lc_fail(diag, LC_ENOMEM, "report: building %s failed", what);
	}
	(void)len;
	return 0;
}

static int pose_text(const lc_cell *c, const char *source, lc_report_buf *out, lc_diag *diag)
{
	char *buf = NULL;
	size_t len = 0;
	FILE *f = open_memstream(&buf, &len);
	if (!f)
		return lc_fail(diag, LC_ENOMEM, "report: pose file: %s", strerror(errno));
	const double *R = c->camera_in_base.R, *t = c->camera_in_base.t;
	double q[4], zyx[3], abc[3], Rt[9], tc[3];
	lc_report_quat_from_R(R, q);
	lc_rot_to_zyx_deg(R, zyx);
	staubli_angles(R, abc);
	for (int i = 0; i < 3; i++)
		for (int j = 0; j < 3; j++)
			Rt[3 * i + j] = R[3 * j + i];
	lc_mat3_apply(Rt, t, tc);
	for (int i = 0; i < 3; i++)
		tc[i] = -tc[i];

	fputs("# lasercal: the camera in the robot base frame, p_B = R p_C + t (mm, degrees).\n"
	      "# Plain YAML; every number reads back bit-identical.\n", f);
	if (source && *source) {
		fputs("source: ", f);
		lc_yaml_put_string(f, source);
		fputc('\n', f);
	}
	fputs("# 4x4 homogeneous transform camera -> base, row by row\n"
	      "T_base_camera:\n", f);
	for (int i = 0; i < 3; i++) {
		double row[4] = { R[3 * i], R[3 * i + 1], R[3 * i + 2], t[i] };
		put_row(f, "  - ", row, 4, NULL);
	}
	put_row(f, "  - ", (const double[4]){ 0, 0, 0, 1 }, 4, NULL);
	fputs("# unit quaternion of R in the order w x y z (Hamilton convention, w >= 0)\n", f);
	put_row(f, "quaternion_wxyz: ", q, 4, NULL);
	fputs("# ZYX Euler angles as in the result: R = Rz(theta) Ry(phi) Rx(varphi), [theta, phi, varphi]\n", f);
	put_row(f, "zyx_deg: ", zyx, 3, NULL);
	double frame[6] = { t[0], t[1], t[2], abc[0], abc[1], abc[2] };
	fputs("# Staubli frame x y z rx ry rz: T = Trans(x,y,z) Rx(rx) Ry(ry) Rz(rz), moving axes, mm and deg\n", f);
	put_row(f, "staubli_xyz_rxryrz: ", frame, 6, NULL);
	fprintf(f, "# for VAL3: {%.3f, %.3f, %.3f, %.4f, %.4f, %.4f}\n", frame[0], frame[1], frame[2],
		frame[3], frame[4], frame[5]);
	fputs("# the inverse, base -> camera (p_C = R^T (p_B - t))\n"
	      "T_camera_base:\n", f);
	for (int i = 0; i < 3; i++) {
		double row[4] = { Rt[3 * i], Rt[3 * i + 1], Rt[3 * i + 2], tc[i] };
		put_row(f, "  - ", row, 4, NULL);
	}
	put_row(f, "  - ", (const double[4]){ 0, 0, 0, 1 }, 4, NULL);
	fputs("# planes as a = (n . T) n, the foot of the perpendicular from the frame's origin (mm)\n", f);
	put_row(f, "laser_in_hand_a: ", c->laser_a, 3, "hand (flange) frame");
	if (c->n_planes <= 0)
		fputs("working_planes_a: []\n", f);
	else {
		fputs("working_planes_a:   # base frame, one per plane index\n", f);
		for (int p = 0; p < c->n_planes; p++)
			put_row(f, "  - ", c->plane_a[p], 3, NULL);
	}
	LC_TRY(close_memstream(f, &buf, &len, "the pose file", diag));
	out->data = (unsigned char *)buf;
	out->len = len;
	return 0;
}

/* ------------------------------------------------------------ ROS */

static void ros_matrix(FILE *f, const char *key, int rows, int cols, const double *v)
{
	fprintf(f, "%s:\n  rows: %d\n  cols: %d\n  data: ", key, rows, cols);
	lc_yaml_put_doubles(f, v, (size_t)rows * cols);
	fputc('\n', f);
}

/* camera_calibration_parsers' YAML (what camera_info_manager loads): the
 * model of lc_report_export_model, K[0][1] 0 as image_geometry computes. */
static int ros_text(const lc_camera *c, const lc_plumb_bob *pb, const char *name, lc_report_buf *out,
		    lc_diag *diag)
{
	char *buf = NULL;
	size_t len = 0;
	const char *model = lc_report_cv_model_name(pb->n);
	if (!model)
		return lc_fail(diag, LC_EINVAL, "report: camera_info: %d coefficients (5 or 8)", pb->n);
	FILE *f = open_memstream(&buf, &len);
	if (!f)
		return lc_fail(diag, LC_ENOMEM, "report: camera_info: %s", strerror(errno));
	double K[9] = { c->fu, 0, c->u0, 0, c->fv, c->v0, 0, 0, 1 };
	double Rr[9] = { 1, 0, 0, 0, 1, 0, 0, 0, 1 };
	double P[12] = { K[0], K[1], K[2], 0, 0, K[4], K[5], 0, 0, 0, 1, 0 };
	char num[LC_YAML_NUM_MAX];
	fprintf(f, "# ROS camera_info written by lasercald %s.\n", LC_VERSION);
	if (c->model == LC_CAMERA_OPENCV)
		fprintf(f, "# Camera model opencv: lasercal estimated this %s camera itself; exact\n", model);
	else
		fprintf(f, "# Camera model paper (eq. 1): %s fitted to it; as image_geometry uses this file\n"
			   "# (camera_matrix[1], the skew, ignored)", model);
	fprintf(f, "# max error %s px over the image", lc_yaml_fmt_double(num, pb->max_px));
	fprintf(f, ", RMS %s px.\n", lc_yaml_fmt_double(num, pb->rms_px));
	if (c->model != LC_CAMERA_OPENCV && pb->max_px > LC_REPORT_FIDELITY_PX)
		fputs("# WARNING: above 0.05 px; calibrate with solver.camera_model: opencv\n"
		      "# (--camera-model opencv) for an exact file.\n", f);
	fprintf(f, "image_width: %d\nimage_height: %d\ncamera_name: ", c->width, c->height);
	lc_yaml_put_string(f, name);
	fputc('\n', f);
	ros_matrix(f, "camera_matrix", 3, 3, K);
	fprintf(f, "distortion_model: %s\n", model);
	ros_matrix(f, "distortion_coefficients", 1, pb->n, pb->D);
	ros_matrix(f, "rectification_matrix", 3, 3, Rr);
	ros_matrix(f, "projection_matrix", 3, 4, P);
	LC_TRY(close_memstream(f, &buf, &len, "the camera_info file", diag));
	out->data = (unsigned char *)buf;
	out->len = len;
	return 0;
}

/* ------------------------------------------------------------ atomic set */

typedef struct pending {
	char path[1024];
	lc_report_buf buf;
	int tmp_written;
} pending;

/* Bounded copies without snprintf: gcc's truncation analysis loses track of
 * the pending[] paths' length (each is < 1024 by construction). */
static void copy_str(char *dst, size_t n, const char *src)
{
	size_t l = strnlen(src, n - 1);
	memcpy(dst, src, l);
	dst[l] = 0;
}

static void tmp_name(char *dst, size_t n, const char *path)
{
	copy_str(dst, n - 4, path);
	strcat(dst, ".tmp");
}

static int write_tmp(pending *p, lc_diag *diag)
{
	char tmp[1100];
	tmp_name(tmp, sizeof tmp, p->path);
	struct stat st;
	if (stat(p->path, &st) == 0 && !S_ISREG(st.st_mode))
		return lc_fail(diag, LC_EIO, "%s: exists and is not a regular file", p->path);
	int fd = open(tmp, O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
	if (fd < 0)
		return lc_fail(diag, LC_EIO, "%s: cannot create %s: %s", p->path, tmp, strerror(errno));
	p->tmp_written = 1;
	size_t off = 0;
	while (off < p->buf.len) {
		ssize_t w = write(fd, p->buf.data + off, p->buf.len - off);
		if (w < 0 && errno == EINTR)
			continue;
		if (w <= 0) {
			int e = w < 0 ? errno : EIO;
			close(fd);
			return lc_fail(diag, LC_EIO, "%s: writing %s failed: %s", p->path, tmp, strerror(e));
		}
		off += (size_t)w;
	}
	if (fsync(fd) != 0) {
		int e = errno;
		close(fd);
		return lc_fail(diag, LC_EIO, "%s: fsync of %s failed: %s", p->path, tmp, strerror(e));
	}
	if (close(fd) != 0)
		return lc_fail(diag, LC_EIO, "%s: closing %s failed: %s", p->path, tmp, strerror(errno));
	return 0;
}

static void unlink_tmps(pending *p, int n)
{
	char tmp[1100];
	for (int i = 0; i < n; i++)
		if (p[i].tmp_written) {
			tmp_name(tmp, sizeof tmp, p[i].path);
			unlink(tmp);
			p[i].tmp_written = 0;
		}
}

static void fsync_dir_of(const char *path)
{
	char *copy = strdup(path);
	if (!copy)
		return;
	int fd = open(dirname(copy), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
	if (fd < 0 || fsync(fd) != 0)
		LC_LOG(LC_LOG_WARN, "%s: fsync of the directory failed: %s", path, strerror(errno));
	if (fd >= 0)
		close(fd);
	free(copy);
}

static int commit(pending *p, int n, lc_diag *diag)
{
	for (int i = 0; i < n; i++) {
		int rc = write_tmp(&p[i], diag);
		if (rc < 0) {
			unlink_tmps(p, n);
			return rc;
		}
	}
	char tmp[1100];
	for (int i = 0; i < n; i++) {
		tmp_name(tmp, sizeof tmp, p[i].path);
		if (rename(tmp, p[i].path) != 0) {
			/* The files before i are complete new ones; none is partial. */
			int rc = lc_fail(diag, LC_EIO, "%s: cannot rename %s into place: %s", p[i].path, tmp,
					 strerror(errno));
			unlink_tmps(p + i, n - i);
			return rc;
		}
		p[i].tmp_written = 0;
	}
	if (n > 0)
		fsync_dir_of(p[0].path);
	return 0;
}

/* ------------------------------------------------------------ orchestration */

static int check_cell(const lc_cell *c, lc_diag *diag)
{
	const lc_camera *k = &c->camera;
	if (k->width < 2 || k->height < 2 || !(k->fu > 0) || !(k->fv > 0) || !isfinite(k->u0) ||
	    !isfinite(k->v0) || !isfinite(k->skew) || !isfinite(k->k1) || !isfinite(k->k2) ||
	    !isfinite(k->p1) || !isfinite(k->p2) || !isfinite(k->k3) ||
	    (k->model == LC_CAMERA_OPENCV && k->skew != 0))
		return lc_fail(diag, LC_EINVAL, "report: the solution's camera is not valid");
	double det = c->camera_in_base.R[0] * (c->camera_in_base.R[4] * c->camera_in_base.R[8] -
					       c->camera_in_base.R[5] * c->camera_in_base.R[7]) -
		     c->camera_in_base.R[1] * (c->camera_in_base.R[3] * c->camera_in_base.R[8] -
					       c->camera_in_base.R[5] * c->camera_in_base.R[6]) +
		     c->camera_in_base.R[2] * (c->camera_in_base.R[3] * c->camera_in_base.R[7] -
					       c->camera_in_base.R[4] * c->camera_in_base.R[6]);
	if (!(lc_rot_orthonormality_error(c->camera_in_base.R) < 1e-6) || !(det > 0))
		return lc_fail(diag, LC_EINVAL, "report: camera_in_base.R is not a rotation");
	for (int i = 0; i < 3; i++)
		if (!isfinite(c->camera_in_base.t[i]) || !isfinite(c->laser_a[i]))
			return lc_fail(diag, LC_EINVAL, "report: the solution has non-finite values");
	if (c->n_planes < 0 || c->n_planes > LC_MAX_PLANES)
		return lc_fail(diag, LC_EINVAL, "report: %d working planes", c->n_planes);
	for (int p = 0; p < c->n_planes; p++)
		for (int i = 0; i < 3; i++)
			if (!isfinite(c->plane_a[p][i]))
				return lc_fail(diag, LC_EINVAL, "report: working plane %d is not finite", p);
	return 0;
}

int lc_report_write(const char *result_path, const lc_solution *sol, const lc_dataset *ds,
		    lc_report_files *files, lc_diag *diag)
{
	lc_report_files local;
	if (!files)
		files = &local;
	memset(files, 0, sizeof *files);
	files->residual_rms_px = NAN;
	if (!result_path || !*result_path || !sol)
		return lc_fail(diag, LC_EINVAL, "report: no result path or solution");
	const lc_cell *cell = &sol->refined;
	LC_TRY(check_cell(cell, diag));

	char base[1000];
	size_t blen = strlen(result_path);
	if (blen >= sizeof base)
		return lc_fail(diag, LC_EINVAL, "report: result path too long: %s", result_path);
	memcpy(base, result_path, blen + 1);
	if (blen > 5 && strcmp(base + blen - 5, ".yaml") == 0)
		base[blen - 5] = 0;
	else if (blen > 4 && strcmp(base + blen - 4, ".yml") == 0)
		base[blen - 4] = 0;
	/* Name the camera after the result file, without its directory, in the
	 * characters camera_info_manager accepts ([A-Za-z0-9_]). */
	const char *stem = strrchr(base, '/');
	stem = stem ? stem + 1 : base;
	char name[64];
	size_t nl = 0;
	for (; stem[nl] && nl < sizeof name - 1; nl++)
		name[nl] = isalnum((unsigned char)stem[nl]) ? stem[nl] : '_';
	name[nl] = 0;

	pending p[4 + LC_MAX_PLANES];
	int n = 0, rc = 0, first_overlay = -1, residual_at = -1;
	memset(p, 0, sizeof p);
	lc_plumb_bob pb;
	lc_report_residuals res = { 0 };
	char *rejected = NULL;

	rc = lc_report_export_model(&cell->camera, 4, &pb, diag);
	if (rc < 0)
		goto out;
	if (pb.max_px > LC_REPORT_FIDELITY_PX)
		LC_LOG(LC_LOG_WARN,
		       "%s.opencv.yaml, %s.camera_info.yaml: OpenCV's %s reproduces the calibrated camera (paper model) "
		       "only to %.3g px (max over the image; RMS %.3g px); calibrate with solver.camera_model: opencv "
		       "(--camera-model opencv) for exact files",
		       base, base, lc_report_cv_model_name(pb.n), pb.max_px, pb.rms_px);

	snprintf(p[n].path, sizeof p[n].path, "%s.opencv.yaml", base);
	rc = lc_report_opencv_text(cell, &pb, result_path, &p[n].buf, diag);
	if (rc < 0)
		goto out;
	n++;
	snprintf(p[n].path, sizeof p[n].path, "%s.camera_info.yaml", base);
	rc = ros_text(&cell->camera, &pb, nl ? name : "lasercal", &p[n].buf, diag);
	if (rc < 0)
		goto out;
	n++;
	snprintf(p[n].path, sizeof p[n].path, "%s.pose.txt", base);
	rc = pose_text(cell, result_path, &p[n].buf, diag);
	if (rc < 0)
		goto out;
	n++;
	if (ds) {
		rc = lc_report_residuals_compute(cell, ds, &res, diag);
		if (rc < 0)
			goto out;
		snprintf(p[n].path, sizeof p[n].path, "%s.residuals.png", base);
		rc = lc_report_residual_png(&res, sol->rms_px, &p[n].buf, diag);
		if (rc < 0)
			goto out;
		residual_at = n++;
		first_overlay = n;
		/* the samples the solve left out, by their index in the dataset */
		rejected = calloc(ds->n_samples ? ds->n_samples : 1, 1);
		if (!rejected) {
			rc = lc_fail(diag, LC_ENOMEM, "out of memory");
			goto out;
		}
		for (size_t k = 0; k < sol->n_rejected && k < LC_MAX_REJECTED; k++)
			if (sol->rejected[k].sample >= 0 && (size_t)sol->rejected[k].sample < ds->n_samples)
				rejected[sol->rejected[k].sample] = 1;
		for (int pl = 0; pl < cell->n_planes; pl++) {
			char frame[1024];
			snprintf(p[n].path, sizeof p[n].path, "%s.plane%d.png", base, pl);
			rc = lc_report_overlay_png(cell, ds, pl, rejected, &p[n].buf, frame, diag);
			if (rc < 0)
				goto out;
			n++;
		}
	}
	rc = commit(p, n, diag);
	if (rc < 0)
		goto out;

	copy_str(files->opencv, sizeof files->opencv, p[0].path);
	copy_str(files->camera_info, sizeof files->camera_info, p[1].path);
	copy_str(files->pose, sizeof files->pose, p[2].path);
	if (residual_at >= 0) {
		copy_str(files->residuals_png, sizeof files->residuals_png, p[residual_at].path);
		files->residual_rms_px = res.rms;
	}
	if (first_overlay >= 0)
		for (int i = first_overlay; i < n; i++)
			copy_str(files->overlay[files->n_overlays++], sizeof files->overlay[0], p[i].path);
	files->opencv_max_err_px = pb.max_px;
	files->opencv_rms_px = pb.rms_px;
	copy_str(files->opencv_model, sizeof files->opencv_model, lc_report_cv_model_name(pb.n));
	files->skew_ignored_px = pb.skew_px;
out:
	for (int i = 0; i < (int)(sizeof p / sizeof p[0]); i++)
		free(p[i].buf.data);
	free(rejected);
	lc_report_residuals_free(&res);
	return rc;
}
