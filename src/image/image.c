/* Images and their files: binary PGM (P5) / PPM (P6), grey or RGB PNG
 * (libpng); JPEG in jpeg.c, Bayer patterns in demosaic.c. */
#include "lasercal/image.h"
#include "lasercal/infile.h"

#include <errno.h>
#include <png.h>
#include <setjmp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* the largest image at 8 bytes a pixel (16-bit RGBA) and more: a file beyond it is not an image */
#define MAX_FILE_BYTES ((size_t)LC_IMAGE_MAX_PIXELS * 8)

static int check_size(int w, int h, const char *name, lc_diag *diag)
{
	if (w <= 0 || h <= 0)
		return lc_fail(diag, LC_EDATA, "%s: zero-sized image (%dx%d)", name, w, h);
	if (w > LC_IMAGE_MAX_SIDE || h > LC_IMAGE_MAX_SIDE || (long)w * h > LC_IMAGE_MAX_PIXELS)
		return lc_fail(diag, LC_EDATA,
			       "%s: image size %dx%d is absurdly large (limit %d per side, %ld pixels)",
			       name, w, h, LC_IMAGE_MAX_SIDE, (long)LC_IMAGE_MAX_PIXELS);
	return 0;
}

int lc_image_alloc_channels(lc_image *img, int width, int height, int channels, int bits, int maxval,
			    lc_diag *diag)
{
	memset(img, 0, sizeof *img);
	if (bits != 8 && bits != 16)
		return lc_fail(diag, LC_EINVAL, "image depth %d (need 8 or 16)", bits);
	if (channels != 1 && channels != 3)
		return lc_fail(diag, LC_EINVAL, "image with %d channels (need 1 or 3)", channels);
	if (maxval == 0)
		maxval = (1 << bits) - 1;
	if (maxval < 1 || maxval > (1 << bits) - 1)
		return lc_fail(diag, LC_EINVAL, "maxval %d out of range for %d-bit", maxval, bits);
	int rc = check_size(width, height, "image", diag);
	if (rc)
		return rc == LC_EDATA ? LC_EINVAL : rc;
	img->data = calloc((size_t)width * height * (size_t)channels, (size_t)bits / 8);
	if (!img->data)
		return lc_fail(diag, LC_ENOMEM, "out of memory for a %dx%d image", width, height);
	img->width = width;
	img->height = height;
	img->bits = bits;
	img->maxval = maxval;
	img->channels = channels;
	img->stride = (size_t)width * (size_t)channels;
	img->owned = 1;
	return 0;
}

int lc_image_alloc(lc_image *img, int width, int height, int bits, int maxval, lc_diag *diag)
{
	return lc_image_alloc_channels(img, width, height, 1, bits, maxval, diag);
}

int lc_image_wrap_channels(lc_image *img, void *data, int width, int height, int channels,
			   size_t stride, int bits, int maxval, lc_diag *diag)
{
	memset(img, 0, sizeof *img);
	if (!data || width <= 0 || height <= 0 || (channels != 1 && channels != 3) ||
	    stride < (size_t)width * (size_t)channels || (bits != 8 && bits != 16))
		return lc_fail(diag, LC_EINVAL, "bad image description %dx%d x%d stride %zu bits %d",
			       width, height, channels, stride, bits);
	if (maxval == 0)
		maxval = (1 << bits) - 1;
	if (maxval < 1 || maxval > (1 << bits) - 1)
		return lc_fail(diag, LC_EINVAL, "maxval %d out of range for %d-bit", maxval, bits);
	img->data = data;
	img->width = width;
	img->height = height;
	img->stride = stride;
	img->bits = bits;
	img->maxval = maxval;
	img->channels = channels;
	img->owned = 0;
	return 0;
}

int lc_image_wrap(lc_image *img, void *data, int width, int height, size_t stride, int bits,
		  int maxval, lc_diag *diag)
{
	return lc_image_wrap_channels(img, data, width, height, 1, stride, bits, maxval, diag);
}

void lc_image_free(lc_image *img)
{
	if (img && img->owned)
		free(img->data);
	if (img)
		memset(img, 0, sizeof *img);
}

int lc_image_same_format(const lc_image *a, const lc_image *b)
{
	return a->width == b->width && a->height == b->height && a->bits == b->bits &&
	       a->maxval == b->maxval && lc_image_nchannels(a) == lc_image_nchannels(b);
}

int lc_image_copy(lc_image *dst, const lc_image *src, lc_diag *diag)
{
	int ch = lc_image_nchannels(src);
	if (!(dst->owned && dst->data && lc_image_same_format(dst, src) &&
	      dst->stride == (size_t)src->width * ch)) {
		lc_image_free(dst);
		LC_TRY(lc_image_alloc_channels(dst, src->width, src->height, ch, src->bits, src->maxval, diag));
	}
	size_t bytes = (size_t)src->bits / 8, row = (size_t)src->width * ch * bytes;
	for (int y = 0; y < src->height; y++)
		memcpy((char *)dst->data + (size_t)y * dst->stride * bytes,
		       (const char *)src->data + (size_t)y * src->stride * bytes, row);
	return 0;
}

int lc_image_require_grey(const lc_image *img, const char *what, lc_diag *diag)
{
	if (lc_image_nchannels(img) == 1)
		return 0;
	return lc_fail(diag, LC_EINVAL, "%s: a colour image (%d channels); this needs grey", what,
		       lc_image_nchannels(img));
}

int lc_image_to_grey(const lc_image *src, lc_image *dst, lc_diag *diag)
{
	if (lc_image_nchannels(src) == 1)
		return lc_image_copy(dst, src, diag);
	LC_TRY(lc_image_alloc(dst, src->width, src->height, src->bits, src->maxval, diag));
	for (int y = 0; y < src->height; y++)
		for (int x = 0; x < src->width; x++) {
			int v = lc_image_get(src, x, y);
			if (src->bits == 8)
				((uint8_t *)dst->data)[(size_t)y * dst->stride + x] = (uint8_t)v;
			else
				((uint16_t *)dst->data)[(size_t)y * dst->stride + x] = (uint16_t)v;
		}
	return 0;
}

/* ---------- PGM ---------- */

/* Skip whitespace and '#' comments; 0 at end of data. */
static int pgm_skip(const unsigned char *b, size_t len, size_t *pos)
{
	while (*pos < len) {
		unsigned char c = b[*pos];
		if (c == '#') {
			while (*pos < len && b[*pos] != '\n' && b[*pos] != '\r')
				(*pos)++;
		} else if (c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\v' || c == '\f') {
			(*pos)++;
		} else {
			return 1;
		}
	}
	return 0;
}

/* A decimal header field; -1 truncated, -2 not a number, -3 too large. */
static int pgm_number(const unsigned char *b, size_t len, size_t *pos, long *out)
{
	if (!pgm_skip(b, len, pos))
		return -1;
	if (b[*pos] < '0' || b[*pos] > '9')
		return -2;
	long v = 0;
	int big = 0;
	while (*pos < len && b[*pos] >= '0' && b[*pos] <= '9') {
		if (v < 100000000L)
			v = v * 10 + (b[*pos] - '0');
		else
			big = 1;
		(*pos)++;
	}
	if (*pos >= len)
		return -1; /* a number must be followed by whitespace */
	*out = v;
	return big ? -3 : 0;
}

/* P5 (ch 1, "PGM") or P6 (ch 3, "PPM"). */
static int read_pnm(const unsigned char *b, size_t len, int ch, const char *name, lc_image *img,
		    lc_diag *diag)
{
	static const char *const field[3] = { "width", "height", "maxval" };
	const char *kind = ch == 3 ? "PPM" : "PGM";
	long v[3];
	size_t pos = 2;
	for (int i = 0; i < 3; i++) {
		int rc = pgm_number(b, len, &pos, &v[i]);
		if (rc == -1)
			return lc_fail(diag, LC_EDATA, "%s: truncated %s header (no %s)", name, kind, field[i]);
		if (rc == -2)
			return lc_fail(diag, LC_EDATA, "%s: bad %s header: %s is not a number", name, kind,
				       field[i]);
		if (rc == -3 && i < 2)
			return lc_fail(diag, LC_EDATA,
				       "%s: %s %s is absurdly large (limit %d per side)", name, kind,
				       field[i], LC_IMAGE_MAX_SIDE);
		if (rc == -3)
			v[i] = 100000000L;
	}
	if (v[0] == 0 || v[1] == 0)
		return lc_fail(diag, LC_EDATA, "%s: zero-sized image (%ldx%ld)", name, v[0], v[1]);
	if (v[0] > LC_IMAGE_MAX_SIDE || v[1] > LC_IMAGE_MAX_SIDE)
		return lc_fail(diag, LC_EDATA,
			       "%s: image size %ldx%ld is absurdly large (limit %d per side)", name,
			       v[0], v[1], LC_IMAGE_MAX_SIDE);
	if (v[2] < 1 || v[2] > 65535)
		return lc_fail(diag, LC_EDATA, "%s: %s maxval %ld out of range 1..65535", name, kind, v[2]);
	LC_TRY(check_size((int)v[0], (int)v[1], name, diag));
	pos++; /* exactly one whitespace byte ends the header */
	int w = (int)v[0], h = (int)v[1], maxval = (int)v[2];
	int bits = maxval > 255 ? 16 : 8;
	size_t ns = (size_t)w * h * (size_t)ch; /* samples */
	size_t need = ns * (size_t)(bits / 8);
	size_t have = len > pos ? len - pos : 0;
	if (have < need)
		return lc_fail(diag, LC_EDATA,
			       "%s: truncated %s: %zu bytes of pixel data, %dx%d %d-bit needs %zu",
			       name, kind, have, w, h, bits, need);
	int rc = lc_image_alloc_channels(img, w, h, ch, bits, maxval, diag);
	if (rc)
		return rc == LC_EINVAL ? LC_EDATA : rc;
	const unsigned char *p = b + pos;
	size_t row = (size_t)w * (size_t)ch;
	if (bits == 8) {
		uint8_t *d = img->data;
		memcpy(d, p, need);
		if (maxval < 255)
			for (size_t i = 0; i < ns; i++)
				if (d[i] > maxval) {
					lc_image_free(img);
					return lc_fail(diag, LC_EDATA,
						       "%s: sample %d at (%zu, %zu) exceeds maxval %d",
						       name, p[i], i % row / (size_t)ch, i / row, maxval);
				}
	} else {
		uint16_t *d = img->data;
		for (size_t i = 0; i < ns; i++) {
			unsigned s = (unsigned)p[2 * i] << 8 | p[2 * i + 1];
			if ((int)s > maxval) {
				lc_image_free(img);
				return lc_fail(diag, LC_EDATA,
					       "%s: sample %u at (%zu, %zu) exceeds maxval %d (wrong depth?)",
					       name, s, i % row / (size_t)ch, i / row, maxval);
			}
			d[i] = (uint16_t)s;
		}
	}
	return 0;
}

/* ---------- PNG ---------- */

struct png_src {
	const unsigned char *buf;
	size_t len, pos;
	const char *name;
	lc_diag *diag;
	int failed;
};

static void png_err_fn(png_structp png, png_const_charp msg)
{
	struct png_src *s = png_get_error_ptr(png);
	if (!s->failed)
		lc_fail(s->diag, LC_EDATA, "%s: corrupt PNG: %s", s->name, msg);
	s->failed = 1;
	png_longjmp(png, 1);
}

static void png_warn_fn(png_structp png, png_const_charp msg)
{
	(void)png;
	(void)msg;
}

static void png_read_fn(png_structp png, png_bytep out, png_size_t n)
{
	struct png_src *s = png_get_io_ptr(png);
	if (s->len - s->pos < n) {
		if (!s->failed)
			lc_fail(s->diag, LC_EDATA, "%s: truncated PNG (%zu bytes)", s->name, s->len);
		s->failed = 1;
		png_longjmp(png, 1);
	}
	memcpy(out, s->buf + s->pos, n);
	s->pos += n;
}

static int read_png(const unsigned char *b, size_t len, const char *name, lc_image *img,
		    lc_diag *diag)
{
	struct png_src src = { .buf = b, .len = len, .pos = 0, .name = name, .diag = diag };
	png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, &src, png_err_fn, png_warn_fn);
	if (!png)
		return lc_fail(diag, LC_ENOMEM, "%s: out of memory for the PNG reader", name);
	png_infop info = png_create_info_struct(png);
	/* volatile: modified between setjmp and longjmp */
	png_bytep *volatile rows = NULL;
	lc_image *volatile out = img;
	memset(img, 0, sizeof *img);
	if (!info) {
		png_destroy_read_struct(&png, NULL, NULL);
		return lc_fail(diag, LC_ENOMEM, "%s: out of memory for the PNG reader", name);
	}
	if (setjmp(png_jmpbuf(png))) {
		free(rows);
		lc_image_free(out);
		png_destroy_read_struct(&png, &info, NULL);
		return src.failed ? LC_EDATA : lc_fail(diag, LC_EDATA, "%s: corrupt PNG", name);
	}
	png_set_read_fn(png, &src, png_read_fn);
	png_set_user_limits(png, LC_IMAGE_MAX_SIDE, LC_IMAGE_MAX_SIDE);
	png_read_info(png, info);
	png_uint_32 w = png_get_image_width(png, info), h = png_get_image_height(png, info);
	int depth = png_get_bit_depth(png, info), ctype = png_get_color_type(png, info);
	int rc = check_size((int)w, (int)h, name, diag);
	if (rc) {
		png_destroy_read_struct(&png, &info, NULL);
		return rc;
	}
	if ((ctype != PNG_COLOR_TYPE_GRAY && ctype != PNG_COLOR_TYPE_RGB) || (depth != 8 && depth != 16)) {
		png_destroy_read_struct(&png, &info, NULL);
		return lc_fail(diag, LC_EDATA,
			       "%s: unsupported PNG: colour type %d, bit depth %d (need 8- or 16-bit greyscale or RGB, no alpha or palette)",
			       name, ctype, depth);
	}
	int ch = ctype == PNG_COLOR_TYPE_RGB ? 3 : 1;
	if (depth == 16) {
		const union { uint16_t u; uint8_t b[2]; } one = { .u = 1 };
		if (one.b[0] == 1)
			png_set_swap(png);
	}
	png_read_update_info(png, info);
	rc = lc_image_alloc_channels(img, (int)w, (int)h, ch, depth, 0, diag);
	if (rc) {
		png_destroy_read_struct(&png, &info, NULL);
		return rc;
	}
	rows = malloc(sizeof(png_bytep) * h);
	if (!rows)
		png_error(png, "out of memory");
	for (png_uint_32 y = 0; y < h; y++)
		rows[y] = (png_bytep)img->data + (size_t)y * img->stride * (size_t)(depth / 8);
	png_read_image(png, rows);
	png_read_end(png, NULL);
	free(rows);
	png_destroy_read_struct(&png, &info, NULL);
	return 0;
}

int lc_image_read_mem(const void *buf, size_t len, const char *name, lc_image *img, lc_diag *diag)
{
	const unsigned char *b = buf;
	memset(img, 0, sizeof *img);
	if (len == 0)
		return lc_fail(diag, LC_EDATA, "%s: empty file (zero bytes)", name);
	if (len >= 8 && !png_sig_cmp(b, 0, 8))
		return read_png(b, len, name, img, diag);
	if (len >= 2 && b[0] == 'P' && b[1] == '5')
		return read_pnm(b, len, 1, name, img, diag);
	if (len >= 2 && b[0] == 'P' && b[1] == '6')
		return read_pnm(b, len, 3, name, img, diag);
	if (len >= 2 && b[0] == 'P' && b[1] == '2')
		return lc_fail(diag, LC_EDATA, "%s: ASCII PGM (P2) is not supported, need binary P5",
			       name);
	if (len >= 2 && b[0] == 'P' && b[1] == '3')
		return lc_fail(diag, LC_EDATA, "%s: ASCII PPM (P3) is not supported, need binary P6",
			       name);
	if (len >= 3 && b[0] == 0xff && b[1] == 0xd8 && b[2] == 0xff)
		return lc_image_decode_jpeg(b, len, name, img, diag);
	if (len >= 4 && !memcmp(b, "\x89PNG", 4))
		return lc_fail(diag, LC_EDATA, "%s: corrupt PNG signature", name);
	return lc_fail(diag, LC_EDATA, "%s: not a PGM (P5), PPM (P6), PNG or JPEG file (bad magic)", name);
}

int lc_image_read(const char *path, lc_image *img, lc_diag *diag)
{
	memset(img, 0, sizeof *img);
	/* a regular file only, opened without blocking, within the limit (infile.h) */
	unsigned char *buf;
	size_t got;
	LC_TRY(lc_infile_read(path, "image", MAX_FILE_BYTES, &buf, &got, diag));
	int rc = lc_image_read_mem(buf, got, path, img, diag);
	free(buf);
	return rc;
}

const char *lc_image_pnm_suffix(const lc_image *img)
{
	return lc_image_nchannels(img) == 3 ? ".ppm" : ".pgm";
}

int lc_image_write_pnm(const char *path, const lc_image *img, lc_diag *diag)
{
	int ch = lc_image_nchannels(img);
	FILE *f = fopen(path, "wb");
	if (!f)
		return lc_fail(diag, LC_EIO, "%s: cannot create: %s", path, strerror(errno));
	errno = 0;
	fprintf(f, "P%c\n%d %d\n%d\n", ch == 3 ? '6' : '5', img->width, img->height, img->maxval);
	int ok = 1;
	size_t n = (size_t)img->width * (size_t)ch;
	if (img->bits == 8) {
		for (int y = 0; y < img->height && ok; y++)
			ok = fwrite(lc_image_row8(img, y), 1, n, f) == n;
	} else {
		unsigned char *row = malloc(n * 2);
		if (!row) {
			fclose(f);
			return lc_fail(diag, LC_ENOMEM, "%s: out of memory", path);
		}
		for (int y = 0; y < img->height && ok; y++) {
			const uint16_t *s = lc_image_row16(img, y);
			for (size_t x = 0; x < n; x++) {
				row[2 * x] = (unsigned char)(s[x] >> 8);
				row[2 * x + 1] = (unsigned char)(s[x] & 0xff);
			}
			ok = fwrite(row, 2, n, f) == n;
		}
		free(row);
	}
	if (fclose(f) != 0)
		ok = 0;
	/* errno: the failed write's or fclose's (ENOSPC on a full disk) */
	return ok ? 0 : lc_fail(diag, LC_EIO, "%s: write error: %s", path, strerror(errno ? errno : EIO));
}

int lc_image_write_pgm(const char *path, const lc_image *img, lc_diag *diag)
{
	LC_TRY(lc_image_require_grey(img, path, diag));
	return lc_image_write_pnm(path, img, diag);
}

struct png_dst {
	const char *path;
	lc_diag *diag;
	unsigned char *buf; /* in memory (lc_image_encode_png): malloc'ed, grown */
	size_t len, cap;
};

static void png_werr_fn(png_structp png, png_const_charp msg)
{
	struct png_dst *d = png_get_error_ptr(png);
	lc_fail(d->diag, LC_EIO, "%s: PNG write failed: %s", d->path, msg);
	png_longjmp(png, 1);
}

static void png_mem_write_fn(png_structp png, png_bytep data, png_size_t n)
{
	struct png_dst *d = png_get_io_ptr(png);
	if (n > d->cap - d->len) {
		size_t cap = d->cap ? d->cap : 65536;
		while (cap - d->len < n)
			cap *= 2;
		unsigned char *grown = realloc(d->buf, cap);
		if (!grown)
			png_error(png, "out of memory");
		d->buf = grown;
		d->cap = cap;
	}
	memcpy(d->buf + d->len, data, n);
	d->len += n;
}

static void png_mem_flush_fn(png_structp png)
{
	(void)png;
}

/* The image through libpng, to the file f or (f NULL) to dst's buffer;
 * bgr: a colour image's samples are in B, G, R order. */
static int write_png(FILE *f, struct png_dst *dst, const lc_image *img, int bgr)
{
	png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, dst, png_werr_fn, png_warn_fn);
	png_infop info = png ? png_create_info_struct(png) : NULL;
	if (!png || !info) {
		png_destroy_write_struct(&png, &info);
		return lc_fail(dst->diag, LC_ENOMEM, "%s: out of memory", dst->path);
	}
	if (setjmp(png_jmpbuf(png))) {
		png_destroy_write_struct(&png, &info);
		return LC_EIO;
	}
	if (f)
		png_init_io(png, f);
	else
		png_set_write_fn(png, dst, png_mem_write_fn, png_mem_flush_fn);
	png_set_IHDR(png, info, (png_uint_32)img->width, (png_uint_32)img->height, img->bits,
		     lc_image_nchannels(img) == 3 ? PNG_COLOR_TYPE_RGB : PNG_COLOR_TYPE_GRAY, PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT,
		     PNG_FILTER_TYPE_DEFAULT);
	png_set_compression_level(png, 1);
	png_write_info(png, info);
	if (bgr)
		png_set_bgr(png);
	if (img->bits == 16) {
		const union { uint16_t u; uint8_t b[2]; } one = { .u = 1 };
		if (one.b[0] == 1)
			png_set_swap(png);
	}
	for (int y = 0; y < img->height; y++)
		png_write_row(png, (png_const_bytep)img->data +
					   (size_t)y * img->stride * (size_t)(img->bits / 8));
	png_write_end(png, NULL);
	png_destroy_write_struct(&png, &info);
	return 0;
}

int lc_image_write_png(const char *path, const lc_image *img, lc_diag *diag)
{
	FILE *f = fopen(path, "wb");
	if (!f)
		return lc_fail(diag, LC_EIO, "%s: cannot create: %s", path, strerror(errno));
	struct png_dst dst = { .path = path, .diag = diag };
	int rc = write_png(f, &dst, img, 0);
	if (fclose(f) != 0 && rc == 0)
		return lc_fail(diag, LC_EIO, "%s: write error", path);
	return rc;
}

int lc_image_encode_png(const lc_image *img, int bgr, const char *name, unsigned char **out, size_t *len,
			lc_diag *diag)
{
	struct png_dst dst = { .path = name, .diag = diag };
	int rc = write_png(NULL, &dst, img, bgr);
	if (rc < 0) {
		free(dst.buf);
		dst.buf = NULL;
		dst.len = 0;
	} else if (dst.len < dst.cap) { /* the doubling's slack back */
		unsigned char *fit = realloc(dst.buf, dst.len ? dst.len : 1);
		if (fit)
			dst.buf = fit;
	}
	*out = dst.buf;
	*len = dst.len;
	return rc;
}
