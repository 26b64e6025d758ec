/* Bayer colour filter arrays: bilinear demosaicing and its inverse sampling
 * (see include/lasercal/image.h). */
#include <string.h>

#include "lasercal/image.h"

int lc_bayer_from_name(const char *name)
{
	static const char *const names[4] = { "RGGB", "BGGR", "GRBG", "GBRG" };
	for (int i = 0; i < 4; i++)
		if (!strcmp(name, names[i]))
			return i;
	return -1;
}

/* Offsets of the samples of colour c around a pixel of parity class
 * (x & 1, y & 1): itself, the 2 in its row or column, or the 4 diagonals /
 * the 4 direct neighbours. */
typedef struct bayer_taps {
	int n, shift;   /* n is 1, 2 or 4; the mean is sum >> shift */
	int dx[4], dy[4];
} bayer_taps;

static void make_taps(lc_bayer p, bayer_taps taps[4][3])
{
	for (int cls = 0; cls < 4; cls++) {
		int x = cls & 1, y = cls >> 1;
		for (int c = 0; c < 3; c++) {
			bayer_taps *t = &taps[cls][c];
			t->n = 0;
			if (lc_bayer_colour(p, x, y) == c) {
				t->n = 1;
				t->dx[0] = t->dy[0] = 0;
			} else {
				for (int dy = -1; dy <= 1; dy++)
					for (int dx = -1; dx <= 1; dx++)
						if ((dx || dy) && lc_bayer_colour(p, x + 2 + dx, y + 2 + dy) == c &&
						    t->n < 4) {
							t->dx[t->n] = dx;
							t->dy[t->n] = dy;
							t->n++;
						}
			}
			t->shift = t->n == 4 ? 2 : t->n == 2 ? 1 : 0;
		}
	}
}

/* Mirror an index into 0..n-1 keeping its parity (n >= 2): -1 -> 1, n -> n - 2. */
static inline int mirror(int i, int n)
{
	return i < 0 ? -i : i >= n ? 2 * n - 2 - i : i;
}

static int alloc_like(lc_image *out, const lc_image *like, int channels, lc_diag *diag)
{
	if (out->owned && out->data && out->width == like->width && out->height == like->height &&
	    out->bits == like->bits && out->maxval == like->maxval && lc_image_nchannels(out) == channels &&
	    out->stride == (size_t)like->width * channels)
		return 0;
	lc_image_free(out);
	return lc_image_alloc_channels(out, like->width, like->height, channels, like->bits, like->maxval, diag);
}

#define DEMOSAIC_BODY(T)                                                                           \
	for (int y = 0; y < H; y++) {                                                              \
		T *o = (T *)rgb->data + (size_t)y * rgb->stride;                                   \
		int inner_y = y >= 1 && y + 1 < H;                                                 \
		for (int x = 0; x < W; x++) {                                                      \
			const bayer_taps *tc = taps[((y & 1) << 1) | (x & 1)];                     \
			int inner = inner_y && x >= 1 && x + 1 < W;                                \
			for (int c = 0; c < 3; c++) {                                              \
				const bayer_taps *t = &tc[c];                                      \
				unsigned sum = 0;                                                  \
				for (int k = 0; k < t->n; k++) {                                   \
					int xx = x + t->dx[k], yy = y + t->dy[k];                  \
					if (!inner) {                                              \
						xx = mirror(xx, W);                                \
						yy = mirror(yy, H);                                \
					}                                                          \
					sum += ((const T *)mosaic->data)[(size_t)yy * mosaic->stride + xx]; \
				}                                                                  \
				o[3 * x + c] = (T)((sum + (t->shift ? 1u << (t->shift - 1) : 0)) >> t->shift); \
			}                                                                          \
		}                                                                                  \
	}

int lc_image_demosaic(const lc_image *mosaic, lc_bayer pattern, lc_image *rgb, lc_diag *diag)
{
	LC_TRY(lc_image_require_grey(mosaic, "demosaic: the mosaic", diag));
	if ((unsigned)pattern > 3)
		return lc_fail(diag, LC_EINVAL, "demosaic: unknown Bayer pattern %d", (int)pattern);
	int W = mosaic->width, H = mosaic->height;
	if (W < 2 || H < 2)
		return lc_fail(diag, LC_EINVAL, "demosaic: a %dx%d mosaic (need at least 2x2)", W, H);
	LC_TRY(alloc_like(rgb, mosaic, 3, diag));
	bayer_taps taps[4][3];
	make_taps(pattern, taps);
	if (mosaic->bits == 8) {
		DEMOSAIC_BODY(uint8_t)
	} else {
		DEMOSAIC_BODY(uint16_t)
	}
	return 0;
}

int lc_image_mosaic(const lc_image *rgb, lc_bayer pattern, lc_image *mosaic, lc_diag *diag)
{
	if (lc_image_nchannels(rgb) != 3)
		return lc_fail(diag, LC_EINVAL, "mosaic: the image is not RGB");
	if ((unsigned)pattern > 3)
		return lc_fail(diag, LC_EINVAL, "mosaic: unknown Bayer pattern %d", (int)pattern);
	LC_TRY(alloc_like(mosaic, rgb, 1, diag));
	for (int y = 0; y < rgb->height; y++)
		for (int x = 0; x < rgb->width; x++) {
			size_t i = (size_t)y * rgb->stride + 3 * (size_t)x + (size_t)lc_bayer_colour(pattern, x, y);
			size_t o = (size_t)y * mosaic->stride + (size_t)x;
			if (rgb->bits == 8)
				((uint8_t *)mosaic->data)[o] = ((const uint8_t *)rgb->data)[i];
			else
				((uint16_t *)mosaic->data)[o] = ((const uint16_t *)rgb->data)[i];
		}
	return 0;
}
