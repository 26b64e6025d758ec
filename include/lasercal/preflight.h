/* The checks a calibration run makes before the robot's first move (issue 17
 * item 1): whatever can fail after the run (an output that cannot be
 * written, a dataset root without room for the frames, a camera that gives
 * no frame) is found while nothing has moved. lc_run_calibration calls them
 * in this order: paths before the drivers open, the camera frame and the
 * space once they have. */
#ifndef LASERCAL_PREFLIGHT_H
#define LASERCAL_PREFLIGHT_H

#include <stddef.h>
#include <stdint.h>

#include "lasercal/common.h"

#ifdef __cplusplus
extern "C" {
#endif

/* The result file (what: the option or key that named it) must be
 * replaceable, the dataset root a directory this process can create files
 * in (made when missing, as the run makes it; a probe file is created and
 * removed). resume_dir, when set, must be a directory holding a run
 * manifest. LC_EINVAL naming the path and the option to change. */
int lc_preflight_paths(const char *result_path, const char *result_what, const char *dataset_root,
		       const char *resume_dir, lc_diag *diag);

/* Bytes a run of `poses` poses writes: each pose's frame(s) as binary PGM
 * (width x height, bits 8 or 16; two frames with a laser-off frame) and its
 * sample (about one point per image column or row), plus a little. */
uint64_t lc_preflight_run_bytes(size_t poses, int width, int height, int bits, int laser_off_frame);

/* The file system of dir must have need bytes free for this process
 * (statvfs f_bavail): else LC_EIO with both figures and the way out. */
int lc_preflight_space(const char *dir, uint64_t need, size_t poses, lc_diag *diag);

#ifdef __cplusplus
}
#endif
#endif
