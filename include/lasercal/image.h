/* Images (8- or 16-bit samples; grey, or RGB interleaved) and their files:
 * binary PGM (P5) and PPM (P6), 8- and 16-bit; PNG (8- and 16-bit grey or
 * RGB, via libpng); JPEG (8-bit grey or colour, read only, via libjpeg).
 *
 * Pixel (x, y) of a grey image is data[y * stride + x]; of an RGB image
 * channel c (0 R, 1 G, 2 B) is data[y * stride + 3 x + c]. Its centre is at
 * coordinates (x, y), the convention of the camera model and of OpenCV.
 * Code that handles grey only checks lc_image_require_grey (or reads
 * through lc_image_get, which gives the luma of a colour pixel): a colour
 * frame must never be read as a wider grey one. */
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
	size_t stride; /* samples per row, >= width * channels */
	void *data;
	int owned;     /* data was allocated by lc_image_alloc / a reader */
	int channels;  /* 1 grey (also 0, for zeroed structs), 3 RGB */
} lc_image;

static inline int lc_image_nchannels(const lc_image *img)
{
	return img->channels > 1 ? img->channels : 1;
}

/* Allocate a zeroed grey image (stride = width). maxval 0 means 2^bits - 1.
 * LC_EINVAL for bad sizes or depth, LC_ENOMEM. */
int lc_image_alloc(lc_image *img, int width, int height, int bits, int maxval, lc_diag *diag);
/* The same with 1 (grey) or 3 (RGB) channels (stride = width * channels). */
int lc_image_alloc_channels(lc_image *img, int width, int height, int channels, int bits, int maxval,
			    lc_diag *diag);
/* Describe a caller-owned grey buffer (not freed by lc_image_free). */
int lc_image_wrap(lc_image *img, void *data, int width, int height, size_t stride, int bits,
		  int maxval, lc_diag *diag);
/* ... and one of 1 or 3 channels (stride in samples, >= width * channels). */
int lc_image_wrap_channels(lc_image *img, void *data, int width, int height, int channels,
			   size_t stride, int bits, int maxval, lc_diag *diag);
void lc_image_free(lc_image *img);
/* dst = a compact copy of src (dst is freed first; may be reused). */
int lc_image_copy(lc_image *dst, const lc_image *src, lc_diag *diag);
/* Same size, depth, maxval and channels. */
int lc_image_same_format(const lc_image *a, const lc_image *b);
/* LC_EINVAL "WHAT: a colour image (3 channels); this needs grey" unless grey. */
int lc_image_require_grey(const lc_image *img, const char *what, lc_diag *diag);
/* dst = the luma of an RGB image (Rec. 601 weights, rounded), or a copy of a
 * grey one; same depth and maxval. */
int lc_image_to_grey(const lc_image *src, lc_image *dst, lc_diag *diag);

static inline const uint8_t *lc_image_row8(const lc_image *img, int y)
{
	return (const uint8_t *)img->data + (size_t)y * img->stride;
}
static inline const uint16_t *lc_image_row16(const lc_image *img, int y)
{
	return (const uint16_t *)img->data + (size_t)y * img->stride;
}
/* Sample c of pixel (x, y) (c = 0 for grey). */
static inline int lc_image_sample(const lc_image *img, int x, int y, int c)
{
	size_t i = (size_t)x * (size_t)lc_image_nchannels(img) + (size_t)c;
	return img->bits == 8 ? lc_image_row8(img, y)[i] : lc_image_row16(img, y)[i];
}
/* The grey value of pixel (x, y): the sample, or the luma of an RGB pixel. */
static inline int lc_image_get(const lc_image *img, int x, int y)
{
	if (lc_image_nchannels(img) == 1)
		return lc_image_sample(img, x, y, 0);
	return (299 * lc_image_sample(img, x, y, 0) + 587 * lc_image_sample(img, x, y, 1) +
		114 * lc_image_sample(img, x, y, 2) + 500) / 1000;
}

/* Read a binary PGM (P5) or PPM (P6), maxval 1..65535; a PNG, 8/16-bit grey
 * or RGB; or a JPEG (baseline or progressive, 8-bit grey or colour), chosen
 * by the file's magic bytes. Errors (diag names the file): LC_EIO (cannot
 * open/read), LC_EDATA (bad magic, truncated, zero-sized, absurdly large,
 * maxval out of range, sample above maxval, corrupt PNG or JPEG, PNG with
 * alpha, palette or fewer than 8 bits). */
int lc_image_read(const char *path, lc_image *img, lc_diag *diag);
/* The same from memory; `name` is used in messages. */
int lc_image_read_mem(const void *buf, size_t len, const char *name, lc_image *img, lc_diag *diag);

/* Write P5 PGM (grey) / P6 PPM (RGB) (16-bit big-endian when bits == 16);
 * write_pgm refuses a colour image, write_pnm picks P5 or P6. */
int lc_image_write_pgm(const char *path, const lc_image *img, lc_diag *diag);
int lc_image_write_pnm(const char *path, const lc_image *img, lc_diag *diag);
/* Grey or RGB PNG, 8/16-bit. */
int lc_image_write_png(const char *path, const lc_image *img, lc_diag *diag);
/* The same into memory: *out malloc'ed (NULL on error); `name` is used in
 * messages; bgr: a colour image's samples are in B, G, R order (OpenCV's). */
int lc_image_encode_png(const lc_image *img, int bgr, const char *name, unsigned char **out, size_t *len,
			lc_diag *diag);
/* The file suffix for a frame of this image as write_pnm writes it: ".pgm" / ".ppm". */
const char *lc_image_pnm_suffix(const lc_image *img);

/* JPEG through libjpeg (src/image/jpeg.c).
 * Decode: grey or RGB as stored; LC_EDATA with diag naming `name`.
 * Encode (tests and benches): an 8-bit grey or RGB image, quality 1..100,
 * *out malloc'ed. */
int lc_image_decode_jpeg(const void *buf, size_t len, const char *name, lc_image *img, lc_diag *diag);
int lc_image_encode_jpeg(const lc_image *img, int quality, unsigned char **out, size_t *len,
			 lc_diag *diag);
/* Decode to 8-bit grey (whatever the coded colours) into a caller's buffer
 * of exactly width x height, rows stride bytes apart (the v4l2 driver's
 * frames; the caller checks the markers). 0, or LC_EDATA with the reason in
 * why (another size, undecodable). Corrupt entropy-coded data that libjpeg
 * decodes around (with a warning) is not an error. */
int lc_image_decode_jpeg_grey_into(const void *buf, size_t len, unsigned char *out, size_t stride, int width,
				   int height, char *why, size_t why_len);

/* Colour filter arrays, named by the colours of the top-left 2x2 cell read
 * row by row (V4L2's SRGGB8 = RGGB, SBGGR8 = BGGR, ...). */
typedef enum lc_bayer {
	LC_BAYER_RGGB = 0,
	LC_BAYER_BGGR = 1,
	LC_BAYER_GRBG = 2,
	LC_BAYER_GBRG = 3,
} lc_bayer;
/* "RGGB" etc. to the pattern; -1 for another name. */
int lc_bayer_from_name(const char *name);
/* The colour (0 R, 1 G, 2 B) a pattern samples at pixel (x, y). */
static inline int lc_bayer_colour(lc_bayer p, int x, int y)
{
	static const unsigned char cell[4][4] = { { 0, 1, 1, 2 }, { 2, 1, 1, 0 }, { 1, 0, 2, 1 }, { 1, 2, 0, 1 } };
	return cell[p & 3][((y & 1) << 1) | (x & 1)];
}
/* Demosaic a grey mosaic (8/16-bit) to RGB of the same depth and maxval:
 * bilinear interpolation of each colour's samples (borders mirrored). rgb is
 * (re)allocated unless it already is an owned RGB image of that format. */
int lc_image_demosaic(const lc_image *mosaic, lc_bayer pattern, lc_image *rgb, lc_diag *diag);
/* The inverse sampling, for tests and renders: mosaic = one sample of rgb
 * per pixel, as the pattern says. Allocated like demosaic's output. */
int lc_image_mosaic(const lc_image *rgb, lc_bayer pattern, lc_image *mosaic, lc_diag *diag);

#ifdef __cplusplus
}
#endif
#endif
