/* lasercal-v4l2feed: the VM test's camera (tests/vm/, tests/e2e/vm_v4l2.sh).
 * It writes rendered stripe frames to a V4L2 video output device (vivid's,
 * looped to its capture device), so that lasercald's v4l2 driver captures
 * them through the real kernel path. Subcommands:
 *   feed  --pattern SEED: frames of a fixed set of scenes whose ground truth
 *         both sides compute from SEED, with a frame stamp (test A);
 *   feed  --world CONFIG --monitor TTY: the true scene of the cell at the pose
 *         the emulated arm reports on its read-only monitor port (test B);
 *   check -c CONFIG --seed SEED: capture through the v4l2 driver, detect,
 *         compare with the ground truth, measure rate and freshness (test A);
 *   score RESULT WORLD: positioning error of a result against the true cell (test B). */
#ifndef LASERCAL_V4L2FEED_H
#define LASERCAL_V4L2FEED_H

#include <stddef.h>
#include <stdint.h>

#include "lasercal/common.h"
#include "lasercal/image.h"
#include "lasercal/render.h"

/* The frame stamp: 64 bits in blocks of STAMP_BLOCK x STAMP_ROWS pixels along
 * the top rows (luma 16 = 0, 235 = 1): frame id (24 bits), the feeder's
 * CLOCK_MONOTONIC time when it queued the frame (32 bits, 0.1 ms) and a
 * check byte. Detection ignores the rows up to STAMP_CLEAR. */
#define STAMP_BLOCK 10
#define STAMP_ROWS 8
#define STAMP_CLEAR 10

typedef struct feed_stamp {
	uint32_t id;
	double queued; /* s, CLOCK_MONOTONIC */
} feed_stamp;

/* luma: the first luma sample; row_bytes apart, step bytes between pixels. */
void feed_stamp_write(uint8_t *luma, size_t row_bytes, int step, int width, const feed_stamp *st);
/* 0, or -1 when the top rows hold no valid stamp. */
int feed_stamp_read(const lc_image *img, feed_stamp *st);

/* The test-A scenes: scene k of SEED is a straight stripe across the frame
 * (centre, angle from SEED and k), rendered with sensor noise. */
#define FEED_SCENES 8
typedef struct feed_scene {
	lc_polyline truth; /* the stripe's exact centre curve, px */
	lc_image img;      /* 8-bit, width x height */
} feed_scene;
int feed_scene_render(uint64_t seed, int k, int width, int height, feed_scene *sc, lc_diag *diag);
void feed_scene_free(feed_scene *sc);

double feed_now(void);

int feed_main(int argc, char **argv);
int check_main(int argc, char **argv);
int score_main(int argc, char **argv);

#endif
