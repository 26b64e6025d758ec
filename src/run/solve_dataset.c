/* Dataset -> solver -> solution, and the positioning error against a truth. */
#include "lasercal/calibrate.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "lasercal/image.h"
#include "lasercal/log.h"
#include "lasercal/positioning.h"
#include "lasercal/spot.h"
#include "lasercal/stripe.h"

double lc_stripe_point_sigma(const lc_stripe_result *res)
{
	double ss = 0;
	size_t n = 0;
	for (size_t k = 0; k < res->n; k++) {
		const lc_stripe_point *p = &res->pts[k];
		if (!(p->strength > 0 && p->width > 0))
			continue;
		ss += res->noise * res->noise * 2 * p->width / sqrt(M_PI) / (p->strength * p->strength);
		n++;
	}
	return n ? sqrt(ss / (double)n) : 0;
}

/* A frame of another size than the dataset's image_size would put the
 * stripes, the principal point and the report's grid in another image. */
static int check_frame_size(const lc_dataset *ds, const lc_image *img, const char *path, lc_diag *why)
{
	if (img->width == ds->image_width && img->height == ds->image_height)
		return 0;
	return lc_fail(why, LC_EDATA, "%s is %d x %d, but the dataset's image_size is %d x %d", path,
		       img->width, img->height, ds->image_width, ds->image_height);
}

/* A point laser's sample: its spot from the frame (spot: [] when none or a
 * doubtful one), the centre's noise from the fit as point_sigma. */
static int detect_spot(lc_dataset *ds, size_t i, const lc_image *img, const lc_image *bg, lc_diag *diag)
{
	lc_sample *s = &ds->samples[i];
	lc_spot_opts opts;
	lc_spot_opts_default(&opts);
	opts.background = bg;
	lc_spot_result res;
	lc_diag why = { "" };
	if (lc_spot_detect(img, &opts, &res, &why) < 0)
		return lc_fail(diag, LC_EDATA, "%s/dataset.yaml: sample %zu: %s", ds->dir, i, why.msg);
	double *pt = res.found && !res.ambiguous ? malloc(2 * sizeof *pt) : NULL;
	if (res.found && !res.ambiguous && !pt)
		return lc_fail(diag, LC_ENOMEM, "out of memory");
	free(s->points);
	s->points = pt;
	s->n_points = pt ? 1 : 0;
	s->has_points = 1;
	s->point_sigma = 0;
	if (pt) {
		pt[0] = res.u;
		pt[1] = res.v;
		double sg = sqrt(0.5 * (res.sigma_u * res.sigma_u + res.sigma_v * res.sigma_v));
		s->point_sigma = isfinite(sg) && sg > 0 ? sg : 0;
	} else {
		LC_LOG(LC_LOG_WARN, "%s/dataset.yaml: sample %zu: %s in %s; sample skipped", ds->dir, i,
		       res.ambiguous ? "an ambiguous spot" : "no spot found", s->image);
	}
	return 0;
}

/* Detect the stripe (det) or, with det NULL, a point laser's spot of sample
 * i from its image (and laser-off frame). */
static int detect_sample(lc_dataset *ds, size_t i, lc_stripe_detector *det, lc_diag *diag)
{
	lc_sample *s = &ds->samples[i];
	char path[4096];
	lc_image img = { 0 }, bg = { 0 };
	lc_stripe_result res = { 0 };
	lc_diag why = { "" };
	int rc;

	snprintf(path, sizeof path, "%s/%s", ds->dir, s->image);
	rc = lc_image_read(path, &img, &why);
	if (rc == 0)
		rc = check_frame_size(ds, &img, path, &why);
	if (rc == 0 && s->background) {
		snprintf(path, sizeof path, "%s/%s", ds->dir, s->background);
		rc = lc_image_read(path, &bg, &why);
		if (rc == 0)
			rc = check_frame_size(ds, &bg, path, &why);
	}
	if (rc == 0 && !det) {
		rc = detect_spot(ds, i, &img, s->background ? &bg : NULL, diag);
		lc_image_free(&bg);
		lc_image_free(&img);
		return rc;
	}
	if (rc == 0) {
		lc_stripe_opts opts;
		lc_stripe_opts_default(&opts);
		opts.background = s->background ? &bg : NULL;
		rc = lc_stripe_detect(det, &img, &opts, &res, &why);
	}
	if (rc < 0) {
		rc = lc_fail(diag, LC_EDATA, "%s/dataset.yaml: sample %zu: %s", ds->dir, i, why.msg);
	} else {
		double *pts = res.n ? malloc(2 * res.n * sizeof *pts) : NULL;
		if (res.n && !pts) {
			rc = lc_fail(diag, LC_ENOMEM, "out of memory");
		} else {
			for (size_t k = 0; k < res.n; k++) {
				pts[2 * k] = res.pts[k].u;
				pts[2 * k + 1] = res.pts[k].v;
			}
			free(s->points);
			s->points = pts;
			s->n_points = res.n;
			s->has_points = 1;
			s->point_sigma = lc_stripe_point_sigma(&res);
			if (res.n == 0)
				LC_LOG(LC_LOG_WARN, "%s/dataset.yaml: sample %zu: no stripe found in %s; sample skipped",
				       ds->dir, i, s->image);
		}
	}
	lc_stripe_result_free(&res);
	lc_image_free(&bg);
	lc_image_free(&img);
	return rc;
}

/* Stripe centres lie in the image the solver and the report assume (a
 * pixel's centre at integer coordinates; up to a pixel beyond the border):
 * a point outside means an image_size that does not match the frames. */
static int check_points_inside(const lc_dataset *ds, size_t i, lc_diag *diag)
{
	const lc_sample *s = &ds->samples[i];
	for (size_t k = 0; k < s->n_points; k++) {
		double u = s->points[2 * k], v = s->points[2 * k + 1];
		if (!(u >= -1 && u <= ds->image_width && v >= -1 && v <= ds->image_height))
			return lc_fail(diag, LC_EDATA,
				       "%s/dataset.yaml: sample %zu: point %zu (%g, %g) lies outside the image "
				       "(image_size %d x %d): image_size does not match the frames",
				       ds->dir, i, k, u, v, ds->image_width, ds->image_height);
	}
	return 0;
}

/* What a sample needs to be fitted: a stripe of 2 points, or a point laser's spot. */
static size_t min_points(const lc_dataset *ds)
{
	return ds->laser_kind == LC_LASER_POINT ? 1 : 2;
}

/* map[k]: the dataset index of the solver's sample k. */
static int add_samples(lc_solver *solver, lc_dataset *ds, int redetect, size_t *map, lc_diag *diag)
{
	lc_stripe_detector *det = NULL;
	size_t added = 0, empty = 0;
	int rc = 0;
	for (size_t i = 0; i < ds->n_samples && rc == 0; i++) {
		lc_sample *s = &ds->samples[i];
		if (s->image && (redetect || !s->has_points)) {
			const int point = ds->laser_kind == LC_LASER_POINT; /* a spot: no stripe detector */
			if (!point && !det && !(det = lc_stripe_detector_create())) {
				rc = lc_fail(diag, LC_ENOMEM, "out of memory");
				break;
			}
			if ((rc = detect_sample(ds, i, point ? NULL : det, diag)) < 0)
				break;
		}
		if (!s->has_points) {
			rc = lc_fail(diag, LC_EDATA, "%s/dataset.yaml: sample %zu: neither 'points' nor 'image'",
				     ds->dir, i);
			break;
		}
		if (s->n_points < min_points(ds)) {
			empty++;
			continue; /* no stripe (or spot): nothing to fit */
		}
		if ((rc = check_points_inside(ds, i, diag)) < 0)
			break;
		if (lc_solver_add_sample(solver, s) < 0)
			rc = lc_fail(diag, LC_EDATA, "%s/dataset.yaml: sample %zu: %s", ds->dir, i,
				     lc_solver_error(solver));
		else
			map[added++] = i;
	}
	if (rc == 0 && empty)
		LC_LOG(LC_LOG_INFO, "%s/dataset.yaml: %zu of %zu samples without %s, not used", ds->dir, empty,
		       ds->n_samples, ds->laser_kind == LC_LASER_POINT ? "a spot" : "stripe points");
	lc_stripe_detector_free(det);
	return rc;
}

/* Samples with a stripe to fit (what the solver was given). */
static size_t count_stripes(const lc_dataset *ds)
{
	size_t n = 0;
	for (size_t i = 0; i < ds->n_samples; i++)
		n += ds->samples[i].has_points && ds->samples[i].n_points >= min_points(ds);
	return n;
}

int lc_solve_dataset(lc_dataset *ds, const lc_solver_options *opt_in, int redetect, lc_solution *sol,
		     lc_diag *diag)
{
	lc_solver_options opt = *opt_in;
	opt.image_width = ds->image_width;
	opt.image_height = ds->image_height;
	opt.laser = ds->laser_kind;  /* the dataset says what the samples saw */
	memset(sol, 0, sizeof *sol);
	lc_solver *solver = lc_solver_create(&opt);
	size_t *map = malloc((ds->n_samples ? ds->n_samples : 1) * sizeof *map);
	if (!solver || !map) {
		lc_solver_free(solver);
		free(map);
		return lc_fail(diag, LC_ENOMEM, "out of memory");
	}
	int rc = add_samples(solver, ds, redetect, map, diag);
	if (rc == 0 && !count_stripes(ds))
		rc = lc_fail(diag, LC_EDATA,
			     "%s/dataset.yaml: none of the %zu samples has a %s (no %s, and none found in "
			     "the images; a 'background' equal to its 'image' cancels it)",
			     ds->dir, ds->n_samples, ds->laser_kind == LC_LASER_POINT ? "spot" : "stripe",
			     ds->laser_kind == LC_LASER_POINT ? "spot" : "points");
	if (rc == 0) {
		rc = lc_solver_solve(solver, sol);
		/* the samples left out by their index in dataset.yaml, with the image */
		size_t shown = sol->n_rejected < LC_MAX_REJECTED ? sol->n_rejected : LC_MAX_REJECTED;
		for (size_t k = 0; k < shown; k++) {
			lc_rejected_sample *r = &sol->rejected[k];
			if (r->sample < 0)
				continue;
			size_t i = map[r->sample];
			r->sample = (int)i;
			snprintf(r->image, sizeof r->image, "%s", ds->samples[i].image ? ds->samples[i].image : "");
		}
		if (rc < 0)
			lc_fail(diag, rc, "%s", lc_solver_error(solver));
		else if (!sol->converged)
			rc = lc_fail(diag, LC_ENOCONV, "the refinement did not converge");
	}
	free(map);
	lc_solver_free(solver);
	return rc;
}

int lc_cell_backproject(const lc_cell *c, int p, double u, double v, double X[3])
{
	double xu[2], ray_c[3], ray[3], n[3], d;
	lc_camera_undistort(&c->camera, u, v, xu);
	ray_c[0] = xu[0];
	ray_c[1] = xu[1];
	ray_c[2] = 1;
	lc_mat3_apply(c->camera_in_base.R, ray_c, ray);
	if (lc_plane_from_a(c->plane_a[p], n, &d) < 0)
		return -1;
	const double *o = c->camera_in_base.t;
	double den = n[0] * ray[0] + n[1] * ray[1] + n[2] * ray[2];
	if (fabs(den) < 1e-12)
		return -1;
	double s = (d - (n[0] * o[0] + n[1] * o[1] + n[2] * o[2])) / den;
	if (!(s > 0))
		return -1;
	for (int i = 0; i < 3; i++)
		X[i] = o[i] + s * ray[i];
	return 0;
}

int lc_positioning_error(const lc_cell *est, const lc_cell *truth, int plane, double *mean_mm,
			 double *max_mm)
{
	double sum = 0, worst = 0;
	int n = 0;
	if (plane < 0 || plane >= truth->n_planes || plane >= est->n_planes)
		return LC_EINVAL;
	for (int k = 0; k < LC_POSITIONING_PIXELS; k++) {
		double u, v, a[3], b[3];
		lc_positioning_pixel(truth->camera.width, truth->camera.height, k, &u, &v);
		if (lc_cell_backproject(truth, plane, u, v, b) < 0 || lc_cell_backproject(est, plane, u, v, a) < 0)
			continue;
		double e = sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) +
				(a[2] - b[2]) * (a[2] - b[2]));
		sum += e;
		if (e > worst)
			worst = e;
		n++;
	}
	if (n == 0)
		return LC_EDEGENERATE;
	*mean_mm = sum / n;
	if (max_mm)
		*max_mm = worst;
	return 0;
}
