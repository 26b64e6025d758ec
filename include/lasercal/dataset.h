/* Dataset directory, version 1 (contract: doc/formats.md): DIR/dataset.yaml plus images. */
#ifndef LASERCAL_DATASET_H
#define LASERCAL_DATASET_H

#include <stddef.h>

#include "lasercal/common.h"
#include "lasercal/sample.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct lc_dataset {
	char *dir;
	int image_width, image_height;
	char laser[16];     /* "line" */
	lc_sample *samples; /* their points and file names belong to the dataset */
	size_t n_samples;
} lc_dataset;

/* Read DIR/dataset.yaml. Every malformed input is LC_EDATA (exit code 4) with
 * diag reading "DIR/dataset.yaml:LINE: sample N: key 'K': what is wrong":
 * missing/unreadable files, not YAML, a version other than 1, laser other
 * than "line", missing keys, wrong types or lengths, NaN/inf, plane outside
 * 0..LC_MAX_PLANES-1, negative group, direction < -1, start poses with
 * step != 0 and other samples with step < 1, hand_R not a rotation (1e-6,
 * det > 0), a group whose rotations differ by more than 0.5 deg or that
 * spans two planes, image/background files missing (relative to DIR, or
 * absolute), duplicate keys, nesting deeper than 64. Unknown keys are
 * ignored. On error ds is left empty (nothing to free). */
int lc_dataset_load(const char *dir, lc_dataset *ds, lc_diag *diag);
/* Frees what lc_dataset_load allocated; safe to call twice. */
void lc_dataset_free(lc_dataset *ds);

/* Writing, for the run loop and the synthetic generator: create DIR (with
 * its parents) and DIR/frames, write the header (an existing DIR/dataset.yaml is replaced);
 * append samples one at a time, each with one write() and fsync'ed so that a
 * run that dies keeps what it recorded; the file is valid YAML after every
 * append, and a failed write (disk full) is cut back to the last whole sample.
 * Numbers are written so that they read back bit-identical. append refuses
 * (LC_EINVAL, nothing written) a sample the reader would reject on its own:
 * non-finite numbers, broken index conventions, hand_R not a rotation,
 * neither points nor an image; a points list is written when has_points or
 * n_points is set. Save a sample's image files before appending it: the
 * reader checks that they exist. Write errors
 * are LC_EIO naming the file. */
typedef struct lc_dataset_writer lc_dataset_writer;
int lc_dataset_writer_open(const char *dir, int image_width, int image_height,
			   lc_dataset_writer **out, lc_diag *diag);
int lc_dataset_writer_append(lc_dataset_writer *w, const lc_sample *s, lc_diag *diag);
int lc_dataset_writer_close(lc_dataset_writer *w);
/* Append to the dataset already in DIR (lasercald --calibrate --resume): a
 * last sample torn by a crash inside its write is cut (logged); the rest
 * must load (else LC_EDATA with the reader's message). *n_samples: the
 * samples kept. Appends then go after them. */
int lc_dataset_writer_reopen(const char *dir, lc_dataset_writer **out, size_t *n_samples, lc_diag *diag);

#ifdef __cplusplus
}
#endif
#endif
