/* Dataset directory, version 1: DIR/dataset.yaml plus images (DESIGN.md contract). */
#include "lasercal/dataset.h"

#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "lasercal/log.h"
#include "lasercal/yaml_util.h"

#define DATASET_FILE "dataset.yaml"

/* ---------------------------------------------------------------- writer */

struct lc_dataset_writer {
	FILE *f;
	char *path;     /* DIR/dataset.yaml, for messages */
	size_t n;       /* samples appended */
	int failed;     /* a write failed: the file may end in a partial item */
};

static char *path_join(const char *dir, const char *name)
{
	size_t a = strlen(dir), b = strlen(name);
	char *p = malloc(a + b + 2);
	if (!p)
		return NULL;
	memcpy(p, dir, a);
	p[a] = '/';
	memcpy(p + a + 1, name, b + 1);
	return p;
}

static int mkdir_one(const char *path, lc_diag *diag)
{
	if (mkdir(path, 0755) == 0)
		return 0;
	struct stat st;
	if (errno == EEXIST && stat(path, &st) == 0 && S_ISDIR(st.st_mode))
		return 0;
	return lc_fail(diag, LC_EIO, "%s: cannot create directory: %s", path, strerror(errno));
}

/* fflush + fsync: what has been appended survives a crash of the run. */
static int writer_sync(lc_dataset_writer *w, lc_diag *diag)
{
	if (ferror(w->f) || fflush(w->f) != 0 || fsync(fileno(w->f)) != 0) {
		w->failed = 1;
		return lc_fail(diag, LC_EIO, "%s: write failed: %s", w->path,
			       strerror(errno ? errno : EIO));
	}
	return 0;
}

int lc_dataset_writer_open(const char *dir, int image_width, int image_height,
			   lc_dataset_writer **out, lc_diag *diag)
{
	*out = NULL;
	if (!dir || !*dir)
		return lc_fail(diag, LC_EINVAL, "dataset writer: empty directory name");
	if (image_width <= 0 || image_height <= 0)
		return lc_fail(diag, LC_EINVAL, "dataset writer: image size %dx%d is not positive",
			       image_width, image_height);
	LC_TRY(mkdir_one(dir, diag));
	char *frames = path_join(dir, "frames");
	if (!frames)
		return lc_fail(diag, LC_ENOMEM, "out of memory");
	int rc = mkdir_one(frames, diag);
	free(frames);
	if (rc < 0)
		return rc;

	lc_dataset_writer *w = calloc(1, sizeof *w);
	if (!w || !(w->path = path_join(dir, DATASET_FILE))) {
		free(w);
		return lc_fail(diag, LC_ENOMEM, "out of memory");
	}
	/* An existing dataset.yaml in DIR is replaced: the run records afresh. */
	w->f = fopen(w->path, "w");
	if (!w->f) {
		rc = lc_fail(diag, LC_EIO, "%s: cannot create: %s", w->path, strerror(errno));
		free(w->path);
		free(w);
		return rc;
	}
	/* `samples:` last so that items can be appended as a block sequence and
	 * the file is valid YAML after every append. */
	fprintf(w->f, "lasercal_dataset: 1\nlaser: line\nimage_size: [%d, %d]\nsamples:\n",
		image_width, image_height);
	rc = writer_sync(w, diag);
	if (rc < 0) {
		fclose(w->f);
		free(w->path);
		free(w);
		return rc;
	}
	*out = w;
	return 0;
}

static int all_finite(const double *v, size_t n)
{
	for (size_t i = 0; i < n; i++)
		if (!isfinite(v[i]))
			return 0;
	return 1;
}

int lc_dataset_writer_append(lc_dataset_writer *w, const lc_dataset_sample *s, lc_diag *diag)
{
	if (!w || !s)
		return lc_fail(diag, LC_EINVAL, "dataset writer: no writer or sample");
	if (w->failed)
		return lc_fail(diag, LC_EIO, "%s: an earlier write failed", w->path);
	/* Refuse what the reader would reject, so a recorded dataset always loads. */
	if (!all_finite(s->hand_R, 9) || !all_finite(s->hand_t, 3) ||
	    (s->n_points && (!s->points || !all_finite(s->points, 2 * s->n_points))))
		return lc_fail(diag, LC_EINVAL, "%s: sample %zu: non-finite pose or points", w->path,
			       w->n);
	if (s->plane < 0 || s->direction < -1)
		return lc_fail(diag, LC_EINVAL, "%s: sample %zu: bad plane %d or direction %d",
			       w->path, w->n, s->plane, s->direction);

	FILE *f = w->f;
	fprintf(f, "  - plane: %d\n    group: %d\n    direction: %d\n    step: %d\n", s->plane,
		s->group, s->direction, s->step);
	fputs("    hand_R: ", f);
	lc_yaml_put_doubles(f, s->hand_R, 9);
	fputs("\n    hand_t: ", f);
	lc_yaml_put_doubles(f, s->hand_t, 3);
	fputc('\n', f);
	if (s->image) {
		fputs("    image: ", f);
		lc_yaml_put_string(f, s->image);
		fputc('\n', f);
	}
	if (s->background) {
		fputs("    background: ", f);
		lc_yaml_put_string(f, s->background);
		fputc('\n', f);
	}
	if (s->has_points || s->n_points) {
		char u[LC_YAML_NUM_MAX], v[LC_YAML_NUM_MAX];
		fputs("    points: [", f);
		for (size_t i = 0; i < s->n_points; i++)
			fprintf(f, "%s[%s, %s]", i ? ", " : "", lc_yaml_fmt_double(u, s->points[2 * i]),
				lc_yaml_fmt_double(v, s->points[2 * i + 1]));
		fputs("]\n", f);
	}
	LC_TRY(writer_sync(w, diag));
	w->n++;
	return 0;
}

int lc_dataset_writer_close(lc_dataset_writer *w)
{
	if (!w)
		return 0;
	int rc = 0;
	if (fclose(w->f) != 0 || w->failed) {
		LC_LOG(LC_LOG_ERR, "%s: closing the dataset failed: %s", w->path, strerror(errno));
		rc = LC_EIO;
	}
	free(w->path);
	free(w);
	return rc;
}

/* ---------------------------------------------------------------- reader */

void lc_dataset_free(lc_dataset *ds)
{
	if (!ds)
		return;
	for (size_t i = 0; i < ds->n_samples; i++) {
		free(ds->samples[i].image);
		free(ds->samples[i].background);
		free(ds->samples[i].points);
	}
	free(ds->samples);
	free(ds->dir);
	memset(ds, 0, sizeof *ds);
}

int lc_dataset_load(const char *dir, lc_dataset *ds, lc_diag *diag)
{
	memset(ds, 0, sizeof *ds);
	return lc_fail(diag, LC_EINTERNAL, "%s: the dataset reader is not implemented yet", dir);
}
