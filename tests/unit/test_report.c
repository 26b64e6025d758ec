/* The report next to a result: the OpenCV camera file reads back with
 * cv::FileStorage and its plumb_bob reproduces lasercal's model through
 * cv::projectPoints within the stated error; the ROS camera_info and the pose
 * file parse (libyaml) and agree with R, t; the PNGs decode at the right size
 * and show what they should; errors name the file and change nothing. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>

#include <ctype.h>
#include <dirent.h>
#include <errno.h>
#include <ftw.h>
#include <math.h>
#include <png.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "lasercal/dataset.h"
#include "lasercal/image.h"
#include "lasercal/link.h"
#include "lasercal/model.h"
#include "lasercal/render.h"
#include "lasercal/report.h"
#include "lasercal/synth.h"
#include "lasercal/yaml_util.h"
#include "report/report_internal.h"
#include "test_util.h"

#define DEG (M_PI / 180.0)

/* ------------------------------------------------------------ helpers */

/* Names in dir (not . and ..), sorted, joined with spaces. */
static void list_dir(const char *dir, char *out, size_t n)
{
	struct dirent **ents;
	int k = scandir(dir, &ents, NULL, alphasort);
	assert_true(k >= 0);
	out[0] = 0;
	for (int i = 0; i < k; i++) {
		if (strcmp(ents[i]->d_name, ".") && strcmp(ents[i]->d_name, "..")) {
			strncat(out, ents[i]->d_name, n - strlen(out) - 2);
			strncat(out, " ", n - strlen(out) - 1);
		}
		free(ents[i]);
	}
	free(ents);
}

static char *slurp(const char *path, size_t *len)
{
	FILE *f = fopen(path, "rb");
	if (!f)
		return NULL;
	char *buf = malloc(16 << 20);
	size_t n = fread(buf, 1, (16 << 20) - 1, f);
	buf[n] = 0;
	fclose(f);
	if (len)
		*len = n;
	return buf;
}

static void Rx(double a, double R[9])
{
	double c = cos(a * DEG), s = sin(a * DEG);
	double T[9] = { 1, 0, 0, 0, c, -s, 0, s, c };
	memcpy(R, T, sizeof T);
}
static void Ry(double a, double R[9])
{
	double c = cos(a * DEG), s = sin(a * DEG);
	double T[9] = { c, 0, s, 0, 1, 0, -s, 0, c };
	memcpy(R, T, sizeof T);
}
static void Rz(double a, double R[9])
{
	double c = cos(a * DEG), s = sin(a * DEG);
	double T[9] = { c, -s, 0, s, c, 0, 0, 0, 1 };
	memcpy(R, T, sizeof T);
}

/* The Staubli definition: R = Rx(rx) Ry(ry) Rz(rz). */
static void staubli_R(const double abc[3], double R[9])
{
	double A[9], B[9], C[9];
	Rx(abc[0], A);
	Ry(abc[1], B);
	Rz(abc[2], C);
	lc_mat3_mul(A, B, R);
	lc_mat3_mul(R, C, R);
}

static void quat_R(const double q[4], double R[9])
{
	double w = q[0], x = q[1], y = q[2], z = q[3];
	double T[9] = { 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
			2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
			2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y) };
	memcpy(R, T, sizeof T);
}

static double max_diff(const double *a, const double *b, int n)
{
	double m = 0;
	for (int i = 0; i < n; i++)
		m = fmax(m, fabs(a[i] - b[i]));
	return m;
}

/* An RGB PNG read with libpng's simplified API. */
typedef struct rgb {
	int w, h;
	unsigned char *px;
} rgb;

static int read_png(const char *path, rgb *out)
{
	png_image im;
	memset(&im, 0, sizeof im);
	im.version = PNG_IMAGE_VERSION;
	if (!png_image_begin_read_from_file(&im, path))
		return -1;
	im.format = PNG_FORMAT_RGB;
	out->w = (int)im.width;
	out->h = (int)im.height;
	out->px = malloc(PNG_IMAGE_SIZE(im));
	if (!png_image_finish_read(&im, NULL, out->px, 0, NULL)) {
		free(out->px);
		return -1;
	}
	return 0;
}

static const unsigned char *pix(const rgb *im, int x, int y)
{
	return im->px + 3 * ((size_t)y * im->w + x);
}

/* The overlay's frame (data area) pixel at (u, v) of the camera image. */
static const unsigned char *frame_pix(const rgb *im, int u, int v)
{
	lc_report_overlay_layout l;
	int cam_w, cam_h;
	/* the layout is a function of the camera size: find the one that fits */
	for (cam_w = 16; cam_w <= im->w; cam_w++) {
		lc_report_overlay_layout_of(cam_w, 2, &l);
		if (l.width == im->w)
			break;
	}
	for (cam_h = 2; cam_h <= im->h; cam_h++) {
		lc_report_overlay_layout_of(cam_w, cam_h, &l);
		if (l.height == im->h)
			break;
	}
	assert_int_equal(l.width, im->w);
	assert_int_equal(l.height, im->h);
	if (u < 0)
		u += cam_w;
	if (v < 0)
		v += cam_h;
	return pix(im, l.data[0] + u, l.data[1] + v);
}

/* t of the residual colour scale nearest to c (RGB), or -1 when c is not
 * within a few levels of the scale (background, text, curves, red marks). */
static double scale_t(const unsigned char *c)
{
	static unsigned char map[201][3];
	static int have_map;
	if (!have_map) {
		for (int k = 0; k <= 200; k++)
			lc_report_residual_colour(k / 200.0, map[k]);
		have_map = 1;
	}
	/* every colour of the scale has a channel <= 30: greys and white are not */
	if (c[0] > 42 && c[1] > 42 && c[2] > 42)
		return -1;
	double best = 1e9, bt = -1;
	for (int k = 0; k <= 200; k++) {
		const unsigned char *m = map[k];
		double d = abs(c[0] - m[0]) + abs(c[1] - m[1]) + abs(c[2] - m[2]);
		if (d < best) {
			best = d;
			bt = k / 200.0;
		}
	}
	return best <= 12 ? bt : -1;
}

static int rects_overlap(const int a[4], const int b[4])
{
	return a[0] < b[0] + b[2] && b[0] < a[0] + a[2] && a[1] < b[1] + b[3] && b[1] < a[1] + a[3];
}

/* ------------------------------------------------------------ the cell */

typedef struct fixture {
	lc_cell truth;
	lc_synth_set ss;
	size_t n;
	lc_dataset ds;
	lc_solution sol;
	char *dir;
} fixture;

/* A solution whose refined cell is the truth, and the dataset behind it.
 * Plane 0's first two samples get a rendered frame; the others have none. */
static void fixture_make(fixture *f, const char *cell, double image_px, int with_frames)
{
	memset(f, 0, sizeof *f);
	lc_diag d;
	assert_int_equal(lc_synth_cell(cell, &f->truth), 0);
	if (lc_synth_plan(&f->truth, NULL, &f->ss, &d) < 0)
		fail_msg("plan: %s", d.msg);
	f->n = f->ss.n;
	lc_synth_noise noise = { .image_px = image_px };
	if (lc_synth_observe(&f->truth, &f->ss, 60, &noise, 4242, &d) < 0)
		fail_msg("observe: %s", d.msg);
	f->dir = make_tmpdir("report");
	f->ds.dir = f->dir;
	f->ds.image_width = f->truth.camera.width;
	f->ds.image_height = f->truth.camera.height;
	snprintf(f->ds.laser, sizeof f->ds.laser, "line");
	f->ds.n_samples = f->n;
	f->ds.samples = calloc(f->n, sizeof *f->ds.samples);
	int framed = 0;
	for (size_t i = 0; i < f->n; i++) {
		lc_sample *s = &f->ds.samples[i];
		*s = f->ss.samples[i]; /* the points stay the synthetic set's */
		if (with_frames && s->plane == 0 && framed < 2) {
			char rel[64], path[1024];
			snprintf(rel, sizeof rel, "frame%zu.pgm", i);
			snprintf(path, sizeof path, "%s/%s", f->dir, rel);
			lc_canvas cv;
			lc_image img;
			lc_polyline pl = { 0 };
			lc_render_opts ro = { .noise = 1.0, .seed = 7 };
			assert_int_equal(lc_canvas_init(&cv, f->ds.image_width, f->ds.image_height, &d), 0);
			lc_canvas_background(&cv, 40, 0, 0);
			assert_int_equal(lc_report_sample_curve(&f->truth, s, 0, &pl), 0);
			lc_canvas_stripe(&cv, &pl, 1.5, 200);
			assert_int_equal(lc_image_alloc(&img, cv.width, cv.height, 8, 0, &d), 0);
			assert_int_equal(lc_render_finish(&cv, &ro, &img, &d), 0);
			assert_int_equal(lc_image_write_pgm(path, &img, &d), 0);
			lc_image_free(&img);
			lc_canvas_free(&cv);
			lc_polyline_free(&pl);
			s->image = strdup(rel);
			framed++;
		}
	}
	f->sol.refined = f->truth;
	f->sol.closed_form = f->truth;
	f->sol.converged = 1;
	f->sol.rms_px = image_px;
	f->sol.samples = f->n;
	f->sol.points = f->n * 60;
}

static void fixture_free(fixture *f)
{
	for (size_t i = 0; i < f->ds.n_samples; i++)
		free(f->ds.samples[i].image);
	free(f->ds.samples);
	lc_synth_free(&f->ss);
	/* LC_TEST_KEEP=1 keeps the files to look at. */
	if (getenv("LC_TEST_KEEP")) {
		printf("kept %s\n", f->dir);
		free(f->dir);
	} else {
		rm_tree(f->dir);
	}
}

static void out_path(const fixture *f, char *buf, size_t n)
{
	snprintf(buf, n, "%s/out/cal.yaml", f->dir);
	char d[1024];
	snprintf(d, sizeof d, "%s/out", f->dir);
	mkdir(d, 0755);
}

/* ------------------------------------------------------------ plumb_bob */

static void test_plumb_bob_distortion_free(void **state)
{
	(void)state;
	lc_cell c;
	lc_plumb_bob pb;
	lc_diag d;
	assert_int_equal(lc_synth_cell("paper-sim", &c), 0);
	assert_true(c.camera.k1 == 0 && c.camera.k2 == 0 && c.camera.p1 == 0 && c.camera.p2 == 0);
	assert_int_equal(lc_report_fit_plumb_bob(&c.camera, 4, &pb, &d), 0);
	for (int i = 0; i < 5; i++)
		assert_true(pb.D[i] == 0);
	assert_true(pb.max_px < 1e-9);
}

/* The fit is the least-squares optimum on its grid: no coefficient nudge
 * lowers the squared error.
 * So a large error is plumb_bob's limit, not the fit's. */
static void check_optimal(const lc_camera *cam, const lc_plumb_bob *pb)
{
	for (int j = 0; j < 5; j++)
		for (int sg = -1; sg <= 1; sg += 2) {
			double D[5];
			memcpy(D, pb->D, sizeof D);
			D[j] += sg * 1e-3 * fmax(fabs(D[j]), 1e-3);
			double s2 = 0;
			size_t m = 0;
			/* the fit's grid: every 4 px and the last row and column */
			for (int v = 0; v < cam->height; v = v + 4 < cam->height - 1 ? v + 4 : v == cam->height - 1 ? cam->height : cam->height - 1)
				for (int u = 0; u < cam->width; u = u + 4 < cam->width - 1 ? u + 4 : u == cam->width - 1 ? cam->width : cam->width - 1) {
					double xu[2], uv[2], uv0[2];
					lc_camera_undistort(cam, u, v, xu);
					lc_report_plumb_bob_project(cam, D, xu, uv);
					lc_report_plumb_bob_project(cam, pb->D, xu, uv0);
					double e = hypot(uv[0] - u, uv[1] - v), e0 = hypot(uv0[0] - u, uv0[1] - v);
					s2 += e * e - e0 * e0;
					m++;
				}
			if (s2 < -1e-9 * (double)m)
				fail_msg("coefficient %d nudged by %+d lowers the squared error", j, sg);
		}
}

/* cv::projectPoints of the undistorted points of a pixel grid (not the fit's)
 * lands on the pixels within the stated max. with_file_K projects with the
 * camera matrix as is (OpenCV ignores its skew entry, as the fit does), else
 * with an identity K and K applied here, skew included (lasercal's camera
 * with the fitted distortion: what the file would be if OpenCV kept skew). */
static double cv_grid_error(const lc_camera *cam, const double K[9], const double *D, int n_D, int with_file_K)
{
	size_t n = 0, cap = (size_t)(cam->width / 7 + 2) * (cam->height / 7 + 2);
	double *xyz = calloc(3 * cap, sizeof *xyz), *uv = calloc(2 * cap, sizeof *uv);
	double *pix_uv = calloc(2 * cap, sizeof *pix_uv);
	for (int v = 1; v < cam->height; v += 7)
		for (int u = 2; u < cam->width; u += 7) {
			double xu[2];
			lc_camera_undistort(cam, u, v, xu);
			xyz[3 * n] = xu[0];
			xyz[3 * n + 1] = xu[1];
			xyz[3 * n + 2] = 1;
			pix_uv[2 * n] = u;
			pix_uv[2 * n + 1] = v;
			n++;
		}
	const double I[9] = { 1, 0, 0, 0, 1, 0, 0, 0, 1 };
	lc_diag d;
	assert_int_equal(lc_report_cv_project(xyz, n, NULL, NULL, with_file_K ? K : I, D, n_D, uv, &d), 0);
	double worst = 0;
	for (size_t i = 0; i < n; i++) {
		double pu = uv[2 * i], pv = uv[2 * i + 1];
		if (!with_file_K) {
			double x = pu, y = pv;
			pu = K[0] * x + K[1] * y + K[2];
			pv = K[4] * y + K[5];
		}
		worst = fmax(worst, hypot(pu - pix_uv[2 * i], pv - pix_uv[2 * i + 1]));
	}
	free(xyz);
	free(uv);
	free(pix_uv);
	return worst;
}

static void test_plumb_bob_paper_real(void **state)
{
	(void)state;
	lc_cell c;
	lc_plumb_bob pb;
	lc_diag d;
	assert_int_equal(lc_synth_cell("paper-real", &c), 0);
	assert_int_equal(lc_report_fit_plumb_bob(&c.camera, 4, &pb, &d), 0);
	printf("paper-real 1280x1024: plumb_bob max %.3f px, RMS %.3f px; skew ignored by OpenCV: %.2f px\n",
	       pb.max_px, pb.rms_px, pb.skew_px);
	printf("  max within 25/50/75/100 %% of the radius: %.3f %.3f %.3f %.3f px\n", pb.max_px_by_radius[0],
	       pb.max_px_by_radius[1], pb.max_px_by_radius[2], pb.max_px_by_radius[3]);
	assert_true(pb.max_px_by_radius[3] == pb.max_px);
	for (int b = 1; b < 4; b++)
		assert_true(pb.max_px_by_radius[b] >= pb.max_px_by_radius[b - 1]);
	check_optimal(&c.camera, &pb);
	/* plumb_bob cannot express paper-real's strong inverse model (its
	 * tangential terms act on x_d, with r_d up to 0.72): measured 36.6 px
	 * max, 3.64 px RMS if OpenCV applied K's skew; as OpenCV uses the file
	 * (skew -0.0287 dropped: 15.8 px alone, the fit made for that) 40.3 px
	 * max, 8.88 px RMS. Pinned loosely so a worse fit is caught. */
	assert_true(pb.max_px < 42 && pb.rms_px < 9.5);
	double K[9] = { c.camera.fu, 0, c.camera.u0, 0, c.camera.fv, c.camera.v0, 0, 0, 1 };
	assert_true(cv_grid_error(&c.camera, K, pb.D, 5, 1) <= pb.max_px + 1e-9);
	assert_true(fabs(pb.skew_px - fabs(c.camera.skew * c.camera.fu) *
					  fmax(c.camera.v0, c.camera.height - 1 - c.camera.v0) / c.camera.fv) < 1e-9);

	/* A usual lens on paper-real's K (k1 0.2, k2 0.05, p 1e-3) is within 0.5 px
	 * (measured 0.377 px max); paper-real's coefficients scaled by 1/4 still
	 * give ~3 px: the tangential terms are what plumb_bob cannot follow. */
	lc_camera m = c.camera;
	m.k1 = 0.2;
	m.k2 = 0.05;
	m.p1 = 0.001;
	m.p2 = -0.001;
	m.skew = 0;
	assert_int_equal(lc_report_fit_plumb_bob(&m, 4, &pb, &d), 0);
	printf("usual lens on paper-real's K: plumb_bob max %.3f px, RMS %.3f px\n", pb.max_px, pb.rms_px);
	assert_true(pb.max_px <= 0.5);
	double Km[9] = { m.fu, 0, m.u0, 0, m.fv, m.v0, 0, 0, 1 };
	assert_true(cv_grid_error(&m, Km, pb.D, 5, 1) <= pb.max_px + 1e-9);
	check_optimal(&m, &pb);

	/* The richer OpenCV models are no way out for paper-real either. */
	for (int nk = 8; nk <= 12; nk += 4) {
		lc_plumb_bob rb;
		assert_int_equal(lc_report_fit_opencv(&c.camera, nk, 8, &rb, &d), 0);
		printf("paper-real, %d OpenCV coefficients: max %.3f px, RMS %.3f px\n", nk, rb.max_px, rb.rms_px);
	}
	assert_int_equal(lc_report_fit_opencv(&c.camera, 6, 4, &pb, &d), LC_EINVAL);
}

/* ------------------------------------------------------------ the files */

static double num_at(lc_yaml_doc *doc, yaml_node_t *seq, size_t i)
{
	yaml_node_t *n = lc_yaml_seq_at(doc, seq, i);
	assert_non_null(n);
	double v;
	lc_diag d;
	if (lc_yaml_get_double(doc, n, "test", 0, &v, &d) < 0)
		fail_msg("%s", d.msg);
	return v;
}

static void get_nums(lc_yaml_doc *doc, yaml_node_t *seq, double *v, size_t n)
{
	assert_non_null(seq);
	assert_int_equal(lc_yaml_seq_len(seq), n);
	for (size_t i = 0; i < n; i++)
		v[i] = num_at(doc, seq, i);
}

static void check_ros(const char *path, const lc_cell *c, const double *D, int n_D)
{
	lc_yaml_doc doc;
	lc_diag d;
	if (lc_yaml_load_file(&doc, path, &d) < 0)
		fail_msg("%s", d.msg);
	yaml_node_t *root = lc_yaml_root(&doc);
	static const char *keys[] = { "image_width", "image_height", "camera_name", "camera_matrix",
				      "distortion_model", "distortion_coefficients", "rectification_matrix",
				      "projection_matrix" };
	for (size_t i = 0; i < sizeof keys / sizeof keys[0]; i++)
		if (!lc_yaml_map_get(&doc, root, keys[i]))
			fail_msg("%s: no key %s", path, keys[i]);
	int w, h;
	assert_int_equal(lc_yaml_get_int(&doc, lc_yaml_map_get(&doc, root, "image_width"), "w", &w, &d), 0);
	assert_int_equal(lc_yaml_get_int(&doc, lc_yaml_map_get(&doc, root, "image_height"), "h", &h, &d), 0);
	assert_int_equal(w, c->camera.width);
	assert_int_equal(h, c->camera.height);
	const char *model, *name;
	assert_int_equal(lc_yaml_get_string(&doc, lc_yaml_map_get(&doc, root, "camera_name"), "n", &name, &d), 0);
	assert_true(*name);
	for (const char *q = name; *q; q++)
		if (!isalnum((unsigned char)*q) && *q != '_')
			fail_msg("camera_name '%s' is not [A-Za-z0-9_]", name);
	assert_int_equal(lc_yaml_get_string(&doc, lc_yaml_map_get(&doc, root, "distortion_model"), "m", &model, &d), 0);
	assert_string_equal(model, n_D == 5 ? "plumb_bob" : "rational_polynomial");
	struct {
		const char *key;
		int rows, cols;
	} mats[] = { { "camera_matrix", 3, 3 }, { "distortion_coefficients", 1, n_D },
		     { "rectification_matrix", 3, 3 }, { "projection_matrix", 3, 4 } };
	double v[4][12];
	for (int k = 0; k < 4; k++) {
		yaml_node_t *m = lc_yaml_map_get(&doc, root, mats[k].key);
		int rows, cols;
		assert_int_equal(lc_yaml_get_int(&doc, lc_yaml_map_get(&doc, m, "rows"), "r", &rows, &d), 0);
		assert_int_equal(lc_yaml_get_int(&doc, lc_yaml_map_get(&doc, m, "cols"), "c", &cols, &d), 0);
		assert_int_equal(rows, mats[k].rows);
		assert_int_equal(cols, mats[k].cols);
		get_nums(&doc, lc_yaml_map_get(&doc, m, "data"), v[k], (size_t)(rows * cols));
	}
	const lc_camera *k = &c->camera;
	/* K[0][1] is 0: image_geometry, like OpenCV, ignores it */
	double K[9] = { k->fu, 0, k->u0, 0, k->fv, k->v0, 0, 0, 1 };
	double I[9] = { 1, 0, 0, 0, 1, 0, 0, 0, 1 };
	double P[12] = { K[0], K[1], K[2], 0, 0, K[4], K[5], 0, 0, 0, 1, 0 };
	assert_memory_equal(v[0], K, sizeof K);
	assert_memory_equal(v[1], D, (size_t)n_D * sizeof(double));
	assert_memory_equal(v[2], I, sizeof I);
	assert_memory_equal(v[3], P, sizeof P);
	lc_yaml_doc_free(&doc);
}

static void check_pose(const char *path, const lc_cell *c)
{
	lc_yaml_doc doc;
	lc_diag d;
	if (lc_yaml_load_file(&doc, path, &d) < 0)
		fail_msg("%s", d.msg);
	yaml_node_t *root = lc_yaml_root(&doc);
	const double *R = c->camera_in_base.R, *t = c->camera_in_base.t;
	yaml_node_t *T = lc_yaml_map_get(&doc, root, "T_base_camera");
	assert_non_null(T);
	assert_int_equal(lc_yaml_seq_len(T), 4);
	double rows[4][4];
	for (int i = 0; i < 4; i++)
		get_nums(&doc, lc_yaml_seq_at(&doc, T, (size_t)i), rows[i], 4);
	for (int i = 0; i < 3; i++) {
		for (int j = 0; j < 3; j++)
			assert_true(rows[i][j] == R[3 * i + j]);
		assert_true(rows[i][3] == t[i]);
	}
	assert_true(rows[3][0] == 0 && rows[3][1] == 0 && rows[3][2] == 0 && rows[3][3] == 1);

	double q[4], Rq[9];
	get_nums(&doc, lc_yaml_map_get(&doc, root, "quaternion_wxyz"), q, 4);
	assert_true(fabs(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3] - 1) < 1e-12);
	assert_true(q[0] >= 0);
	quat_R(q, Rq);
	assert_true(max_diff(Rq, R, 9) < 1e-12);

	double zyx[3], Rzyx[9];
	get_nums(&doc, lc_yaml_map_get(&doc, root, "zyx_deg"), zyx, 3);
	lc_rot_from_zyx_deg(zyx, Rzyx);
	assert_true(max_diff(Rzyx, R, 9) < 1e-12);

	double st[6], Rs[9];
	get_nums(&doc, lc_yaml_map_get(&doc, root, "staubli_xyz_rxryrz"), st, 6);
	assert_true(max_diff(st, t, 3) == 0);
	staubli_R(st + 3, Rs);
	assert_true(max_diff(Rs, R, 9) < 1e-12);
	assert_true(st[4] >= -90 && st[4] <= 90);
	/* The same frame as the robot link's conversion (one convention). */
	double link[6];
	assert_int_equal(lc_staubli_from_rigid(&c->camera_in_base, link), 0);
	assert_true(max_diff(link, st, 6) < 1e-9);

	yaml_node_t *Ti = lc_yaml_map_get(&doc, root, "T_camera_base");
	assert_non_null(Ti);
	double inv[4][4];
	for (int i = 0; i < 4; i++)
		get_nums(&doc, lc_yaml_seq_at(&doc, Ti, (size_t)i), inv[i], 4);
	for (int i = 0; i < 3; i++)
		for (int j = 0; j < 3; j++) {
			double s = inv[i][3] * (i == j ? 0 : 0);
			for (int k = 0; k < 3; k++)
				s += inv[i][k] * rows[k][j];
			assert_true(fabs(s - (i == j)) < 1e-12);
		}
	for (int i = 0; i < 3; i++) {
		double s = inv[i][3];
		for (int k = 0; k < 3; k++)
			s += inv[i][k] * t[k];
		assert_true(fabs(s) < 1e-9);
	}
	double la[3];
	get_nums(&doc, lc_yaml_map_get(&doc, root, "laser_in_hand_a"), la, 3);
	assert_memory_equal(la, c->laser_a, sizeof la);
	yaml_node_t *wp = lc_yaml_map_get(&doc, root, "working_planes_a");
	assert_int_equal(lc_yaml_seq_len(wp), (size_t)c->n_planes);
	for (int p = 0; p < c->n_planes; p++) {
		double a[3];
		get_nums(&doc, lc_yaml_seq_at(&doc, wp, (size_t)p), a, 3);
		assert_memory_equal(a, c->plane_a[p], sizeof a);
	}
	lc_yaml_doc_free(&doc);
}

static void check_opencv(const char *path, const lc_cell *c, const lc_report_files *files)
{
	lc_report_opencv_file o;
	lc_diag d;
	if (lc_report_opencv_read(path, &o, &d) < 0)
		fail_msg("%s", d.msg);
	const lc_camera *k = &c->camera;
	double K[9] = { k->fu, 0, k->u0, 0, k->fv, k->v0, 0, 0, 1 };
	assert_int_equal(o.image_width, k->width);
	assert_int_equal(o.image_height, k->height);
	lc_plumb_bob pb;
	assert_int_equal(lc_report_export_model(k, 4, &pb, &d), 0);
	assert_string_equal(o.distortion_model, lc_report_cv_model_name(pb.n));
	assert_string_equal(o.distortion_model, files->opencv_model);
	assert_int_equal(o.n_D, pb.n);
	assert_memory_equal(o.K, K, sizeof K);
	/* The coefficients round-trip exactly (FileStorage writes 17 digits). */
	assert_memory_equal(o.D, pb.D, (size_t)pb.n * sizeof(double));
	assert_true(o.max_px == files->opencv_max_err_px && o.max_px == pb.max_px);
	assert_true(o.rms_px == files->opencv_rms_px);
	assert_memory_equal(o.R, c->camera_in_base.R, sizeof o.R);
	assert_memory_equal(o.t, c->camera_in_base.t, sizeof o.t);
	/* The file's own K and D through cv::projectPoints: within the stated max. */
	assert_true(cv_grid_error(k, o.K, o.D, o.n_D, 1) <= o.max_px + 1e-9);

	/* rvec/tvec project base points like lasercal, within the fit's error. */
	double xyz[3 * 25], uv[2 * 25];
	int n = 0;
	for (int i = -2; i <= 2; i++)
		for (int j = -2; j <= 2; j++) {
			double pc[3] = { 0.08 * i * 400, 0.08 * j * 400, 400 }, pb3[3];
			lc_mat3_apply(c->camera_in_base.R, pc, pb3);
			for (int a = 0; a < 3; a++)
				xyz[3 * n + a] = pb3[a] + c->camera_in_base.t[a];
			n++;
		}
	const double I[9] = { 1, 0, 0, 0, 1, 0, 0, 0, 1 };
	assert_int_equal(lc_report_cv_project(xyz, (size_t)n, o.rvec, o.tvec, I, o.D, o.n_D, uv, &d), 0);
	for (int i = 0; i < n; i++) {
		double ref[2];
		assert_int_equal(lc_project_base_point(c, xyz + 3 * i, ref), 0);
		double pu = o.K[0] * uv[2 * i] + o.K[1] * uv[2 * i + 1] + o.K[2];
		double pv = o.K[4] * uv[2 * i + 1] + o.K[5];
		if (hypot(pu - ref[0], pv - ref[1]) > o.max_px + 1e-6)
			fail_msg("base point %d: OpenCV (%.3f %.3f) lasercal (%.3f %.3f)", i, pu, pv, ref[0], ref[1]);
	}
}

static void check_pngs(const fixture *f, const lc_report_files *files, int framed_plane)
{
	rgb im;
	assert_int_equal(read_png(files->residuals_png, &im), 0);
	assert_int_equal(im.w, 1400);
	assert_int_equal(im.h, 1000);
	free(im.px);
	assert_int_equal(files->n_overlays, f->truth.n_planes);
	for (int p = 0; p < files->n_overlays; p++) {
		char want[64];
		snprintf(want, sizeof want, ".plane%d.png", p);
		assert_non_null(strstr(files->overlay[p], want));
		assert_int_equal(read_png(files->overlay[p], &im), 0);
		/* The frame 1:1 inside margins for the axes, scale and legend. */
		lc_report_overlay_layout lay;
		lc_report_overlay_layout_of(f->truth.camera.width, f->truth.camera.height, &lay);
		assert_int_equal(im.w, lay.width);
		assert_int_equal(im.h, lay.height);
		assert_int_equal(lay.data[2], f->truth.camera.width);
		assert_int_equal(lay.data[3], f->truth.camera.height);
		/* Background: the frame's (~40) where one was captured, grey 96 elsewhere. */
		const unsigned char *bg = frame_pix(&im, -2, -2);
		if (p == framed_plane)
			assert_true(abs(bg[0] - 40) < 12 && bg[0] == bg[1] && bg[1] == bg[2]);
		else
			assert_true(bg[0] == 96 && bg[1] == 96 && bg[2] == 96);
		/* Curves in magenta, centres in the residual scale's colours are
		 * drawn in the frame. */
		size_t magenta = 0, scaled = 0;
		for (int y = lay.data[1]; y < lay.data[1] + lay.data[3]; y++)
			for (int x = lay.data[0]; x < lay.data[0] + lay.data[2]; x++) {
				const unsigned char *c = pix(&im, x, y);
				magenta += c[0] > 200 && c[1] < 60 && c[2] > 200;
				scaled += scale_t(c) >= 0;
			}
		if (magenta < 1000 || scaled < 1000)
			fail_msg("plane %d overlay: %zu magenta, %zu residual-coloured pixels", p, magenta, scaled);
		free(im.px);
	}
}

static void test_report_paper_real(void **state)
{
	(void)state;
	fixture f;
	fixture_make(&f, "paper-real", 0.1, 1);
	char res[1024];
	out_path(&f, res, sizeof res);
	lc_report_files files;
	lc_diag d;
	struct timespec t0, t1;
	clock_gettime(CLOCK_MONOTONIC, &t0);
	if (lc_report_write(res, &f.sol, &f.ds, &files, &d) < 0)
		fail_msg("%s", d.msg);
	clock_gettime(CLOCK_MONOTONIC, &t1);
	printf("report written in %.2f s\n", (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec));
	printf("report: OpenCV file (%s) max %.3f px RMS %.3f px, residual RMS %.4f px\n", files.opencv_model,
	       files.opencv_max_err_px, files.opencv_rms_px, files.residual_rms_px);
	char listing[4096], odir[1100];
	snprintf(odir, sizeof odir, "%s/out", f.dir);
	list_dir(odir, listing, sizeof listing);
	assert_string_equal(listing, "cal.camera_info.yaml cal.opencv.yaml cal.plane0.png cal.plane1.png "
				     "cal.plane2.png cal.pose.txt cal.residuals.png ");
	check_opencv(files.opencv, &f.truth, &files);
	lc_plumb_bob pb;
	assert_int_equal(lc_report_export_model(&f.truth.camera, 4, &pb, &d), 0);
	check_ros(files.camera_info, &f.truth, pb.D, pb.n);
	check_pose(files.pose, &f.truth);
	check_pngs(&f, &files, 0);
	/* Point-to-curve residuals of N(0, 0.1 px) per axis centres: RMS ~0.1. */
	assert_true(files.residual_rms_px > 0.085 && files.residual_rms_px < 0.115);
	fixture_free(&f);
}

static void test_report_undistorted_camera(void **state)
{
	(void)state;
	fixture f;
	fixture_make(&f, "paper-sim", 0, 0);
	char res[1024];
	out_path(&f, res, sizeof res);
	lc_report_files files;
	lc_diag d;
	if (lc_report_write(res, &f.sol, &f.ds, &files, &d) < 0)
		fail_msg("%s", d.msg);
	assert_true(files.opencv_max_err_px < 1e-9);
	check_opencv(files.opencv, &f.truth, &files);
	double zero[5] = { 0 };
	check_ros(files.camera_info, &f.truth, zero, 5);
	check_pose(files.pose, &f.truth);
	check_pngs(&f, &files, -1);
	/* Noise-free centres lie on their curves. */
	assert_true(files.residual_rms_px < 0.01);
	/* No dataset: no pictures, and the text files still come out. */
	assert_int_equal(lc_report_write(res, &f.sol, NULL, &files, &d), 0);
	assert_int_equal(files.n_overlays, 0);
	assert_string_equal(files.residuals_png, "");
	assert_true(isnan(files.residual_rms_px));
	assert_int_equal(lc_report_write(res, &f.sol, NULL, NULL, &d), 0);
	fixture_free(&f);
}

/* Samples the solve left out (fit.rejected, issue 15) are marked in red on
 * their plane's overlay and on no other. */
static size_t red_pixels(const char *png)
{
	rgb im;
	assert_int_equal(read_png(png, &im), 0);
	size_t red = 0;
	for (int y = 0; y < im.h; y++)
		for (int x = 0; x < im.w; x++) {
			const unsigned char *c = pix(&im, x, y);
			red += c[0] > 200 && c[1] < 80 && c[2] < 80;
		}
	free(im.px);
	return red;
}

static void test_report_rejected_marked(void **state)
{
	(void)state;
	fixture f;
	fixture_make(&f, "paper-sim", 0, 0);
	char res[1024];
	out_path(&f, res, sizeof res);
	lc_report_files files;
	lc_diag d;
	assert_int_equal(lc_report_write(res, &f.sol, &f.ds, &files, &d), 0);
	size_t before[3];
	for (int p = 0; p < 3; p++)
		before[p] = red_pixels(files.overlay[p]);
	/* two samples of plane 1 left out */
	size_t k = 0;
	for (size_t i = 0; i < f.ds.n_samples && k < 2; i++)
		if (f.ds.samples[i].plane == 1) {
			f.sol.rejected[k].sample = (int)i;
			snprintf(f.sol.rejected[k].reason, sizeof f.sol.rejected[k].reason, "test");
			k++;
		}
	f.sol.n_rejected = k;
	assert_int_equal(lc_report_write(res, &f.sol, &f.ds, &files, &d), 0);
	size_t after[3];
	for (int p = 0; p < 3; p++)
		after[p] = red_pixels(files.overlay[p]);
	printf("red pixels before/after: plane 0 %zu/%zu, plane 1 %zu/%zu, plane 2 %zu/%zu\n", before[0], after[0],
	       before[1], after[1], before[2], after[2]);
	assert_true(after[1] > before[1] + 200);
	assert_true(after[0] == before[0] && after[2] == before[2]);
	fixture_free(&f);
}

/* Pixels of the overlay in rectangle r whose colour is on the residual scale
 * at t >= t_min. */
static size_t scale_pixels(const rgb *im, const int r[4], double t_min)
{
	size_t n = 0;
	for (int y = r[1]; y < r[1] + r[3]; y++)
		for (int x = r[0]; x < r[0] + r[2]; x++)
			n += scale_t(pix(im, x, y)) >= t_min;
	return n;
}

static size_t red_in(const rgb *im, const int r[4])
{
	size_t n = 0;
	for (int y = r[1]; y < r[1] + r[3]; y++)
		for (int x = r[0]; x < r[0] + r[2]; x++) {
			const unsigned char *c = pix(im, x, y);
			n += c[0] > 200 && c[1] < 80 && c[2] < 80;
		}
	return n;
}

/* The median scale t under a sample's centres in the frame (those with a
 * scale colour: the marks thin a stripe to one per 9 px), -1 for none. */
static double sample_t(const rgb *im, const lc_sample *s)
{
	double *t = malloc((s->n_points + 1) * sizeof *t);
	size_t n = 0;
	for (size_t k = 0; k < s->n_points; k++) {
		double v = scale_t(frame_pix(im, (int)lround(s->points[2 * k]), (int)lround(s->points[2 * k + 1])));
		if (v >= 0)
			t[n++] = v;
	}
	for (size_t i = 1; i < n; i++)  /* insertion sort: 60 values */
		for (size_t j = i; j > 0 && t[j - 1] > t[j]; j--) {
			double x = t[j];
			t[j] = t[j - 1];
			t[j - 1] = x;
		}
	double m = n ? t[n / 2] : -1;
	free(t);
	return m;
}

/* A bad stripe shows (issue 17 item 10): one sample's centres shifted 5 px
 * get the scale's hot colour in the frame and in the magnified panel while
 * a clean dataset has none; the scale bar runs cold to hot; the parts of the
 * picture do not overlap; rejected, the sample becomes red crosses. */
static void test_overlay_bad_stripe(void **state)
{
	(void)state;
	fixture f;
	fixture_make(&f, "paper-sim", 0.1, 0);
	char res[1024];
	out_path(&f, res, sizeof res);
	lc_report_files files;
	lc_diag d;
	lc_report_overlay_layout lay;
	lc_report_overlay_layout_of(f.truth.camera.width, f.truth.camera.height, &lay);
	const int *parts[4] = { lay.data, lay.panel, lay.scale, lay.legend };
	for (int a = 0; a < 4; a++) {
		assert_true(parts[a][0] >= 0 && parts[a][1] >= 0 && parts[a][0] + parts[a][2] <= lay.width &&
			    parts[a][1] + parts[a][3] <= lay.height);
		for (int b = a + 1; b < 4; b++)
			if (rects_overlap(parts[a], parts[b]))
				fail_msg("overlay parts %d and %d overlap", a, b);
	}
	/* the bad sample and a good one of plane 0, both with centres in the image */
	size_t bad = (size_t)-1, good = (size_t)-1;
	for (size_t i = 0; i < f.ds.n_samples && good == (size_t)-1; i++) {
		const lc_sample *s = &f.ds.samples[i];
		const double *m = s->n_points >= 20 ? s->points + 2 * (s->n_points / 2) : NULL;
		if (s->plane != 0 || !m || m[0] < 10 || m[1] < 10 || m[0] > f.truth.camera.width - 10 ||
		    m[1] > f.truth.camera.height - 10)
			continue;
		if (bad == (size_t)-1)
			bad = i;
		else
			good = i;
	}
	assert_true(bad != (size_t)-1 && good != (size_t)-1);
	lc_sample *sb = &f.ds.samples[bad], *sg = &f.ds.samples[good];

	assert_int_equal(lc_report_write(res, &f.sol, &f.ds, &files, &d), 0);
	rgb im;
	assert_int_equal(read_png(files.overlay[0], &im), 0);
	size_t hot_clean = scale_pixels(&im, lay.data, 0.8), hot_panel_clean = scale_pixels(&im, lay.panel, 0.8);
	double t_good = sample_t(&im, sg);
	/* The bar: hot at the top, cold at the bottom. */
	int bx = lay.scale[0] + lay.scale[2] / 2;
	double t_top = scale_t(pix(&im, bx, lay.scale[1] + 2)), t_bot = scale_t(pix(&im, bx, lay.scale[1] + lay.scale[3] - 3));
	/* The legend is text (dark ink) below the panel. */
	size_t ink = 0;
	for (int y = lay.legend[1]; y < lay.legend[1] + lay.legend[3]; y++)
		for (int x = lay.legend[0]; x < lay.legend[0] + lay.legend[2]; x++) {
			const unsigned char *c = pix(&im, x, y);
			ink += c[0] < 100 && c[1] < 100 && c[2] < 100;
		}
	free(im.px);
	printf("clean: %zu hot pixels in the frame, %zu in the panel; good sample t %.2f; bar t %.2f..%.2f; legend ink %zu\n",
	       hot_clean, hot_panel_clean, t_good, t_bot, t_top, ink);
	assert_true(hot_clean == 0 && hot_panel_clean == 0);
	assert_true(t_good >= 0 && t_good < 0.5);
	assert_true(t_top > 0.95 && t_bot >= 0 && t_bot < 0.05);
	assert_true(ink > 500);

	/* 5 px across the stripe (its chord's normal) */
	double ex = sb->points[2 * (sb->n_points - 1)] - sb->points[0];
	double ey = sb->points[2 * (sb->n_points - 1) + 1] - sb->points[1], el = hypot(ex, ey);
	for (size_t k = 0; k < sb->n_points; k++) {
		sb->points[2 * k] += 5 * -ey / el;
		sb->points[2 * k + 1] += 5 * ex / el;
	}
	assert_int_equal(lc_report_write(res, &f.sol, &f.ds, &files, &d), 0);
	assert_int_equal(read_png(files.overlay[0], &im), 0);
	size_t hot = scale_pixels(&im, lay.data, 0.8), hot_panel = scale_pixels(&im, lay.panel, 0.8);
	double t_bad = sample_t(&im, sb);
	t_good = sample_t(&im, sg);
	size_t red = red_in(&im, lay.data);
	free(im.px);
	printf("bad stripe: %zu hot pixels in the frame, %zu in the panel; bad sample t %.2f, good %.2f; red %zu\n", hot,
	       hot_panel, t_bad, t_good, red);
	assert_true(hot > 200 && hot_panel > 50);
	assert_true(t_bad > 0.8);
	assert_true(t_good >= 0 && t_good < 0.2);
	assert_int_equal(red, 0);

	/* Left out of the fit: red crosses in the frame and the panel, nothing hot. */
	f.sol.rejected[0].sample = (int)bad;
	snprintf(f.sol.rejected[0].reason, sizeof f.sol.rejected[0].reason, "test");
	f.sol.n_rejected = 1;
	assert_int_equal(lc_report_write(res, &f.sol, &f.ds, &files, &d), 0);
	assert_int_equal(read_png(files.overlay[0], &im), 0);
	size_t red_frame = red_in(&im, lay.data), red_panel = red_in(&im, lay.panel);
	hot = scale_pixels(&im, lay.data, 0.8);
	free(im.px);
	printf("rejected: %zu red pixels in the frame, %zu in the panel, %zu hot\n", red_frame, red_panel, hot);
	assert_true(red_frame > 200 && red_panel > 50);
	assert_int_equal(hot, 0);
	fixture_free(&f);
}

/* No samples at all, and a plane nobody imaged: grey overlays, an empty
 * residual plot, still every file. */
static void test_report_empty_dataset(void **state)
{
	(void)state;
	fixture f;
	fixture_make(&f, "paper-sim", 0, 0);
	size_t n = f.ds.n_samples;
	char res[1024];
	out_path(&f, res, sizeof res);
	lc_report_files files;
	lc_diag d;
	f.ds.n_samples = 0;
	assert_int_equal(lc_report_write(res, &f.sol, &f.ds, &files, &d), 0);
	assert_true(isnan(files.residual_rms_px));
	rgb im;
	assert_int_equal(read_png(files.residuals_png, &im), 0);
	free(im.px);
	assert_int_equal(files.n_overlays, f.truth.n_planes);
	for (int p = 0; p < files.n_overlays; p++) {
		assert_int_equal(read_png(files.overlay[p], &im), 0);
		/* Nothing but data is drawn in the frame: no legend, no ticks. */
		lc_report_overlay_layout lay;
		lc_report_overlay_layout_of(f.truth.camera.width, f.truth.camera.height, &lay);
		for (int y = lay.data[1]; y < lay.data[1] + lay.data[3]; y++)
			for (int x = lay.data[0]; x < lay.data[0] + lay.data[2]; x++)
				if (pix(&im, x, y)[0] != 96 || pix(&im, x, y)[1] != 96)
					fail_msg("plane %d: an empty frame has (%d, %d) drawn", p, x, y);
		free(im.px);
	}
	/* Samples of plane 2 only: planes 0 and 1 still get their overlay. */
	f.ds.n_samples = n;
	for (size_t i = 0; i < n; i++)
		if (f.ds.samples[i].plane != 2)
			f.ds.samples[i].n_points = 0;
	/* A stale .tmp of a crashed run does not get in the way. */
	char stale[1100];
	snprintf(stale, sizeof stale, "%s.tmp", files.pose);
	FILE *fp = fopen(stale, "w");
	fputs("half", fp);
	fclose(fp);
	assert_int_equal(lc_report_write(res, &f.sol, &f.ds, &files, &d), 0);
	assert_int_equal(access(stale, F_OK), -1);
	assert_true(files.residual_rms_px < 0.01);
	f.ds.n_samples = n;
	fixture_free(&f);
}

/* Hand-computed poses: R = Rx(90) Rz(90) = [[0 -1 0] [0 0 -1] [1 0 0]] is the
 * Staubli frame (90, 0, 90) and the quaternion (0.5, 0.5, -0.5, 0.5); at the
 * pole R = Ry(90) Rz(30) it is (0, 90, 30). Random rotations round-trip. */
static void test_pose_cases(void **state)
{
	(void)state;
	fixture f;
	memset(&f, 0, sizeof f);
	f.dir = make_tmpdir("report");
	assert_int_equal(lc_synth_cell("paper-sim", &f.truth), 0);
	f.sol.refined = f.truth;
	char res[1024];
	snprintf(res, sizeof res, "%s/cell-2.pose.yaml", f.dir);
	lc_diag d;
	lc_report_files files;

	static const double R1[9] = { 0, -1, 0, 0, 0, -1, 1, 0, 0 };
	memcpy(f.sol.refined.camera_in_base.R, R1, sizeof R1);
	f.sol.refined.camera_in_base.t[0] = 100;
	f.sol.refined.camera_in_base.t[1] = 200;
	f.sol.refined.camera_in_base.t[2] = 300;
	assert_int_equal(lc_report_write(res, &f.sol, NULL, &files, &d), 0);
	check_pose(files.pose, &f.sol.refined);
	char *ros = slurp(files.camera_info, NULL);
	assert_non_null(strstr(ros, "\ncamera_name: \"cell_2_pose\"\n"));
	free(ros);
	lc_yaml_doc doc;
	assert_int_equal(lc_yaml_load_file(&doc, files.pose, &d), 0);
	double st[6], q[4];
	get_nums(&doc, lc_yaml_map_get(&doc, lc_yaml_root(&doc), "staubli_xyz_rxryrz"), st, 6);
	get_nums(&doc, lc_yaml_map_get(&doc, lc_yaml_root(&doc), "quaternion_wxyz"), q, 4);
	lc_yaml_doc_free(&doc);
	const double want_st[6] = { 100, 200, 300, 90, 0, 90 }, want_q[4] = { 0.5, 0.5, -0.5, 0.5 };
	assert_true(max_diff(st, want_st, 6) < 1e-12);
	assert_true(max_diff(q, want_q, 4) < 1e-15);
	char *text = slurp(files.pose, NULL);
	assert_non_null(strstr(text, "# for VAL3: {100.000, 200.000, 300.000, 90.0000, 0.0000, 90.0000}"));
	assert_non_null(strstr(text, "w x y z"));
	free(text);

	double R2[9], abc[3] = { 0, 90, 30 };
	staubli_R(abc, R2);
	memcpy(f.sol.refined.camera_in_base.R, R2, sizeof R2);
	assert_int_equal(lc_report_write(res, &f.sol, NULL, &files, &d), 0);
	check_pose(files.pose, &f.sol.refined);
	assert_int_equal(lc_yaml_load_file(&doc, files.pose, &d), 0);
	get_nums(&doc, lc_yaml_map_get(&doc, lc_yaml_root(&doc), "staubli_xyz_rxryrz"), st, 6);
	lc_yaml_doc_free(&doc);
	assert_true(fabs(st[3]) < 1e-9 && fabs(st[4] - 90) < 1e-9 && fabs(st[5] - 30) < 1e-6);

	/* Random rotations, including the quaternion's four branches. */
	lc_rng rng;
	uint64_t seed = getenv("LC_TEST_SEED") ? strtoull(getenv("LC_TEST_SEED"), NULL, 0) : 20261213;
	printf("seed %llu (LC_TEST_SEED)\n", (unsigned long long)seed);
	lc_rng_seed(&rng, seed);
	for (int it = 0; it < 40; it++) {
		double axis[3] = { lc_rng_gauss(&rng), lc_rng_gauss(&rng), lc_rng_gauss(&rng) };
		double ang = it < 4 ? 179.9 + 0.02 * it : 360 * lc_rng_uniform(&rng) - 180;
		lc_rot_axis_angle_deg(axis, ang, f.sol.refined.camera_in_base.R);
		double qq[4], Rq[9];
		lc_report_quat_from_R(f.sol.refined.camera_in_base.R, qq);
		quat_R(qq, Rq);
		assert_true(max_diff(Rq, f.sol.refined.camera_in_base.R, 9) < 1e-12);
		if (it % 8 == 0) {
			assert_int_equal(lc_report_write(res, &f.sol, NULL, &files, &d), 0);
			check_pose(files.pose, &f.sol.refined);
		}
	}
	fixture_free(&f);
}

/* ------------------------------------------------------------ errors */

static void test_errors(void **state)
{
	(void)state;
	fixture f;
	fixture_make(&f, "paper-real", 0.1, 1);
	lc_diag d;
	char res[1200], odir[1100], listing[4096];
	snprintf(odir, sizeof odir, "%s/out", f.dir);

	/* The directory is a regular file: nothing can be created. */
	FILE *fp = fopen(odir, "w");
	assert_non_null(fp);
	fclose(fp);
	snprintf(res, sizeof res, "%s/cal.yaml", odir);
	assert_int_equal(lc_report_write(res, &f.sol, &f.ds, NULL, &d), LC_EIO);
	printf("not a directory: %s\n", d.msg);
	assert_non_null(strstr(d.msg, "cal.opencv.yaml"));
	assert_non_null(strstr(d.msg, strerror(ENOTDIR)));
	unlink(odir);

	/* A good report, then failing writes must leave it exactly as it was. */
	out_path(&f, res, sizeof res);
	lc_report_files files;
	assert_int_equal(lc_report_write(res, &f.sol, &f.ds, &files, &d), 0);
	size_t len0;
	char *before = slurp(files.opencv, &len0);
	char *pose_before = slurp(files.pose, NULL);
	list_dir(odir, listing, sizeof listing);
	char listing0[4096];
	strcpy(listing0, listing);
	lc_solution moved = f.sol;
	moved.refined.camera.fu += 1;
	moved.refined.camera_in_base.t[0] += 1;

	/* Out of space: a file size limit fails the first PNG (the text files
	 * are much smaller); no .tmp remains and the old report is whole. */
	struct rlimit old, lim;
	getrlimit(RLIMIT_FSIZE, &old);
	lim = old;
	lim.rlim_cur = 64 * 1024;
	signal(SIGXFSZ, SIG_IGN);
	assert_int_equal(setrlimit(RLIMIT_FSIZE, &lim), 0);
	int rc = lc_report_write(res, &moved, &f.ds, NULL, &d);
	setrlimit(RLIMIT_FSIZE, &old);
	signal(SIGXFSZ, SIG_DFL);
	printf("file size limit: %s\n", d.msg);
	assert_int_equal(rc, LC_EIO);
	assert_non_null(strstr(d.msg, ".png"));
	assert_non_null(strstr(d.msg, strerror(EFBIG)));
	list_dir(odir, listing, sizeof listing);
	assert_string_equal(listing, listing0);
	size_t len1;
	char *after = slurp(files.opencv, &len1);
	assert_true(len0 == len1 && memcmp(before, after, len0) == 0);
	free(after);
	after = slurp(files.pose, NULL);
	assert_string_equal(after, pose_before);
	free(after);

	/* A report path taken by a directory: named, nothing changed. */
	char pose_dir[1200];
	snprintf(pose_dir, sizeof pose_dir, "%s/out/cal.plane1.png", f.dir);
	assert_int_equal(unlink(pose_dir), 0);
	assert_int_equal(mkdir(pose_dir, 0755), 0);
	assert_int_equal(lc_report_write(res, &moved, &f.ds, NULL, &d), LC_EIO);
	printf("directory in the way: %s\n", d.msg);
	assert_non_null(strstr(d.msg, "cal.plane1.png"));
	after = slurp(files.opencv, &len1);
	assert_true(len0 == len1 && memcmp(before, after, len0) == 0);
	free(after);
	list_dir(odir, listing, sizeof listing);
	assert_string_equal(listing, listing0);
	rmdir(pose_dir);

	/* A solution that is not one. */
	moved.refined.camera_in_base.R[0] = 2;
	assert_int_equal(lc_report_write(res, &moved, &f.ds, NULL, &d), LC_EINVAL);
	moved = f.sol;
	moved.refined.camera.fu = NAN;
	assert_int_equal(lc_report_write(res, &moved, &f.ds, NULL, &d), LC_EINVAL);
	assert_int_equal(lc_report_write(NULL, &f.sol, &f.ds, NULL, &d), LC_EINVAL);
	assert_int_equal(lc_report_write("", &f.sol, &f.ds, NULL, &d), LC_EINVAL);

	/* Unreadable frame: a warning, and the grey canvas. */
	char frame[1200];
	for (size_t i = 0; i < f.ds.n_samples; i++)
		if (f.ds.samples[i].image) {
			snprintf(frame, sizeof frame, "%s/%s", f.dir, f.ds.samples[i].image);
			fp = fopen(frame, "w");
			fputs("P5 garbage", fp);
			fclose(fp);
		}
	assert_int_equal(lc_report_write(res, &f.sol, &f.ds, &files, &d), 0);
	rgb im;
	assert_int_equal(read_png(files.overlay[0], &im), 0);
	assert_true(frame_pix(&im, -2, -2)[0] == 96);
	free(im.px);
	free(before);
	free(pose_before);
	fixture_free(&f);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_plumb_bob_distortion_free),
		cmocka_unit_test(test_plumb_bob_paper_real),
		cmocka_unit_test(test_report_paper_real),
		cmocka_unit_test(test_report_undistorted_camera),
		cmocka_unit_test(test_report_rejected_marked),
		cmocka_unit_test(test_overlay_bad_stripe),
		cmocka_unit_test(test_report_empty_dataset),
		cmocka_unit_test(test_pose_cases),
		cmocka_unit_test(test_errors),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
