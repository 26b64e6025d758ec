/* Grey images (8- or 16-bit samples) and their files: binary PGM (P5, 8- and
 * 16-bit) and PNG (8- and 16-bit greyscale, via libpng).
 *
 * Pixel (x, y) is data[y * stride + x]; its centre is at coordinates (x, y),
 * the convention of the camera model and of OpenCV. */
#ifndef LASERCAL_IMAGE_H
#define LASERCAL_IMAGE_H

#include <stddef.h>
#include <stdint.h>

#include "lasercal/common.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Limits of what the readers accept ("absurdly large" beyond them). */
#define LC_IMAGE_MAX_SIDE 32768
#define LC_IMAGE_MAX_PIXELS (64L * 1024 * 1024)

typedef struct lc_image {
	int width, height;
	int bits;      /* 8 (uint8_t samples) or 16 (uint16_t, host order) */
	int maxval;    /* largest valid sample: 255, 4095, 65535, ... */
	size_t stride; /* samples per row, >= width */
	void *data;
	int owned;     /* data was allocated by lc_image_alloc / a reader */
} lc_image;

/* Allocate a zeroed image (stride = width). maxval 0 means 2^bits - 1.
 * LC_EINVAL for bad sizes or depth, LC_ENOMEM. */
int lc_image_alloc(lc_image *img, int width, int height, int bits, int maxval, lc_diag *diag);
/* Describe a caller-owned buffer (not freed by lc_image_free). */
int lc_image_wrap(lc_image *img, void *data, int width, int height, size_t stride, int bits,
		  int maxval, lc_diag *diag);
void lc_image_free(lc_image *img);

static inline const uint8_t *lc_image_row8(const lc_image *img, int y)
{
	return (const uint8_t *)img->data + (size_t)y * img->stride;
}
static inline const uint16_t *lc_image_row16(const lc_image *img, int y)
{
	return (const uint16_t *)img->data + (size_t)y * img->stride;
}
static inline int lc_image_get(const lc_image *img, int x, int y)
{
	return img->bits == 8 ? lc_image_row8(img, y)[x] : lc_image_row16(img, y)[x];
}

/* Read a binary PGM (P5, maxval 1..65535) or a greyscale PNG (8/16 bit),
 * chosen by the file's magic bytes. Errors (diag names the file):
 * LC_EIO (cannot open/read), LC_EDATA (bad magic, truncated, zero-sized,
 * absurdly large, maxval out of range, sample above maxval, corrupt PNG,
 * colour or sub-8-bit PNG). */
int lc_image_read(const char *path, lc_image *img, lc_diag *diag);
/* The same from memory; `name` is used in messages. */
int lc_image_read_mem(const void *buf, size_t len, const char *name, lc_image *img, lc_diag *diag);

/* Write P5 PGM (16-bit big-endian when bits == 16) / greyscale PNG. */
int lc_image_write_pgm(const char *path, const lc_image *img, lc_diag *diag);
int lc_image_write_png(const char *path, const lc_image *img, lc_diag *diag);

#ifdef __cplusplus
}
#endif
#endif
