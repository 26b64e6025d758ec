/* The test world's camera, shared by the feeders that put the simulated cell
 * behind a real camera path (src/feed/world_feed.c): lasercal-v4l2feed (the
 * VM test: vivid's looped output) and lasercal-aravisfeed (a GigE Vision
 * fake camera on loopback). A render thread asks the emulated arm's
 * read-only monitor port (staubli-emu --monitor-pty) for its pose and laser
 * state, tells them to the sim camera driver of the world's config through
 * its hub as a run would (at a plan pose, that pose's index: the arm's
 * positioning error is keyed on it as in an in-process run), renders the
 * true scene (true cell, lens, the arm's error) and publishes it as the
 * current frame. The feeder copies the current frame into what it sends and
 * says when a frame has been shown; with --monitor-gate the emulator counts
 * the arm as settled (a laser switch as confirmed) only once told so
 * ("R <t>"), so lasercald never sees a stale scene. The feeders never talk
 * to lasercald: only to the arm's monitor port and their camera path. */
#ifndef LASERCAL_WORLD_FEED_H
#define LASERCAL_WORLD_FEED_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#include "lasercal/common.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct lc_world_feed lc_world_feed;

/* CONFIG: a lasercald config whose camera section is the sim driver (the
 * true scene) and whose plan is the run's; TTY: the monitor port.
 * ack_on_publish: a published frame counts as shown at once (a camera that
 * takes the current frame when it is triggered); else the feeder calls
 * lc_world_feed_shown. LC_EINVAL (config), LC_EIO (port). */
int lc_world_feed_open(const char *config, const char *tty, int ack_on_publish, lc_world_feed **out,
		       lc_diag *diag);
/* The true camera's frame size. */
void lc_world_feed_size(const lc_world_feed *w, int *width, int *height);
int lc_world_feed_start(lc_world_feed *w, lc_diag *diag);
/* The current frame's 8-bit luma into dst (rows row_bytes apart, step bytes
 * between pixels); its generation, or 0 (dst untouched) before the first. */
uint64_t lc_world_feed_copy(lc_world_feed *w, uint8_t *dst, size_t row_bytes, int step);
/* Frames up to generation gen have left the camera path. */
void lc_world_feed_shown(lc_world_feed *w, uint64_t gen);
/* Set once the render thread has stopped by itself (out of memory). */
int lc_world_feed_failed(const lc_world_feed *w);
/* Stop the thread, print "N scenes rendered (...)" to report (may be NULL), free. */
void lc_world_feed_close(lc_world_feed *w, FILE *report);

/* The positioning error of RESULT's refined cell against WORLD's true cell,
 * per plane, printed as lasercald prints it for a simulated camera
 * ("  plane N: mean X mm, max Y mm"), with the camera's main values: an exit code. */
int lc_world_feed_score(const char *result, const char *world_config, FILE *out, const char *prog);

/* The feeders' check lines: "ok   - ..." or "FAIL - ..." on stdout (flushed),
 * *fails counted up on a failure. */
void lc_feed_check(int *fails, int ok, const char *fmt, ...) __attribute__((format(printf, 3, 4)));

#ifdef __cplusplus
}
#endif
#endif
