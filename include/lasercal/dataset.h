/* Dataset directory, version 1 (shared/DESIGN.md contract): DIR/dataset.yaml plus images. */
#ifndef LASERCAL_DATASET_H
#define LASERCAL_DATASET_H

#include <stddef.h>

#include "lasercal/common.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct lc_dataset_sample {
	int plane, group, direction, step;
	double hand_R[9];
	double hand_t[3];
	char *image;        /* relative to the dataset dir; NULL if absent */
	char *background;   /* NULL if absent */
	double *points;     /* 2 * n_points; NULL if the key is absent */
	size_t n_points;
	int has_points;     /* the key was present (possibly empty) */
} lc_dataset_sample;

typedef struct lc_dataset {
	char *dir;
	int image_width, image_height;
	char laser[16];     /* "line" */
	lc_dataset_sample *samples;
	size_t n_samples;
} lc_dataset;

/* Read DIR/dataset.yaml. On error diag names the file, the sample index and the key. */
int lc_dataset_load(const char *dir, lc_dataset *ds, lc_diag *diag);
void lc_dataset_free(lc_dataset *ds);

/* Writing, for the run loop and the synthetic generator: create DIR (and
 * DIR/frames), write the header; append samples one at a time, each flushed
 * and fsync'ed so that a run that dies keeps what it recorded. */
typedef struct lc_dataset_writer lc_dataset_writer;
int lc_dataset_writer_open(const char *dir, int image_width, int image_height,
			   lc_dataset_writer **out, lc_diag *diag);
int lc_dataset_writer_append(lc_dataset_writer *w, const lc_dataset_sample *s, lc_diag *diag);
int lc_dataset_writer_close(lc_dataset_writer *w);

#ifdef __cplusplus
}
#endif
#endif
