/* lasercal-v4l2feed: frame stamps, the test-A scenes, the command line. */
#include <math.h>
#include <stdio.h>
#include <string.h>
#include <time.h>

#include "feed.h"
#include "lasercal/synth.h"

double feed_now(void)
{
	struct timespec ts;
	clock_gettime(CLOCK_MONOTONIC, &ts);
	return ts.tv_sec + ts.tv_nsec * 1e-9;
}

static uint8_t stamp_check(uint32_t id, uint32_t t)
{
	uint32_t x = id * 2654435761u ^ t * 40503u;
	return (uint8_t)((x ^ (x >> 8) ^ (x >> 16) ^ (x >> 24) ^ 0xa5u) & 0xffu);
}

void feed_stamp_write(uint8_t *luma, size_t row_bytes, int step, int width, const feed_stamp *st)
{
	uint32_t t = (uint32_t)llround(st->queued * 1e4);
	uint32_t id = st->id & 0xffffffu;
	uint64_t bits = (uint64_t)id | (uint64_t)t << 24 | (uint64_t)stamp_check(id, t) << 56;
	for (int y = 0; y < STAMP_ROWS; y++)
		for (int b = 0; b < 64 && (b + 1) * STAMP_BLOCK <= width; b++) {
			uint8_t v = (bits >> b) & 1 ? 235 : 16;
			for (int x = b * STAMP_BLOCK; x < (b + 1) * STAMP_BLOCK; x++)
				luma[(size_t)y * row_bytes + (size_t)x * (size_t)step] = v;
		}
}

int feed_stamp_read(const lc_image *img, feed_stamp *st)
{
	if (img->bits != 8 || img->width < 64 * STAMP_BLOCK || img->height < STAMP_ROWS)
		return -1;
	uint64_t bits = 0;
	for (int b = 0; b < 64; b++) {
		/* the block's centre pixels */
		int sum = 0;
		for (int y = 2; y < STAMP_ROWS - 2; y++)
			for (int x = b * STAMP_BLOCK + 2; x < (b + 1) * STAMP_BLOCK - 2; x++)
				sum += lc_image_row8(img, y)[x];
		int n = (STAMP_ROWS - 4) * (STAMP_BLOCK - 4);
		if (sum > n * 126)
			bits |= 1ull << b;
	}
	uint32_t id = (uint32_t)(bits & 0xffffffu), t = (uint32_t)(bits >> 24);
	if ((uint8_t)(bits >> 56) != stamp_check(id, t))
		return -1;
	st->id = id;
	st->queued = t * 1e-4;
	return 0;
}

int feed_scene_render(uint64_t seed, int k, int width, int height, feed_scene *sc, lc_diag *diag)
{
	memset(sc, 0, sizeof *sc);
	lc_rng rng;
	lc_rng_seed(&rng, seed * 1000003u + (uint64_t)k);
	double cx = width / 2.0 + (lc_rng_uniform(&rng) - 0.5) * 0.4 * width;
	double cy = height / 2.0 + (lc_rng_uniform(&rng) - 0.5) * 0.4 * height;
	double angle = 180.0 * lc_rng_uniform(&rng);
	lc_canvas cv;
	LC_TRY(lc_canvas_init(&cv, width, height, diag));
	int rc = lc_render_line(&sc->truth, width, height, cx, cy, angle);
	if (rc < 0) {
		lc_canvas_free(&cv);
		return lc_fail(diag, rc, "scene %d: no stripe line", k);
	}
	lc_canvas_background(&cv, 12, 0, 0);
	lc_canvas_stripe(&cv, &sc->truth, 1.5, 180);
	lc_render_opts ro = { .noise = 1.5, .seed = seed ^ (0x5eedull << 20) ^ (uint64_t)k };
	rc = lc_image_alloc(&sc->img, width, height, 8, 0, diag);
	if (rc == 0)
		rc = lc_render_finish(&cv, &ro, &sc->img, diag);
	lc_canvas_free(&cv);
	if (rc < 0)
		feed_scene_free(sc);
	return rc;
}

void feed_scene_free(feed_scene *sc)
{
	lc_polyline_free(&sc->truth);
	lc_image_free(&sc->img);
}

int main(int argc, char **argv)
{
	if (argc >= 2 && !strcmp(argv[1], "feed"))
		return feed_main(argc - 1, argv + 1);
	if (argc >= 2 && !strcmp(argv[1], "check"))
		return check_main(argc - 1, argv + 1);
	if (argc >= 2 && !strcmp(argv[1], "score"))
		return score_main(argc - 1, argv + 1);
	fputs("usage: lasercal-v4l2feed feed --out DEV --cap DEV (--pattern SEED | --world CONFIG --monitor TTY)\n"
	      "                         [--input N] [--output N] [--buffers N] [--ready FILE]\n"
	      "       lasercal-v4l2feed check -c CONFIG --seed SEED [--frames N] [--accuracy N] [--fresh N]\n"
	      "       lasercal-v4l2feed score RESULT WORLD_CONFIG\n",
	      stderr);
	return LC_EXIT_USAGE;
}
