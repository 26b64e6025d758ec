/* Spoilt synthetic datasets (include/lasercal/spoil.h): missing poses and
 * wrong stripes. Geometry only: the wrong points are what any stripe detector
 * could return when something else in the frame is brighter than the laser. */
#include "lasercal/spoil.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

#define DEG (M_PI / 180.0)
#define MARGIN_PX 3.0

const char *lc_spoil_kind_name(lc_spoil_kind k)
{
	static const char *const names[LC_SPOIL_KINDS] = { "none", "line", "curve", "reflection", "other-pose" };
	return k >= 0 && k < LC_SPOIL_KINDS ? names[k] : "?";
}

static double uniform(lc_rng *r, double a, double b)
{
	return a + (b - a) * lc_rng_uniform(r);
}

static int inside(const lc_cell *c, double u, double v)
{
	return u >= MARGIN_PX && v >= MARGIN_PX && u <= c->camera.width - 1 - MARGIN_PX &&
	       v <= c->camera.height - 1 - MARGIN_PX;
}

/* Principal axis of a stripe's points: centre and unit direction. */
static void stripe_axis(const lc_sample *s, double c[2], double d[2])
{
	double sx = 0, sy = 0, sxx = 0, sxy = 0, syy = 0;
	size_t n = s->n_points;
	for (size_t i = 0; i < n; i++) {
		sx += s->points[2 * i];
		sy += s->points[2 * i + 1];
	}
	c[0] = sx / (double)n;
	c[1] = sy / (double)n;
	for (size_t i = 0; i < n; i++) {
		double x = s->points[2 * i] - c[0], y = s->points[2 * i + 1] - c[1];
		sxx += x * x, sxy += x * y, syy += y * y;
	}
	double a = 0.5 * atan2(2 * sxy, sxx - syy);
	d[0] = cos(a);
	d[1] = sin(a);
}

/* Mean distance of the points of s to the line through c along d. */
static double mean_distance(const lc_sample *s, const double c[2], const double d[2])
{
	double sum = 0;
	for (size_t i = 0; i < s->n_points; i++)
		sum += fabs(-d[1] * (s->points[2 * i] - c[0]) + d[0] * (s->points[2 * i + 1] - c[1]));
	return s->n_points ? sum / (double)s->n_points : 0;
}

/* Points along a curve x(t) = P + t e + h(t) f, t in [-L, L], h a parabola
 * with sagitta `sag` (0 = straight), kept where inside the image; the longest
 * inside run, resampled to m points. 0 when at least half the curve is in
 * view (out filled), -1 otherwise. */
static int curve_points(const lc_cell *c, const double P[2], double ang, double L, double sag, size_t m,
			double noise, lc_rng *rng, double *out)
{
	enum { K = 400 };
	double e[2] = { cos(ang), sin(ang) }, f[2] = { -sin(ang), cos(ang) };
	int best0 = -1, best1 = -1, run0 = -1;
	for (int k = 0; k <= K; k++) {
		int in = 0;
		if (k < K + 1) {
			double t = -L + 2 * L * k / K, h = sag * (1 - (t / L) * (t / L));
			in = inside(c, P[0] + t * e[0] + h * f[0], P[1] + t * e[1] + h * f[1]);
		}
		if (in && run0 < 0)
			run0 = k;
		if ((!in || k == K) && run0 >= 0) {
			int end = in ? k : k - 1;
			if (end - run0 > best1 - best0)
				best0 = run0, best1 = end;
			run0 = -1;
		}
	}
	if (best0 < 0 || best1 - best0 < K / 2)
		return -1;
	for (size_t i = 0; i < m; i++) {
		double k = best0 + (best1 - best0) * (m > 1 ? (double)i / (double)(m - 1) : 0.5);
		double t = -L + 2 * L * k / K, h = sag * (1 - (t / L) * (t / L));
		out[2 * i] = P[0] + t * e[0] + h * f[0] + noise * lc_rng_gauss(rng);
		out[2 * i + 1] = P[1] + t * e[1] + h * f[1] + noise * lc_rng_gauss(rng);
	}
	return 0;
}

/* A line or curve elsewhere: not along the true stripe (at least 15 px away
 * on average or 5 deg off its direction). */
static int elsewhere(const lc_cell *c, lc_sample *s, int curved, double noise, lc_rng *rng, double *out)
{
	const double W = c->camera.width, H = c->camera.height, diag = hypot(W, H);
	double sc[2], sd[2];
	stripe_axis(s, sc, sd);
	for (int tries = 0; tries < 1000; tries++) {
		double P[2] = { uniform(rng, 0.1, 0.9) * W, uniform(rng, 0.1, 0.9) * H };
		double ang = uniform(rng, 0, M_PI), L = uniform(rng, 0.15, 0.45) * diag;
		double sag = curved ? (lc_rng_uniform(rng) < 0.5 ? -1 : 1) * uniform(rng, 10, 80) : 0;
		double dang = fabs(remainder(ang - atan2(sd[1], sd[0]), M_PI));
		double e[2] = { cos(ang), sin(ang) };
		if (dang < 5 * DEG && mean_distance(s, P, e) < 15)
			continue;
		if (curve_points(c, P, ang, L, sag, s->n_points, noise, rng, out) == 0)
			return 0;
	}
	return -1;
}

/* The stripe's reflection: the points turned by up to 3 deg about one of
 * them and shifted 4-30 px across the stripe, over 50-100 % of its length
 * (a contiguous part, as a detector that follows the brighter of two lines
 * would report it); the count kept. */
static int reflection(const lc_cell *c, lc_sample *s, lc_rng *rng, double *out)
{
	double sc[2], sd[2];
	stripe_axis(s, sc, sd);
	const size_t n = s->n_points;
	for (int tries = 0; tries < 1000; tries++) {
		double a = uniform(rng, -3, 3) * DEG, shift = (lc_rng_uniform(rng) < 0.5 ? -1 : 1) * uniform(rng, 4, 30);
		double frac = uniform(rng, 0.5, 1.0);
		size_t len = (size_t)lround(frac * (double)n), first = (size_t)(lc_rng_uniform(rng) * (double)(n - len + 1));
		if (len < 2)
			len = 2;
		if (first + len > n)
			first = n - len;
		const double *pv = &s->points[2 * (first + len / 2)];
		double ca = cos(a), sa = sin(a), nrm[2] = { -sd[1], sd[0] };
		size_t ok = 0;
		double *tmp = out;  /* len points, then stretched to n below */
		for (size_t i = 0; i < len; i++) {
			double x = s->points[2 * (first + i)] - pv[0], y = s->points[2 * (first + i) + 1] - pv[1];
			double u = pv[0] + ca * x - sa * y + shift * nrm[0], v = pv[1] + sa * x + ca * y + shift * nrm[1];
			if (!inside(c, u, v))
				break;
			tmp[2 * ok] = u, tmp[2 * ok + 1] = v;
			ok++;
		}
		if (ok < len)
			continue;
		/* n points over the part: linear interpolation between its points */
		double *part = malloc(2 * len * sizeof *part);
		if (!part)
			return -1;
		memcpy(part, tmp, 2 * len * sizeof *part);
		for (size_t i = 0; i < n; i++) {
			double t = n > 1 ? (double)i * (double)(len - 1) / (double)(n - 1) : 0;
			size_t k = (size_t)t;
			if (k >= len - 1)
				k = len - 2;
			double f = t - (double)k;
			out[2 * i] = (1 - f) * part[2 * k] + f * part[2 * k + 2];
			out[2 * i + 1] = (1 - f) * part[2 * k + 1] + f * part[2 * k + 3];
		}
		free(part);
		return 0;
	}
	return -1;
}

static int cmp_size(const void *a, const void *b)
{
	size_t x = *(const size_t *)a, y = *(const size_t *)b;
	return x < y ? -1 : x > y;
}

/* k distinct indices from 0..n-1 (partial Fisher-Yates), sorted. */
static void pick(size_t *idx, size_t n, size_t k, lc_rng *rng)
{
	for (size_t i = 0; i < n; i++)
		idx[i] = i;
	for (size_t i = 0; i < k && i < n; i++) {
		size_t j = i + (size_t)(lc_rng_uniform(rng) * (double)(n - i));
		size_t t = idx[i];
		idx[i] = idx[j];
		idx[j] = t;
	}
	qsort(idx, k, sizeof *idx, cmp_size);
}

int lc_spoil_samples(const lc_cell *cell, lc_synth_set *set, const lc_spoil_options *o, uint64_t seed,
		     int *kind_out, size_t *orig_out, lc_diag *diag)
{
	if (!(o->wrong_fraction >= 0 && o->wrong_fraction <= 1) || !(o->missing_fraction >= 0 && o->missing_fraction < 1) ||
	    o->missing_starts < 0 || !(o->image_px >= 0) || o->kinds >= (1u << LC_SPOIL_KINDS) || (o->kinds & 1u))
		return lc_fail(diag, LC_EINVAL, "spoil options: fractions 0..1, kinds a mask of 1..%d, noise >= 0",
			       LC_SPOIL_KINDS - 1);
	lc_sample *s = set->samples;
	size_t n = set->n;
	lc_rng rng;
	lc_rng_seed(&rng, seed ^ 0x5b0115eedULL);
	size_t *idx = malloc((n ? n : 1) * sizeof *idx);
	char *gone = calloc(n ? n : 1, 1);
	if (!idx || !gone) {
		free(idx);
		free(gone);
		return lc_fail(diag, LC_ENOMEM, "out of memory");
	}
	/* missing: start poses first, then any */
	size_t n_missing = (size_t)lround(o->missing_fraction * (double)n), n_starts = 0, removed = 0;
	for (size_t i = 0; i < n; i++)
		if (s[i].direction < 0)
			idx[n_starts++] = i;
	size_t want_starts = (size_t)o->missing_starts < n_starts ? (size_t)o->missing_starts : n_starts;
	for (size_t i = 0; i < want_starts; i++) {
		size_t j = i + (size_t)(lc_rng_uniform(&rng) * (double)(n_starts - i));
		size_t t = idx[i];
		idx[i] = idx[j];
		idx[j] = t;
		gone[idx[i]] = 1;
		removed++;
	}
	while (removed < n_missing) {
		size_t j = (size_t)(lc_rng_uniform(&rng) * (double)n);
		if (!gone[j]) {
			gone[j] = 1;
			removed++;
		}
	}
	size_t m = 0;
	for (size_t i = 0; i < n; i++) {
		if (gone[i]) {
			free(s[i].points);
			continue;
		}
		if (orig_out)
			orig_out[m] = i;
		set->truth[m] = set->truth[i];
		s[m++] = s[i];
	}
	set->n = m;
	free(gone);

	/* wrong stripes */
	size_t n_wrong = (size_t)lround(o->wrong_fraction * (double)m);
	pick(idx, m, n_wrong, &rng);
	if (kind_out)
		for (size_t i = 0; i < m; i++)
			kind_out[i] = LC_SPOIL_NONE;
	unsigned kinds = o->kinds ? o->kinds : ((1u << LC_SPOIL_KINDS) - 2);
	int kind = 0, rc = 0;
	for (size_t w = 0; w < n_wrong && rc == 0; w++) {
		lc_sample *x = &s[idx[w]];
		do
			kind = kind % (LC_SPOIL_KINDS - 1) + 1;
		while (!(kinds & (1u << kind)));
		double *pts = malloc(2 * x->n_points * sizeof *pts);
		if (!pts) {
			rc = lc_fail(diag, LC_ENOMEM, "out of memory");
			break;
		}
		int ok = -1;
		if (kind == LC_SPOIL_LINE || kind == LC_SPOIL_CURVE) {
			ok = elsewhere(cell, x, kind == LC_SPOIL_CURVE, o->image_px, &rng, pts);
		} else if (kind == LC_SPOIL_REFLECTION) {
			ok = reflection(cell, x, &rng, pts);
		} else {
			/* another pose of the same plane, else any other */
			size_t cand = 0, other = 0;
			for (size_t i = 0; i < m; i++)
				cand += i != idx[w] && s[i].plane == x->plane;
			if (cand) {
				size_t k = (size_t)(lc_rng_uniform(&rng) * (double)cand);
				for (size_t i = 0; i < m; i++)
					if (i != idx[w] && s[i].plane == x->plane && k-- == 0) {
						other = i;
						break;
					}
				free(pts);
				pts = malloc(2 * s[other].n_points * sizeof *pts);
				if (pts) {
					memcpy(pts, s[other].points, 2 * s[other].n_points * sizeof *pts);
					x->n_points = s[other].n_points;
					ok = 0;
				}
			}
		}
		if (ok < 0) {
			free(pts);
			rc = lc_fail(diag, LC_EINTERNAL, "sample %zu: no %s spoiler fits the image", idx[w],
				     lc_spoil_kind_name((lc_spoil_kind)kind));
			break;
		}
		free(x->points);
		x->points = pts;
		if (kind_out)
			kind_out[idx[w]] = kind;
	}
	free(idx);
	return rc;
}
