/* Helpers shared by the cmocka unit tests (tests/unit/test_*.c). Header-only:
 * every test binary is one .c file, so everything here is static inline (or a
 * macro) and costs nothing where unused. Include it after <cmocka.h>. */
#ifndef LASERCAL_TEST_UTIL_H
#define LASERCAL_TEST_UTIL_H

#include <fcntl.h>
#include <ftw.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

/* One cmocka test with a description and a state pointer, no setup/teardown. */
#define CASE(desc, fn, state) { desc, fn, NULL, NULL, state }

/* A seed that changes from run to run (wall clock and CPU clock): the default
 * of tests whose random cases differ every run. */
static inline uint64_t clock_seed(void)
{
	return (uint64_t)time(NULL) ^ ((uint64_t)clock() << 32);
}

/* The seed of a test's random cases: $LC_SEED (strtoull, any base) when set
 * and non-empty, else dflt (a fixed number, or clock_seed()). The caller
 * prints it. */
static inline uint64_t seed_from_env(uint64_t dflt)
{
	const char *s = getenv("LC_SEED");
	if (s && *s)
		return strtoull(s, NULL, 0);
	return dflt;
}

/* The seed of the dataset and result tests' random cases:
 * $LASERCAL_TEST_SEED (strtoull, any base) when set, else the time; printed
 * (print_message) with how to replay it. */
static inline uint64_t lasercal_test_seed(void)
{
	const char *s = getenv("LASERCAL_TEST_SEED");
	uint64_t seed = s ? strtoull(s, NULL, 0) : (uint64_t)time(NULL);
	print_message("seed %llu (set LASERCAL_TEST_SEED to replay)\n", (unsigned long long)seed);
	return seed;
}

/* nftw callback of rm_tree: remove one entry (children come first). */
static inline int rm_entry(const char *path, const struct stat *st, int flag, struct FTW *ftw)
{
	(void)st;
	(void)flag;
	(void)ftw;
	return remove(path);
}

/* A new empty directory $TMPDIR/lasercal-test-TAG-XXXXXX (/tmp without
 * TMPDIR); fails the test if it can't. Malloc'ed path; rm_tree frees it. */
static inline char *make_tmpdir(const char *tag)
{
	const char *base = getenv("TMPDIR");
	char tmpl[512];
	snprintf(tmpl, sizeof tmpl, "%s/lasercal-test-%s-XXXXXX", base && *base ? base : "/tmp", tag);
	char *d = mkdtemp(tmpl);
	assert_non_null(d);
	return strdup(d);
}

/* Remove dir and everything below it (symlinks not followed), then free the
 * path; dir is made writable first in case a test left it read-only. NULL is
 * a no-op. */
static inline void rm_tree(char *dir)
{
	if (dir) {
		chmod(dir, 0700);
		nftw(dir, rm_entry, 16, FTW_DEPTH | FTW_PHYS);
	}
	free(dir);
}

/* Write text to path (created or truncated); fails the test on any error. */
static inline void write_text(const char *path, const char *text)
{
	FILE *f = fopen(path, "wb");
	assert_non_null(f);
	fputs(text, f);
	assert_int_equal(fclose(f), 0);
}

/* 1-based line of the first "#<" marker in text, 0 if none. */
static inline int marker_line(const char *text)
{
	const char *m = strstr(text, "#<");
	if (!m)
		return 0;
	int line = 1;
	for (const char *p = text; p < m; p++)
		line += *p == '\n';
	return line;
}

/* max |a[i] - b[i]| over n values; INFINITY if any difference is NaN. */
static inline double max_abs_diff(const double *a, const double *b, int n)
{
	double m = 0;
	for (int i = 0; i < n; i++)
		m = fmax(m, isnan(a[i] - b[i]) ? INFINITY : fabs(a[i] - b[i]));
	return m;
}

/* Run a command's entry point (lc_cmd_detect, ...) with stdout and stderr
 * captured into files in dir, then into out and err (NUL-terminated,
 * truncated to their sizes). Its exit code. */
static inline int run_captured(int (*cmd)(int, char **), int argc, char **argv, const char *dir, char *out,
			       size_t outn, char *err, size_t errn)
{
	char po[512], pe[512];
	snprintf(po, sizeof po, "%s/stdout", dir);
	snprintf(pe, sizeof pe, "%s/stderr", dir);
	fflush(stdout);
	fflush(stderr);
	int so = dup(1), se = dup(2);
	int fo = open(po, O_WRONLY | O_CREAT | O_TRUNC, 0600), fe = open(pe, O_WRONLY | O_CREAT | O_TRUNC, 0600);
	dup2(fo, 1);
	dup2(fe, 2);
	int rc = cmd(argc, argv);
	fflush(stdout);
	fflush(stderr);
	dup2(so, 1);
	dup2(se, 2);
	close(so);
	close(se);
	close(fo);
	close(fe);
	char *bufs[2] = { out, err };
	size_t lens[2] = { outn, errn };
	const char *paths[2] = { po, pe };
	for (int i = 0; i < 2; i++) {
		FILE *f = fopen(paths[i], "r");
		size_t k = f ? fread(bufs[i], 1, lens[i] - 1, f) : 0;
		bufs[i][k] = 0;
		if (f)
			fclose(f);
	}
	return rc;
}

#endif
