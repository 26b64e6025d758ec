/* Bounded input (issue 14): the YAML composer (src/formats/yaml_load.c)
 * builds the same document as libyaml's own loader for every file we ship
 * and write, and refuses, naming FILE:LINE, nesting over the limit (also
 * behind a quote in a plain scalar), too many nodes, too many bytes, a second
 * document and aliases; the input-file helper (src/formats/infile.c) refuses
 * FIFOs, devices, directories and files over the limit without blocking;
 * the output check refuses a directory as the result; the dataset reader
 * refuses an image_size over the image caps and absolute image paths. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <cmocka.h>

#include <fcntl.h>
#include <sys/stat.h>

#include "lasercal/dataset.h"
#include "lasercal/image.h"
#include "lasercal/infile.h"
#include "lasercal/yaml_util.h"
#include "test_util.h"

/* ------------------------------------------------------------ helpers */

static char *read_all(const char *path, size_t *len)
{
	FILE *f = fopen(path, "rb");
	assert_non_null(f);
	fseek(f, 0, SEEK_END);
	long n = ftell(f);
	rewind(f);
	char *b = malloc((size_t)n + 1);
	assert_non_null(b);
	assert_int_equal(fread(b, 1, (size_t)n, f), (size_t)n);
	b[n] = 0;
	fclose(f);
	*len = (size_t)n;
	return b;
}

static void write_file(const char *path, const char *text, size_t len)
{
	FILE *f = fopen(path, "wb");
	assert_non_null(f);
	assert_int_equal(fwrite(text, 1, len, f), len);
	assert_int_equal(fclose(f), 0);
}

/* Node trees a and b are the same: kinds, tags, values, styles, lines. */
static void assert_same_node(yaml_document_t *da, yaml_node_t *a, yaml_document_t *db, yaml_node_t *b)
{
	assert_non_null(a);
	assert_non_null(b);
	assert_int_equal(a->type, b->type);
	assert_string_equal((const char *)a->tag, (const char *)b->tag);
	assert_int_equal(a->start_mark.line, b->start_mark.line);
	assert_int_equal(a->start_mark.column, b->start_mark.column);
	switch (a->type) {
	case YAML_SCALAR_NODE:
		assert_int_equal(a->data.scalar.length, b->data.scalar.length);
		assert_memory_equal(a->data.scalar.value, b->data.scalar.value, a->data.scalar.length);
		assert_int_equal(a->data.scalar.style, b->data.scalar.style);
		break;
	case YAML_SEQUENCE_NODE: {
		ptrdiff_t n = a->data.sequence.items.top - a->data.sequence.items.start;
		assert_int_equal(n, b->data.sequence.items.top - b->data.sequence.items.start);
		for (ptrdiff_t i = 0; i < n; i++)
			assert_same_node(da, yaml_document_get_node(da, a->data.sequence.items.start[i]), db,
					 yaml_document_get_node(db, b->data.sequence.items.start[i]));
		break;
	}
	case YAML_MAPPING_NODE: {
		ptrdiff_t n = a->data.mapping.pairs.top - a->data.mapping.pairs.start;
		assert_int_equal(n, b->data.mapping.pairs.top - b->data.mapping.pairs.start);
		for (ptrdiff_t i = 0; i < n; i++) {
			yaml_node_pair_t *pa = &a->data.mapping.pairs.start[i], *pb = &b->data.mapping.pairs.start[i];
			assert_same_node(da, yaml_document_get_node(da, pa->key), db, yaml_document_get_node(db, pb->key));
			assert_same_node(da, yaml_document_get_node(da, pa->value), db,
					 yaml_document_get_node(db, pb->value));
		}
		break;
	}
	default: fail_msg("unexpected node type %d", a->type);
	}
}

/* Load text with the composer (limits lim) and return rc; diag filled. */
static int load_text(const char *text, const lc_yaml_limits *lim, lc_diag *diag)
{
	lc_yaml_doc d;
	int rc = lc_yaml_load_buffer_limited(&d, "t.yaml", (const unsigned char *)text, strlen(text), lim, diag);
	if (rc == 0)
		lc_yaml_doc_free(&d);
	return rc;
}

static void expect_refused(const char *text, const lc_yaml_limits *lim, const char *want)
{
	lc_diag diag = { "" };
	int rc = load_text(text, lim, &diag);
	print_message("-> %s\n", diag.msg);
	assert_int_equal(rc, lim->bad_input ? lim->bad_input : LC_EDATA); /* a configuration: LC_EINVAL */
	if (!strstr(diag.msg, want))
		fail_msg("message lacks \"%s\": %s", want, diag.msg);
}

static char *append(char *w, const char *s)
{
	size_t n = strlen(s);
	memcpy(w, s, n);
	return w + n;
}

static char *repeat(const char *head, const char *unit, size_t n, const char *mid, const char *unit2,
		    size_t n2, const char *tail)
{
	size_t len = strlen(head) + strlen(unit) * n + strlen(mid) + strlen(unit2) * n2 + strlen(tail) + 1;
	char *b = malloc(len);
	if (!b)
		fail_msg("out of memory building a %zu-byte document", len);
	char *w = append(b, head);
	for (size_t i = 0; i < n; i++)
		w = append(w, unit);
	w = append(w, mid);
	for (size_t i = 0; i < n2; i++)
		w = append(w, unit2);
	w = append(w, tail);
	*w = '\0';
	return b;
}

/* ------------------------------------------------------------ composer */

/* The files we ship and write: the same document as yaml_parser_load's. */
static void test_same_document_as_libyaml(void **state)
{
	(void)state;
	char *dir = make_tmpdir("bounds");
	char ds[600];
	snprintf(ds, sizeof ds, "%s/dataset.yaml", dir);
	static const char dataset[] =
		"lasercal_dataset: 1\nlaser: line\nimage_size: [640, 480]\nsamples:\n"
		"  - plane: 0\n    group: 0\n    direction: -1\n    step: 0\n"
		"    hand_R: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n    hand_t: [512.0, 140.0, 230.0]\n"
		"    points: [[101.25, 230.50], [102.25, 230.75]]\n"
		"    note: 'a quoted ''string'''\n    tagged: !!str 12\n    block: |\n      two\n      lines\n"
		"  - {plane: 1, group: 1, direction: -1, step: 0, points: !lc0 }\n...\n";
	write_file(ds, dataset, sizeof dataset - 1);
	const char *files[] = { "config/sim.yaml", "config/lasercald.yaml", "tests/fuzz/corpus/result/solved.yaml",
				"tests/fuzz/corpus/dataset/images.yaml", ds };
	for (size_t f = 0; f < sizeof files / sizeof files[0]; f++) {
		size_t len;
		char *text = read_all(files[f], &len);
		yaml_parser_t p;
		yaml_document_t ref;
		assert_true(yaml_parser_initialize(&p));
		yaml_parser_set_input_string(&p, (const unsigned char *)text, len);
		assert_true(yaml_parser_load(&p, &ref));
		yaml_parser_delete(&p);
		lc_yaml_doc d;
		lc_diag diag = { "" };
		if (lc_yaml_load_buffer_limited(&d, files[f], (const unsigned char *)text, len, &lc_yaml_limits_any,
						&diag) < 0)
			fail_msg("%s: %s", files[f], diag.msg);
		assert_same_node(&ref, yaml_document_get_root_node(&ref), &d.doc, lc_yaml_root(&d));
		print_message("%s: same document as yaml_parser_load\n", files[f]);
		yaml_document_delete(&ref);
		lc_yaml_doc_free(&d);
		free(text);
	}
	rm_tree(dir);
}

static void test_depth(void **state)
{
	(void)state;
	const lc_yaml_limits *lim = &lc_yaml_limits_config;
	/* 64 levels: the root mapping and 63 lists */
	char *ok = repeat("x: ", "[", 63, "1", "]", 63, "\n");
	lc_diag diag = { "" };
	if (load_text(ok, lim, &diag) < 0)
		fail_msg("64 levels refused: %s", diag.msg);
	free(ok);
	char *deep = repeat("x: ", "[", 64, "1", "]", 64, "\n");
	expect_refused(deep, lim, "t.yaml:1: not accepted: lists and mappings nested deeper than 64");
	free(deep);
	/* the quote in a plain scalar that blinded the old lexical check */
	char *quoted = repeat("c: a '\nx: ", "[", 100000, "", "]", 100000, "\n");
	expect_refused(quoted, lim, "t.yaml:2: not accepted: lists and mappings nested deeper than 64");
	free(quoted);
	char *block = repeat("x:\n", "- ", 70, "1\n", "", 0, "");
	expect_refused(block, lim, "nested deeper than 64");
	free(block);
	char *maps = repeat("", "{a: ", 80, "1", "}", 80, "\n");
	expect_refused(maps, lim, "nested deeper than 64");
	free(maps);
}

static void test_nodes_and_bytes(void **state)
{
	(void)state;
	const lc_yaml_limits small = { "test", 1000, 8, 10, LC_EDATA };
	/* the root mapping + 4 pairs = 9 nodes: accepted; 5 pairs = 11: refused */
	lc_diag diag = { "" };
	assert_int_equal(load_text("a: 1\nb: 2\nc: 3\nd: 4\n", &small, &diag), 0);
	expect_refused("a: 1\nb: 2\nc: 3\nd: 4\ne: 5\n", &small,
		       "t.yaml:5: not accepted: more than 10 YAML nodes (the limit for test files)");
	char *big = repeat("", "k: v\n", 250, "", "", 0, "");
	expect_refused(big, &small, "1250 bytes, over the limit of 1000 bytes for test files");
	free(big);
	/* the configuration's limit, with the file of key: value lines */
	char *lines = malloc(1 << 20), *w = lines;
	for (int i = 0; i < 60000; i++)
		w += sprintf(w, "k%d: v\n", i);
	expect_refused(lines, &lc_yaml_limits_config, "more than 100000 YAML nodes (the limit for configuration files)");
	free(lines);
}

static void test_one_document_no_alias(void **state)
{
	(void)state;
	const lc_yaml_limits *lim = &lc_yaml_limits_dataset;
	expect_refused("a: 1\n---\nb: 2\n", lim, "t.yaml:2: not accepted: a second YAML document starts here");
	expect_refused("a: 1\n...\n---\nb: 2\n", lim, "t.yaml:3: not accepted: a second YAML document");
	expect_refused("a: 1\n...\nnot: [closed\n", lim, "t.yaml:");
	expect_refused("s:\n  - &one {plane: 0}\n  - *one\n", lim,
		       "t.yaml:3: not accepted: alias '*one': lasercal files do not use YAML anchors and aliases");
	lc_diag diag = { "" };
	/* an anchor nobody refers to is harmless; explicit start and end markers are one document */
	assert_int_equal(load_text("a: &x 1\nb: 2\n", lim, &diag), 0);
	assert_int_equal(load_text("---\na: 1\n...\n", lim, &diag), 0);
	/* empty input: no document */
	expect_refused("", lim, "t.yaml:1: empty document");
	expect_refused("# only a comment\n", lim, "empty document");
}

/* ------------------------------------------------------------ files */

static void test_regular_files_only(void **state)
{
	(void)state;
	char *dir = make_tmpdir("bounds");
	char fifo[600], reg[600], sub[600];
	snprintf(fifo, sizeof fifo, "%s/fifo.yaml", dir);
	snprintf(reg, sizeof reg, "%s/ok.yaml", dir);
	snprintf(sub, sizeof sub, "%s/sub", dir);
	assert_int_equal(mkfifo(fifo, 0600), 0);
	assert_int_equal(mkdir(sub, 0700), 0);
	write_file(reg, "a: 1\n", 5);
	struct {
		const char *path;
		int rc;
		const char *want;
	} cases[] = {
		{ fifo, LC_EDATA, "is a FIFO (test files must be regular files)" }, /* no writer: would block */
		{ "/dev/zero", LC_EDATA, "is a character device" },                 /* endless */
		{ "/dev/null", LC_EDATA, "is a character device" },
		{ sub, LC_EDATA, "is a directory" },
		{ "/nonexistent/x.yaml", LC_EIO, "cannot open" },
	};
	for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
		unsigned char *buf = NULL;
		size_t len;
		lc_diag diag = { "" };
		int rc = lc_infile_read(cases[i].path, "test", 1000, &buf, &len, &diag);
		print_message("%s -> %s\n", cases[i].path, diag.msg);
		assert_int_equal(rc, cases[i].rc);
		assert_null(buf);
		assert_non_null(strstr(diag.msg, cases[i].path));
		assert_non_null(strstr(diag.msg, cases[i].want));
	}
	unsigned char *buf;
	size_t len;
	lc_diag diag = { "" };
	assert_int_equal(lc_infile_read(reg, "test", 5, &buf, &len, &diag), 0);
	assert_int_equal(len, 5);
	assert_string_equal((char *)buf, "a: 1\n");
	free(buf);
	assert_int_equal(lc_infile_read(reg, "test", 4, &buf, &len, &diag), LC_EDATA);
	assert_non_null(strstr(diag.msg, "5 bytes, over the limit of 4 bytes for test files"));
	/* a descriptor that blocks again once open (the flag is cleared) */
	int fd;
	assert_int_equal(lc_infile_open(reg, "test", 100, &fd, &len, &diag), 0);
	assert_false(fcntl(fd, F_GETFL) & O_NONBLOCK);
	close(fd);
	/* the YAML readers go through it: a FIFO as a configuration (a
	 * configuration error, exit 2) or a dataset */
	lc_yaml_doc d;
	assert_int_equal(lc_yaml_load_file_limited(&d, fifo, &lc_yaml_limits_config, &diag), LC_EINVAL);
	assert_non_null(strstr(diag.msg, "is a FIFO (configuration files must be regular files)"));
	char dsdir[600], dsfile[700];
	snprintf(dsdir, sizeof dsdir, "%s/ds", dir);
	snprintf(dsfile, sizeof dsfile, "%s/dataset.yaml", dsdir);
	assert_int_equal(mkdir(dsdir, 0700), 0);
	assert_int_equal(symlink("/dev/zero", dsfile), 0);
	lc_dataset ds;
	assert_int_equal(lc_dataset_load(dsdir, &ds, &diag), LC_EDATA);
	assert_non_null(strstr(diag.msg, "is a character device (dataset files must be regular files)"));
	lc_image img;
	assert_int_equal(lc_image_read(fifo, &img, &diag), LC_EDATA);
	assert_non_null(strstr(diag.msg, "is a FIFO (image files must be regular files)"));
	rm_tree(dir);
}

static void test_output_path(void **state)
{
	(void)state;
	char *dir = make_tmpdir("bounds");
	char file[600], missing[600], fifo[600];
	snprintf(file, sizeof file, "%s/r.yaml", dir);
	snprintf(missing, sizeof missing, "%s/no/r.yaml", dir);
	snprintf(fifo, sizeof fifo, "%s/fifo", dir);
	assert_int_equal(mkfifo(fifo, 0600), 0);
	lc_diag diag = { "" };
	assert_int_equal(lc_outfile_check(file, "-o", &diag), 0); /* new file in an existing directory */
	write_file(file, "x", 1);
	assert_int_equal(lc_outfile_check(file, "-o", &diag), 0); /* replaced, kept as .prev */
	assert_int_equal(lc_outfile_check(dir, "-o", &diag), LC_EINVAL);
	assert_non_null(strstr(diag.msg, "is a directory; the result is a file"));
	assert_int_equal(lc_outfile_check(fifo, "-o", &diag), LC_EINVAL);
	assert_non_null(strstr(diag.msg, "is a FIFO"));
	assert_int_equal(lc_outfile_check(missing, "-o", &diag), LC_EINVAL);
	assert_non_null(strstr(diag.msg, "No such file or directory"));
	assert_int_equal(lc_outfile_check("", "-o", &diag), LC_EINVAL);
	rm_tree(dir);
}

/* ------------------------------------------------------------ dataset */

static const char HEAD[] = "lasercal_dataset: 1\nlaser: line\nimage_size: [%s]\nsamples:\n"
			   "  - plane: 0\n    group: 0\n    direction: -1\n    step: 0\n"
			   "    hand_R: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n    hand_t: [512.0, 140.0, 230.0]\n"
			   "    %s\n";

static int load_dataset(const char *size, const char *line, lc_diag *diag)
{
	char *dir = make_tmpdir("bounds");
	char path[600], frames[600], text[2000];
	snprintf(path, sizeof path, "%s/dataset.yaml", dir);
	snprintf(frames, sizeof frames, "%s/frames", dir);
	assert_int_equal(mkdir(frames, 0700), 0);
	snprintf(path, sizeof path, "%s/frames/a.pgm", dir);
	write_file(path, "P5\n2 2\n255\n\1\2\3\4", 15);
	snprintf(path, sizeof path, "%s/dataset.yaml", dir);
	int n = snprintf(text, sizeof text, HEAD, size, line);
	write_file(path, text, (size_t)n);
	lc_dataset ds;
	int rc = lc_dataset_load(dir, &ds, diag);
	if (rc == 0)
		lc_dataset_free(&ds);
	print_message("[%s] %s -> %s\n", size, line, rc ? diag->msg : "loaded");
	rm_tree(dir);
	return rc;
}

static void test_dataset_image_size_and_paths(void **state)
{
	(void)state;
	lc_diag diag = { "" };
	assert_int_equal(load_dataset("640, 480", "points: [[1, 2], [3, 4]]", &diag), 0);
	assert_int_equal(load_dataset("32768, 2048", "points: [[1, 2], [3, 4]]", &diag), 0); /* 64 Mpx */
	assert_int_equal(load_dataset("20000, 20000", "points: [[1, 2], [3, 4]]", &diag), LC_EDATA);
	assert_non_null(strstr(diag.msg, "dataset.yaml:3: key 'image_size': 20000 x 20000 is over the limit"));
	assert_int_equal(load_dataset("32769, 16", "points: [[1, 2], [3, 4]]", &diag), LC_EDATA);
	assert_non_null(strstr(diag.msg, "over the limit (32768 per side"));
	assert_int_equal(load_dataset("640, 480", "image: frames/a.pgm", &diag), 0);
	assert_int_equal(load_dataset("640, 480", "image: /etc/passwd", &diag), LC_EDATA);
	assert_non_null(strstr(diag.msg, "sample 0: key 'image': '/etc/passwd' is an absolute path; image paths are "
					 "relative to the dataset directory"));
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_same_document_as_libyaml),
		cmocka_unit_test(test_depth),
		cmocka_unit_test(test_nodes_and_bytes),
		cmocka_unit_test(test_one_document_no_alias),
		cmocka_unit_test(test_regular_files_only),
		cmocka_unit_test(test_output_path),
		cmocka_unit_test(test_dataset_image_size_and_paths),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
