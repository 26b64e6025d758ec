/* One sample of a calibration: where the hand was and what the camera saw.
 * The one type of the plan (a pose is a sample without an observation), the
 * run loop (which fills in the pose read back and the stripe it detected),
 * the dataset (one item of its `samples:` list) and the solver's input; the
 * C++ solver reads it through its shim (src/solver/shim.cpp, one conversion).
 * A new field added here reaches all of them; the dataset reader and writer
 * (src/formats/dataset.c) decide whether and how it is recorded. */
#ifndef LASERCAL_SAMPLE_H
#define LASERCAL_SAMPLE_H

#include <stddef.h>

#include "lasercal/model.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct lc_sample {
	/* Indices, as in the dataset contract. */
	int plane;      /* working-plane pose, 0-based */
	int group;      /* hand orientation: one rotation and one plane per group */
	int direction;  /* translation direction within the group; -1 = the start pose */
	int step;       /* index along the direction, >= 1; 0 for the start pose */
	lc_rigid hand;  /* flange in the base (dataset hand_R, hand_t): as commanded in a
			 * plan, as read back from the robot once recorded */

	/* The observation; all zero in a plan pose. The points are distorted
	 * image pixels, u and v interleaved: a stripe's centres for a line laser
	 * (a point laser's spot would be one point; the dataset's `laser` says
	 * which kind). Memory belongs to the container (the dataset, the
	 * synthetic data set), never to a copy of the sample. */
	double *points;     /* 2 * n_points */
	size_t n_points;
	int has_points;     /* observed (the dataset's `points` key present, maybe empty) */
	double point_sigma; /* the points' noise across the stripe from the detector, px;
			     * 0 = unknown (what else the detector says of a sample
			     * belongs beside it) */
	char *image;        /* frame, relative to the dataset directory; NULL = none */
	char *background;   /* laser-off frame; NULL = none */
} lc_sample;

#ifdef __cplusplus
}
#endif
#endif
