/* Daemon configuration: load, validate, defaults (the format is documented at
 * the top of config/sim.yaml). Every error names FILE:LINE and the dotted key;
 * unknown keys are errors, so a typo never silently falls back to a default. */
#include "lasercal/config.h"
#include "lasercal/stripe.h"

#include <errno.h>
#include <float.h>
#include <inttypes.h>
#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "lasercal/image.h"

#define PATH_MAX_KEY 192

/* Dotted key paths in messages are cut at PATH_MAX_KEY on purpose. */
#pragma GCC diagnostic ignored "-Wformat-truncation"

static void join_key(char *buf, size_t n, const char *path, const char *key)
{
	if (path && *path && key)
		snprintf(buf, n, "%s.%s", path, key);
	else
		snprintf(buf, n, "%s", key ? key : (path ? path : ""));
}

static void key_ctx(char *buf, size_t n, const char *path, const char *key)
{
	char k[PATH_MAX_KEY];
	join_key(k, sizeof k, path, key);
	snprintf(buf, n, "key '%s'", k);
}

static int cfail(lc_yaml_doc *d, const yaml_node_t *n, lc_diag *diag, const char *fmt, ...)
	__attribute__((format(printf, 4, 5)));
static int cfail(lc_yaml_doc *d, const yaml_node_t *n, lc_diag *diag, const char *fmt, ...)
{
	char what[400];
	va_list ap;
	va_start(ap, fmt);
	vsnprintf(what, sizeof what, fmt, ap);
	va_end(ap);
	return lc_yaml_fail(d, n, NULL, diag, "%s", what);
}

static int is_absent(const yaml_node_t *n)
{
	return !n || lc_yaml_is_null(n);
}

/* ------------------------------------------------------------- helpers --- */

int lc_config_check_keys(lc_yaml_doc *d, yaml_node_t *map, const char *path,
			 const char *const *allowed, lc_diag *diag)
{
	if (is_absent(map))
		return 0;
	char ctx[PATH_MAX_KEY + 8];
	snprintf(ctx, sizeof ctx, "key '%s'", path && *path ? path : "(top level)");
	if (!path || !*path)
		snprintf(ctx, sizeof ctx, "top level");
	LC_TRY(lc_yaml_check_map(d, map, ctx, diag));
	for (yaml_node_pair_t *p = map->data.mapping.pairs.start; p < map->data.mapping.pairs.top; p++) {
		yaml_node_t *k = yaml_document_get_node(&d->doc, p->key);
		if (!k || k->type != YAML_SCALAR_NODE)
			return cfail(d, k, diag, "%s: keys must be plain names, got %s", ctx,
				     lc_yaml_kind(k));
		const char *name = (const char *)k->data.scalar.value;
		int known = 0;
		for (const char *const *a = allowed; a && *a; a++)
			if (strlen(*a) == k->data.scalar.length && !memcmp(*a, name, k->data.scalar.length))
				known = 1;
		if (known)
			continue;
		char list[256] = "", full[PATH_MAX_KEY];
		for (const char *const *a = allowed; a && *a; a++) {
			size_t l = strlen(list);
			snprintf(list + l, sizeof list - l, "%s%s", l ? ", " : "", *a);
		}
		char shown[72];
		snprintf(shown, sizeof shown, "%.64s", name);
		join_key(full, sizeof full, path, shown);
		return cfail(d, k, diag, "unknown key '%s' (known here: %s)", full, list);
	}
	return 0;
}

static int get_double_in(lc_yaml_doc *d, yaml_node_t *n, const char *ctx, double lo, double hi,
			 double *out, lc_diag *diag)
{
	double v;
	LC_TRY(lc_yaml_get_double(d, n, ctx, LC_YAML_FINITE, &v, diag));
	if (v < lo || v > hi) {
		if (hi == INFINITY)
			return cfail(d, n, diag, "%s: %g is out of range (must be >= %g)", ctx, v, lo);
		if (lo == -INFINITY)
			return cfail(d, n, diag, "%s: %g is out of range (must be <= %g)", ctx, v, hi);
		return cfail(d, n, diag, "%s: %g is out of range [%g, %g]", ctx, v, lo, hi);
	}
	*out = v;
	return 0;
}

int lc_config_opt_double(lc_yaml_doc *d, yaml_node_t *map, const char *path, const char *key,
			 double lo, double hi, double *out, lc_diag *diag)
{
	yaml_node_t *n = lc_yaml_map_get(d, map, key);
	if (!n)
		return 0;
	char ctx[PATH_MAX_KEY + 8];
	key_ctx(ctx, sizeof ctx, path, key);
	LC_TRY(get_double_in(d, n, ctx, lo, hi, out, diag));
	return 1;
}

static int get_int_in(lc_yaml_doc *d, yaml_node_t *n, const char *ctx, int lo, int hi, int *out,
		      lc_diag *diag)
{
	int v;
	LC_TRY(lc_yaml_get_int(d, n, ctx, &v, diag));
	if (v < lo || v > hi)
		return cfail(d, n, diag, "%s: %d is out of range [%d, %d]", ctx, v, lo, hi);
	*out = v;
	return 0;
}

int lc_config_opt_int(lc_yaml_doc *d, yaml_node_t *map, const char *path, const char *key, int lo,
		      int hi, int *out, lc_diag *diag)
{
	yaml_node_t *n = lc_yaml_map_get(d, map, key);
	if (!n)
		return 0;
	char ctx[PATH_MAX_KEY + 8];
	key_ctx(ctx, sizeof ctx, path, key);
	LC_TRY(get_int_in(d, n, ctx, lo, hi, out, diag));
	return 1;
}

int lc_config_opt_bool(lc_yaml_doc *d, yaml_node_t *map, const char *path, const char *key,
		       int *out, lc_diag *diag)
{
	yaml_node_t *n = lc_yaml_map_get(d, map, key);
	if (!n)
		return 0;
	char ctx[PATH_MAX_KEY + 8];
	key_ctx(ctx, sizeof ctx, path, key);
	int v;
	if (lc_yaml_get_bool(d, n, ctx, &v, NULL) == 0) {
		*out = v;
		return 1;
	}
	/* 0/1 too: the brief's and most integrators' habit */
	if (n->type == YAML_SCALAR_NODE && n->data.scalar.style == YAML_PLAIN_SCALAR_STYLE &&
	    lc_yaml_parse_int((const char *)n->data.scalar.value, n->data.scalar.length, &v) &&
	    (v == 0 || v == 1)) {
		*out = v;
		return 1;
	}
	return cfail(d, n, diag, "%s: expected true, false, 0 or 1, got %s", ctx, lc_yaml_kind(n));
}

int lc_config_opt_string(lc_yaml_doc *d, yaml_node_t *map, const char *path, const char *key,
			 const char **out, lc_diag *diag)
{
	yaml_node_t *n = lc_yaml_map_get(d, map, key);
	if (!n)
		return 0;
	char ctx[PATH_MAX_KEY + 8];
	key_ctx(ctx, sizeof ctx, path, key);
	if (n->type != YAML_SCALAR_NODE || lc_yaml_is_null(n))
		return cfail(d, n, diag, "%s: expected a string, got %s", ctx, lc_yaml_kind(n));
	LC_TRY(lc_yaml_get_string(d, n, ctx, out, diag));
	if (!**out)
		return cfail(d, n, diag, "%s: empty string", ctx);
	return 1;
}

int lc_config_opt_u64(lc_yaml_doc *d, yaml_node_t *map, const char *path, const char *key,
		      uint64_t *out, lc_diag *diag)
{
	yaml_node_t *n = lc_yaml_map_get(d, map, key);
	if (!n)
		return 0;
	char ctx[PATH_MAX_KEY + 8];
	key_ctx(ctx, sizeof ctx, path, key);
	if (n->type != YAML_SCALAR_NODE || n->data.scalar.style != YAML_PLAIN_SCALAR_STYLE ||
	    n->data.scalar.length == 0 || n->data.scalar.length > 20)
		return cfail(d, n, diag, "%s: expected an integer 0..2^64-1, got %s", ctx,
			     lc_yaml_kind(n));
	const char *s = (const char *)n->data.scalar.value;
	for (size_t i = 0; i < n->data.scalar.length; i++)
		if (s[i] < '0' || s[i] > '9')
			return cfail(d, n, diag, "%s: expected an integer 0..2^64-1, got '%.40s'", ctx, s);
	errno = 0;
	unsigned long long v = strtoull(s, NULL, 10);
	if (errno == ERANGE)
		return cfail(d, n, diag, "%s: %.40s is larger than 2^64-1", ctx, s);
	*out = (uint64_t)v;
	return 1;
}

static int require(lc_yaml_doc *d, yaml_node_t *map, const char *path, const char *key,
		   yaml_node_t **out, lc_diag *diag)
{
	*out = lc_yaml_map_get(d, map, key);
	if (*out)
		return 0;
	char k[PATH_MAX_KEY];
	join_key(k, sizeof k, path, key);
	return cfail(d, map, diag, "missing key '%s'", k);
}

/* A required or optional number with a range; required = 1: missing is an error. */
static int num(lc_yaml_doc *d, yaml_node_t *map, const char *path, const char *key, int required,
	       double lo, double hi, double *out, lc_diag *diag)
{
	if (required && !lc_yaml_map_get(d, map, key)) {
		yaml_node_t *n;
		return require(d, map, path, key, &n, diag);
	}
	int rc = lc_config_opt_double(d, map, path, key, lo, hi, out, diag);
	return rc < 0 ? rc : 0;
}

/* n numbers, all finite. */
static int vec(lc_yaml_doc *d, yaml_node_t *map, const char *path, const char *key, int required,
	       double *out, size_t count, int *present, lc_diag *diag)
{
	yaml_node_t *n = lc_yaml_map_get(d, map, key);
	if (present)
		*present = n != NULL;
	if (!n)
		return required ? require(d, map, path, key, &n, diag) : 0;
	char ctx[PATH_MAX_KEY + 8];
	key_ctx(ctx, sizeof ctx, path, key);
	return lc_yaml_get_doubles(d, n, ctx, LC_YAML_FINITE, out, count, diag);
}

/* ---------------------------------------------------------------- cell --- */

static const char *const camera_keys[] = { "image_size", "fu", "fv", "skew", "u0", "v0", "k1",
					   "k2", "p1", "p2", "zyx_deg", "t", NULL };

/* Corners and edge midpoints must map back and forth through the distortion
 * model: otherwise the coefficients fold the image (a typo like k1: -15). */
static int check_distortion(lc_yaml_doc *d, yaml_node_t *map, const char *path, const lc_camera *c,
			    lc_diag *diag)
{
	double W = c->width - 1, H = c->height - 1;
	double pts[8][2] = { { 0, 0 }, { W, 0 }, { 0, H }, { W, H },
			     { W / 2, 0 }, { 0, H / 2 }, { W, H / 2 }, { W / 2, H } };
	for (int i = 0; i < 8; i++) {
		double xu[2], uv[2];
		lc_camera_undistort(c, pts[i][0], pts[i][1], xu);
		if (lc_camera_distort(c, xu, uv) < 0 ||
		    hypot(uv[0] - pts[i][0], uv[1] - pts[i][1]) > 1e-3)
			return cfail(d, map, diag,
				     "key '%s': the distortion (k1 %g, k2 %g, p1 %g, p2 %g) is not invertible at pixel (%.0f, %.0f): the coefficients fold the image",
				     path, c->k1, c->k2, c->p1, c->p2, pts[i][0], pts[i][1]);
	}
	return 0;
}

/* camera: {...}; required = 1 for the config's nominal cell, 0 for overrides. */
static int parse_camera(lc_yaml_doc *d, yaml_node_t *map, const char *path, lc_cell *cell,
			int required, lc_diag *diag)
{
	LC_TRY(lc_config_check_keys(d, map, path, camera_keys, diag));
	if (is_absent(map)) {
		if (!required)
			return 0;
		return cfail(d, map, diag, "key '%s': expected a mapping, got %s", path,
			     lc_yaml_kind(map));
	}
	lc_camera *c = &cell->camera;
	yaml_node_t *sz = lc_yaml_map_get(d, map, "image_size");
	if (!sz && required)
		LC_TRY(require(d, map, path, "image_size", &sz, diag));
	if (sz) {
		char ctx[PATH_MAX_KEY + 8];
		key_ctx(ctx, sizeof ctx, path, "image_size");
		if (lc_yaml_seq_len(sz) != 2)
			return cfail(d, sz, diag, "%s: expected [width, height], got %s", ctx,
				     sz->type == YAML_SEQUENCE_NODE ? "a list of another length"
								    : lc_yaml_kind(sz));
		int wh[2];
		for (int i = 0; i < 2; i++) {
			char sub[PATH_MAX_KEY + 16];
			snprintf(sub, sizeof sub, "%s[%d]", ctx, i);
			LC_TRY(get_int_in(d, lc_yaml_seq_at(d, sz, (size_t)i), sub, 16, LC_IMAGE_MAX_SIDE,
					  &wh[i], diag));
		}
		if ((long)wh[0] * wh[1] > LC_IMAGE_MAX_PIXELS)
			return cfail(d, sz, diag, "%s: %dx%d is over %ld pixels", ctx, wh[0], wh[1],
				     (long)LC_IMAGE_MAX_PIXELS);
		c->width = wh[0];
		c->height = wh[1];
	}
	LC_TRY(num(d, map, path, "fu", required, 1, 1e6, &c->fu, diag));
	LC_TRY(num(d, map, path, "fv", required, 1, 1e6, &c->fv, diag));
	LC_TRY(num(d, map, path, "skew", 0, -1, 1, &c->skew, diag));
	LC_TRY(num(d, map, path, "u0", required, -1e6, 1e6, &c->u0, diag));
	LC_TRY(num(d, map, path, "v0", required, -1e6, 1e6, &c->v0, diag));
	LC_TRY(num(d, map, path, "k1", 0, -100, 100, &c->k1, diag));
	LC_TRY(num(d, map, path, "k2", 0, -1000, 1000, &c->k2, diag));
	LC_TRY(num(d, map, path, "p1", 0, -10, 10, &c->p1, diag));
	LC_TRY(num(d, map, path, "p2", 0, -10, 10, &c->p2, diag));
	/* the principal point within the image (a real lens is never far off) */
	yaml_node_t *u0n = lc_yaml_map_get(d, map, "u0"), *v0n = lc_yaml_map_get(d, map, "v0");
	if (c->u0 < 0 || c->u0 > c->width)
		return cfail(d, u0n ? u0n : map, diag, "key '%s.u0': %g is outside the image width %d",
			     path, c->u0, c->width);
	if (c->v0 < 0 || c->v0 > c->height)
		return cfail(d, v0n ? v0n : map, diag, "key '%s.v0': %g is outside the image height %d",
			     path, c->v0, c->height);
	LC_TRY(check_distortion(d, map, path, c, diag));

	double zyx[3], t[3];
	int has_zyx, has_t;
	lc_rot_to_zyx_deg(cell->camera_in_base.R, zyx);
	memcpy(t, cell->camera_in_base.t, sizeof t);
	LC_TRY(vec(d, map, path, "zyx_deg", required, zyx, 3, &has_zyx, diag));
	LC_TRY(vec(d, map, path, "t", required, t, 3, &has_t, diag));
	if (has_zyx)
		lc_rot_from_zyx_deg(zyx, cell->camera_in_base.R);
	memcpy(cell->camera_in_base.t, t, sizeof t);
	return 0;
}

static const char *const plane_keys[] = { "a", NULL };
static const char *const working_plane_keys[] = { "a", "extent", NULL };
static const char *const extent_keys[] = { "min", "max", NULL };

/* extent: {min: [x, y, z], max: [x, y, z]}, min < max per axis. */
static int parse_extent(lc_yaml_doc *d, yaml_node_t *map, const char *path, lc_plane_extent *ext, lc_diag *diag)
{
	if (map->type != YAML_MAPPING_NODE)
		return cfail(d, map, diag, "key '%s': expected a mapping {min: [x, y, z], max: [x, y, z]}, got %s",
			     path, lc_yaml_kind(map));
	LC_TRY(lc_config_check_keys(d, map, path, extent_keys, diag));
	LC_TRY(vec(d, map, path, "min", 1, ext->min, 3, NULL, diag));
	LC_TRY(vec(d, map, path, "max", 1, ext->max, 3, NULL, diag));
	for (int k = 0; k < 3; k++)
		if (!(ext->min[k] < ext->max[k]))
			return cfail(d, map, diag, "key '%s': min[%d] %g is not below max[%d] %g", path, k, ext->min[k],
				     k, ext->max[k]);
	ext->set = 1;
	return 0;
}

/* {a: [x, y, z]} with |a| > 0 (a = d n: the plane must not contain the
 * origin); with ext (a working plane of the nominal cell) also its optional
 * extent. */
static int parse_plane(lc_yaml_doc *d, yaml_node_t *map, const char *path, double a[3], lc_plane_extent *ext,
		       lc_diag *diag)
{
	if (is_absent(map) || map->type != YAML_MAPPING_NODE)
		return cfail(d, map, diag, "key '%s': expected a mapping {a: [x, y, z]}, got %s", path,
			     lc_yaml_kind(map));
	LC_TRY(lc_config_check_keys(d, map, path, ext ? working_plane_keys : plane_keys, diag));
	LC_TRY(vec(d, map, path, "a", 1, a, 3, NULL, diag));
	if (!(sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]) >= 1e-3))
		return cfail(d, lc_yaml_map_get(d, map, "a"), diag,
			     "key '%s.a': the vector is zero (a = d n needs a plane off the frame's origin)",
			     path);
	yaml_node_t *e = ext ? lc_yaml_map_get(d, map, "extent") : NULL;
	if (e) {
		char sub[PATH_MAX_KEY];
		join_key(sub, sizeof sub, path, "extent");
		LC_TRY(parse_extent(d, e, sub, ext, diag));
	}
	return 0;
}

static const char *const laser_ray_keys[] = { "point", "direction", NULL };

/* A point laser's ray {point: [x, y, z], direction: [x, y, z]} in the hand
 * frame (mm): the direction made unit, the point moved along the ray to its
 * foot nearest the flange origin (the form lc_cell and the result keep). */
static int parse_laser_ray(lc_yaml_doc *d, yaml_node_t *map, const char *path, lc_cell *cell, lc_diag *diag)
{
	if (is_absent(map) || map->type != YAML_MAPPING_NODE)
		return cfail(d, map, diag,
			     "key '%s': expected a mapping {point: [x, y, z], direction: [x, y, z]} (a point laser's ray), got %s",
			     path, lc_yaml_kind(map));
	if (lc_yaml_map_get(d, map, "a"))
		return cfail(d, lc_yaml_map_get(d, map, "a"), diag,
			     "key '%s.a': a point laser (laser: point) is a ray {point: [x, y, z], direction: [x, y, z]}, "
			     "not a plane", path);
	LC_TRY(lc_config_check_keys(d, map, path, laser_ray_keys, diag));
	double p[3], dir[3];
	LC_TRY(vec(d, map, path, "point", 1, p, 3, NULL, diag));
	LC_TRY(vec(d, map, path, "direction", 1, dir, 3, NULL, diag));
	if (lc_point_ray_normalize(p, dir) < 0)
		return cfail(d, lc_yaml_map_get(d, map, "direction"), diag,
			     "key '%s.direction': the vector is zero (the beam's direction in the hand frame)", path);
	memcpy(cell->laser_point, p, sizeof p);
	memcpy(cell->laser_dir, dir, sizeof dir);
	return 0;
}

static int parse_planes(lc_yaml_doc *d, yaml_node_t *seq, const char *path, lc_cell *cell,
			lc_plane_extent *ext, lc_diag *diag)
{
	if (!seq || seq->type != YAML_SEQUENCE_NODE)
		return cfail(d, seq, diag, "key '%s': expected a list of {a: [x, y, z]}, got %s", path,
			     lc_yaml_kind(seq));
	size_t n = lc_yaml_seq_len(seq);
	if (n < 1 || n > LC_MAX_PLANES)
		return cfail(d, seq, diag, "key '%s': %zu planes, must be 1..%d", path, n, LC_MAX_PLANES);
	double a[LC_MAX_PLANES][3];
	for (size_t i = 0; i < n; i++) {
		char sub[PATH_MAX_KEY];
		snprintf(sub, sizeof sub, "%s[%zu]", path, i);
		LC_TRY(parse_plane(d, lc_yaml_seq_at(d, seq, i), sub, a[i], ext ? &ext[i] : NULL, diag));
	}
	cell->n_planes = (int)n;
	memcpy(cell->plane_a, a, n * sizeof a[0]);
	return 0;
}

static int cell_parts(lc_yaml_doc *d, yaml_node_t *map, const char *path, lc_cell *cell,
		      lc_plane_extent *ext, int required, lc_diag *diag)
{
	char sub[PATH_MAX_KEY];
	yaml_node_t *n = lc_yaml_map_get(d, map, "camera");
	join_key(sub, sizeof sub, path, "camera");
	if (!n && required)
		LC_TRY(require(d, map, path, "camera", &n, diag));
	if (n)
		LC_TRY(parse_camera(d, n, sub, cell, required, diag));

	n = lc_yaml_map_get(d, map, "laser_in_hand");
	join_key(sub, sizeof sub, path, "laser_in_hand");
	if (!n && required)
		LC_TRY(require(d, map, path, "laser_in_hand", &n, diag));
	if (n && cell->laser == LC_LASER_POINT)
		LC_TRY(parse_laser_ray(d, n, sub, cell, diag));
	else if (n && n->type == YAML_MAPPING_NODE &&
		 (lc_yaml_map_get(d, n, "point") || lc_yaml_map_get(d, n, "direction")))
		return cfail(d, n, diag, "key '%s': a ray {point, direction} is a point laser's: a line laser is "
			     "a plane {a: [x, y, z]} (cell.laser: point for a single-point laser)", sub);
	else if (n)
		LC_TRY(parse_plane(d, n, sub, cell->laser_a, NULL, diag));

	n = lc_yaml_map_get(d, map, "working_planes");
	join_key(sub, sizeof sub, path, "working_planes");
	if (!n && required)
		LC_TRY(require(d, map, path, "working_planes", &n, diag));
	if (n)
		LC_TRY(parse_planes(d, n, sub, cell, ext, diag));
	return 0;
}

int lc_config_cell_overrides(lc_yaml_doc *d, yaml_node_t *map, const char *path, lc_cell *cell,
			     lc_diag *diag)
{
	if (is_absent(map))
		return 0;
	return cell_parts(d, map, path, cell, NULL, 0, diag);
}

static const char *const cell_keys[] = { "camera", "laser", "laser_in_hand", "working_planes",
					 "plane_change", NULL };

static int parse_cell(lc_yaml_doc *d, yaml_node_t *map, lc_config *cfg, lc_diag *diag)
{
	if (is_absent(map) || map->type != YAML_MAPPING_NODE)
		return cfail(d, map, diag, "key 'cell': expected a mapping, got %s", lc_yaml_kind(map));
	LC_TRY(lc_config_check_keys(d, map, "cell", cell_keys, diag));
	memset(&cfg->nominal, 0, sizeof cfg->nominal);
	static const double I[9] = { 1, 0, 0, 0, 1, 0, 0, 0, 1 };
	memcpy(cfg->nominal.camera_in_base.R, I, sizeof I);
	memset(cfg->plane_extent, 0, sizeof cfg->plane_extent);
	const char *laser = "line"; /* the paper's line laser, or a single-point laser's ray */
	LC_TRY(lc_config_opt_string(d, map, "cell", "laser", &laser, diag));
	if (!strcmp(laser, "point"))
		cfg->nominal.laser = LC_LASER_POINT;
	else if (strcmp(laser, "line"))
		return cfail(d, lc_yaml_map_get(d, map, "laser"), diag,
			     "key 'cell.laser': '%.40s', expected line or point", laser);
	LC_TRY(cell_parts(d, map, "cell", &cfg->nominal, cfg->plane_extent, 1, diag));
	const char *pc = "operator";
	LC_TRY(lc_config_opt_string(d, map, "cell", "plane_change", &pc, diag));
	if (!strcmp(pc, "operator"))
		cfg->plane_change = LC_PLANE_CHANGE_OPERATOR;
	else if (!strcmp(pc, "stations"))
		cfg->plane_change = LC_PLANE_CHANGE_STATIONS;
	else
		return cfail(d, lc_yaml_map_get(d, map, "plane_change"), diag,
			     "key 'cell.plane_change': '%.40s', expected operator or stations", pc);
	return 0;
}

/* ------------------------------------------------------------- drivers --- */

static const char *const driver_keys[] = { "driver", "options", NULL };
/* the camera's section also says what the detector needs to know */
static const char *const camera_section_keys[] = { "driver", "options", "laser_color", "search_band_px",
							"running_estimate", NULL };

static int parse_driver(lc_yaml_doc *d, yaml_node_t *map, const char *section,
			lc_driver_config *dc, lc_diag *diag)
{
	if (is_absent(map) || map->type != YAML_MAPPING_NODE)
		return cfail(d, map, diag, "key '%s': expected a mapping {driver, options}, got %s",
			     section, lc_yaml_kind(map));
	LC_TRY(lc_config_check_keys(d, map, section, strcmp(section, "camera") ? driver_keys : camera_section_keys, diag));
	yaml_node_t *n;
	LC_TRY(require(d, map, section, "driver", &n, diag));
	const char *name;
	LC_TRY(lc_config_opt_string(d, map, section, "driver", &name, diag));
	size_t len = strlen(name);
	int ok = len < sizeof dc->name;
	for (size_t i = 0; i < len && ok; i++)
		ok = (name[i] >= 'a' && name[i] <= 'z') || (name[i] >= '0' && name[i] <= '9') ||
		     name[i] == '_' || name[i] == '-';
	if (!ok)
		return cfail(d, n, diag,
			     "key '%s.driver': '%.40s' is not a driver name (lower-case letters, digits, '-', '_'; under %zu characters)",
			     section, name, sizeof dc->name);
	memcpy(dc->name, name, len + 1);
	yaml_node_t *opt = lc_yaml_map_get(d, map, "options");
	if (is_absent(opt)) {
		dc->options = NULL;
	} else if (opt->type != YAML_MAPPING_NODE) {
		return cfail(d, opt, diag, "key '%s.options': expected a mapping, got %s", section,
			     lc_yaml_kind(opt));
	} else {
		dc->options = opt;
	}
	return 0;
}

/* camera.laser_color (white | red | green | blue), camera.search_band_px and
 * camera.running_estimate. */
static int parse_camera_detect(lc_yaml_doc *d, yaml_node_t *map, lc_detect_config *dc, lc_diag *diag)
{
	dc->laser_color = LC_LASER_WHITE;
	dc->search_band_px = -1;
	dc->running_estimate = 1;
	LC_TRY(lc_config_opt_bool(d, map, "camera", "running_estimate", &dc->running_estimate, diag));
	const char *c = NULL;
	LC_TRY(lc_config_opt_string(d, map, "camera", "laser_color", &c, diag));
	if (c) {
		dc->laser_color = lc_laser_color_from_name(c);
		if (dc->laser_color < 0)
			return cfail(d, lc_yaml_map_get(d, map, "laser_color"), diag,
				     "key 'camera.laser_color': '%.40s', expected white, red, green or blue", c);
	}
	yaml_node_t *b = lc_yaml_map_get(d, map, "search_band_px");
	if (b && b->type == YAML_SCALAR_NODE && !strcmp((const char *)b->data.scalar.value, "auto"))
		return 0;
	LC_TRY(lc_config_opt_double(d, map, "camera", "search_band_px", 0, LC_IMAGE_MAX_SIDE, &dc->search_band_px,
				    diag));
	return 0;
}

double lc_config_search_band(const lc_detect_config *dc, int w, int h)
{
	return dc->search_band_px < 0 ? 0.25 * hypot(w, h) : dc->search_band_px;
}

yaml_node_t *lc_config_section_options(lc_yaml_doc *d, const char *section, const char **driver)
{
	if (driver)
		*driver = NULL;
	if (!d || !d->loaded)
		return NULL;
	yaml_node_t *sec = lc_yaml_map_get(d, lc_yaml_root(d), section);
	if (!sec || sec->type != YAML_MAPPING_NODE)
		return NULL;
	yaml_node_t *drv = lc_yaml_map_get(d, sec, "driver");
	if (driver && drv && drv->type == YAML_SCALAR_NODE)
		*driver = (const char *)drv->data.scalar.value;
	yaml_node_t *opt = lc_yaml_map_get(d, sec, "options");
	return opt && opt->type == YAML_MAPPING_NODE ? opt : NULL;
}

void lc_config_driver_env(lc_config *cfg, const lc_driver_config *dc, lc_driver_env *env)
{
	*env = (lc_driver_env){ .doc = &cfg->doc, .options = dc->options, .nominal = &cfg->nominal,
				.config_path = cfg->path };
}

int lc_config_check_drivers(lc_config *cfg, int *unchecked, lc_diag *diag)
{
	if (unchecked)
		*unchecked = 0;
	for (int which = 0; which < 2; which++) {
		const char *section = which ? "robot" : "camera";
		lc_driver_config *dc = which ? &cfg->robot : &cfg->camera;
		yaml_node_t *sec = lc_yaml_map_get(&cfg->doc, lc_yaml_root(&cfg->doc), section);
		yaml_node_t *drv = lc_yaml_map_get(&cfg->doc, sec, "driver");
		const lc_camera_ops *cam = which ? NULL : lc_camera_driver(dc->name);
		const lc_robot_ops *rob = which ? lc_robot_driver(dc->name) : NULL;
		if (!cam && !rob)
			return cfail(&cfg->doc, drv, diag,
				     "key '%s.driver': driver '%s' is not compiled in (compiled in: %s)",
				     section, dc->name,
				     which ? lc_robot_driver_names() : lc_camera_driver_names());
		int (*check)(const lc_driver_env *, lc_diag *) =
			cam ? cam->check_options : rob->check_options;
		if (!check) {
			if (unchecked)
				*unchecked |= 1 << which;
			continue;
		}
		lc_driver_env env;
		lc_config_driver_env(cfg, dc, &env);
		LC_TRY(check(&env, diag));
	}
	return 0;
}

/* ---------------------------------------------------------------- plan --- */

static const char *const plan_keys[] = { "groups", "directions", "steps", "step_mm",
					 "speed_mm_s", "settle_timeout_s", "laser_off_frame",
					 "capture_retries", "optimise", "pixel_sigma", "angular_speed_deg_s",
					 "settle_s", "order", "target_mm", "pipeline", NULL };

static int parse_plan(lc_yaml_doc *d, yaml_node_t *map, lc_plan_config *p, lc_diag *diag)
{
	p->groups = 3;
	p->directions = 3;
	p->steps = 3;
	p->step_mm = 0;
	p->speed_mm_s = 0; /* filled in from the safety limit if absent */
	p->settle_timeout_s = 10;
	p->angular_speed_deg_s = 90;
	p->settle_s = 0.3;
	p->laser_off_frame = 1;
	p->capture_retries = 2;
	p->optimise = 0;
	p->order_travel = 1;
	p->pipeline = 1;
	p->target_mm = 0;
	p->pixel_sigma = 0.1;
	if (is_absent(map))
		return 0;
	if (map->type != YAML_MAPPING_NODE)
		return cfail(d, map, diag, "key 'plan': expected a mapping, got %s", lc_yaml_kind(map));
	LC_TRY(lc_config_check_keys(d, map, "plan", plan_keys, diag));
	/* the limits of the paper's plan shape (lc_plan_design): N <= 3
	 * independent translation directions */
	LC_TRY(lc_config_opt_int(d, map, "plan", "groups", 1, 64, &p->groups, diag));
	LC_TRY(lc_config_opt_int(d, map, "plan", "directions", 1, 3, &p->directions, diag));
	LC_TRY(lc_config_opt_int(d, map, "plan", "steps", 1, 1000, &p->steps, diag));
	yaml_node_t *st = lc_yaml_map_get(d, map, "step_mm");
	if (st && !(st->type == YAML_SCALAR_NODE && st->data.scalar.style == YAML_PLAIN_SCALAR_STYLE &&
		    !strcmp((const char *)st->data.scalar.value, "auto"))) {
		double v;
		LC_TRY(get_double_in(d, st, "key 'plan.step_mm'", -INFINITY, 1000, &v, diag));
		if (!(v > 0))
			return cfail(d, st, diag, "key 'plan.step_mm': %g, must be > 0 or auto", v);
		p->step_mm = v;
	}
	yaml_node_t *sp = lc_yaml_map_get(d, map, "speed_mm_s");
	if (sp) {
		LC_TRY(get_double_in(d, sp, "key 'plan.speed_mm_s'", -INFINITY, 10000, &p->speed_mm_s,
				     diag));
		if (!(p->speed_mm_s > 0))
			return cfail(d, sp, diag, "key 'plan.speed_mm_s': %g, must be > 0", p->speed_mm_s);
	}
	yaml_node_t *to = lc_yaml_map_get(d, map, "settle_timeout_s");
	if (to) {
		LC_TRY(get_double_in(d, to, "key 'plan.settle_timeout_s'", -INFINITY, 3600,
				     &p->settle_timeout_s, diag));
		if (!(p->settle_timeout_s > 0))
			return cfail(d, to, diag, "key 'plan.settle_timeout_s': %g, must be > 0",
				     p->settle_timeout_s);
	}
	LC_TRY(lc_config_opt_double(d, map, "plan", "angular_speed_deg_s", 1, 1000, &p->angular_speed_deg_s, diag));
	LC_TRY(lc_config_opt_double(d, map, "plan", "settle_s", 0, 60, &p->settle_s, diag));
	LC_TRY(lc_config_opt_bool(d, map, "plan", "laser_off_frame", &p->laser_off_frame, diag));
	LC_TRY(lc_config_opt_int(d, map, "plan", "capture_retries", 0, 100, &p->capture_retries, diag));
	LC_TRY(lc_config_opt_bool(d, map, "plan", "optimise", &p->optimise, diag));
	LC_TRY(lc_config_opt_bool(d, map, "plan", "pipeline", &p->pipeline, diag));
	LC_TRY(lc_config_opt_double(d, map, "plan", "target_mm", 0, 100, &p->target_mm, diag));
	const char *order = NULL;
	LC_TRY(lc_config_opt_string(d, map, "plan", "order", &order, diag));
	if (order) {
		if (!strcmp(order, "travel") || !strcmp(order, "design"))
			p->order_travel = !strcmp(order, "travel");
		else
			return cfail(d, lc_yaml_map_get(d, map, "order"), diag,
				     "key 'plan.order': '%s' is not an order (travel or design)", order);
	}
	/* the point noise the predicted uncertainty assumes (lasercal/fisher.h) */
	LC_TRY(lc_config_opt_double(d, map, "plan", "pixel_sigma", 1e-4, 100, &p->pixel_sigma, diag));
	return 0;
}

/* -------------------------------------------------------------- safety --- */

static const char *const safety_keys[] = { "box", "reach", "max_speed_mm_s", NULL };
static const char *const box_keys[] = { "min", "max", NULL };
static const char *const reach_keys[] = { "centre", "radius_mm", NULL };

/* No defaults here: an envelope is the integrator's statement about the cell. */
static int parse_safety(lc_yaml_doc *d, yaml_node_t *map, lc_safety_config *s, lc_diag *diag)
{
	if (is_absent(map) || map->type != YAML_MAPPING_NODE)
		return cfail(d, map, diag, "key 'safety': expected a mapping {box, reach, max_speed_mm_s}, got %s",
			     lc_yaml_kind(map));
	LC_TRY(lc_config_check_keys(d, map, "safety", safety_keys, diag));
	yaml_node_t *box, *reach, *ms;
	LC_TRY(require(d, map, "safety", "box", &box, diag));
	if (box->type != YAML_MAPPING_NODE)
		return cfail(d, box, diag, "key 'safety.box': expected a mapping {min, max}, got %s",
			     lc_yaml_kind(box));
	LC_TRY(lc_config_check_keys(d, box, "safety.box", box_keys, diag));
	LC_TRY(vec(d, box, "safety.box", "min", 1, s->box_min, 3, NULL, diag));
	LC_TRY(vec(d, box, "safety.box", "max", 1, s->box_max, 3, NULL, diag));
	for (int i = 0; i < 3; i++)
		if (!(s->box_min[i] < s->box_max[i]))
			return cfail(d, lc_yaml_map_get(d, box, "min"), diag,
				     "key 'safety.box': min[%d] = %g is not below max[%d] = %g", i,
				     s->box_min[i], i, s->box_max[i]);

	LC_TRY(require(d, map, "safety", "reach", &reach, diag));
	if (reach->type != YAML_MAPPING_NODE)
		return cfail(d, reach, diag,
			     "key 'safety.reach': expected a mapping {centre, radius_mm}, got %s",
			     lc_yaml_kind(reach));
	LC_TRY(lc_config_check_keys(d, reach, "safety.reach", reach_keys, diag));
	LC_TRY(vec(d, reach, "safety.reach", "centre", 1, s->reach_centre, 3, NULL, diag));
	yaml_node_t *r;
	LC_TRY(require(d, reach, "safety.reach", "radius_mm", &r, diag));
	LC_TRY(get_double_in(d, r, "key 'safety.reach.radius_mm'", -INFINITY, 1e5, &s->reach_mm, diag));
	if (!(s->reach_mm > 0))
		return cfail(d, r, diag, "key 'safety.reach.radius_mm': %g, must be > 0", s->reach_mm);

	LC_TRY(require(d, map, "safety", "max_speed_mm_s", &ms, diag));
	LC_TRY(get_double_in(d, ms, "key 'safety.max_speed_mm_s'", -INFINITY, 10000, &s->max_speed_mm_s,
			     diag));
	if (!(s->max_speed_mm_s > 0))
		return cfail(d, ms, diag, "key 'safety.max_speed_mm_s': %g, must be > 0",
			     s->max_speed_mm_s);
	return 0;
}

/* -------------------------------------------------------------- verify --- */

static const char *const verify_keys[] = { "poses", "plane", "drift_px", "drift_mm", NULL };

static int parse_verify(lc_yaml_doc *d, yaml_node_t *map, lc_config *cfg, lc_diag *diag)
{
	lc_verify_config *v = &cfg->verify;
	v->poses = 6;
	v->plane = -1;
	v->drift_px = 1.0;
	v->drift_mm = 0.5;
	if (is_absent(map))
		return 0;
	if (map->type != YAML_MAPPING_NODE)
		return cfail(d, map, diag, "key 'verify': expected a mapping, got %s", lc_yaml_kind(map));
	LC_TRY(lc_config_check_keys(d, map, "verify", verify_keys, diag));
	LC_TRY(lc_config_opt_int(d, map, "verify", "poses", 1, 1000, &v->poses, diag));
	LC_TRY(lc_config_opt_int(d, map, "verify", "plane", -1, cfg->nominal.n_planes - 1, &v->plane, diag));
	LC_TRY(lc_config_opt_double(d, map, "verify", "drift_px", 0.01, 1000, &v->drift_px, diag));
	LC_TRY(lc_config_opt_double(d, map, "verify", "drift_mm", 0, 1000, &v->drift_mm, diag));
	return 0;
}

/* -------------------------------------------------------------- solver --- */

static const char *const solver_keys[] = { "hand_sigma_mm", "hand_sigma_deg", "pixel_sigma", "robust_loss",
					   "camera_model", NULL };

static int parse_solver(lc_yaml_doc *d, yaml_node_t *map, lc_solver_config *s, lc_diag *diag)
{
	memset(s, 0, sizeof *s);
	if (is_absent(map))
		return 0;
	if (map->type != YAML_MAPPING_NODE)
		return cfail(d, map, diag, "key 'solver': expected a mapping, got %s", lc_yaml_kind(map));
	LC_TRY(lc_config_check_keys(d, map, "solver", solver_keys, diag));
	LC_TRY(lc_config_opt_double(d, map, "solver", "hand_sigma_mm", 0, 100, &s->hand_sigma_mm, diag));
	LC_TRY(lc_config_opt_double(d, map, "solver", "hand_sigma_deg", 0, 10, &s->hand_sigma_deg, diag));
	LC_TRY(lc_config_opt_double(d, map, "solver", "pixel_sigma", 0, 100, &s->pixel_sigma, diag));
	LC_TRY(lc_config_opt_bool(d, map, "solver", "robust_loss", &s->robust_loss, diag));
	const char *model = NULL;
	LC_TRY(lc_config_opt_string(d, map, "solver", "camera_model", &model, diag));
	if (model && (s->camera_model = lc_camera_model_from_name(model)) < 0)
		return cfail(d, lc_yaml_map_get(d, map, "camera_model"), diag,
			     "key 'solver.camera_model': '%s' is not a camera model (paper or opencv)", model);
	return 0;
}

/* ------------------------------------------------------------- service --- */

static const char *const service_keys[] = { "idle_timeout_s", "keep_runs", "keep_mb", NULL };

static int parse_service(lc_yaml_doc *d, yaml_node_t *map, lc_service_config *s, lc_diag *diag)
{
	s->idle_timeout_s = 60;
	s->keep_runs = 10;
	s->keep_mb = 0;
	if (is_absent(map))
		return 0;
	if (map->type != YAML_MAPPING_NODE)
		return cfail(d, map, diag, "key 'service': expected a mapping, got %s", lc_yaml_kind(map));
	LC_TRY(lc_config_check_keys(d, map, "service", service_keys, diag));
	LC_TRY(lc_config_opt_double(d, map, "service", "idle_timeout_s", 1, 86400, &s->idle_timeout_s, diag));
	LC_TRY(lc_config_opt_int(d, map, "service", "keep_runs", 0, 1000000, &s->keep_runs, diag));
	LC_TRY(lc_config_opt_double(d, map, "service", "keep_mb", 0, 1e9, &s->keep_mb, diag));
	return 0;
}

/* -------------------------------------------------------------- output --- */

static const char *const output_keys[] = { "dataset_dir", "result", NULL };

static int parse_output(lc_yaml_doc *d, yaml_node_t *map, lc_config *cfg, lc_diag *diag)
{
	const char *ds = "lasercal-dataset", *res = "lasercal-result.yaml";
	if (!is_absent(map)) {
		if (map->type != YAML_MAPPING_NODE)
			return cfail(d, map, diag, "key 'output': expected a mapping, got %s",
				     lc_yaml_kind(map));
		LC_TRY(lc_config_check_keys(d, map, "output", output_keys, diag));
		LC_TRY(lc_config_opt_string(d, map, "output", "dataset_dir", &ds, diag));
		LC_TRY(lc_config_opt_string(d, map, "output", "result", &res, diag));
	}
	if (strlen(ds) >= sizeof cfg->dataset_dir)
		return cfail(d, lc_yaml_map_get(d, map, "dataset_dir"), diag,
			     "key 'output.dataset_dir': longer than %zu characters",
			     sizeof cfg->dataset_dir - 1);
	if (strlen(res) >= sizeof cfg->result_path)
		return cfail(d, lc_yaml_map_get(d, map, "result"), diag,
			     "key 'output.result': longer than %zu characters", sizeof cfg->result_path - 1);
	strcpy(cfg->dataset_dir, ds);
	strcpy(cfg->result_path, res);
	return 0;
}

/* ---------------------------------------------------------------- load --- */

static const char *const top_keys[] = { "lasercal_config", "cell", "camera", "robot",
					"plan", "safety", "output", "verify", "solver", "service", NULL };

static int parse_root(lc_config *cfg, lc_diag *diag)
{
	lc_yaml_doc *d = &cfg->doc;
	yaml_node_t *root = lc_yaml_root(d);
	if (!root || root->type != YAML_MAPPING_NODE)
		return cfail(d, root, diag, "expected a mapping with lasercal_config: 1 at the top, got %s",
			     lc_yaml_kind(root));
	LC_TRY(lc_config_check_keys(d, root, "", top_keys, diag));
	yaml_node_t *ver;
	LC_TRY(require(d, root, "", "lasercal_config", &ver, diag));
	int v;
	LC_TRY(get_int_in(d, ver, "key 'lasercal_config'", INT_MIN, INT_MAX, &v, diag));
	if (v != 1)
		return cfail(d, ver, diag, "key 'lasercal_config': version %d, this lasercald reads version 1", v);

	yaml_node_t *n;
	LC_TRY(require(d, root, "", "cell", &n, diag));
	LC_TRY(parse_cell(d, n, cfg, diag));
	LC_TRY(require(d, root, "", "camera", &n, diag));
	LC_TRY(parse_driver(d, n, "camera", &cfg->camera, diag));
	LC_TRY(parse_camera_detect(d, n, &cfg->detect, diag));
	LC_TRY(require(d, root, "", "robot", &n, diag));
	LC_TRY(parse_driver(d, n, "robot", &cfg->robot, diag));
	yaml_node_t *plan = lc_yaml_map_get(d, root, "plan");
	LC_TRY(parse_plan(d, plan, &cfg->plan, diag));
	LC_TRY(require(d, root, "", "safety", &n, diag));
	LC_TRY(parse_safety(d, n, &cfg->safety, diag));
	LC_TRY(parse_output(d, lc_yaml_map_get(d, root, "output"), cfg, diag));
	LC_TRY(parse_verify(d, lc_yaml_map_get(d, root, "verify"), cfg, diag));
	LC_TRY(parse_solver(d, lc_yaml_map_get(d, root, "solver"), &cfg->solver, diag));
	LC_TRY(parse_service(d, lc_yaml_map_get(d, root, "service"), &cfg->service, diag));

	/* cross-checks */
	lc_plan_config *p = &cfg->plan;
	if (p->speed_mm_s == 0) {
		p->speed_mm_s = fmin(50, cfg->safety.max_speed_mm_s);
	} else if (p->speed_mm_s > cfg->safety.max_speed_mm_s) {
		return cfail(d, lc_yaml_map_get(d, plan, "speed_mm_s"), diag,
			     "key 'plan.speed_mm_s': %g mm/s exceeds safety.max_speed_mm_s (%g)",
			     p->speed_mm_s, cfg->safety.max_speed_mm_s);
	}
	/* the plan's Cramer-Rao model (lasercal/fisher.h) is the line laser's */
	if (cfg->nominal.laser == LC_LASER_POINT && (p->optimise || p->target_mm > 0))
		return cfail(d, lc_yaml_map_get(d, plan, p->optimise ? "optimise" : "target_mm"), diag,
			     "key 'plan.%s': not with a point laser (cell.laser: point): the predicted "
			     "uncertainty it needs is the line laser's", p->optimise ? "optimise" : "target_mm");
	long poses = (long)cfg->nominal.n_planes * p->groups * (1 + (long)p->directions * p->steps);
	if (poses > 100000)
		return cfail(d, plan, diag, "key 'plan': %ld poses (planes x groups x (1 + directions x steps)), over 100000",
			     poses);
	return 0;
}

int lc_config_load_buffer(const char *name, const char *text, size_t len, lc_config *cfg,
			  lc_diag *diag)
{
	memset(cfg, 0, sizeof *cfg);
	cfg->path = strdup(name ? name : "(config)");
	if (!cfg->path)
		return lc_fail(diag, LC_ENOMEM, "out of memory");
	int rc = lc_yaml_load_buffer_limited(&cfg->doc, cfg->path, (const unsigned char *)text, len,
					     &lc_yaml_limits_config, diag);
	if (rc == 0)
		rc = parse_root(cfg, diag);
	if (rc < 0) {
		lc_config_free(cfg);
		return rc;
	}
	return 0;
}

int lc_config_load(const char *path, lc_config *cfg, lc_diag *diag)
{
	memset(cfg, 0, sizeof *cfg);
	unsigned char *buf;
	size_t len;
	LC_TRY(lc_yaml_read_file_limited(path, &lc_yaml_limits_config, &buf, &len, diag));
	int rc = lc_config_load_buffer(path, (const char *)buf, len, cfg, diag);
	free(buf);
	return rc;
}

int lc_config_load_builtin(lc_config *cfg, lc_diag *diag)
{
	return lc_config_load_buffer(LC_CONFIG_BUILTIN_NAME, lc_config_builtin_yaml,
				     strlen(lc_config_builtin_yaml), cfg, diag);
}

int lc_config_load_default(const char *path_or_null, lc_config *cfg, lc_diag *diag)
{
	if (path_or_null)
		return lc_config_load(path_or_null, cfg, diag);
	if (access(LC_CONFIG_DEFAULT_PATH, F_OK) == 0)
		return lc_config_load(LC_CONFIG_DEFAULT_PATH, cfg, diag);
	return lc_config_load_builtin(cfg, diag);
}

void lc_config_free(lc_config *cfg)
{
	if (!cfg)
		return;
	lc_yaml_doc_free(&cfg->doc);
	free(cfg->path);
	memset(cfg, 0, sizeof *cfg);
}
