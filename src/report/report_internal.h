/* Pieces of the report (src/report/) shared between its C and C++ files and
 * reachable from tests/unit/test_report.c. Each file's content is built in
 * memory first, so that nothing is written before every part has succeeded. */
#ifndef LASERCAL_REPORT_INTERNAL_H
#define LASERCAL_REPORT_INTERNAL_H

#include <stddef.h>

#include "lasercal/common.h"
#include "lasercal/dataset.h"
#include "lasercal/model.h"

#ifdef __cplusplus
extern "C" {
#endif

/* A malloc'ed byte buffer (free with free()). */
typedef struct lc_report_buf {
	unsigned char *data;
	size_t len;
} lc_report_buf;

/* ---- plumb_bob (opencv_export.cpp) ---- */

/* OpenCV's plumb_bob fitted to cam's inverse model with K unchanged: a grid
 * of distorted pixels (every step_px, 0 = 4, borders included) is mapped to
 * x_u by lc_camera_undistort and (k1 k2 p1 p2 k3) minimise, by linear least
 * squares in pixels, the distance from OpenCV's projection of x_u to the
 * pixel. max_px / rms_px: that distance over every pixel of the image. */
typedef struct lc_plumb_bob {
	int n;              /* coefficients: 5 plumb_bob, 8 rational, 12 + thin prism */
	double D[12];       /* k1 k2 p1 p2 k3 [k4 k5 k6 [s1 s2 s3 s4]], OpenCV's order */
	double max_px, rms_px;
	/* max error within 25, 50, 75, 100 % of the largest distance from the
	 * principal point to a pixel: how far out the fit can be trusted */
	double max_px_by_radius[4];
	double skew_px;     /* max |skew * fu * y_d| over the image: what OpenCV's
			     * projectPoints/undistort, which ignore K[0][1], get wrong */
} lc_plumb_bob;
int lc_report_fit_plumb_bob(const lc_camera *cam, double step_px, lc_plumb_bob *out, lc_diag *diag);

/* The same for OpenCV's 8 (rational_polynomial) or 12 (+ thin prism)
 * coefficient models, by Levenberg-Marquardt from the plumb_bob fit. */
int lc_report_fit_opencv(const lc_camera *cam, int n, double step_px, lc_plumb_bob *out,
			 lc_diag *diag);

/* OpenCV's forward model (x_u -> pixel) with K of cam and n coefficients D. */
void lc_report_cv_model_project(const lc_camera *cam, const double *D, int n, const double xu[2],
				double uv[2]);
void lc_report_plumb_bob_project(const lc_camera *cam, const double D[5], const double xu[2],
				 double uv[2]);

/* Above this max error (px) the exported model is not the calibrated camera:
 * say so and point to solver.camera_model: opencv. */
#define LC_REPORT_FIDELITY_PX 0.05

/* The OpenCV model written to the OpenCV and ROS files: the camera's own
 * coefficients for the opencv model (exact); for the paper's, plumb_bob
 * fitted, or rational_polynomial (8) where plumb_bob is off by more than
 * LC_REPORT_FIDELITY_PX and the rational model is closer. */
int lc_report_export_model(const lc_camera *cam, double step_px, lc_plumb_bob *out, lc_diag *diag);
/* "plumb_bob" (5), "rational_polynomial" (8), else NULL. */
const char *lc_report_cv_model_name(int n);

/* The FileStorage camera file (YAML) in memory (K[0][1] written 0, as OpenCV
 * computes; pb->n 5 or 8). */
int lc_report_opencv_text(const lc_cell *cell, const lc_plumb_bob *pb, const char *source,
			  lc_report_buf *out, lc_diag *diag);

/* Read back with cv::FileStorage (src/report/opencv_read.cpp; tests: the
 * other tools' view of the file). */
typedef struct lc_report_opencv_file {
	int image_width, image_height;
	double K[9], D[8];
	int n_D;                      /* 5 (plumb_bob) or 8 (rational_polynomial) */
	char distortion_model[32];
	char camera_model[16];        /* lasercal_camera_model: paper / opencv */
	double max_px, rms_px;        /* fidelity_max_px, fidelity_rms_px */
	double R[9], t[3];            /* camera in base */
	double rvec[3], tvec[3];      /* base -> camera, as cv::projectPoints takes them */
} lc_report_opencv_file;
int lc_report_opencv_read(const char *path, lc_report_opencv_file *out, lc_diag *diag);

/* cv::projectPoints of n 3D points (xyz, 3n) with rvec, tvec (NULL = 0),
 * camera matrix K and n_D coefficients D: uv (2n). */
int lc_report_cv_project(const double *xyz, size_t n, const double rvec[3], const double tvec[3],
			 const double K[9], const double *D, int n_D, double *uv, lc_diag *diag);
/* cv::undistortPoints of n pixels (uv, 2n) to normalised points xu (2n);
 * iterations 0 = OpenCV's default criteria, else that many at most. */
int lc_report_cv_undistort(const double *uv, size_t n, const double K[9], const double *D, int n_D,
			   int iterations, double *xu, lc_diag *diag);

/* ---- residuals (report.c) ---- */

typedef struct lc_report_residuals {
	size_t n;          /* points with a fitted curve */
	size_t missing;    /* points of samples whose fitted stripe misses the image */
	double *d;         /* signed distance of each point to its sample's fitted curve, px */
	int *sample;       /* its sample index */
	int *plane;
	size_t n_samples;
	double rms;        /* over the n points */
	double plane_rms[LC_MAX_PLANES];
	size_t plane_n[LC_MAX_PLANES];
} lc_report_residuals;
/* Fitted stripe curve of one sample (lc_render_base_line of
 * lc_stripe_line_base with cell), 1 px steps, margin_px outside the image. */
struct lc_polyline;
int lc_report_sample_curve(const lc_cell *cell, const lc_sample *s, double margin_px,
			   struct lc_polyline *pl);
int lc_report_residuals_compute(const lc_cell *cell, const lc_dataset *ds, lc_report_residuals *r,
				lc_diag *diag);
void lc_report_residuals_free(lc_report_residuals *r);

/* ---- pictures (plots.cpp), PNG bytes ---- */

/* Where the overlay's parts lie (rectangles x y w h, PNG pixels) for an
 * img_w x img_h camera: data is the frame 1:1, panel the magnified
 * residuals, scale the colour bar, legend the text; none overlaps another. */
#define LC_REPORT_LEGEND_LINES 5
typedef struct lc_report_overlay_layout {
	int width, height;
	int data[4], panel[4], scale[4], legend[4];
	int line_px;
	double font_scale;
} lc_report_overlay_layout;
void lc_report_overlay_layout_of(int img_w, int img_h, lc_report_overlay_layout *l);
/* The residual colour scale at t in [0, 1] (0 no residual, 1 the scale's
 * top or beyond), RGB; no value is red or magenta. */
void lc_report_residual_colour(double t, unsigned char rgb[3]);
/* Overlay of plane `plane`: frame of one of its samples (else grey) 1:1 with
 * pixel axes, the fitted curves of its samples and their detected centres
 * coloured by the residual to the fitted curve (lc_report_residual_colour of
 * |d| / the scale bar's top: the larger of 1 px and the largest residual,
 * rounded up); below, the residuals against the position along the stripes
 * magnified; the scale bar right of the frame, the legend below the panel.
 * The samples with rejected[i] set (may be NULL; ds->n_samples entries: left
 * out of the fit) are red crosses with their sample number, residuals to
 * their predicted curve. *frame gets the dataset path of the frame used (""
 * for none; at least 1024 bytes). */
int lc_report_overlay_png(const lc_cell *cell, const lc_dataset *ds, int plane, const char *rejected,
			  lc_report_buf *out, char *frame, lc_diag *diag);
/* Histogram of the signed residuals and residual vs sample index. */
int lc_report_residual_png(const lc_report_residuals *r, double solver_rms_px, lc_report_buf *out,
			   lc_diag *diag);

/* ---- pose (report.c) ---- */

/* Unit quaternion (w x y z, w >= 0) of rotation R. */
void lc_report_quat_from_R(const double R[9], double q[4]);

#ifdef __cplusplus
}
#endif
#endif
