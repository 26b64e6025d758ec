/* The fuzz targets' inputs with the normal build: every file of
 * tests/fuzz/corpus/<name>/ (the seeds) and tests/fuzz/regressions/<name>/
 * (each input a fuzzer once crashed on, kept after the fix) goes through the
 * same harness as in tests/fuzz/fuzz_<name>.c and must end cleanly: accepted
 * with the harness's invariants holding, or rejected with the error the
 * parser's contract promises and a message. Run from the source tree (or set
 * LC_SOURCE_DIR). */
#include <dirent.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>

#include <cmocka.h>

#define FUZZ_REPLAY 1
#include "../fuzz/fuzz_config.c"
#include "../fuzz/fuzz_dataset.c"
#include "../fuzz/fuzz_image.c"
#include "../fuzz/fuzz_link.c"
#include "../fuzz/fuzz_result.c"
#include "../fuzz/fuzz_service.c"
#include "../fuzz/fuzz_spot.c"
#include "../fuzz/fuzz_stripe.c"

#include "test_util.h"

typedef struct target {
	const char *name;
	int (*run)(const uint8_t *data, size_t size, lc_diag *diag);
	int err;
} target;

#define T(n) { #n, fuzz_##n, fuzz_err_##n }
static const target targets[] = { T(config), T(dataset), T(image), T(link), T(result), T(service), T(spot), T(stripe) };

static const char *source_dir(void)
{
	const char *s = getenv("LC_SOURCE_DIR");
	return s && *s ? s : ".";
}

static uint8_t *slurp(const char *path, size_t *len)
{
	FILE *f = fopen(path, "rb");
	assert_non_null(f);
	size_t cap = 4096, n = 0;
	uint8_t *b = malloc(cap);
	assert_non_null(b);
	size_t got;
	while ((got = fread(b + n, 1, cap - n, f)) > 0) {
		n += got;
		if (n == cap) {
			b = realloc(b, cap *= 2);
			assert_non_null(b);
		}
	}
	fclose(f);
	*len = n;
	return b;
}

/* Replays every file of DIR; returns how many there were (0 if no DIR). */
static int replay_dir(const target *t, const char *kind)
{
	char dir[1024];
	snprintf(dir, sizeof dir, "%s/tests/fuzz/%s/%s", source_dir(), kind, t->name);
	DIR *d = opendir(dir);
	if (!d)
		return 0;
	int count = 0;
	struct dirent *e;
	while ((e = readdir(d))) {
		if (e->d_name[0] == '.')
			continue;
		char path[1400];
		snprintf(path, sizeof path, "%s/%s", dir, e->d_name);
		size_t len;
		uint8_t *data = slurp(path, &len);
		lc_diag diag = { { 0 } };
		fprintf(stderr, "%s: ", path); /* before the run: an abort names the input */
		int rc = t->run(data, len, &diag);
		const char *why = fuzz_unclean(rc, t->err, &diag);
		fprintf(stderr, "rc %d%s%s\n", rc, diag.msg[0] ? ": " : "", diag.msg);
		if (why)
			fail_msg("%s: %s (rc %d, '%s')", path, why, rc, diag.msg);
		free(data);
		count++;
	}
	closedir(d);
	return count;
}

static void test_seeds(void **state)
{
	const target *t = *state;
	int n = replay_dir(t, "corpus");
	print_message("%s: %d seed inputs\n", t->name, n);
	assert_true(n >= 2); /* a target without seeds starts blind */
}

static void test_regressions(void **state)
{
	const target *t = *state;
	print_message("%s: %d regression inputs\n", t->name, replay_dir(t, "regressions"));
}

/* Every tests/fuzz/fuzz_<name>.c is replayed here. */
static void test_all_targets_listed(void **state)
{
	(void)state;
	char dir[1024];
	snprintf(dir, sizeof dir, "%s/tests/fuzz", source_dir());
	DIR *d = opendir(dir);
	if (!d)
		fail_msg("%s: %s (run from the source tree or set LC_SOURCE_DIR)", dir, strerror(errno));
	struct dirent *e;
	int seen = 0;
	while ((e = readdir(d))) {
		size_t l = strlen(e->d_name);
		if (strncmp(e->d_name, "fuzz_", 5) || l < 8 || strcmp(e->d_name + l - 2, ".c"))
			continue;
		int found = 0;
		for (size_t i = 0; i < sizeof targets / sizeof *targets; i++)
			found |= strlen(targets[i].name) == l - 7 &&
				 !strncmp(e->d_name + 5, targets[i].name, l - 7);
		if (!found)
			fail_msg("%s/%s is not replayed by this test", dir, e->d_name);
		seen++;
	}
	closedir(d);
	assert_int_equal(seen, sizeof targets / sizeof *targets);
}

int main(void)
{
	enum { N = sizeof targets / sizeof *targets };
	struct CMUnitTest tests[2 * N + 1];
	static char desc[2 * N][64];
	tests[0] = (struct CMUnitTest)CASE("every fuzz target is replayed", test_all_targets_listed, NULL);
	for (int i = 0; i < N; i++) {
		snprintf(desc[2 * i], sizeof desc[0], "%s: seed corpus", targets[i].name);
		snprintf(desc[2 * i + 1], sizeof desc[0], "%s: regression inputs", targets[i].name);
		tests[1 + 2 * i] = (struct CMUnitTest)CASE(desc[2 * i], test_seeds, (void *)&targets[i]);
		tests[2 + 2 * i] = (struct CMUnitTest)CASE(desc[2 * i + 1], test_regressions, (void *)&targets[i]);
	}
	return _cmocka_run_group_tests("fuzz_replay", tests, 2 * N + 1, NULL, NULL);
}
