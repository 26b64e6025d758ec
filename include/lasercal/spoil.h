/* Spoilt synthetic datasets (issue 15): wrong stripes and missing poses
 * added to lc_synth samples, to show that the solve finds the wrong samples,
 * survives the missing ones and refuses data it cannot trust. The spoilers
 * are geometric, not shaped after one detector: whatever a detector may
 * return instead of the laser stripe. Implemented in src/sim/spoil.c. */
#ifndef LASERCAL_SPOIL_H
#define LASERCAL_SPOIL_H

#include <stddef.h>
#include <stdint.h>

#include "lasercal/common.h"
#include "lasercal/model.h"
#include "lasercal/synth.h"

#ifdef __cplusplus
extern "C" {
#endif

/* What a wrong sample's points are instead of its stripe. */
typedef enum lc_spoil_kind {
	LC_SPOIL_NONE = 0,
	LC_SPOIL_LINE,       /* a straight line elsewhere in the image (an edge, a seam) */
	LC_SPOIL_CURVE,      /* a curved line elsewhere (a round edge, a cable) */
	LC_SPOIL_REFLECTION, /* the stripe's reflection: a copy shifted 4-30 px across
			      * it and turned by up to 3 deg, over part of its length */
	LC_SPOIL_OTHER_POSE, /* the stripe of another pose (a stale frame, a mix-up) */
	LC_SPOIL_KINDS
} lc_spoil_kind;

/* "line", "curve", "reflection", "other-pose"; "none" for 0. */
const char *lc_spoil_kind_name(lc_spoil_kind k);

typedef struct lc_spoil_options {
	double wrong_fraction;   /* of the samples kept, 0..1: points replaced */
	unsigned kinds;          /* bit (1 << kind) per kind used; 0 = all four, in turn */
	double missing_fraction; /* of all samples, 0..1: removed from the dataset */
	int missing_starts;      /* of these, at least this many group start poses */
	double image_px;         /* noise of the wrong points, px per axis */
} lc_spoil_options;

/* Apply the spoilers to set (from lc_synth_plan / lc_synth_observe on
 * `cell`): first remove the missing samples (freed; the rest keep their
 * order, with their truth; set->n the number kept), then replace the points of round(wrong_fraction * kept) samples,
 * chosen at random, by a spoiler. kind_out (may be NULL; at least set->n entries)
 * gets each kept sample's lc_spoil_kind; orig_out (may be NULL) its index
 * before the removal. Deterministic in seed. LC_EINVAL for bad options. */
int lc_spoil_samples(const lc_cell *cell, lc_synth_set *set, const lc_spoil_options *opt, uint64_t seed,
		     int *kind_out, size_t *orig_out, lc_diag *diag);

#ifdef __cplusplus
}
#endif
#endif
