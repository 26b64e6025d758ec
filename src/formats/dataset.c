/* Dataset directory, version 1: DIR/dataset.yaml plus images (contract: doc/formats.md). */
#include "lasercal/dataset.h"

#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include "lasercal/fs.h"
#include "lasercal/image.h"
#include "lasercal/infile.h"
#include "lasercal/log.h"
#include "lasercal/model.h"
#include "lasercal/yaml_util.h"

#define DATASET_FILE "dataset.yaml"

/* ---------------------------------------------------------------- writer */

/* Each item is formatted in memory and appended with one write(), then
 * fsync'ed: a crash between appends leaves whole items only; a failed or
 * short write (disk full) is cut back to the last whole item. */
struct lc_dataset_writer {
	int fd;
	char *path;     /* DIR/dataset.yaml, for messages */
	size_t n;       /* samples appended */
	off_t size;     /* bytes of whole items: the file is valid up to here */
	int failed;     /* a write failed and could not be cut back */
};

static double det3(const double R[9])
{
	return R[0] * (R[4] * R[8] - R[5] * R[7]) - R[1] * (R[3] * R[8] - R[5] * R[6]) +
	       R[2] * (R[3] * R[7] - R[4] * R[6]);
}

static void fsync_dir(const char *dir)
{
	int fd = open(dir, O_RDONLY | O_DIRECTORY | O_CLOEXEC);
	if (fd < 0 || fsync(fd) != 0)
		LC_LOG(LC_LOG_WARN, "%s: fsync of the directory failed: %s", dir, strerror(errno));
	if (fd >= 0)
		close(fd);
}

/* Append buf[0..len) (one item) with one write() and fsync it; on failure
 * truncate back to the last whole item so the file stays loadable. */
static int writer_put(lc_dataset_writer *w, const char *buf, size_t len, lc_diag *diag)
{
	size_t done = 0;
	while (done < len) {
		ssize_t k = write(w->fd, buf + done, len - done);
		if (k < 0 && errno == EINTR)
			continue;
		if (k <= 0) {
			if (k == 0)
				errno = ENOSPC;
			break;
		}
		done += (size_t)k;
	}
	if (done == len && fsync(w->fd) == 0) {
		w->size += (off_t)len;
		return 0;
	}
	int e = errno ? errno : EIO;
	if (ftruncate(w->fd, w->size) != 0 || lseek(w->fd, w->size, SEEK_SET) < 0 || fsync(w->fd) != 0)
		w->failed = 1;
	return lc_fail(diag, LC_EIO, "%s: write failed: %s%s", w->path, strerror(e),
		       w->failed ? "" : " (cut back to the last whole sample)");
}

static int writer_new(const char *dir, lc_dataset_writer **out, lc_diag *diag)
{
	lc_dataset_writer *w = calloc(1, sizeof *w);
	if (!w || !(w->path = lc_path_join(dir, DATASET_FILE))) {
		free(w);
		return lc_fail(diag, LC_ENOMEM, "out of memory");
	}
	w->fd = -1;
	*out = w;
	return 0;
}

static void writer_free(lc_dataset_writer *w)
{
	if (w->fd >= 0)
		close(w->fd);
	free(w->path);
	free(w);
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
	/* mkdir -p: a run may record into a new tree (runs/2026-12-13/run-3) */
	LC_TRY(lc_mkdir_p(dir, 0755, diag));
	char *frames = lc_path_join(dir, "frames");
	if (!frames)
		return lc_fail(diag, LC_ENOMEM, "out of memory");
	int rc = lc_mkdir_p(frames, 0755, diag);
	free(frames);
	if (rc < 0)
		return rc;

	lc_dataset_writer *w;
	LC_TRY(writer_new(dir, &w, diag));
	/* An existing dataset.yaml in DIR is replaced: the run records afresh. */
	w->fd = open(w->path, O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
	if (w->fd < 0) {
		rc = lc_fail(diag, LC_EIO, "%s: cannot create: %s", w->path, strerror(errno));
		writer_free(w);
		return rc;
	}
	/* the new directory entries must survive a crash as much as the data */
	fsync_dir(dir);
	/* `samples:` last so that items can be appended as a block sequence and
	 * the file is valid YAML after every append. */
	char head[128];
	int hl = snprintf(head, sizeof head, "lasercal_dataset: 1\nlaser: line\nimage_size: [%d, %d]\nsamples:\n",
			  image_width, image_height);
	if ((rc = writer_put(w, head, (size_t)hl, diag)) < 0) {
		writer_free(w);
		return rc;
	}
	*out = w;
	return 0;
}

/* Start of the last item ("  - " at the start of a line, or a part of it
 * at the very end) in buf[0..len), or len when there is none. */
static size_t last_item(const char *buf, size_t len)
{
	for (size_t i = len; i-- > 0;)
		if ((i == 0 || buf[i - 1] == '\n') && memcmp(buf + i, "  - ", len - i < 4 ? len - i : 4) == 0)
			return i;
	return len;
}

int lc_dataset_writer_reopen(const char *dir, lc_dataset_writer **out, size_t *n_samples, lc_diag *diag)
{
	*out = NULL;
	*n_samples = 0;
	lc_dataset_writer *w;
	LC_TRY(writer_new(dir, &w, diag));
	int rc;
	unsigned char *buf = NULL;
	size_t len = 0;
	if ((rc = lc_yaml_read_file_limited(w->path, &lc_yaml_limits_dataset, &buf, &len, diag)) < 0)
		goto fail;
	/* A crash inside the write() of an item (a kill, a power cut) can leave
	 * it torn: a file that does not end in a newline, or that does not load
	 * because of its last item, loses that item (and only that one). */
	w->fd = open(w->path, O_RDWR | O_CLOEXEC);
	if (w->fd < 0) {
		rc = lc_fail(diag, LC_EIO, "%s: cannot open for appending: %s", w->path, strerror(errno));
		goto fail;
	}
	size_t keep = len && buf[len - 1] != '\n' ? last_item((const char *)buf, len) : len;
	for (int attempt = 0;; attempt++) {
		if (keep != len) {
			if (ftruncate(w->fd, (off_t)keep) != 0) {
				rc = lc_fail(diag, LC_EIO, "%s: cannot cut the torn last sample: %s", w->path,
					     strerror(errno));
				goto fail;
			}
			LC_LOG(LC_LOG_WARN, "%s: the last sample was torn by the crash (%zu bytes); cut", w->path,
			       len - keep);
			len = keep;
		}
		if (last_item((const char *)buf, len) == len)
			break; /* the header only: nothing recorded yet */
		lc_dataset ds;
		lc_diag why = { "" };
		if (lc_dataset_load(dir, &ds, &why) == 0) {
			*n_samples = ds.n_samples;
			lc_dataset_free(&ds);
			break;
		}
		if (attempt > 0) {
			rc = lc_fail(diag, LC_EDATA, "%s", why.msg);
			goto fail;
		}
		keep = last_item((const char *)buf, len);
	}
	w->size = (off_t)len;
	w->n = *n_samples;
	if (lseek(w->fd, w->size, SEEK_SET) < 0 || fsync(w->fd) != 0) {
		rc = lc_fail(diag, LC_EIO, "%s: %s", w->path, strerror(errno));
		goto fail;
	}
	free(buf);
	*out = w;
	return 0;
fail:
	free(buf);
	writer_free(w);
	return rc;
}

static int all_finite(const double *v, size_t n)
{
	for (size_t i = 0; i < n; i++)
		if (!isfinite(v[i]))
			return 0;
	return 1;
}

int lc_dataset_writer_append(lc_dataset_writer *w, const lc_sample *s, lc_diag *diag)
{
	if (!w || !s)
		return lc_fail(diag, LC_EINVAL, "dataset writer: no writer or sample");
	if (w->failed)
		return lc_fail(diag, LC_EIO, "%s: an earlier write failed", w->path);
	/* Refuse what the reader would reject, so a recorded dataset always loads. */
	if (!all_finite(s->hand.R, 9) || !all_finite(s->hand.t, 3) ||
	    (s->n_points && (!s->points || !all_finite(s->points, 2 * s->n_points))))
		return lc_fail(diag, LC_EINVAL, "%s: sample %zu: non-finite pose or points", w->path,
			       w->n);
	if (s->plane < 0 || s->plane >= LC_MAX_PLANES || s->group < 0 || s->direction < -1 ||
	    (s->direction == -1 && s->step != 0) || (s->direction >= 0 && s->step < 1))
		return lc_fail(diag, LC_EINVAL,
			       "%s: sample %zu: plane %d, group %d, direction %d, step %d break the conventions",
			       w->path, w->n, s->plane, s->group, s->direction, s->step);
	if (lc_rot_orthonormality_error(s->hand.R) > 1e-6 || det3(s->hand.R) < 0)
		return lc_fail(diag, LC_EINVAL, "%s: sample %zu: hand_R is not a rotation", w->path,
			       w->n);
	if (!s->has_points && !s->n_points && !s->image)
		return lc_fail(diag, LC_EINVAL, "%s: sample %zu: has neither points nor an image",
			       w->path, w->n);

	char *buf = NULL;
	size_t len = 0;
	FILE *f = open_memstream(&buf, &len);
	if (!f)
		return lc_fail(diag, LC_ENOMEM, "out of memory");
	fprintf(f, "  - plane: %d\n    group: %d\n    direction: %d\n    step: %d\n", s->plane,
		s->group, s->direction, s->step);
	fputs("    hand_R: ", f);
	lc_yaml_put_doubles(f, s->hand.R, 9);
	fputs("\n    hand_t: ", f);
	lc_yaml_put_doubles(f, s->hand.t, 3);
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
	if (s->point_sigma > 0) {
		char b[LC_YAML_NUM_MAX];
		fprintf(f, "    point_sigma: %s\n", lc_yaml_fmt_double(b, s->point_sigma));
	}
	int bad = ferror(f);
	if (fclose(f) != 0 || bad) {
		free(buf);
		return lc_fail(diag, LC_ENOMEM, "out of memory");
	}
	int rc = writer_put(w, buf, len, diag);
	free(buf);
	if (rc < 0)
		return rc;
	w->n++;
	return 0;
}

int lc_dataset_writer_close(lc_dataset_writer *w)
{
	if (!w)
		return 0;
	int rc = 0;
	if (close(w->fd) != 0 || w->failed) {
		LC_LOG(LC_LOG_ERR, "%s: closing the dataset failed%s", w->path,
		       w->failed ? ": it may end in a partial sample" : "");
		rc = LC_EIO;
	}
	w->fd = -1;
	writer_free(w);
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

/* libyaml needs ~100 ms to tokenise the points of a 210 x 600 dataset (5 MB
 * of 17-digit numbers), far over budget. So before parsing, each line of the
 * form `[- ]points: [[u, v], ...]` whose list is complete, well formed and
 * finite is parsed here with the same number syntax, and its list is replaced
 * in the buffer by the tag `!lcN` (entry N of this table). The rest of the
 * line stays, so line numbers and the document's structure are unchanged;
 * anything irregular is left to libyaml and the normal, fully reported path. */
typedef struct fast_points {
	double *uv; /* 2 * n; moved to the sample that uses it */
	size_t n;
} fast_points;

typedef struct fast_table {
	fast_points *e;
	size_t n, cap;
} fast_table;

#define FAST_TAG "!lc"

static void fast_free(fast_table *t)
{
	for (size_t i = 0; i < t->n; i++)
		free(t->e[i].uv);
	free(t->e);
	memset(t, 0, sizeof *t);
}

static const char *skip_sp(const char *p, const char *end)
{
	while (p < end && *p == ' ')
		p++;
	return p;
}

static const char *fast_number(const char *p, const char *end, double *out)
{
	const char *q = lc_yaml_scan_number(p, end, out);
	if (!q || !isfinite(*out) || (q < end && *q != ' ' && *q != ',' && *q != ']'))
		return NULL;
	return q;
}

/* Try the fast path on [p, eol): p just after "points:". Returns 1 and the
 * list's extent [*from, *to) when the line was taken over (entry t->n - 1),
 * 0 when it is left to libyaml, -1 out of memory. */
static int fast_line(fast_table *t, const char *p, const char *eol, const char **from,
		     const char **to)
{
	const char *start = skip_sp(p, eol), *q = start;
	if (q >= eol || *q != '[')
		return 0;
	/* a point takes at least 5 characters ("[u,v]"): an upper bound, trimmed
	 * below; counting the brackets first costs more than it saves */
	size_t cap = (size_t)(eol - start) / 5 + 1;
	double *uv = malloc(2 * cap * sizeof *uv);
	if (!uv)
		return -1;
	size_t n = 0;
	q = skip_sp(q + 1, eol);
	for (;;) {
		if (q >= eol || *q != '[' || n == cap)
			goto bail;
		q = skip_sp(q + 1, eol);
		if (!(q = fast_number(q, eol, &uv[2 * n])))
			goto bail;
		q = skip_sp(q, eol);
		if (q >= eol || *q != ',')
			goto bail;
		q = skip_sp(q + 1, eol);
		if (!(q = fast_number(q, eol, &uv[2 * n + 1])))
			goto bail;
		q = skip_sp(q, eol);
		if (q >= eol || *q != ']')
			goto bail;
		n++;
		q = skip_sp(q + 1, eol);
		if (q < eol && *q == ',') {
			q = skip_sp(q + 1, eol);
			continue;
		}
		if (q < eol && *q == ']')
			break;
		goto bail;
	}
	const char *after = q + 1;
	q = skip_sp(after, eol);
	/* only a comment (after a blank) or a CR may follow */
	if (q < eol && !(*q == '#' && q > after) && !(*q == '\r' && q + 1 == eol))
		goto bail;
	if (t->n == t->cap) {
		size_t ncap = t->cap ? 2 * t->cap : 256;
		fast_points *e = realloc(t->e, ncap * sizeof *e);
		if (!e) {
			free(uv);
			return -1;
		}
		t->e = e;
		t->cap = ncap;
	}
	double *trimmed = realloc(uv, 2 * n * sizeof *uv);
	t->e[t->n].uv = trimmed ? trimmed : uv;
	t->e[t->n].n = n;
	t->n++;
	*from = start;
	*to = after;
	return 1;
bail:
	free(uv);
	return 0;
}

/* Copy in[0..len) to out (len + 1 bytes; may be in itself), replacing the
 * lists taken over by their tags. Returns the new length or -1 out of memory. */
static long fast_prepass(fast_table *t, const char *in, size_t len, char *out)
{
	const char *end = in + len;
	char *w = out;
	for (const char *line = in; line < end;) {
		const char *eol = memchr(line, '\n', (size_t)(end - line));
		eol = eol ? eol + 1 : end; /* eol includes the newline */
		const char *p = skip_sp(line, eol), *from, *to;
		if (p + 1 < eol && p[0] == '-' && p[1] == ' ')
			p = skip_sp(p + 1, eol);
		int took = 0;
		if ((size_t)(eol - p) > 7 && memcmp(p, "points:", 7) == 0) {
			char tag[32];
			took = fast_line(t, p + 7, eol[-1] == '\n' ? eol - 1 : eol, &from, &to);
			if (took < 0)
				return -1;
			int tl = took ? snprintf(tag, sizeof tag, FAST_TAG "%zu", t->n - 1) : 0;
			if (took && tl <= to - from) {
				/* the list shrinks to its tag, so w never passes the read point */
				memmove(w, line, (size_t)(from - line));
				w += from - line;
				memcpy(w, tag, (size_t)tl);
				w += tl;
				memmove(w, to, (size_t)(eol - to));
				w += eol - to;
			} else if (took) {
				t->n--;
				free(t->e[t->n].uv);
				took = 0;
			}
		}
		if (!took) {
			memmove(w, line, (size_t)(eol - line));
			w += eol - line;
		}
		line = eol;
	}
	*w = 0;
	return (long)(w - out);
}

/* Map the file read-only: reading 5 MB into fresh heap memory costs ~20 ms of
 * page faults here, mapping the page cache ~3 ms. Falls back to reading
 * (empty files). A regular file within the dataset limit only (infile.h). */
static int map_file(const char *path, const char **buf, size_t *len, int *mapped, lc_diag *diag)
{
	*mapped = 0;
	int fd;
	size_t size;
	int rc = lc_infile_open(path, lc_yaml_limits_dataset.what, lc_yaml_limits_dataset.max_bytes, &fd,
				&size, diag);
	if (rc < 0)
		return rc == LC_EIO ? LC_EDATA : rc;
	if (size > 0) {
		void *p = mmap(NULL, size, PROT_READ, MAP_PRIVATE | MAP_POPULATE, fd, 0);
		if (p != MAP_FAILED) {
			close(fd);
			*buf = p;
			*len = size;
			*mapped = 1;
			return 0;
		}
	}
	close(fd);
	unsigned char *b;
	LC_TRY(lc_yaml_read_file_limited(path, &lc_yaml_limits_dataset, &b, len, diag));
	*buf = (const char *)b;
	return 0;
}

static void unmap_file(const char *buf, size_t len, int mapped)
{
	if (mapped)
		munmap((void *)buf, len);
	else
		free((void *)buf);
}

/* ---------------------------------------------------------------- checks */

typedef struct loader {
	lc_yaml_doc doc;
	const char *dir;
	fast_table fast;
	lc_diag *diag;
} loader;

static int req_key(loader *L, yaml_node_t *map, size_t i, const char *key, yaml_node_t **out)
{
	*out = lc_yaml_map_get(&L->doc, map, key);
	if (*out)
		return 0;
	return lc_yaml_fail(&L->doc, map, NULL, L->diag, "sample %zu: missing key '%s'", i, key);
}

static void key_ctx(char *buf, size_t size, size_t i, const char *key)
{
	snprintf(buf, size, "sample %zu: key '%s'", i, key);
}

static int load_int_key(loader *L, yaml_node_t *map, size_t i, const char *key, int *out)
{
	yaml_node_t *n;
	char ctx[96];
	LC_TRY(req_key(L, map, i, key, &n));
	key_ctx(ctx, sizeof ctx, i, key);
	return lc_yaml_get_int(&L->doc, n, ctx, out, L->diag);
}

/* Angle of Ra^T Rb, degrees. */
static double rot_angle_deg(const double Ra[9], const double Rb[9])
{
	double tr = 0;
	for (int k = 0; k < 9; k++)
		tr += Ra[k] * Rb[k];
	double c = (tr - 1) / 2;
	if (c > 1)
		c = 1;
	if (c < -1)
		c = -1;
	return acos(c) * 180.0 / M_PI;
}

static char *dup_str(const char *s)
{
	return s ? strdup(s) : NULL;
}

/* Optional file-name key (image, background): must name a readable regular file, relative to DIR. */
static int load_file_key(loader *L, yaml_node_t *map, size_t i, const char *key, char **out)
{
	yaml_node_t *n = lc_yaml_map_get(&L->doc, map, key);
	if (!n)
		return 0;
	char ctx[96];
	const char *name;
	key_ctx(ctx, sizeof ctx, i, key);
	LC_TRY(lc_yaml_get_string(&L->doc, n, ctx, &name, L->diag));
	/* relative to DIR (doc/formats.md), so that a dataset moves as a whole and
	 * every reader (--redetect, the report, --resume) finds the same file */
	if (name[0] == '/')
		return lc_yaml_fail(&L->doc, n, ctx, L->diag,
				    "'%.200s' is an absolute path; image paths are relative to the dataset directory",
				    name);
	char *full = lc_path_join(L->dir, name);
	if (!full)
		return lc_fail(L->diag, LC_ENOMEM, "out of memory");
	struct stat st;
	int rc = 0;
	if (stat(full, &st) != 0)
		rc = lc_yaml_fail(&L->doc, n, ctx, L->diag, "%s: %s", full, strerror(errno));
	else if (!S_ISREG(st.st_mode))
		rc = lc_yaml_fail(&L->doc, n, ctx, L->diag, "%s: not a regular file", full);
	else if (access(full, R_OK) != 0)
		rc = lc_yaml_fail(&L->doc, n, ctx, L->diag, "%s: %s", full, strerror(errno));
	free(full);
	if (rc < 0)
		return rc;
	if (!(*out = dup_str(name)))
		return lc_fail(L->diag, LC_ENOMEM, "out of memory");
	return 0;
}

static int load_points(loader *L, yaml_node_t *n, size_t i, lc_sample *s)
{
	char ctx[96];
	key_ctx(ctx, sizeof ctx, i, "points");
	s->has_points = 1;
	const char *tag = (const char *)n->tag;
	if (n->type == YAML_SCALAR_NODE && tag && strncmp(tag, FAST_TAG, strlen(FAST_TAG)) == 0) {
		int idx;
		const char *digits = tag + strlen(FAST_TAG);
		if (!lc_yaml_parse_int(digits, strlen(digits), &idx) || idx < 0 ||
		    (size_t)idx >= L->fast.n)
			return lc_yaml_fail(&L->doc, n, ctx, L->diag, "unexpected tag '%s'", tag);
		fast_points *e = &L->fast.e[idx];
		if (!e->uv)
			return lc_yaml_fail(&L->doc, n, ctx, L->diag, "tag '%s' used twice", tag);
		s->n_points = e->n;
		s->points = e->uv;
		e->uv = NULL;
		return 0;
	}
	if (n->type != YAML_SEQUENCE_NODE)
		return lc_yaml_fail(&L->doc, n, ctx, L->diag, "expected a list of [u, v] points, got %s",
				    lc_yaml_kind(n));
	size_t np = lc_yaml_seq_len(n);
	s->n_points = np;
	if (np == 0)
		return 0;
	if (!(s->points = malloc(2 * np * sizeof *s->points)))
		return lc_fail(L->diag, LC_ENOMEM, "out of memory");
	for (size_t k = 0; k < np; k++) {
		snprintf(ctx, sizeof ctx, "sample %zu: key 'points': point %zu", i, k);
		LC_TRY(lc_yaml_get_doubles(&L->doc, lc_yaml_seq_at(&L->doc, n, k), ctx, LC_YAML_FINITE,
					   &s->points[2 * k], 2, L->diag));
	}
	return 0;
}

static int load_sample(loader *L, yaml_node_t *map, size_t i, lc_sample *s)
{
	char ctx[96];
	yaml_node_t *n;
	snprintf(ctx, sizeof ctx, "sample %zu", i);
	LC_TRY(lc_yaml_check_map(&L->doc, map, ctx, L->diag));

	LC_TRY(load_int_key(L, map, i, "plane", &s->plane));
	LC_TRY(load_int_key(L, map, i, "group", &s->group));
	LC_TRY(load_int_key(L, map, i, "direction", &s->direction));
	LC_TRY(load_int_key(L, map, i, "step", &s->step));
	yaml_node_t *pn = lc_yaml_map_get(&L->doc, map, "plane");
	if (s->plane < 0 || s->plane >= LC_MAX_PLANES)
		return lc_yaml_fail(&L->doc, pn, NULL, L->diag,
				    "sample %zu: key 'plane': %d is out of range 0..%d", i, s->plane,
				    LC_MAX_PLANES - 1);
	if (s->group < 0)
		return lc_yaml_fail(&L->doc, lc_yaml_map_get(&L->doc, map, "group"), NULL, L->diag,
				    "sample %zu: key 'group': %d is negative", i, s->group);
	yaml_node_t *dn = lc_yaml_map_get(&L->doc, map, "direction");
	yaml_node_t *sn = lc_yaml_map_get(&L->doc, map, "step");
	if (s->direction < -1)
		return lc_yaml_fail(&L->doc, dn, NULL, L->diag,
				    "sample %zu: key 'direction': %d (must be -1 for the start pose, or >= 0)",
				    i, s->direction);
	if (s->direction == -1 && s->step != 0)
		return lc_yaml_fail(&L->doc, sn, NULL, L->diag,
				    "sample %zu: key 'step': %d, but the start pose (direction -1) has step 0",
				    i, s->step);
	if (s->direction >= 0 && s->step < 1)
		return lc_yaml_fail(&L->doc, sn, NULL, L->diag,
				    "sample %zu: key 'step': %d, but a sample along a direction has step >= 1",
				    i, s->step);

	LC_TRY(req_key(L, map, i, "hand_R", &n));
	key_ctx(ctx, sizeof ctx, i, "hand_R");
	LC_TRY(lc_yaml_get_doubles(&L->doc, n, ctx, LC_YAML_FINITE, s->hand.R, 9, L->diag));
	double orth = lc_rot_orthonormality_error(s->hand.R);
	if (orth > 1e-6)
		return lc_yaml_fail(&L->doc, n, ctx, L->diag,
				    "not a rotation: |R R^T - I| = %.3g (tolerance 1e-6)", orth);
	if (det3(s->hand.R) < 0)
		return lc_yaml_fail(&L->doc, n, ctx, L->diag,
				    "not a rotation: det = %.6f (a reflection)", det3(s->hand.R));

	LC_TRY(req_key(L, map, i, "hand_t", &n));
	key_ctx(ctx, sizeof ctx, i, "hand_t");
	LC_TRY(lc_yaml_get_doubles(&L->doc, n, ctx, LC_YAML_FINITE, s->hand.t, 3, L->diag));

	LC_TRY(load_file_key(L, map, i, "image", &s->image));
	LC_TRY(load_file_key(L, map, i, "background", &s->background));
	if ((n = lc_yaml_map_get(&L->doc, map, "points")))
		LC_TRY(load_points(L, n, i, s));
	if ((n = lc_yaml_map_get(&L->doc, map, "point_sigma"))) {  /* extension (doc/formats.md) */
		key_ctx(ctx, sizeof ctx, i, "point_sigma");
		LC_TRY(lc_yaml_get_double(&L->doc, n, ctx, LC_YAML_FINITE, &s->point_sigma, L->diag));
		if (!(s->point_sigma > 0))
			return lc_yaml_fail(&L->doc, n, ctx, L->diag, "%g px, must be > 0", s->point_sigma);
	}
	if (!s->has_points && !s->image)
		return lc_yaml_fail(&L->doc, map, NULL, L->diag,
				    "sample %zu: needs 'points' or 'image' (has neither)", i);
	return 0;
}

/* Groups: one hand rotation (0.5 deg) and one plane each, across the dataset. */
typedef struct group_ref {
	int group;
	size_t index;
} group_ref;

static int cmp_group_ref(const void *a, const void *b)
{
	const group_ref *x = a, *y = b;
	if (x->group != y->group)
		return x->group < y->group ? -1 : 1;
	return (x->index > y->index) - (x->index < y->index);
}

static int check_groups(loader *L, const lc_dataset *ds, yaml_node_t *samples)
{
	size_t n = ds->n_samples;
	group_ref *g = malloc(n * sizeof *g);
	if (!g)
		return lc_fail(L->diag, LC_ENOMEM, "out of memory");
	for (size_t i = 0; i < n; i++)
		g[i] = (group_ref){ ds->samples[i].group, i };
	qsort(g, n, sizeof *g, cmp_group_ref);
	int rc = 0;
	for (size_t a = 0, b; a < n && rc == 0; a = b) {
		const lc_sample *first = &ds->samples[g[a].index];
		yaml_node_t *fnode = lc_yaml_seq_at(&L->doc, samples, g[a].index);
		for (b = a + 1; b < n && g[b].group == g[a].group; b++) {
			size_t i = g[b].index;
			const lc_sample *s = &ds->samples[i];
			yaml_node_t *map = lc_yaml_seq_at(&L->doc, samples, i);
			if (s->plane != first->plane) {
				rc = lc_yaml_fail(&L->doc, lc_yaml_map_get(&L->doc, map, "group"), NULL,
						  L->diag,
						  "sample %zu: key 'group': group %d is on plane %d here but on plane %d at sample %zu (line %d); a group belongs to one plane",
						  i, s->group, s->plane, first->plane, g[a].index,
						  lc_yaml_line(fnode));
				break;
			}
			double ang = rot_angle_deg(first->hand.R, s->hand.R);
			if (ang > 0.5) {
				rc = lc_yaml_fail(&L->doc, lc_yaml_map_get(&L->doc, map, "hand_R"), NULL,
						  L->diag,
						  "sample %zu: key 'hand_R': rotation differs by %.3f deg from sample %zu (line %d) of the same group %d (tolerance 0.5 deg)",
						  i, ang, g[a].index, lc_yaml_line(fnode), s->group);
				break;
			}
		}
	}
	free(g);
	return rc;
}

static int load_header(loader *L, yaml_node_t *root, lc_dataset *ds, yaml_node_t **samples)
{
	lc_yaml_doc *d = &L->doc;
	if (!root || root->type != YAML_MAPPING_NODE)
		return lc_yaml_fail(d, root, NULL, L->diag,
				    "expected a mapping with 'lasercal_dataset: 1' at the top, got %s",
				    lc_yaml_kind(root));
	LC_TRY(lc_yaml_check_map(d, root, "top level", L->diag));

	int version;
	yaml_node_t *n = lc_yaml_map_get(d, root, "lasercal_dataset");
	if (!n)
		return lc_yaml_fail(d, root, NULL, L->diag,
				    "missing key 'lasercal_dataset' (not a lasercal dataset?)");
	LC_TRY(lc_yaml_get_int(d, n, "key 'lasercal_dataset'", &version, L->diag));
	if (version != 1)
		return lc_yaml_fail(d, n, "key 'lasercal_dataset'", L->diag,
				    "version %d is not supported (this reader knows version 1)", version);

	const char *laser;
	if (!(n = lc_yaml_map_get(d, root, "laser")))
		return lc_yaml_fail(d, root, NULL, L->diag, "missing key 'laser'");
	LC_TRY(lc_yaml_get_string(d, n, "key 'laser'", &laser, L->diag));
	if (strcmp(laser, "point") == 0)
		return lc_yaml_fail(d, n, "key 'laser'", L->diag,
				    "'point' is reserved and not supported; only 'line' is");
	if (strcmp(laser, "line") != 0)
		return lc_yaml_fail(d, n, "key 'laser'", L->diag, "'%.40s' is not supported; only 'line' is",
				    laser);
	snprintf(ds->laser, sizeof ds->laser, "%s", laser);

	if (!(n = lc_yaml_map_get(d, root, "image_size")))
		return lc_yaml_fail(d, root, NULL, L->diag, "missing key 'image_size'");
	if (n->type != YAML_SEQUENCE_NODE || lc_yaml_seq_len(n) != 2)
		return lc_yaml_fail(d, n, "key 'image_size'", L->diag,
				    "expected [width, height], got %s of %zu", lc_yaml_kind(n),
				    lc_yaml_seq_len(n));
	LC_TRY(lc_yaml_get_int(d, lc_yaml_seq_at(d, n, 0), "key 'image_size'[0]", &ds->image_width,
			       L->diag));
	LC_TRY(lc_yaml_get_int(d, lc_yaml_seq_at(d, n, 1), "key 'image_size'[1]", &ds->image_height,
			       L->diag));
	if (ds->image_width <= 0 || ds->image_height <= 0)
		return lc_yaml_fail(d, n, "key 'image_size'", L->diag, "%d x %d is not a positive size",
				    ds->image_width, ds->image_height);
	if (ds->image_width > LC_IMAGE_MAX_SIDE || ds->image_height > LC_IMAGE_MAX_SIDE ||
	    (long)ds->image_width * ds->image_height > LC_IMAGE_MAX_PIXELS)
		return lc_yaml_fail(d, n, "key 'image_size'", L->diag,
				    "%d x %d is over the limit (%d per side, %ld pixels)", ds->image_width,
				    ds->image_height, LC_IMAGE_MAX_SIDE, (long)LC_IMAGE_MAX_PIXELS);

	if (!(n = lc_yaml_map_get(d, root, "samples")))
		return lc_yaml_fail(d, root, NULL, L->diag, "missing key 'samples'");
	if (lc_yaml_is_null(n))
		return lc_yaml_fail(d, n, "key 'samples'", L->diag, "no samples");
	if (n->type != YAML_SEQUENCE_NODE)
		return lc_yaml_fail(d, n, "key 'samples'", L->diag, "expected a list of samples, got %s",
				    lc_yaml_kind(n));
	if (lc_yaml_seq_len(n) == 0)
		return lc_yaml_fail(d, n, "key 'samples'", L->diag, "no samples");
	*samples = n;
	return 0;
}

int lc_dataset_load(const char *dir, lc_dataset *ds, lc_diag *diag)
{
	memset(ds, 0, sizeof *ds);
	if (!dir || !*dir)
		return lc_fail(diag, LC_EDATA, "dataset: empty directory name");
	struct stat st;
	if (stat(dir, &st) != 0)
		return lc_fail(diag, LC_EDATA, "%s: cannot open the dataset directory: %s", dir,
			       strerror(errno));
	if (!S_ISDIR(st.st_mode))
		return lc_fail(diag, LC_EDATA, "%s: not a directory (a dataset is DIR/" DATASET_FILE ")",
			       dir);

	loader L = { .dir = dir, .diag = diag };
	char *path = lc_path_join(dir, DATASET_FILE), *text = NULL;
	const char *raw = NULL;
	size_t len = 0;
	int rc, mapped = 0;
	if (!path || !(ds->dir = strdup(dir))) {
		rc = lc_fail(diag, LC_ENOMEM, "out of memory");
		goto out;
	}
	if ((rc = map_file(path, &raw, &len, &mapped, diag)) < 0) {
		raw = NULL;
		goto out;
	}
	/* malloc'ed but mostly untouched: only the compacted text is written */
	long flen = (text = malloc(len + 1)) ? fast_prepass(&L.fast, raw, len, text) : -1;
	unmap_file(raw, len, mapped);
	raw = NULL;
	if (flen < 0) {
		rc = lc_fail(diag, LC_ENOMEM, "out of memory");
		goto out;
	}
	rc = lc_yaml_load_buffer_limited(&L.doc, path, (const unsigned char *)text, (size_t)flen,
					 &lc_yaml_limits_dataset, diag);
	free(text);
	text = NULL;
	if (rc < 0)
		goto out;

	yaml_node_t *samples = NULL;
	if ((rc = load_header(&L, lc_yaml_root(&L.doc), ds, &samples)) < 0)
		goto out;
	size_t n = lc_yaml_seq_len(samples);
	if (!(ds->samples = calloc(n, sizeof *ds->samples))) {
		rc = lc_fail(diag, LC_ENOMEM, "out of memory");
		goto out;
	}
	for (size_t i = 0; i < n; i++) {
		ds->n_samples = i + 1; /* so that lc_dataset_free frees a partial sample */
		if ((rc = load_sample(&L, lc_yaml_seq_at(&L.doc, samples, i), i, &ds->samples[i])) < 0)
			goto out;
	}
	rc = check_groups(&L, ds, samples);
out:
	free(text);
	free(path);
	fast_free(&L.fast);
	lc_yaml_doc_free(&L.doc);
	if (rc < 0)
		lc_dataset_free(ds);
	return rc;
}
