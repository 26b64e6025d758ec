/* Result file, version 1 (shared/DESIGN.md contract). */
#ifndef LASERCAL_RESULT_H
#define LASERCAL_RESULT_H

#include "lasercal/common.h"
#include "lasercal/solver.h"

#include <stdio.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Write atomically: PATH.tmp, fsync, rename over PATH (fsync of the directory).
 * When keep_prev is set and PATH exists, it is first kept as PATH.prev. */
int lc_result_write(const char *path, const lc_solution *sol, int keep_prev, lc_diag *diag);
/* Read a result file back (camera, camera_in_base, laser_in_hand, working_planes,
 * sigma, fit); diag names the file, line and key on error. */
int lc_result_read(const char *path, lc_solution *sol, lc_diag *diag);
/* The human summary printed by --solve and --calibrate. When truth is given
 * (simulated cell) the true values and errors are printed too. */
void lc_result_print_summary(FILE *out, const lc_solution *sol, const lc_cell *truth);

#ifdef __cplusplus
}
#endif
#endif
