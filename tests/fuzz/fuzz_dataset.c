/* libFuzzer target: the dataset reader (src/formats/dataset.c). The input is
 * DIR/dataset.yaml of a scratch directory that also holds the image files
 * the seed corpus names (frames/img.pgm, frames/bg.pgm), so that samples
 * with images get past the existence check. */
#include "fuzz.h"

#include <math.h>

#include "lasercal/dataset.h"
#include "lasercal/image.h"

static int fuzz_dataset(const uint8_t *data, size_t size, lc_diag *diag)
{
	static char dir[300];
	if (!dir[0]) {
		snprintf(dir, sizeof dir, "%s/ds", fuzz_dir());
		char frames[320];
		snprintf(frames, sizeof frames, "%s/frames", dir);
		if (mkdir(dir, 0700) != 0 || mkdir(frames, 0700) != 0)
			abort();
		static const uint8_t pgm[] = "P5\n2 2\n255\n\x01\x02\x03\x04";
		fuzz_write_file("ds/frames/img.pgm", pgm, sizeof pgm - 1);
		fuzz_write_file("ds/frames/bg.pgm", pgm, sizeof pgm - 1);
	}
	fuzz_write_file("ds/dataset.yaml", data, size);
	lc_dataset ds;
	int rc = lc_dataset_load(dir, &ds, diag);
	if (rc < 0) {
		FUZZ_ASSERT(ds.samples == NULL && ds.n_samples == 0); /* "nothing to free" */
		return rc;
	}
	FUZZ_ASSERT(ds.n_samples > 0 && !strcmp(ds.laser, "line"));
	/* the input bounds (doc/reliability.md): image_size within the image caps */
	FUZZ_ASSERT(ds.image_width > 0 && ds.image_height > 0 && ds.image_width <= LC_IMAGE_MAX_SIDE &&
		    ds.image_height <= LC_IMAGE_MAX_SIDE &&
		    (long)ds.image_width * ds.image_height <= LC_IMAGE_MAX_PIXELS);
	for (size_t i = 0; i < ds.n_samples; i++) {
		const lc_sample *s = &ds.samples[i];
		FUZZ_ASSERT(s->plane >= 0 && s->group >= 0 && s->direction >= -1);
		FUZZ_ASSERT(s->image || s->has_points);
		FUZZ_ASSERT(!s->image || s->image[0] != '/'); /* relative to DIR */
		FUZZ_ASSERT(!s->background || s->background[0] != '/');
		for (int k = 0; k < 9; k++)
			FUZZ_ASSERT(isfinite(s->hand.R[k]));
		for (size_t k = 0; k < 2 * s->n_points; k++)
			FUZZ_ASSERT(isfinite(s->points[k]));
	}
	lc_dataset_free(&ds);
	lc_dataset_free(&ds);
	return 0;
}
FUZZ_TARGET(dataset, LC_EDATA)
