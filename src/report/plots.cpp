// Pictures of the report, drawn with cv:: imgproc and encoded to PNG in
// memory: one overlay per plane (detected centres and fitted stripe curves
// over a captured frame) and the residual plot.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "lasercal/image.h"
#include "lasercal/log.h"
#include "lasercal/render.h"
#include "report/report_internal.h"

namespace {

const int kFont = cv::FONT_HERSHEY_SIMPLEX;

// The picture (8-bit BGR, continuous or not) as PNG, encoded in place.
int to_buf(const cv::Mat &img, lc_report_buf *out, const char *what, lc_diag *diag)
{
	if (img.type() != CV_8UC3)
		return lc_fail(diag, LC_EINTERNAL, "report: %s is not 8-bit BGR", what);
	lc_image view;
	int rc = lc_image_wrap_channels(&view, img.data, img.cols, img.rows, 3, img.step[0], 8, 0, diag);
	if (rc < 0)
		return rc;
	return lc_image_encode_png(&view, 1, what, &out->data, &out->len, diag);
}

// Text with a dark halo, readable on any frame.
void label(cv::Mat &img, const std::string &s, cv::Point at, double scale, cv::Scalar colour,
	   bool halo = true)
{
	if (halo)
		cv::putText(img, s, at, kFont, scale, cv::Scalar(0, 0, 0), 3, cv::LINE_AA);
	cv::putText(img, s, at, kFont, scale, colour, 1, cv::LINE_AA);
}

// The frame as 8-bit BGR; empty when it cannot be read or has another size.
cv::Mat load_frame(const lc_dataset *ds, const char *rel, int w, int h)
{
	std::string path = rel[0] == '/' || !ds->dir ? std::string(rel) : std::string(ds->dir) + "/" + rel;
	lc_image img;
	lc_diag d;
	if (lc_image_read(path.c_str(), &img, &d) < 0) {
		LC_LOG(LC_LOG_WARN, "report overlay: %s", d.msg);
		return cv::Mat();
	}
	cv::Mat out;
	if (img.width == w && img.height == h) {
		cv::Mat grey(h, w, CV_8U);
		double scale = 255.0 / (img.maxval > 0 ? img.maxval : 255);
		for (int y = 0; y < h; y++)
			for (int x = 0; x < w; x++)
				grey.at<unsigned char>(y, x) =
					cv::saturate_cast<unsigned char>(lc_image_get(&img, x, y) * scale);
		cv::cvtColor(grey, out, cv::COLOR_GRAY2BGR);
	} else {
		LC_LOG(LC_LOG_WARN, "report overlay: %s is %dx%d, the camera %dx%d; not used", path.c_str(),
		       img.width, img.height, w, h);
	}
	lc_image_free(&img);
	return out;
}

// 1, 2 or 5 times a power of ten, about span / n.
double nice_step(double span, int n)
{
	double raw = span / n, p = std::pow(10.0, std::floor(std::log10(raw)));
	for (double m : { 1.0, 2.0, 5.0, 10.0 })
		if (m * p >= raw)
			return m * p;
	return 10 * p;
}

std::string tick_text(double v, double step)
{
	int dec = step >= 1 ? 0 : (int)std::ceil(-std::log10(step) - 1e-9);
	char b[32];
	std::snprintf(b, sizeof b, "%.*f", dec, std::fabs(v) < step * 1e-6 ? 0.0 : v);
	return b;
}

// A plot panel: data range mapped onto a pixel rectangle.
struct Panel {
	cv::Rect r;
	double x0, x1, y0, y1;
	cv::Point2d px(double x, double y) const
	{
		return cv::Point2d(r.x + (x - x0) / (x1 - x0) * r.width, r.y + r.height - (y - y0) / (y1 - y0) * r.height);
	}
};

const cv::Scalar kInk(40, 40, 40), kGrid(225, 225, 225);

void axes(cv::Mat &img, const Panel &p, const std::string &xlab, const std::string &ylab, double sc)
{
	double xs = nice_step(p.x1 - p.x0, 8), ys = nice_step(p.y1 - p.y0, 6);
	for (double x = std::ceil(p.x0 / xs) * xs; x <= p.x1 + xs * 1e-9; x += xs) {
		cv::Point2d a = p.px(x, p.y0);
		cv::line(img, cv::Point((int)a.x, p.r.y), cv::Point((int)a.x, p.r.y + p.r.height), kGrid, 1);
		std::string t = tick_text(x, xs);
		int base = 0;
		cv::Size ts = cv::getTextSize(t, kFont, sc, 1, &base);
		label(img, t, cv::Point((int)a.x - ts.width / 2, p.r.y + p.r.height + ts.height + 8), sc, kInk, false);
	}
	for (double y = std::ceil(p.y0 / ys) * ys; y <= p.y1 + ys * 1e-9; y += ys) {
		cv::Point2d a = p.px(p.x0, y);
		cv::line(img, cv::Point(p.r.x, (int)a.y), cv::Point(p.r.x + p.r.width, (int)a.y), kGrid, 1);
		std::string t = tick_text(y, ys);
		int base = 0;
		cv::Size ts = cv::getTextSize(t, kFont, sc, 1, &base);
		label(img, t, cv::Point(p.r.x - ts.width - 8, (int)a.y + ts.height / 2), sc, kInk, false);
	}
	cv::rectangle(img, p.r, kInk, 1);
	int base = 0;
	cv::Size xs_sz = cv::getTextSize(xlab, kFont, sc * 1.1, 1, &base);
	label(img, xlab, cv::Point(p.r.x + (p.r.width - xs_sz.width) / 2, p.r.y + p.r.height + 50), sc * 1.1, kInk,
	      false);
	// The y label is drawn horizontally above the axis: rotated Hershey text
	// is hard to read.
	label(img, ylab, cv::Point(p.r.x - 60, p.r.y - 12), sc * 1.1, kInk, false);
}

} // namespace

extern "C" void lc_report_overlay_layout_of(int img_w, int img_h, lc_report_overlay_layout *l)
{
	// Margins: the frame keeps its pixels 1:1; ticks, the scale bar, the
	// deviation panel and the legend all lie outside it.
	const double sc = std::max(0.45, img_w / 1600.0), k = sc / 0.45;  // text and margins grow together
	const int ml = (int)(80 * k), mt = (int)(50 * k), mr = (int)(170 * k), gap = (int)(80 * k);
	const int ph = std::max(160, std::min(300, img_h / 4));
	const int lh = (int)std::lround(26 * sc / 0.5);
	l->data[0] = ml;
	l->data[1] = mt;
	l->data[2] = img_w;
	l->data[3] = img_h;
	l->panel[0] = ml;
	l->panel[1] = mt + img_h + gap;
	l->panel[2] = img_w;
	l->panel[3] = ph;
	l->scale[0] = ml + img_w + (int)(40 * k);
	l->scale[1] = mt + img_h / 8;
	l->scale[2] = (int)(26 * k);
	l->scale[3] = img_h * 3 / 4;
	l->legend[0] = 10;
	l->legend[1] = l->panel[1] + ph + (int)(60 * k);
	l->legend[2] = ml + img_w + mr - 20;
	l->legend[3] = LC_REPORT_LEGEND_LINES * lh + lh / 2;
	l->width = ml + img_w + mr;
	l->height = l->legend[1] + l->legend[3];
	l->line_px = lh;
	l->font_scale = sc;
}

extern "C" void lc_report_residual_colour(double t, unsigned char rgb[3])
{
	// blue -> cyan -> yellow -> orange: ordered in lightness and hue, and
	// none of it the curves' magenta or the rejected marks' red.
	static const double stops[4][3] = { { 30, 80, 255 }, { 0, 220, 230 }, { 240, 230, 0 }, { 255, 140, 0 } };
	t = std::isfinite(t) ? std::max(0.0, std::min(1.0, t)) : 1.0;
	double x = t * 3;
	int k = std::min(2, (int)x);
	double f = x - k;
	for (int c = 0; c < 3; c++)
		rgb[c] = (unsigned char)std::lround(stops[k][c] + (stops[k + 1][c] - stops[k][c]) * f);
}

namespace {

cv::Scalar map_colour(double t)
{
	unsigned char c[3];
	lc_report_residual_colour(t, c);
	return cv::Scalar(c[2], c[1], c[0]);  // BGR
}

cv::Rect rect_of(const int r[4])
{
	return cv::Rect(r[0], r[1], r[2], r[3]);
}

} // namespace

extern "C" int lc_report_overlay_png(const lc_cell *cell, const lc_dataset *ds, int plane, const char *rejected,
				     lc_report_buf *out, char *frame, lc_diag *diag)
{
	out->data = nullptr;
	out->len = 0;
	frame[0] = 0;
	try {
		int w = cell->camera.width, h = cell->camera.height;
		lc_report_overlay_layout lay;
		lc_report_overlay_layout_of(w, h, &lay);
		const double sc = lay.font_scale;
		// The frame: the plane's sample with an image and the most centres
		// (its stripe is the most visible); the next one if it cannot be read.
		std::vector<size_t> cand;
		size_t n_samples = 0, n_points = 0;
		for (size_t i = 0; i < ds->n_samples; i++)
			if (ds->samples[i].plane == plane) {
				n_samples++;
				n_points += ds->samples[i].n_points;
				if (ds->samples[i].image)
					cand.push_back(i);
			}
		std::stable_sort(cand.begin(), cand.end(), [ds](size_t a, size_t b) {
			return ds->samples[a].n_points > ds->samples[b].n_points;
		});
		cv::Mat shot;
		size_t shown = (size_t)-1;
		for (size_t i : cand) {
			shot = load_frame(ds, ds->samples[i].image, w, h);
			if (!shot.empty()) {
				std::snprintf(frame, 1024, "%s", ds->samples[i].image);
				shown = i;
				break;
			}
		}
		cv::Mat img(lay.height, lay.width, CV_8UC3, cv::Scalar(255, 255, 255));
		cv::Mat data = img(rect_of(lay.data));  // drawing here is clipped to the frame
		if (shot.empty())
			data.setTo(cv::Scalar(96, 96, 96));
		else
			shot.copyTo(data);
		shot.release();  // 4 MB at 1280x1024, not needed while drawing

		// Residuals: each centre's signed distance to its sample's fitted
		// stripe (for a rejected sample, the stripe the model predicts).
		struct pt {
			double x, y, d;
			size_t sample;
			bool rej;
		};
		std::vector<pt> pts;
		pts.reserve(n_points);  // one each at most: not twice that from doubling
		std::vector<std::vector<cv::Point>> curves;
		size_t n_rejected = 0, missing = 0;
		double sum2 = 0, max_fit = 0;
		size_t n_fit = 0;
		double umin = 1e300, umax = -1e300, vmin = 1e300, vmax = -1e300;
		const int shift = 4;  // sub-pixel drawing: 1/16 px
		for (size_t i = 0; i < ds->n_samples; i++) {
			const lc_sample *s = &ds->samples[i];
			if (s->plane != plane)
				continue;
			const bool rej = rejected && rejected[i];
			n_rejected += rej;
			lc_polyline pl = {};
			// The margin keeps the curve under centres detected at the border.
			if (lc_report_sample_curve(cell, s, 50, &pl) < 0 || pl.n < 2) {
				missing += s->n_points;
				lc_polyline_free(&pl);
				continue;
			}
			if (!rej) {
				std::vector<cv::Point> c(pl.n);
				for (size_t k = 0; k < pl.n; k++)
					c[k] = cv::Point((int)std::lround(pl.pts[2 * k] * (1 << shift)),
							 (int)std::lround(pl.pts[2 * k + 1] * (1 << shift)));
				curves.push_back(std::move(c));
			}
			for (size_t k = 0; k < s->n_points; k++) {
				double x = s->points[2 * k], y = s->points[2 * k + 1], sd = NAN;
				lc_polyline_distance(&pl, x, y, &sd);
				if (!std::isfinite(sd)) {
					missing++;
					continue;
				}
				pts.push_back({ x, y, sd, i, rej });
				umin = std::min(umin, x), umax = std::max(umax, x);
				vmin = std::min(vmin, y), vmax = std::max(vmax, y);
				if (!rej) {
					sum2 += sd * sd;
					n_fit++;
					max_fit = std::max(max_fit, std::fabs(sd));
				}
			}
			lc_polyline_free(&pl);
		}
		const double rms = n_fit ? std::sqrt(sum2 / (double)n_fit) : NAN;
		// Colour scale: 0 .. at least 1 px, so that a good fit stays in the
		// cold colours and a stripe off by pixels stands out; clipped above.
		double top = std::max(1.0, max_fit);
		top = std::ceil(top / nice_step(top, 4) - 1e-9) * nice_step(top, 4);

		// Fitted curves first, the centres over them; a mark every kMarkGap
		// px along a stripe, coloured by the largest residual it stands for.
		for (const auto &c : curves)
			cv::polylines(data, c, false, cv::Scalar(255, 0, 255), 1, cv::LINE_AA, shift);
		const double kMarkGap = 9;
		const cv::Scalar rejected_col(40, 40, 255);  // red (BGR)
		// Marks in order of residual, the rejected last: where stripes
		// cross, the worst stays on top.
		struct mark {
			cv::Point c;
			double worst;
			bool rej;
		};
		std::vector<mark> marks;
		for (size_t a = 0; a < pts.size();) {
			size_t b = a + 1;
			double worst = std::fabs(pts[a].d);
			while (b < pts.size() && pts[b].sample == pts[a].sample &&
			       std::hypot(pts[b].x - pts[a].x, pts[b].y - pts[a].y) < kMarkGap)
				worst = std::max(worst, std::fabs(pts[b++].d));
			marks.push_back({ cv::Point((int)std::lround(pts[a].x * (1 << shift)),
						    (int)std::lround(pts[a].y * (1 << shift))),
					  worst, pts[a].rej });
			a = b;
		}
		std::stable_sort(marks.begin(), marks.end(), [](const mark &a, const mark &b) {
			return a.rej != b.rej ? b.rej : a.worst < b.worst;
		});
		const size_t drawn = marks.size();
		for (const mark &m : marks) {
			if (m.rej) {  // a red cross: left out of the fit
				int r = 4 << shift;
				cv::line(data, m.c - cv::Point(r, r), m.c + cv::Point(r, r), rejected_col, 2, cv::LINE_AA, shift);
				cv::line(data, m.c - cv::Point(r, -r), m.c + cv::Point(r, -r), rejected_col, 2, cv::LINE_AA, shift);
			} else {
				cv::circle(data, m.c, 3 << shift, map_colour(m.worst / top), cv::FILLED, cv::LINE_8, shift);
			}
		}
		// A rejected sample's number by its middle point.
		for (size_t i = 0; i < ds->n_samples; i++) {
			const lc_sample *s = &ds->samples[i];
			if (s->plane != plane || !(rejected && rejected[i]) || !s->n_points)
				continue;
			const size_t m = s->n_points / 2;
			char b[32];
			std::snprintf(b, sizeof b, "%zu", i);
			label(data, b, cv::Point((int)s->points[2 * m] + 8, (int)s->points[2 * m + 1] - 8), sc, rejected_col);
		}

		// Pixel axes of the frame.
		{
			double xs = nice_step(w, 8), ys = nice_step(h, 6);
			for (double x = 0; x <= w + 1e-9; x += xs) {
				int px = lay.data[0] + (int)std::lround(x);
				cv::line(img, cv::Point(px, lay.data[1] + h + 1), cv::Point(px, lay.data[1] + h + 6), kInk, 1);
				std::string t = tick_text(x, xs);
				int base = 0;
				cv::Size ts = cv::getTextSize(t, kFont, sc * 0.8, 1, &base);
				label(img, t, cv::Point(px - ts.width / 2, lay.data[1] + h + 10 + ts.height), sc * 0.8, kInk, false);
			}
			for (double y = 0; y <= h + 1e-9; y += ys) {
				int py = lay.data[1] + (int)std::lround(y);
				cv::line(img, cv::Point(lay.data[0] - 7, py), cv::Point(lay.data[0] - 2, py), kInk, 1);
				std::string t = tick_text(y, ys);
				int base = 0;
				cv::Size ts = cv::getTextSize(t, kFont, sc * 0.8, 1, &base);
				label(img, t, cv::Point(lay.data[0] - ts.width - 10, py + ts.height / 2), sc * 0.8, kInk, false);
			}
			cv::rectangle(img, cv::Rect(lay.data[0] - 1, lay.data[1] - 1, w + 2, h + 2), kInk, 1);  // outside the frame
			const double k = sc / 0.45;
			label(img, "u (px)", cv::Point(lay.data[0] + w - (int)(60 * k), lay.data[1] + h + (int)(44 * k)),
			      sc * 0.9, kInk, false);
			label(img, "v (px)", cv::Point(4, lay.data[1] - (int)(14 * k)), sc * 0.9, kInk, false);
		}
		char b[1200];
		if (n_fit)
			std::snprintf(b, sizeof b, "plane %d: %zu samples, %zu centres; residual to the fitted stripe RMS "
					      "%.3f px, max %.3f px", plane, n_samples, n_points, rms, max_fit);
		else
			std::snprintf(b, sizeof b, "plane %d: %zu samples, %zu centres, none fitted", plane, n_samples,
				      n_points);
		label(img, b, cv::Point(lay.data[0] + (int)(50 * sc / 0.45), lay.data[1] - (int)(26 * sc / 0.45)), sc, kInk,
		      false);

		// Colour scale bar (right margin), labelled in px.
		{
			cv::Rect r = rect_of(lay.scale);
			for (int y = 0; y < r.height; y++)
				cv::line(img, cv::Point(r.x, r.y + y), cv::Point(r.x + r.width - 1, r.y + y),
					 map_colour(1.0 - (double)y / (r.height - 1)), 1);
			cv::rectangle(img, r, kInk, 1);
			double st = nice_step(top, 4);
			for (double v = 0; v <= top + 1e-9; v += st) {
				int py = r.y + r.height - 1 - (int)std::lround(v / top * (r.height - 1));
				cv::line(img, cv::Point(r.x + r.width, py), cv::Point(r.x + r.width + 5, py), kInk, 1);
				std::string t = tick_text(v, st) + (v + st > top + 1e-9 ? "+" : "");
				label(img, t, cv::Point(r.x + r.width + 8, py + 5), sc * 0.8, kInk, false);
			}
			const int k10 = (int)(10 * sc / 0.45);
			label(img, "|residual|", cv::Point(r.x - 2 * k10, r.y - 4 * k10), sc * 0.8, kInk, false);
			label(img, "(px)", cv::Point(r.x, r.y - 3 * k10 / 2), sc * 0.8, kInk, false);
		}

		// Deviation panel: signed residual vs the position along the stripes
		// (u or v, whichever they run along), magnified.
		const bool along_u = pts.empty() || umax - umin >= vmax - vmin;
		double R = std::max({ top, 1.0 });
		Panel dp{ rect_of(lay.panel), 0, along_u ? (double)w : (double)h, -R, R };
		cv::rectangle(img, dp.r, cv::Scalar(245, 245, 245), cv::FILLED);
		axes(img, dp, along_u ? "u (px) along the stripe" : "v (px) along the stripe", "", sc * 0.8);
		cv::line(img, dp.px(dp.x0, 0), dp.px(dp.x1, 0), kInk, 1);
		const double gain = dp.r.height / (2 * R);  // panel px per residual px
		size_t clipped = 0;
		for (const pt &p : pts)
			clipped += std::fabs(p.d) > R;
		int len = std::snprintf(b, sizeof b, "signed residual (px) vs position; deviations magnified x%.0f (the "
						     "frame above: x1)", gain);
		if (clipped && len > 0 && (size_t)len < sizeof b)
			std::snprintf(b + len, sizeof b - (size_t)len, "; %zu beyond +-%.3g px on the edges", clipped, R);
		label(img, b, cv::Point(dp.r.x, dp.r.y - (int)(14 * sc / 0.45)), sc * 0.9, kInk, false);
		std::vector<const pt *> order;
		for (const pt &p : pts)
			order.push_back(&p);
		std::stable_sort(order.begin(), order.end(), [](const pt *a, const pt *b) {
			return a->rej != b->rej ? b->rej : std::fabs(a->d) < std::fabs(b->d);
		});
		for (const pt *pp : order) {
			const pt &p = *pp;
			cv::Point2d q = dp.px(along_u ? p.x : p.y, std::max(-R, std::min(R, p.d)));
			cv::Point c((int)std::lround(q.x * 16), (int)std::lround(q.y * 16));
			if (p.rej) {
				cv::line(img, c - cv::Point(32, 32), c + cv::Point(32, 32), rejected_col, 1, cv::LINE_AA, 4);
				cv::line(img, c - cv::Point(32, -32), c + cv::Point(32, -32), rejected_col, 1, cv::LINE_AA, 4);
			} else {
				cv::circle(img, c, 2 << 4, map_colour(std::fabs(p.d) / top), cv::FILLED, cv::LINE_8, 4);
			}
		}

		// Legend, below everything drawn from data.
		cv::Point at(lay.legend[0], lay.legend[1] + lay.line_px);
		std::snprintf(b, sizeof b, "dots: centres by |residual| to the fitted stripe (scale right; %zu for %zu, "
				      "one per %.0f px, its worst)", drawn, pts.size(), kMarkGap);
		label(img, b, at, sc * 0.8, kInk, false);
		at.y += lay.line_px;
		label(img, "magenta line: fitted stripe (refined model)", at, sc * 0.8, cv::Scalar(160, 0, 160), false);
		at.y += lay.line_px;
		if (n_rejected) {
			std::snprintf(b, sizeof b, "red x: %zu sample%s left out of the fit (numbered; fit.rejected); "
					      "residual to the predicted stripe", n_rejected,
				      n_rejected == 1 ? "" : "s");
			label(img, b, at, sc * 0.8, rejected_col, false);
			at.y += lay.line_px;
		}
		if (frame[0])
			std::snprintf(b, sizeof b, "frame: %s (sample %zu)", frame, shown);
		else
			std::snprintf(b, sizeof b, "frame: none captured (grey canvas)");
		label(img, b, at, sc * 0.8, kInk, false);
		if (missing) {
			at.y += lay.line_px;
			std::snprintf(b, sizeof b, "%zu centres of samples whose fitted stripe misses the image (not shown)",
				      missing);
			label(img, b, at, sc * 0.8, cv::Scalar(0, 100, 200), false);
		}
		char what[64];
		std::snprintf(what, sizeof what, "the plane %d overlay", plane);
		return to_buf(img, out, what, diag);
	} catch (const std::exception &e) {
		std::free(out->data);
		out->data = nullptr;
		return lc_fail(diag, LC_EINTERNAL, "report: plane %d overlay: %s", plane, e.what());
	} catch (...) {
		std::free(out->data);
		out->data = nullptr;
		return lc_fail(diag, LC_EINTERNAL, "report: plane %d overlay: unknown exception", plane);
	}
}

namespace {

// Colours per plane, distinguishable and printable.
cv::Scalar plane_colour(int p)
{
	static const cv::Scalar c[] = { { 180, 119, 31 }, { 14, 127, 255 }, { 44, 160, 44 }, { 40, 39, 214 },
					{ 189, 103, 148 }, { 75, 86, 140 }, { 194, 119, 227 }, { 127, 127, 127 } };
	return c[p % 8];
}

} // namespace

extern "C" int lc_report_residual_png(const lc_report_residuals *r, double solver_rms_px,
				      lc_report_buf *out, lc_diag *diag)
{
	out->data = nullptr;
	out->len = 0;
	try {
		const int W = 1400, H = 1000;
		const double sc = 0.55;
		cv::Mat img(H, W, CV_8UC3, cv::Scalar(255, 255, 255));
		char b[256];
		std::snprintf(b, sizeof b, "lasercal fit residuals: distance of each detected centre to its fitted stripe");
		label(img, b, cv::Point(20, 34), 0.8, kInk, false);
		std::snprintf(b, sizeof b, "%zu points, %zu samples, RMS %.3f px (solver: %.3f px)", r->n, r->n_samples,
			      r->rms, solver_rms_px);
		label(img, b, cv::Point(20, 66), 0.7, cv::Scalar(0, 0, 160), false);
		if (r->missing) {
			std::snprintf(b, sizeof b, "%zu points without a fitted stripe in the image (not shown)", r->missing);
			label(img, b, cv::Point(20, 92), 0.55, cv::Scalar(0, 100, 200), false);
		}
		if (r->n == 0) {
			label(img, "no detected centres: nothing to plot", cv::Point(W / 2 - 250, H / 2), 0.9, kInk, false);
			return to_buf(img, out, "the residual plot", diag);
		}

		// Range: the bulk of the data, symmetric; the rest is counted, not lost.
		std::vector<double> a(r->d, r->d + r->n);
		for (double &x : a)
			x = std::fabs(x);
		std::sort(a.begin(), a.end());
		double p999 = a[std::min(a.size() - 1, (size_t)(0.999 * (double)a.size()))];
		double R = std::max({ 4 * r->rms, p999 * 1.05, 1e-3 });
		R = std::ceil(R / nice_step(R, 4)) * nice_step(R, 4);
		size_t beyond = 0;
		for (size_t i = 0; i < r->n; i++)
			beyond += std::fabs(r->d[i]) > R;

		// Histogram (top).
		const int bins = 61;
		std::vector<size_t> hist(bins, 0);
		for (size_t i = 0; i < r->n; i++) {
			int k = (int)std::floor((r->d[i] + R) / (2 * R) * bins);
			hist[std::min(bins - 1, std::max(0, k))]++;
		}
		size_t hmax = *std::max_element(hist.begin(), hist.end());
		Panel h{ cv::Rect(110, 140, W - 160, 300), -R, R, 0, (double)hmax * 1.1 };
		axes(img, h, "signed residual (px)", "points per bin", sc);
		for (int k = 0; k < bins; k++) {
			cv::Point2d p0 = h.px(-R + 2 * R * k / bins, 0), p1 = h.px(-R + 2 * R * (k + 1) / bins, (double)hist[k]);
			cv::rectangle(img, cv::Point((int)p0.x + 1, (int)p1.y), cv::Point((int)p1.x - 1, (int)p0.y),
				      cv::Scalar(200, 150, 90), cv::FILLED);
		}
		// The normal curve with sigma = RMS: what pure detection noise would give.
		std::vector<cv::Point> g;
		double binw = 2 * R / bins;
		for (int k = 0; k <= 400; k++) {
			double x = -R + 2 * R * k / 400;
			double y = (double)r->n * binw / (r->rms * std::sqrt(2 * M_PI)) *
				   std::exp(-x * x / (2 * r->rms * r->rms));
			g.push_back(h.px(x, std::min(y, h.y1)));
		}
		cv::polylines(img, g, false, cv::Scalar(0, 0, 200), 2, cv::LINE_AA);
		label(img, "normal with sigma = RMS", cv::Point(h.r.x + h.r.width - 270, h.r.y + 24), sc, cv::Scalar(0, 0, 200),
		      false);
		if (beyond) {
			std::snprintf(b, sizeof b, "%zu beyond +-%.3g px (in the end bins)", beyond, R);
			label(img, b, cv::Point(h.r.x + 10, h.r.y + 24), sc, kInk, false);
		}

		// Residual vs sample index (bottom), coloured by plane.
		double xmax = std::max<double>(1, (double)r->n_samples - 1);
		Panel s{ cv::Rect(110, 580, W - 160, 300), -0.5, xmax + 0.5, -R, R };
		axes(img, s, "sample index (dataset order)", "signed residual (px)", sc);
		cv::line(img, s.px(s.x0, 0), s.px(s.x1, 0), kInk, 1);
		for (double lvl : { -r->rms, r->rms })
			for (double x = s.x0; x < s.x1; x += (s.x1 - s.x0) / 120)
				cv::line(img, s.px(x, lvl), s.px(std::min(s.x1, x + (s.x1 - s.x0) / 240), lvl),
					 cv::Scalar(0, 0, 200), 1, cv::LINE_AA);
		for (size_t i = 0; i < r->n; i++) {
			double y = std::max(-R, std::min(R, r->d[i]));
			cv::circle(img, s.px(r->sample[i], y), 1, plane_colour(r->plane[i]), cv::FILLED, cv::LINE_AA);
		}
		// Plane legend with per-plane RMS.
		cv::Point at(s.r.x, s.r.y + s.r.height + 85);
		label(img, "dashed: +-RMS.", at, sc, cv::Scalar(0, 0, 200), false);
		at.x += 170;
		for (int p = 0; p < LC_MAX_PLANES; p++) {
			if (!r->plane_n[p])
				continue;
			std::snprintf(b, sizeof b, "plane %d: RMS %.3f px (%zu pts)", p, r->plane_rms[p], r->plane_n[p]);
			int base = 0;
			int tw = cv::getTextSize(b, kFont, sc, 1, &base).width + 12 + 30;
			if (at.x + tw > W - 20) {
				at.x = s.r.x + 170;
				at.y += 24;
			}
			cv::circle(img, at + cv::Point(0, -5), 5, plane_colour(p), cv::FILLED, cv::LINE_AA);
			label(img, b, at + cv::Point(12, 0), sc, kInk, false);
			at.x += tw;
		}
		return to_buf(img, out, "the residual plot", diag);
	} catch (const std::exception &e) {
		std::free(out->data);
		out->data = nullptr;
		return lc_fail(diag, LC_EINTERNAL, "report: residual plot: %s", e.what());
	} catch (...) {
		std::free(out->data);
		out->data = nullptr;
		return lc_fail(diag, LC_EINTERNAL, "report: residual plot: unknown exception");
	}
}
