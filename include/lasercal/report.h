/* The report written next to a result file: interop files for other tools
 * and pictures for people. */
#ifndef LASERCAL_REPORT_H
#define LASERCAL_REPORT_H

#include "lasercal/common.h"
#include "lasercal/dataset.h"
#include "lasercal/solver.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct lc_report_files {
	char opencv[1024];       /* RESULT_BASE.opencv.yaml */
	char camera_info[1024];  /* RESULT_BASE.camera_info.yaml */
	char pose[1024];         /* RESULT_BASE.pose.txt */
	char residuals_png[1024];/* RESULT_BASE.residuals.png */
	int n_overlays;
	char overlay[16][1024];  /* RESULT_BASE.plane<P>.png */
	char opencv_model[24];       /* the files' distortion_model: plumb_bob, rational_polynomial */
	/* Fidelity of the OpenCV and ROS files: max and RMS over every pixel of
	 * the distance from OpenCV's projection of the calibrated camera's
	 * undistorted point to the pixel, K[0][1] ignored as OpenCV does (~1e-12
	 * for the opencv camera model; above 0.05 px a warning is logged). */
	double opencv_max_err_px;
	double opencv_rms_px;
	double skew_ignored_px;      /* the paper model's skew OpenCV drops: how far it moves a pixel, max */
	double residual_rms_px;      /* RMS of the plotted point-to-curve residuals (NaN: no ds) */
} lc_report_files;

/* result_path names the result file (e.g. out/lasercal-result.yaml); the
 * report files take its name without the .yaml suffix as their base. ds gives
 * the samples (points, images) behind sol; it may be NULL (then no pictures).
 * Each file is written atomically (PATH.tmp, fsync, rename), and the renames
 * start only once every file has been built and written: an error (LC_EIO
 * naming the file and the errno text; LC_EINVAL for a bad solution) leaves
 * the previous report unchanged and no .tmp behind; only a rename failing
 * midway (not seen in practice: same directory) leaves the files before it
 * new. files may be NULL. */
int lc_report_write(const char *result_path, const lc_solution *sol, const lc_dataset *ds,
		    lc_report_files *files, lc_diag *diag);

#ifdef __cplusplus
}
#endif
#endif
