/* Unit tests of the image readers and writers (src/image/): round trips of
 * 8/16-bit PGM, PPM and PNG (grey and RGB), JPEG decoding (grey and colour,
 * against OpenCV's own encoder), Bayer demosaicing of every pattern, the
 * grey-only guards, and every reader error case, each checked for its code
 * and for a message that names the file and the problem. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

#include <png.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "lasercal/image.h"

#include "test_util.h"

static char tmpdir[256];

static void tmp_path(char *out, size_t n, const char *name)
{
	snprintf(out, n, "%s/%s", tmpdir, name);
}

static void write_bytes(const char *path, const void *b, size_t n)
{
	FILE *f = fopen(path, "wb");
	assert_non_null(f);
	if (n)
		assert_int_equal(fwrite(b, 1, n, f), n);
	fclose(f);
}

static void *read_bytes(const char *path, size_t *n)
{
	FILE *f = fopen(path, "rb");
	assert_non_null(f);
	fseek(f, 0, SEEK_END);
	long sz = ftell(f);
	rewind(f);
	void *b = malloc((size_t)sz + 1);
	assert_int_equal(fread(b, 1, (size_t)sz, f), (size_t)sz);
	fclose(f);
	*n = (size_t)sz;
	return b;
}

static void fill_pattern(lc_image *img)
{
	int ch = lc_image_nchannels(img);
	for (int y = 0; y < img->height; y++)
		for (int x = 0; x < img->width; x++)
			for (int c = 0; c < ch; c++) {
				unsigned v = (unsigned)(x * 37 + y * 101 + x * y + 53 * c * (x + 1)) %
					     (unsigned)(img->maxval + 1);
				size_t i = y * img->stride + (size_t)x * ch + c;
				if (img->bits == 8)
					((uint8_t *)img->data)[i] = (uint8_t)v;
				else
					((uint16_t *)img->data)[i] = (uint16_t)v;
			}
}

/* ------------------------------------------------------------ round trips --- */

typedef struct rt_case {
	int bits, maxval, png, channels;
	const char *name;
} rt_case;

static void test_roundtrip(void **state)
{
	const rt_case *c = *state;
	lc_image a, b;
	lc_diag dg = { { 0 } };
	char path[512];
	int ch = c->channels ? c->channels : 1;
	tmp_path(path, sizeof path, c->name);
	assert_int_equal(lc_image_alloc_channels(&a, 37, 23, ch, c->bits, c->maxval, &dg), 0);
	fill_pattern(&a);
	int rc = c->png ? lc_image_write_png(path, &a, &dg)
		 : ch == 1 ? lc_image_write_pgm(path, &a, &dg) : lc_image_write_pnm(path, &a, &dg);
	assert_int_equal(rc, 0);
	rc = lc_image_read(path, &b, &dg);
	if (rc)
		fail_msg("%s: %s", c->name, dg.msg);
	assert_int_equal(b.width, 37);
	assert_int_equal(b.height, 23);
	assert_int_equal(b.bits, c->bits);
	assert_int_equal(lc_image_nchannels(&b), ch);
	if (!c->png)
		assert_int_equal(b.maxval, a.maxval);
	for (int y = 0; y < 23; y++)
		for (int x = 0; x < 37; x++)
			for (int k = 0; k < ch; k++)
				assert_int_equal(lc_image_sample(&a, x, y, k), lc_image_sample(&b, x, y, k));
	lc_image_free(&a);
	lc_image_free(&b);
}

static const rt_case rt_pgm8 = { 8, 255, 0, 1, "rt8.pgm" };
static const rt_case rt_pgm8m = { 8, 200, 0, 1, "rt8m.pgm" };
static const rt_case rt_pgm16 = { 16, 4095, 0, 1, "rt12.pgm" };
static const rt_case rt_pgm16f = { 16, 65535, 0, 1, "rt16.pgm" };
static const rt_case rt_png8 = { 8, 255, 1, 1, "rt8.png" };
static const rt_case rt_png16 = { 16, 65535, 1, 1, "rt16.png" };
static const rt_case rt_ppm8 = { 8, 255, 0, 3, "rt8.ppm" };
static const rt_case rt_ppm8m = { 8, 200, 0, 3, "rt8m.ppm" };
static const rt_case rt_ppm16 = { 16, 4095, 0, 3, "rt12.ppm" };
static const rt_case rt_pngrgb8 = { 8, 255, 1, 3, "rt8rgb.png" };
static const rt_case rt_pngrgb16 = { 16, 65535, 1, 3, "rt16rgb.png" };

/* ------------------------------------------------------------------ JPEG --- */

/* A smooth test picture (JPEG keeps it to a few DN). */
static void fill_smooth(lc_image *img)
{
	int ch = lc_image_nchannels(img);
	for (int y = 0; y < img->height; y++)
		for (int x = 0; x < img->width; x++)
			for (int c = 0; c < ch; c++)
				((uint8_t *)img->data)[y * img->stride + (size_t)x * ch + c] =
					(uint8_t)(40 + c * 60 + 0.8 * x + 0.5 * y);
}

static void test_jpeg(void **state)
{
	int ch = *(const int *)*state;
	lc_image a, b;
	lc_diag dg = { { 0 } };
	assert_int_equal(lc_image_alloc_channels(&a, 64, 48, ch, 8, 0, &dg), 0);
	fill_smooth(&a);
	unsigned char *jpg;
	size_t len;
	assert_int_equal(lc_image_encode_jpeg(&a, 95, &jpg, &len, &dg), 0);
	char path[512];
	tmp_path(path, sizeof path, ch == 3 ? "rgb.jpg" : "grey.jpg");
	write_bytes(path, jpg, len);
	assert_int_equal(lc_image_read(path, &b, &dg), 0);
	assert_int_equal(b.width, 64);
	assert_int_equal(b.height, 48);
	assert_int_equal(b.bits, 8);
	assert_int_equal(lc_image_nchannels(&b), ch);
	/* channel order: RGB in, RGB out (OpenCV's is BGR) */
	int worst = 0;
	for (int y = 0; y < 48; y++)
		for (int x = 0; x < 64; x++)
			for (int c = 0; c < ch; c++) {
				int d = abs(lc_image_sample(&a, x, y, c) - lc_image_sample(&b, x, y, c));
				worst = d > worst ? d : worst;
			}
	print_message("  JPEG %d channel(s), quality 95: largest error %d DN\n", ch, worst);
	assert_true(worst <= 6);
	/* cut short: the end marker is missing */
	lc_image c;
	assert_int_equal(lc_image_read_mem(jpg, len / 2, "cut.jpg", &c, &dg), LC_EDATA);
	assert_non_null(strstr(dg.msg, "cut.jpg"));
	assert_non_null(strstr(dg.msg, "truncated JPEG"));
	assert_null(c.data);
	/* a frame header claiming 40000 x 40000 pixels */
	for (size_t i = 2; i + 9 < len; i++)
		if (jpg[i] == 0xff && (jpg[i + 1] == 0xc0 || jpg[i + 1] == 0xc2)) {
			jpg[i + 5] = jpg[i + 7] = 0x9c;
			jpg[i + 6] = jpg[i + 8] = 0x40;
			break;
		}
	assert_int_equal(lc_image_read_mem(jpg, len, "big.jpg", &c, &dg), LC_EDATA);
	assert_non_null(strstr(dg.msg, "absurdly large"));
	free(jpg);
	lc_image_free(&a);
	lc_image_free(&b);
}
static const int one_channel = 1, three_channels = 3;

/* ------------------------------------------------------------- demosaic --- */

/* Every pattern: a mosaic sampled from a flat-coloured RGB image demosaics
 * back to it exactly; one sampled from a linear ramp (which bilinear
 * interpolation reproduces) too, away from the mirrored border; each colour
 * is taken from where the pattern says (a pure-red picture gives red only). */
static void test_demosaic(void **state)
{
	int bits = *(const int *)*state;
	static const char *const names[4] = { "RGGB", "BGGR", "GRBG", "GBRG" };
	lc_diag dg = { { 0 } };
	for (int p = 0; p < 4; p++) {
		assert_int_equal(lc_bayer_from_name(names[p]), p);
		lc_image rgb, mos = { 0 }, back = { 0 };
		assert_int_equal(lc_image_alloc_channels(&rgb, 20, 14, 3, bits, 0, &dg), 0);
		for (int pass = 0; pass < 3; pass++) {
			for (int y = 0; y < 14; y++)
				for (int x = 0; x < 20; x++)
					for (int c = 0; c < 3; c++) {
						unsigned v = pass == 0 ? (unsigned)(30 + 70 * c)
							     : pass == 1 ? (unsigned)(10 + 4 * x + 6 * y + 20 * c)
							     : (c == 0 ? 200u : 0u);
						if (bits == 16)
							v *= 200;
						size_t i = y * rgb.stride + 3 * (size_t)x + c;
						if (bits == 8)
							((uint8_t *)rgb.data)[i] = (uint8_t)v;
						else
							((uint16_t *)rgb.data)[i] = (uint16_t)v;
					}
			assert_int_equal(lc_image_mosaic(&rgb, (lc_bayer)p, &mos, &dg), 0);
			for (int y = 0; y < 14; y++)
				for (int x = 0; x < 20; x++)
					assert_int_equal(lc_image_sample(&mos, x, y, 0),
							 lc_image_sample(&rgb, x, y, lc_bayer_colour((lc_bayer)p, x, y)));
			assert_int_equal(lc_image_demosaic(&mos, (lc_bayer)p, &back, &dg), 0);
			assert_int_equal(lc_image_nchannels(&back), 3);
			assert_int_equal(back.bits, bits);
			int m = pass == 1 ? 1 : 0;
			for (int y = m; y < 14 - m; y++)
				for (int x = m; x < 20 - m; x++)
					for (int c = 0; c < 3; c++)
						if (abs(lc_image_sample(&back, x, y, c) - lc_image_sample(&rgb, x, y, c)) > 1)
							fail_msg("%s %d-bit pass %d: (%d, %d) channel %d: %d, expected %d",
								 names[p], bits, pass, x, y, c,
								 lc_image_sample(&back, x, y, c),
								 lc_image_sample(&rgb, x, y, c));
		}
		lc_image_free(&rgb);
		lc_image_free(&mos);
		lc_image_free(&back);
	}
	assert_int_equal(lc_bayer_from_name("RGBG"), -1);
}
static const int eight_bits = 8, sixteen_bits = 16;

/* Code that needs grey refuses colour; luma and copies. */
static void test_grey_guards(void **state)
{
	(void)state;
	lc_image rgb, g = { 0 }, cp = { 0 };
	lc_diag dg = { { 0 } };
	assert_int_equal(lc_image_alloc_channels(&rgb, 5, 4, 3, 8, 0, &dg), 0);
	uint8_t *d = rgb.data;
	for (int i = 0; i < 20; i++) {
		d[3 * i] = 200;
		d[3 * i + 1] = 100;
		d[3 * i + 2] = 50;
	}
	assert_int_equal(lc_image_require_grey(&rgb, "frame.ppm", &dg), LC_EINVAL);
	assert_non_null(strstr(dg.msg, "frame.ppm"));
	char path[512];
	tmp_path(path, sizeof path, "colour.pgm");
	assert_int_equal(lc_image_write_pgm(path, &rgb, &dg), LC_EINVAL);
	assert_string_equal(lc_image_pnm_suffix(&rgb), ".ppm");
	/* luma: 0.299 200 + 0.587 100 + 0.114 50 = 124.2 */
	assert_int_equal(lc_image_get(&rgb, 3, 2), 124);
	assert_int_equal(lc_image_to_grey(&rgb, &g, &dg), 0);
	assert_int_equal(lc_image_nchannels(&g), 1);
	assert_int_equal(lc_image_get(&g, 4, 3), 124);
	assert_string_equal(lc_image_pnm_suffix(&g), ".pgm");
	assert_int_equal(lc_image_copy(&cp, &rgb, &dg), 0);
	assert_true(lc_image_same_format(&cp, &rgb));
	assert_int_equal(memcmp(cp.data, rgb.data, 60), 0);
	assert_false(lc_image_same_format(&cp, &g));
	lc_image_free(&cp); /* an output: alloc does not free what it held (LSan) */
	assert_int_equal(lc_image_alloc_channels(&cp, 5, 4, 2, 8, 0, &dg), LC_EINVAL);
	lc_image_free(&rgb);
	lc_image_free(&g);
	lc_image_free(&cp);
}

/* ---------------------------------------------------------- error cases --- */

typedef struct err_case {
	const char *desc;
	const char *bytes; /* NULL: built by `make` */
	size_t len;        /* 0 with bytes: strlen */
	void (*make)(const char *path);
	int code;
	const char *msg;   /* substring of the message */
} err_case;

static void make_16bit_over_maxval(const char *path)
{
	unsigned char b[64];
	int n = snprintf((char *)b, sizeof b, "P5\n2 2\n1023\n");
	const unsigned char px[8] = { 0, 1, 3, 255, 4, 0, 0, 2 }; /* 1, 1023, 1024, 2 */
	memcpy(b + n, px, 8);
	write_bytes(path, b, (size_t)n + 8);
}

static void make_16bit_truncated(const char *path)
{
	unsigned char b[64];
	int n = snprintf((char *)b, sizeof b, "P5\n4 4\n1023\n");
	memset(b + n, 0, 16); /* 16 of the 32 bytes */
	write_bytes(path, b, (size_t)n + 16);
}

static void make_8bit_truncated(const char *path)
{
	unsigned char b[64];
	int n = snprintf((char *)b, sizeof b, "P5\n4 4\n255\n");
	memset(b + n, 7, 10);
	write_bytes(path, b, (size_t)n + 10);
}

static void make_png(const char *path, int w, int h)
{
	lc_image img;
	assert_int_equal(lc_image_alloc(&img, w, h, 8, 0, NULL), 0);
	fill_pattern(&img);
	assert_int_equal(lc_image_write_png(path, &img, NULL), 0);
	lc_image_free(&img);
}

/* Corrupt the compressed data (IDAT payload) of a valid PNG. */
static void make_png_corrupt(const char *path)
{
	make_png(path, 64, 64);
	size_t n;
	unsigned char *b = read_bytes(path, &n);
	for (size_t i = 8; i + 8 < n; i++)
		if (!memcmp(b + i, "IDAT", 4)) {
			for (size_t j = i + 6; j < i + 40 && j < n; j++)
				b[j] ^= 0x5a;
			break;
		}
	write_bytes(path, b, n);
	free(b);
}

static void make_png_truncated(const char *path)
{
	make_png(path, 64, 64);
	size_t n;
	unsigned char *b = read_bytes(path, &n);
	write_bytes(path, b, n / 2);
	free(b);
}

static uint32_t crc32_of(const unsigned char *p, size_t n)
{
	uint32_t c = 0xffffffffu;
	for (size_t i = 0; i < n; i++) {
		c ^= p[i];
		for (int k = 0; k < 8; k++)
			c = (c >> 1) ^ (0xedb88320u & (0u - (c & 1)));
	}
	return c ^ 0xffffffffu;
}

/* A PNG whose IHDR (with a correct CRC) claims 100000 x 100000 pixels. */
static void make_png_absurd(const char *path)
{
	make_png(path, 16, 16);
	size_t n;
	unsigned char *b = read_bytes(path, &n);
	/* signature (8), length (4), "IHDR" at 12, data at 16 */
	assert_memory_equal(b + 12, "IHDR", 4);
	const unsigned char big[4] = { 0x00, 0x01, 0x86, 0xa0 }; /* 100000 */
	memcpy(b + 16, big, 4);
	memcpy(b + 20, big, 4);
	uint32_t crc = crc32_of(b + 12, 4 + 13);
	b[29] = (unsigned char)(crc >> 24);
	b[30] = (unsigned char)(crc >> 16);
	b[31] = (unsigned char)(crc >> 8);
	b[32] = (unsigned char)crc;
	write_bytes(path, b, n);
	free(b);
}

static void make_png_rgba(const char *path)
{
	FILE *f = fopen(path, "wb");
	assert_non_null(f);
	png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, NULL, NULL, NULL);
	png_infop info = png_create_info_struct(png);
	png_init_io(png, f);
	png_set_IHDR(png, info, 8, 8, 8, PNG_COLOR_TYPE_RGB_ALPHA, PNG_INTERLACE_NONE,
		     PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
	png_write_info(png, info);
	unsigned char row[32] = { 0 };
	for (int y = 0; y < 8; y++)
		png_write_row(png, row);
	png_write_end(png, NULL);
	png_destroy_write_struct(&png, &info);
	fclose(f);
}

static void make_png_1bit(const char *path)
{
	FILE *f = fopen(path, "wb");
	assert_non_null(f);
	png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, NULL, NULL, NULL);
	png_infop info = png_create_info_struct(png);
	png_init_io(png, f);
	png_set_IHDR(png, info, 16, 4, 1, PNG_COLOR_TYPE_GRAY, PNG_INTERLACE_NONE,
		     PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
	png_write_info(png, info);
	unsigned char row[2] = { 0xaa, 0x55 };
	for (int y = 0; y < 4; y++)
		png_write_row(png, row);
	png_write_end(png, NULL);
	png_destroy_write_struct(&png, &info);
	fclose(f);
}

static void test_error(void **state)
{
	const err_case *c = *state;
	char path[512];
	tmp_path(path, sizeof path, "bad.img");
	unlink(path);
	if (c->make)
		c->make(path);
	else if (c->bytes)
		write_bytes(path, c->bytes, c->len ? c->len : strlen(c->bytes));
	lc_image img;
	lc_diag dg = { { 0 } };
	int rc = lc_image_read(path, &img, &dg);
	print_message("  %-40s -> %d \"%s\"\n", c->desc, rc, dg.msg);
	assert_int_equal(rc, c->code);
	assert_null(img.data);
	if (!strstr(dg.msg, c->msg))
		fail_msg("%s: message \"%s\" lacks \"%s\"", c->desc, dg.msg, c->msg);
	if (!strstr(dg.msg, path))
		fail_msg("%s: message \"%s\" does not name the file", c->desc, dg.msg);
}

static const err_case err_cases[] = {
	{ "missing file", NULL, 0, NULL, LC_EIO, "cannot open" },
	{ "zero-byte file", "", 0, NULL, LC_EDATA, "empty file" },
	{ "wrong magic (GIF)", "GIF89a\x01\x00\x01\x00", 10, NULL, LC_EDATA, "bad magic" },
	{ "truncated P6 colour PPM", "P6\n2 2\n255\nxxxxxxxxx", 0, NULL, LC_EDATA, "truncated PPM" },
	{ "P6 sample above maxval", "P6\n1 1\n100\n\x10\x10\xff", 0, NULL, LC_EDATA, "exceeds maxval" },
	{ "ASCII PPM", "P3\n1 1\n255\n1 2 3\n", 0, NULL, LC_EDATA, "ASCII PPM" },
	{ "JPEG without a frame header", "\xff\xd8\xff\xd9\x00\x00", 6, NULL, LC_EDATA, "corrupt JPEG" },
	{ "ASCII PGM", "P2\n2 2\n255\n1 2 3 4\n", 0, NULL, LC_EDATA, "ASCII PGM" },
	{ "truncated header", "P5\n64 48\n", 0, NULL, LC_EDATA, "truncated PGM header" },
	{ "header with a non-number", "P5\nab 48\n255\n", 0, NULL, LC_EDATA, "not a number" },
	{ "zero width", "P5\n0 48\n255\n", 0, NULL, LC_EDATA, "zero-sized" },
	{ "zero height", "P5\n# comment\n48 0\n255\n", 0, NULL, LC_EDATA, "zero-sized" },
	{ "absurd side", "P5\n100000 100000\n255\n", 0, NULL, LC_EDATA, "absurdly large" },
	{ "absurd pixel count", "P5\n32768 32768\n255\n", 0, NULL, LC_EDATA, "absurdly large" },
	{ "absurd digits", "P5\n99999999999999999999 2\n255\n", 0, NULL, LC_EDATA, "absurdly large" },
	{ "maxval 0", "P5\n2 2\n0\nabcd", 0, NULL, LC_EDATA, "maxval 0 out of range" },
	{ "maxval 65536", "P5\n2 2\n65536\nabcdabcd", 0, NULL, LC_EDATA, "maxval 65536 out of range" },
	{ "truncated 8-bit data", NULL, 0, make_8bit_truncated, LC_EDATA, "truncated PGM" },
	{ "truncated 16-bit data", NULL, 0, make_16bit_truncated, LC_EDATA, "truncated PGM" },
	{ "16-bit sample above maxval", NULL, 0, make_16bit_over_maxval, LC_EDATA, "exceeds maxval" },
	{ "8-bit sample above maxval", "P5\n2 1\n100\n\x10\xff", 0, NULL, LC_EDATA, "exceeds maxval" },
	{ "PNG corrupt data", NULL, 0, make_png_corrupt, LC_EDATA, "PNG" },
	{ "PNG truncated", NULL, 0, make_png_truncated, LC_EDATA, "PNG" },
	{ "PNG bad signature", "\x89PNG\r\n\x1b\n0000000000000000", 24, NULL, LC_EDATA, "corrupt PNG" },
	{ "PNG absurd size", NULL, 0, make_png_absurd, LC_EDATA, "corrupt PNG" },
	{ "PNG with alpha", NULL, 0, make_png_rgba, LC_EDATA, "need 8- or 16-bit greyscale or RGB" },
	{ "PNG 1-bit (wrong depth)", NULL, 0, make_png_1bit, LC_EDATA, "need 8- or 16-bit greyscale" },
};

static void test_comments_and_extra_data(void **state)
{
	(void)state;
	char path[512];
	tmp_path(path, sizeof path, "comments.pgm");
	const char b[] = "P5 # magic\n# a comment line\n3 # width\n1\n255\nabcEXTRA";
	write_bytes(path, b, sizeof b - 1);
	lc_image img;
	lc_diag dg = { { 0 } };
	assert_int_equal(lc_image_read(path, &img, &dg), 0);
	assert_int_equal(img.width, 3);
	assert_int_equal(lc_image_get(&img, 0, 0), 'a');
	assert_int_equal(lc_image_get(&img, 2, 0), 'c');
	lc_image_free(&img);
}

static void test_alloc_limits(void **state)
{
	(void)state;
	lc_image img;
	lc_diag dg = { { 0 } };
	assert_int_equal(lc_image_alloc(&img, 0, 10, 8, 0, &dg), LC_EINVAL);
	assert_int_equal(lc_image_alloc(&img, 10, 10, 12, 0, &dg), LC_EINVAL);
	assert_int_equal(lc_image_alloc(&img, 10, 10, 8, 300, &dg), LC_EINVAL);
	assert_int_equal(lc_image_alloc(&img, 10, 10, 16, 0, &dg), 0);
	assert_int_equal(img.maxval, 65535);
	lc_image_free(&img);
}

int main(void)
{
	snprintf(tmpdir, sizeof tmpdir, "/tmp/lc_test_image.XXXXXX");
	if (!mkdtemp(tmpdir)) {
		perror("mkdtemp");
		return 1;
	}
	struct CMUnitTest tests[64];
	size_t n = 0;
	tests[n++] = (struct CMUnitTest)CASE("round trip PGM 8-bit", test_roundtrip, (void *)&rt_pgm8);
	tests[n++] = (struct CMUnitTest)CASE("round trip PGM 8-bit maxval 200", test_roundtrip, (void *)&rt_pgm8m);
	tests[n++] = (struct CMUnitTest)CASE("round trip PGM 16-bit maxval 4095", test_roundtrip, (void *)&rt_pgm16);
	tests[n++] = (struct CMUnitTest)CASE("round trip PGM 16-bit maxval 65535", test_roundtrip, (void *)&rt_pgm16f);
	tests[n++] = (struct CMUnitTest)CASE("round trip PNG 8-bit", test_roundtrip, (void *)&rt_png8);
	tests[n++] = (struct CMUnitTest)CASE("round trip PNG 16-bit", test_roundtrip, (void *)&rt_png16);
	tests[n++] = (struct CMUnitTest)CASE("round trip PPM 8-bit", test_roundtrip, (void *)&rt_ppm8);
	tests[n++] = (struct CMUnitTest)CASE("round trip PPM 8-bit maxval 200", test_roundtrip, (void *)&rt_ppm8m);
	tests[n++] = (struct CMUnitTest)CASE("round trip PPM 16-bit maxval 4095", test_roundtrip, (void *)&rt_ppm16);
	tests[n++] = (struct CMUnitTest)CASE("round trip PNG RGB 8-bit", test_roundtrip, (void *)&rt_pngrgb8);
	tests[n++] = (struct CMUnitTest)CASE("round trip PNG RGB 16-bit", test_roundtrip, (void *)&rt_pngrgb16);
	tests[n++] = (struct CMUnitTest)CASE("JPEG grey: decoded, cut short and absurd size refused", test_jpeg, (void *)&one_channel);
	tests[n++] = (struct CMUnitTest)CASE("JPEG colour: RGB order, cut short and absurd size refused", test_jpeg, (void *)&three_channels);
	tests[n++] = (struct CMUnitTest)CASE("demosaic RGGB/BGGR/GRBG/GBRG 8-bit", test_demosaic, (void *)&eight_bits);
	tests[n++] = (struct CMUnitTest)CASE("demosaic RGGB/BGGR/GRBG/GBRG 16-bit", test_demosaic, (void *)&sixteen_bits);
	tests[n++] = (struct CMUnitTest)CASE("grey-only code refuses colour; luma, copy", test_grey_guards, NULL);
	tests[n++] = (struct CMUnitTest)CASE("PGM comments and trailing data", test_comments_and_extra_data, NULL);
	tests[n++] = (struct CMUnitTest)CASE("allocation limits", test_alloc_limits, NULL);
	for (size_t i = 0; i < sizeof err_cases / sizeof err_cases[0]; i++)
		tests[n++] = (struct CMUnitTest)CASE(err_cases[i].desc, test_error, (void *)&err_cases[i]);
	int rc = _cmocka_run_group_tests("image", tests, n, NULL, NULL);
	char cmd[300];
	snprintf(cmd, sizeof cmd, "rm -rf '%s'", tmpdir);
	if (system(cmd) != 0)
		fprintf(stderr, "could not remove %s\n", tmpdir);
	return rc;
}
