/* The retention policy (config service: keep_runs, keep_mb; doc/service.md).
 * After each run the datasets under STATE/datasets/ (calibrations) and
 * STATE/verify/ (verify runs) the policy does not keep are removed, oldest
 * first, each removal logged with the space it freed. Kept whatever the
 * limits say: the datasets behind results/current.yaml and
 * results/current.yaml.prev, and the newest dataset of each kind (the run
 * that has just ended, which the log has just named). No run is in progress
 * while this runs: it is called on the main thread once the worker has been
 * joined, and a new run can only start from the main thread. */
#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <fts.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "lasercal/log.h"
#include "service/service_internal.h"

#define MAX_ENTRIES 100000 /* what one pass looks at, at most */
#define STAMP_LEN 16       /* lc_utc_stamp: YYYYMMDDTHHMMSSZ */

enum { KIND_CALIBRATE, KIND_VERIFY, N_KINDS };
static const char *const kind_dirs[N_KINDS] = { "datasets", "verify" };

typedef struct entry {
	char name[256];
	int kind;
	double bytes;      /* on disk */
	const char *keep;  /* why it is kept whatever the limits say, or NULL */
	const char *drop;  /* why it is removed, or NULL */
} entry;

typedef struct entries {
	entry *v;
	size_t n, cap;
} entries;

/* Bytes on disk under path, not following symlinks nor leaving the filesystem. */
static double disk_usage(const char *path)
{
	char *argv[] = { (char *)path, NULL };
	FTS *f = fts_open(argv, FTS_PHYSICAL | FTS_XDEV | FTS_NOCHDIR, NULL);
	if (!f)
		return 0;
	double bytes = 0;
	for (FTSENT *e; (e = fts_read(f));)
		if (e->fts_info != FTS_DP && e->fts_statp)
			bytes += (double)e->fts_statp->st_blocks * 512;
	fts_close(f);
	return bytes;
}

/* rm -r path, without following symlinks; 0, or -1 with errno. */
static int remove_tree(const char *path)
{
	char *argv[] = { (char *)path, NULL };
	FTS *f = fts_open(argv, FTS_PHYSICAL | FTS_XDEV | FTS_NOCHDIR, NULL);
	if (!f)
		return -1;
	int rc = 0, err = 0;
	for (FTSENT *e; (e = fts_read(f));) {
		int r = 0;
		switch (e->fts_info) {
		case FTS_D: continue;                      /* pre-order: its contents come first */
		case FTS_DP: r = rmdir(e->fts_accpath); break;
		case FTS_DNR: case FTS_ERR: case FTS_NS: r = -1; errno = e->fts_errno; break;
		default: r = unlink(e->fts_accpath); break; /* files, symlinks, sockets... */
		}
		if (r < 0 && !rc) {
			rc = -1;
			err = errno;
		}
	}
	fts_close(f);
	errno = err;
	return rc;
}

static int list_kind(svc *s, int kind, entries *es)
{
	char dir[1100];
	snprintf(dir, sizeof dir, "%s/%s", s->state_dir, kind_dirs[kind]);
	DIR *d = opendir(dir);
	if (!d)
		return errno == ENOENT ? 0 : -1;
	for (struct dirent *de; (de = readdir(d)) && es->n < MAX_ENTRIES;) {
		struct stat st;
		if (de->d_name[0] == '.' || strlen(de->d_name) >= sizeof es->v[0].name ||
		    fstatat(dirfd(d), de->d_name, &st, AT_SYMLINK_NOFOLLOW) < 0 || !S_ISDIR(st.st_mode))
			continue;
		if (es->n == es->cap) {
			size_t cap = es->cap ? es->cap * 2 : 64;
			entry *v = realloc(es->v, cap * sizeof *v);
			if (!v)
				break;
			es->v = v;
			es->cap = cap;
		}
		entry *e = &es->v[es->n++];
		memset(e, 0, sizeof *e);
		snprintf(e->name, sizeof e->name, "%s", de->d_name);
		e->kind = kind;
		char path[1400];
		snprintf(path, sizeof path, "%s/%s", dir, e->name);
		e->bytes = disk_usage(path);
	}
	closedir(d);
	return 0;
}

/* Oldest first: the names are UTC stamps, "-N" added within one second. */
static int by_age(const void *a, const void *b)
{
	const entry *x = a, *y = b;
	int c = strverscmp(x->name, y->name);
	return c ? c : x->kind - y->kind;
}

/* results/LINK -> <stem>.yaml: the stem ("" without the link). */
static void result_stem(svc *s, const char *link, char *stem, size_t len)
{
	char path[1100], target[512];
	snprintf(path, sizeof path, "%s/%s", s->results_dir, link);
	ssize_t n = readlink(path, target, sizeof target - 1);
	stem[0] = 0;
	if (n <= 0)
		return;
	target[n] = 0;
	const char *base = strrchr(target, '/');
	base = base ? base + 1 : target;
	size_t l = strlen(base);
	if (l > 5 && !strcmp(base + l - 5, ".yaml"))
		l -= 5;
	snprintf(stem, len, "%.*s", (int)l, base);
}

/* Keep the calibration dataset behind results/LINK: named by <stem>.dataset
 * (svc_link_dataset), or, for a result written before those links, the
 * datasets of the same second and the first one after (a run creates its
 * dataset just after choosing its result's name). */
static void keep_behind(svc *s, entries *es, const char *link, const char *why)
{
	char stem[512], path[1200], target[512];
	result_stem(s, link, stem, sizeof stem);
	if (!stem[0])
		return;
	snprintf(path, sizeof path, "%s/%s.dataset", s->results_dir, stem);
	ssize_t n = readlink(path, target, sizeof target - 1);
	const char *ds = NULL;
	if (n > 0) {
		target[n] = 0;
		ds = strrchr(target, '/');
		ds = ds ? ds + 1 : target;
	}
	int after = 0;
	for (size_t i = 0; i < es->n; i++) {
		entry *e = &es->v[i];
		if (e->kind != KIND_CALIBRATE)
			continue;
		if (ds ? !strcmp(e->name, ds)
		       : (!strncmp(e->name, stem, STAMP_LEN) || (!after && strverscmp(e->name, stem) >= 0)))
			e->keep = why;
		if (!ds && strverscmp(e->name, stem) >= 0)
			after = 1;
	}
}

/* results/<stem>.dataset links whose dataset is gone. */
static void drop_dangling_links(svc *s)
{
	DIR *d = opendir(s->results_dir);
	if (!d)
		return;
	for (struct dirent *de; (de = readdir(d));) {
		size_t l = strlen(de->d_name);
		struct stat st;
		if (l > 8 && !strcmp(de->d_name + l - 8, ".dataset") &&
		    fstatat(dirfd(d), de->d_name, &st, 0) < 0 && errno == ENOENT)
			unlinkat(dirfd(d), de->d_name, 0);
	}
	closedir(d);
}

void svc_apply_retention(svc *s)
{
	const lc_service_config *pol = &s->cfg->service;
	if (pol->keep_runs <= 0 && !(pol->keep_mb > 0))
		return;
	entries es = { 0 };
	for (int k = 0; k < N_KINDS; k++)
		if (list_kind(s, k, &es) < 0)
			LC_LOG(LC_LOG_WARN, "retention: cannot list %s/%s: %s", s->state_dir, kind_dirs[k], strerror(errno));
	qsort(es.v, es.n, sizeof *es.v, by_age);

	keep_behind(s, &es, "current.yaml", "behind results/current.yaml");
	keep_behind(s, &es, "current.yaml.prev", "behind results/current.yaml.prev");
	int newer[N_KINDS] = { 0 };
	for (size_t i = es.n; i-- > 0;) {
		entry *e = &es.v[i];
		if (newer[e->kind]++ == 0 && !e->keep)
			e->keep = "the newest";
		else if (pol->keep_runs > 0 && newer[e->kind] > pol->keep_runs && !e->keep)
			e->drop = e->kind == KIND_CALIBRATE ? "older than the newest service.keep_runs calibration runs"
							    : "older than the newest service.keep_runs verify runs";
	}
	double total = 0;
	for (size_t i = 0; i < es.n; i++)
		if (!es.v[i].drop)
			total += es.v[i].bytes;
	double budget = pol->keep_mb * 1e6;
	for (size_t i = 0; i < es.n && pol->keep_mb > 0 && total > budget; i++) {
		entry *e = &es.v[i];
		if (!e->keep && !e->drop) {
			e->drop = "over the service.keep_mb budget";
			total -= e->bytes;
		}
	}

	int removed = 0, kept = 0;
	double freed = 0;
	for (size_t i = 0; i < es.n; i++) {
		entry *e = &es.v[i];
		char path[1400];
		snprintf(path, sizeof path, "%s/%s/%s", s->state_dir, kind_dirs[e->kind], e->name);
		if (!e->drop) {
			kept++;
			continue;
		}
		if (remove_tree(path) < 0) {
			LC_LOG(LC_LOG_WARN, "retention: cannot remove %s: %s", path, strerror(errno));
			kept++;
			total += e->bytes;
			continue;
		}
		removed++;
		freed += e->bytes;
		LC_LOG(LC_LOG_INFO, "retention: removed %s (%.1f MB): %s", path, e->bytes / 1e6, e->drop);
	}
	if (removed) {
		drop_dangling_links(s);
		LC_LOG(LC_LOG_INFO, "retention: removed %d dataset%s, freed %.1f MB; %d kept (%.1f MB; service.keep_runs "
		       "%d, keep_mb %g)", removed, removed == 1 ? "" : "s", freed / 1e6, kept, total / 1e6, pol->keep_runs,
		       pol->keep_mb);
	}
	if (pol->keep_mb > 0 && total > budget)
		LC_LOG(LC_LOG_WARN, "retention: the datasets kept take %.1f MB, over service.keep_mb %g: the ones behind "
		       "the current and previous result and the newest are never removed", total / 1e6, pol->keep_mb);
	free(es.v);
}
