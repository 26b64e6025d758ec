/* JPEG files through libjpeg(-turbo) (see include/lasercal/image.h). Not
 * through OpenCV's imgcodecs: linking it maps GDAL, Poppler, GDCM and some
 * 130 more libraries into every process (42 MB of resident memory before
 * main, doc/reliability.md) for the one codec used here. */
#include "lasercal/image.h"

#include <setjmp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <jpeglib.h>

/* libjpeg reports a fatal error through error_exit, which must not return:
 * it jumps back to the call with the message kept. Warnings (corrupt data
 * libjpeg can decode around, common in webcams' MJPEG) are not errors. */
typedef struct jpeg_fail {
	struct jpeg_error_mgr mgr;
	jmp_buf back;
	char msg[JMSG_LENGTH_MAX];
} jpeg_fail;

static void fail_exit(j_common_ptr c)
{
	jpeg_fail *f = (jpeg_fail *)c->err;
	(*c->err->format_message)(c, f->msg);
	longjmp(f->back, 1);
}

static void quiet(j_common_ptr c, int level)
{
	(void)c;
	(void)level;
}

static void fail_init(jpeg_fail *f)
{
	jpeg_std_error(&f->mgr);
	f->mgr.error_exit = fail_exit;
	f->mgr.emit_message = quiet;
	f->msg[0] = 0;
}

/* The frame size from the SOF marker, before anything is allocated: a header
 * that claims an absurd size must not reach the decoder. 0, or -1 when the
 * markers before the scan hold no frame header. */
static int jpeg_frame_size(const unsigned char *b, size_t len, int *w, int *h)
{
	size_t pos = 2;
	while (pos + 4 <= len) {
		if (b[pos] != 0xff)
			return -1;
		unsigned m = b[pos + 1];
		if (m == 0xff) { /* fill byte */
			pos++;
			continue;
		}
		if (m == 0x01 || (m >= 0xd0 && m <= 0xd7)) { /* no length */
			pos += 2;
			continue;
		}
		size_t seg = (size_t)b[pos + 2] << 8 | b[pos + 3];
		if (seg < 2 || pos + 2 + seg > len)
			return -1;
		int sof = m >= 0xc0 && m <= 0xcf && m != 0xc4 && m != 0xc8 && m != 0xcc;
		if (sof) {
			if (seg < 7)
				return -1;
			*h = b[pos + 5] << 8 | b[pos + 6];
			*w = b[pos + 7] << 8 | b[pos + 8];
			return 0;
		}
		if (m == 0xda || m == 0xd9)
			return -1;
		pos += 2 + seg;
	}
	return -1;
}

/* Decode the scan into rows `stride` bytes apart from `out` (the caller
 * checked the size and chose the output colour space). */
static void read_rows(struct jpeg_decompress_struct *c, unsigned char *out, size_t stride)
{
	jpeg_start_decompress(c);
	while (c->output_scanline < c->output_height) {
		JSAMPROW row = out + (size_t)c->output_scanline * stride;
		jpeg_read_scanlines(c, &row, 1);
	}
	jpeg_finish_decompress(c);
}

int lc_image_decode_jpeg(const void *buf, size_t len, const char *name, lc_image *img, lc_diag *diag)
{
	memset(img, 0, sizeof *img);
	const unsigned char *b = buf;
	if (len < 4 || b[0] != 0xff || b[1] != 0xd8)
		return lc_fail(diag, LC_EDATA, "%s: not a JPEG (no SOI marker)", name);
	if (len > (size_t)1 << 30)
		return lc_fail(diag, LC_EDATA, "%s: JPEG of %zu bytes is absurdly large", name, len);
	int fw = 0, fh = 0;
	if (jpeg_frame_size(b, len, &fw, &fh) < 0)
		return lc_fail(diag, LC_EDATA, "%s: corrupt JPEG (no frame header before the scan)", name);
	if (fw <= 0 || fh <= 0)
		return lc_fail(diag, LC_EDATA, "%s: zero-sized image (%dx%d)", name, fw, fh);
	if (fw > LC_IMAGE_MAX_SIDE || fh > LC_IMAGE_MAX_SIDE || (long)fw * fh > LC_IMAGE_MAX_PIXELS)
		return lc_fail(diag, LC_EDATA, "%s: image size %dx%d is absurdly large (limit %d per side, %ld pixels)",
			       name, fw, fh, LC_IMAGE_MAX_SIDE, (long)LC_IMAGE_MAX_PIXELS);
	/* a file cut short decodes with grey rows and only a warning: insist on
	 * the end marker (near the end: some cameras append data after it) */
	int eoi = 0;
	for (size_t i = len - 1; i >= 1 && i + 4096 >= len && !eoi; i--)
		eoi = b[i - 1] == 0xff && b[i] == 0xd9;
	if (!eoi)
		return lc_fail(diag, LC_EDATA, "%s: truncated JPEG (no EOI marker at the end)", name);

	struct jpeg_decompress_struct c;
	jpeg_fail f;
	fail_init(&f);
	c.err = &f.mgr;
	if (setjmp(f.back)) {
		jpeg_destroy_decompress(&c);
		lc_image_free(img);
		return lc_fail(diag, LC_EDATA, "%s: corrupt or undecodable JPEG (%s)", name, f.msg);
	}
	jpeg_create_decompress(&c);
	jpeg_mem_src(&c, b, (unsigned long)len);
	jpeg_read_header(&c, TRUE);
	/* grey stays grey, colour comes as RGB; EXIF orientation is not applied
	 * (it would turn the pixel grid the camera model describes) */
	int ch = c.num_components;
	if (c.data_precision != 8 || (ch != 1 && ch != 3) || (int)c.image_width != fw || (int)c.image_height != fh) {
		int prec = c.data_precision;
		jpeg_destroy_decompress(&c);
		return lc_fail(diag, LC_EDATA, "%s: unsupported JPEG (%d channels, %d bits)", name, ch, prec);
	}
	c.out_color_space = ch == 3 ? JCS_RGB : JCS_GRAYSCALE;
	int rc = lc_image_alloc_channels(img, fw, fh, ch, 8, 0, diag);
	if (rc < 0) {
		jpeg_destroy_decompress(&c);
		return rc == LC_EINVAL ? LC_EDATA : rc;
	}
	read_rows(&c, img->data, img->stride);
	jpeg_destroy_decompress(&c);
	return 0;
}

int lc_image_decode_jpeg_grey_into(const void *buf, size_t len, unsigned char *out, size_t stride, int width,
				   int height, char *why, size_t why_len)
{
	struct jpeg_decompress_struct c;
	jpeg_fail f;
	fail_init(&f);
	c.err = &f.mgr;
	if (setjmp(f.back)) {
		jpeg_destroy_decompress(&c);
		snprintf(why, why_len, "undecodable JPEG (%s)", f.msg);
		return LC_EDATA;
	}
	jpeg_create_decompress(&c);
	jpeg_mem_src(&c, buf, (unsigned long)len);
	jpeg_read_header(&c, TRUE);
	if ((int)c.image_width != width || (int)c.image_height != height || c.data_precision != 8) {
		snprintf(why, why_len, "the JPEG is %ux%u, the negotiated size %dx%d", c.image_width, c.image_height,
			 width, height);
		jpeg_destroy_decompress(&c);
		return LC_EDATA;
	}
	c.out_color_space = JCS_GRAYSCALE;
	read_rows(&c, out, stride);
	jpeg_destroy_decompress(&c);
	return 0;
}

int lc_image_encode_jpeg(const lc_image *img, int quality, unsigned char **out, size_t *len, lc_diag *diag)
{
	*out = NULL;
	*len = 0;
	int ch = lc_image_nchannels(img);
	if (img->bits != 8)
		return lc_fail(diag, LC_EINVAL, "JPEG: %d-bit image (need 8-bit)", img->bits);
	struct jpeg_compress_struct c;
	jpeg_fail f;
	fail_init(&f);
	c.err = &f.mgr;
	unsigned char *mem = NULL; /* in memory: libjpeg writes it through &mem */
	unsigned long size = 0;
	if (setjmp(f.back)) {
		jpeg_destroy_compress(&c);
		free(mem);
		return lc_fail(diag, LC_EINTERNAL, "JPEG: %s", f.msg);
	}
	jpeg_create_compress(&c);
	jpeg_mem_dest(&c, &mem, &size);
	c.image_width = (JDIMENSION)img->width;
	c.image_height = (JDIMENSION)img->height;
	c.input_components = ch;
	c.in_color_space = ch == 3 ? JCS_RGB : JCS_GRAYSCALE;
	jpeg_set_defaults(&c);
	jpeg_set_quality(&c, quality < 1 ? 1 : quality > 100 ? 100 : quality, TRUE);
	jpeg_start_compress(&c, TRUE);
	const unsigned char *px = img->data;
	while (c.next_scanline < c.image_height) {
		JSAMPROW row = (JSAMPROW)(px + (size_t)c.next_scanline * img->stride);
		jpeg_write_scanlines(&c, &row, 1);
	}
	jpeg_finish_compress(&c);
	jpeg_destroy_compress(&c);
	*out = mem;
	*len = size;
	return 0;
}
