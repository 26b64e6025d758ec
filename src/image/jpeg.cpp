// JPEG files through OpenCV's imgcodecs (see include/lasercal/image.h).
#include <cstdlib>
#include <cstring>
#include <exception>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "lasercal/image.h"

namespace {

// The frame size from the SOF marker, before anything is allocated: a header
// that claims an absurd size must not reach the decoder. 0, or -1 when the
// markers before the scan hold no frame header.
int jpeg_frame_size(const unsigned char *b, size_t len, int *w, int *h)
{
	size_t pos = 2;
	while (pos + 4 <= len) {
		if (b[pos] != 0xff)
			return -1;
		unsigned m = b[pos + 1];
		if (m == 0xff) { // fill byte
			pos++;
			continue;
		}
		if (m == 0x01 || (m >= 0xd0 && m <= 0xd7)) { // no length
			pos += 2;
			continue;
		}
		size_t seg = (size_t)b[pos + 2] << 8 | b[pos + 3];
		if (seg < 2 || pos + 2 + seg > len)
			return -1;
		bool sof = m >= 0xc0 && m <= 0xcf && m != 0xc4 && m != 0xc8 && m != 0xcc;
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

} // namespace

extern "C" int lc_image_decode_jpeg(const void *buf, size_t len, const char *name, lc_image *img,
				    lc_diag *diag)
{
	std::memset(img, 0, sizeof *img);
	const unsigned char *b = static_cast<const unsigned char *>(buf);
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
	// a file cut short decodes with grey rows and only a warning: insist on
	// the end marker (near the end: some cameras append data after it)
	bool eoi = false;
	for (size_t i = len - 1; i >= 1 && i + 4096 >= len && !eoi; i--)
		eoi = b[i - 1] == 0xff && b[i] == 0xd9;
	if (!eoi)
		return lc_fail(diag, LC_EDATA, "%s: truncated JPEG (no EOI marker at the end)", name);
	try {
		const cv::Mat raw(1, (int)len, CV_8UC1, const_cast<unsigned char *>(b));
		// IMREAD_UNCHANGED keeps a grey JPEG grey; EXIF orientation would turn
		// the pixel grid the camera model describes, so it is ignored
		cv::Mat got = cv::imdecode(raw, cv::IMREAD_UNCHANGED | cv::IMREAD_IGNORE_ORIENTATION);
		if (got.empty())
			return lc_fail(diag, LC_EDATA, "%s: corrupt or undecodable JPEG", name);
		if (got.depth() != CV_8U || (got.channels() != 1 && got.channels() != 3))
			return lc_fail(diag, LC_EDATA, "%s: unsupported JPEG (%d channels, depth %d)", name,
				       got.channels(), got.depth());
		int ch = got.channels();
		int rc = lc_image_alloc_channels(img, got.cols, got.rows, ch, 8, 0, diag);
		if (rc < 0)
			return rc == LC_EINVAL ? LC_EDATA : rc;
		cv::Mat dst(got.rows, got.cols, ch == 3 ? CV_8UC3 : CV_8UC1, img->data, img->stride);
		if (ch == 3)
			cv::cvtColor(got, dst, cv::COLOR_BGR2RGB); // OpenCV's order is BGR
		else
			got.copyTo(dst);
		return 0;
	} catch (const std::exception &e) {
		lc_image_free(img);
		return lc_fail(diag, LC_EDATA, "%s: undecodable JPEG (%s)", name, e.what());
	} catch (...) {
		lc_image_free(img);
		return lc_fail(diag, LC_EDATA, "%s: undecodable JPEG", name);
	}
}

extern "C" int lc_image_encode_jpeg(const lc_image *img, int quality, unsigned char **out, size_t *len,
				    lc_diag *diag)
{
	*out = nullptr;
	*len = 0;
	int ch = lc_image_nchannels(img);
	if (img->bits != 8)
		return lc_fail(diag, LC_EINVAL, "JPEG: %d-bit image (need 8-bit)", img->bits);
	try {
		const cv::Mat m(img->height, img->width, ch == 3 ? CV_8UC3 : CV_8UC1, img->data, img->stride);
		cv::Mat bgr;
		if (ch == 3)
			cv::cvtColor(m, bgr, cv::COLOR_RGB2BGR);
		std::vector<uchar> bytes;
		if (!cv::imencode(".jpg", ch == 3 ? bgr : m, bytes, { cv::IMWRITE_JPEG_QUALITY, quality }))
			return lc_fail(diag, LC_EINTERNAL, "JPEG: OpenCV could not encode the image");
		*out = static_cast<unsigned char *>(std::malloc(bytes.size()));
		if (!*out)
			return lc_fail(diag, LC_ENOMEM, "JPEG: out of memory");
		std::memcpy(*out, bytes.data(), bytes.size());
		*len = bytes.size();
		return 0;
	} catch (const std::exception &e) {
		return lc_fail(diag, LC_EINTERNAL, "JPEG: %s", e.what());
	} catch (...) {
		return lc_fail(diag, LC_EINTERNAL, "JPEG: encoding failed");
	}
}
