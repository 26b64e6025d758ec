/* Shared by the libFuzzer targets tests/fuzz/fuzz_<name>.c and by their replay
 * in `make test` (tests/unit/test_fuzz_replay.c).
 *
 * Each target file defines one harness
 *     static int fuzz_<name>(const uint8_t *data, size_t size, lc_diag *diag)
 * that feeds the bytes to a parser through its public API and returns what the
 * parser returned (>= 0 accepted, < 0 an lc_err), after checking what holds of
 * every accepted input (a violated invariant aborts: libFuzzer reports it as
 * a crash and the replay test dies). Then FUZZ_TARGET(name, err) makes the
 * libFuzzer entry point, unless FUZZ_REPLAY is defined, in which case the
 * replay test includes every target file and calls the harnesses itself.
 * `err` is the error the parser's contract promises for malformed input.
 *
 * A clean rejection is `err` (or LC_ENOMEM) with a message in diag; anything
 * else (another code, an empty message, a crash, a leak) is a bug. */
#ifndef LASERCAL_FUZZ_H
#define LASERCAL_FUZZ_H

#include <errno.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "lasercal/common.h"

/* NULL when rc is a clean outcome, else what is wrong with it. */
static inline const char *fuzz_unclean(int rc, int err, const lc_diag *diag)
{
	if (rc >= 0)
		return NULL;
	if (rc != err && rc != LC_ENOMEM)
		return "rejected with an error code the contract does not promise";
	if (!diag->msg[0])
		return "rejected without a message";
	return NULL;
}

/* Abort (a finding) when cond does not hold of an accepted input. */
#define FUZZ_ASSERT(cond)                                                                   \
	do {                                                                                \
		if (!(cond)) {                                                              \
			fprintf(stderr, "%s:%d: invariant violated: %s\n", __FILE__, __LINE__, \
				#cond);                                                     \
			abort();                                                            \
		}                                                                           \
	} while (0)

/* A private scratch directory for parsers that read files (made once per
 * process under $TMPDIR or /tmp, removed at exit with what it holds). */
static char fuzz_dir_path[256];
static void fuzz_dir_cleanup(void)
{
	char cmd[300];
	if (fuzz_dir_path[0] && snprintf(cmd, sizeof cmd, "rm -rf '%s'", fuzz_dir_path) < (int)sizeof cmd)
		(void)!system(cmd);
}
static inline const char *fuzz_dir(void)
{
	if (!fuzz_dir_path[0]) {
		const char *t = getenv("TMPDIR");
		snprintf(fuzz_dir_path, sizeof fuzz_dir_path, "%s/lasercal-fuzz-XXXXXX", t && *t ? t : "/tmp");
		if (!mkdtemp(fuzz_dir_path)) {
			perror("fuzz: mkdtemp");
			abort();
		}
		atexit(fuzz_dir_cleanup);
	}
	return fuzz_dir_path;
}

/* Write data to fuzz_dir()/name (replacing it); aborts on failure (not a finding
 * about the parser, but nothing could be tested). Returns the full path (static). */
static inline const char *fuzz_write_file(const char *name, const uint8_t *data, size_t size)
{
	static char path[512];
	snprintf(path, sizeof path, "%s/%s", fuzz_dir(), name);
	FILE *f = fopen(path, "wb");
	if (!f || (size && fwrite(data, 1, size, f) != size) || fclose(f) != 0) {
		fprintf(stderr, "fuzz: cannot write %s: %s\n", path, strerror(errno));
		abort();
	}
	return path;
}

#ifdef FUZZ_REPLAY
#define FUZZ_TARGET(name, err) enum { fuzz_err_##name = (err) };
#else
#define FUZZ_TARGET(name, err)                                                      \
	int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);               \
	int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)                \
	{                                                                           \
		lc_diag diag = { { 0 } };                                           \
		int rc = fuzz_##name(data, size, &diag);                            \
		const char *why = fuzz_unclean(rc, (err), &diag);                   \
		if (why) {                                                          \
			fprintf(stderr, "fuzz_" #name ": %s (rc %d: %s): '%s'\n", why, rc, \
				lc_strerror(rc), diag.msg);                         \
			abort();                                                    \
		}                                                                   \
		return 0;                                                           \
	}
#endif

#endif
