/* Result file, version 1 (contract: doc/formats.md). */
#ifndef LASERCAL_RESULT_H
#define LASERCAL_RESULT_H

#include "lasercal/common.h"
#include "lasercal/solver.h"

#include <stdio.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Write atomically: PATH.tmp, fsync, rename over PATH (fsync of the directory).
 * When keep_prev is set and PATH exists, it is first kept as PATH.prev (a hard
 * link, so PATH never disappears). On error (LC_EIO, the message names the
 * path and the errno text) PATH is untouched and PATH.tmp removed. Numbers
 * read back bit-identical; NaN is written .nan. Besides the contract's keys,
 * fit carries start, starts_tried, iterations, cost and seconds, the noise
 * model and the samples left out (doc/formats.md). */
int lc_result_write(const char *path, const lc_solution *sol, int keep_prev, lc_diag *diag);
/* Where a result that did not converge goes, beside PATH so that PATH (the
 * last good calibration) stays: PATH with ".unconverged" before its ".yaml"
 * or ".yml", else appended (lasercal-result.yaml ->
 * lasercal-result.unconverged.yaml). LC_EINVAL when it does not fit. */
int lc_result_unconverged_path(const char *path, char *out, size_t size);
/* Read a result file back: the main values into refined, closed_form, sigma
 * and fit. LC_EDATA with "FILE:LINE: key 'sigma.camera.fu': ..." on error.
 * sigma, fit and closed_form may be absent (a hand-written truth file): then
 * sigma and rms_px are NaN and closed_form is all zero. */
int lc_result_read(const char *path, lc_solution *sol, lc_diag *diag);
/* The human summary printed by --solve and --calibrate. When truth is given
 * (simulated cell) the true values and errors are printed too. */
void lc_result_print_summary(FILE *out, const lc_solution *sol, const lc_cell *truth);

#ifdef __cplusplus
}
#endif
#endif
