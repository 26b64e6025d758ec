/* Dataset directory v1: every malformed input is LC_EDATA with file, line,
 * sample and key in the message; the writer round-trips exactly; a large
 * dataset loads fast. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>

#include <errno.h>
#include <ftw.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "lasercal/dataset.h"
#include "lasercal/fs.h"
#include "lasercal/model.h"
#include "lasercal/yaml_util.h"
#include "test_util.h"

/* ------------------------------------------------------------ helpers */

static void write_file(const char *dir, const char *name, const char *text)
{
	char path[1024];
	snprintf(path, sizeof path, "%s/%s", dir, name);
	write_text(path, text);
}

/* A dataset dir with frames/000000.pgm and its background, and dataset.yaml = text. */
static char *make_dataset(const char *text)
{
	char *dir = make_tmpdir("dataset"), frames[1024];
	snprintf(frames, sizeof frames, "%s/frames", dir);
	assert_int_equal(mkdir(frames, 0755), 0);
	write_file(dir, "frames/000000.pgm", "P5\n1 1\n255\n\x80");
	write_file(dir, "frames/000000_off.pgm", "P5\n1 1\n255\n\x00");
	if (text)
		write_file(dir, "dataset.yaml", text);
	return dir;
}

/* ------------------------------------------------------------ fixtures */

#define HDR "lasercal_dataset: 1\nlaser: line\nimage_size: [640, 480]\nsamples:\n"
#define R_ID "[1, 0, 0, 0, 1, 0, 0, 0, 1]"
#define L_PLANE(x) "  - plane: " x "\n"
#define L_GROUP(x) "    group: " x "\n"
#define L_DIR(x) "    direction: " x "\n"
#define L_STEP(x) "    step: " x "\n"
#define L_R(x) "    hand_R: " x "\n"
#define L_T(x) "    hand_t: " x "\n"
#define L_PTS(x) "    points: " x "\n"
#define L_IMG(x) "    image: " x "\n"
#define L_BG(x) "    background: " x "\n"
#define T0 "[512.0, 140.0, 230.0]"
#define P0 "[[1.5, 2.5], [3, 4]]"
/* samples 0 and 1: a start pose and one step of group 0 on plane 0 */
#define S0 L_PLANE("0") L_GROUP("0") L_DIR("-1") L_STEP("0") L_R(R_ID) L_T(T0) L_PTS(P0)
#define S1 L_PLANE("0") L_GROUP("0") L_DIR("0") L_STEP("1") L_R(R_ID) L_T("[532.0, 140.0, 230.0]") L_PTS(P0)
#define GOOD HDR S0 S1
/* a point-laser dataset: sample 0 a start pose with its spot */
#define PHDR "lasercal_dataset: 1\nlaser: point\nimage_size: [640, 480]\nsamples:\n"
#define PS0 L_PLANE("0") L_GROUP("0") L_DIR("-1") L_STEP("0") L_R(R_ID) L_T(T0) "    spot: [101.25, 230.5]\n"

typedef struct bad_case {
	const char *desc;
	const char *text;      /* dataset.yaml; NULL: no file */
	const char *want[4];   /* substrings of the message */
	int special;           /* 1: dir missing, 2: dir is a file, 3: dataset.yaml is a directory */
} bad_case;

static const bad_case bad_cases[] = {
	{ "directory missing", NULL, { "No such file", "nonexistent" }, 1 },
	{ "path is a file, not a directory", NULL, { "not a directory" }, 2 },
	{ "dataset.yaml missing", NULL, { "dataset.yaml", "cannot open", "No such file" }, 0 },
	{ "dataset.yaml is a directory", NULL, { "dataset.yaml", "cannot read" }, 3 },
	{ "empty file", "", { "dataset.yaml", "empty document" }, 0 },
	{ "not YAML: unclosed flow list", "lasercal_dataset: 1\nlaser: [line\nimage_size: [1, 2] #<\n: : :\n",
	  { "not valid YAML" }, 0 },
	{ "not YAML: bad indentation", "lasercal_dataset: 1\n  laser: line #<\n", { "not valid YAML" }, 0 },
	{ "top level is a list", "- 1 #<\n- 2\n", { "expected a mapping", "lasercal_dataset" }, 0 },
	{ "lasercal_dataset missing", "laser: line #<\nimage_size: [640, 480]\nsamples: []\n",
	  { "missing key 'lasercal_dataset'" }, 0 },
	{ "lasercal_dataset is 2", "lasercal_dataset: 2 #<\nlaser: line\n", { "version 2", "lasercal_dataset" }, 0 },
	{ "lasercal_dataset is a string", "lasercal_dataset: \"1\" #<\nlaser: line\n",
	  { "lasercal_dataset", "expected an integer", "string" }, 0 },
	{ "laser is unknown", "lasercal_dataset: 1\nlaser: spot #<\n", { "laser", "'spot'", "line or point" }, 0 },
	{ "spot in a line dataset", HDR S0 S1 L_PLANE("0") L_GROUP("0") L_DIR("0") L_STEP("2") L_R(R_ID) L_T(T0) "    spot: [1, 2] #<\n",
	  { "sample 2", "key 'spot'", "line-laser dataset", "laser: point" }, 0 },
	{ "points in a point dataset", PHDR PS0 L_PLANE("0") L_GROUP("0") L_DIR("0") L_STEP("1") L_R(R_ID) L_T(T0) L_PTS(P0 " #<"),
	  { "sample 1", "key 'points'", "point-laser dataset", "spot: [u, v]" }, 0 },
	{ "spot has 3 numbers", PHDR PS0 L_PLANE("0") L_GROUP("0") L_DIR("0") L_STEP("1") L_R(R_ID) L_T(T0) "    spot: [1, 2, 3] #<\n",
	  { "sample 1", "key 'spot'", "[u, v]", "of 3" }, 0 },
	{ "spot is a string", PHDR PS0 L_PLANE("0") L_GROUP("0") L_DIR("0") L_STEP("1") L_R(R_ID) L_T(T0) "    spot: [1, x] #<\n",
	  { "sample 1", "key 'spot'", "expected a number" }, 0 },
	{ "neither spot nor image", PHDR PS0 L_PLANE("0 #<") L_GROUP("0") L_DIR("0") L_STEP("1") L_R(R_ID) L_T(T0),
	  { "sample 1", "'spot' or 'image'" }, 0 },
	{ "laser missing", "lasercal_dataset: 1 #<\nimage_size: [640, 480]\n", { "missing key 'laser'" }, 0 },
	{ "image_size has one number", "lasercal_dataset: 1\nlaser: line\nimage_size: [640] #<\n",
	  { "image_size", "[width, height]" }, 0 },
	{ "image_size negative", "lasercal_dataset: 1\nlaser: line\nimage_size: [640, -480] #<\n",
	  { "image_size", "positive" }, 0 },
	{ "image_size float", "lasercal_dataset: 1\nlaser: line\nimage_size: [640.5, 480] #<\n",
	  { "image_size", "expected an integer", "640.5" }, 0 },
	{ "image_size missing", "lasercal_dataset: 1 #<\nlaser: line\nsamples: []\n", { "missing key 'image_size'" }, 0 },
	{ "samples missing", "lasercal_dataset: 1 #<\nlaser: line\nimage_size: [640, 480]\n",
	  { "missing key 'samples'" }, 0 },
	{ "samples not a list", "lasercal_dataset: 1\nlaser: line\nimage_size: [640, 480]\nsamples: 3 #<\n",
	  { "samples", "expected a list" }, 0 },
	{ "samples empty", "lasercal_dataset: 1\nlaser: line\nimage_size: [640, 480]\nsamples: [] #<\n",
	  { "samples", "no samples" }, 0 },
	{ "samples null (writer header only)", "lasercal_dataset: 1\nlaser: line\nimage_size: [640, 480]\nsamples: #<\n",
	  { "samples", "no samples" }, 0 },
	{ "duplicate top-level key", "lasercal_dataset: 1\nlaser: line\nlaser: line #<\n",
	  { "duplicate key 'laser'", "first at line 2" }, 0 },
	{ "sample is not a mapping", HDR S0 S1 "  - 5 #<\n", { "sample 2", "expected a mapping" }, 0 },
	{ "missing plane", HDR S0 S1 "  - group: 0 #<\n" L_DIR("0") L_STEP("2") L_R(R_ID) L_T(T0) L_PTS(P0),
	  { "sample 2", "missing key 'plane'" }, 0 },
	{ "missing group", HDR S0 S1 L_PLANE("0 #<") L_DIR("0") L_STEP("2") L_R(R_ID) L_T(T0) L_PTS(P0),
	  { "sample 2", "missing key 'group'" }, 0 },
	{ "missing direction", HDR S0 S1 L_PLANE("0 #<") L_GROUP("0") L_STEP("2") L_R(R_ID) L_T(T0) L_PTS(P0),
	  { "sample 2", "missing key 'direction'" }, 0 },
	{ "missing step", HDR S0 S1 L_PLANE("0 #<") L_GROUP("0") L_DIR("0") L_R(R_ID) L_T(T0) L_PTS(P0),
	  { "sample 2", "missing key 'step'" }, 0 },
	{ "missing hand_R", HDR S0 S1 L_PLANE("0 #<") L_GROUP("0") L_DIR("0") L_STEP("2") L_T(T0) L_PTS(P0),
	  { "sample 2", "missing key 'hand_R'" }, 0 },
	{ "missing hand_t", HDR S0 S1 L_PLANE("0 #<") L_GROUP("0") L_DIR("0") L_STEP("2") L_R(R_ID) L_PTS(P0),
	  { "sample 2", "missing key 'hand_t'" }, 0 },
	{ "neither points nor image", HDR S0 S1 L_PLANE("0 #<") L_GROUP("0") L_DIR("0") L_STEP("2") L_R(R_ID) L_T(T0),
	  { "sample 2", "'points' or 'image'" }, 0 },
	{ "plane is a string", HDR S0 S1 L_PLANE("\"0\" #<") L_GROUP("0") L_DIR("0") L_STEP("2") L_R(R_ID) L_T(T0) L_PTS(P0),
	  { "sample 2", "key 'plane'", "expected an integer", "string" }, 0 },
	{ "group is a float", HDR S0 S1 L_PLANE("0") L_GROUP("0.5 #<") L_DIR("0") L_STEP("2") L_R(R_ID) L_T(T0) L_PTS(P0),
	  { "sample 2", "key 'group'", "expected an integer", "0.5" }, 0 },
	{ "step overflows int", HDR S0 S1 L_PLANE("0") L_GROUP("0") L_DIR("0") L_STEP("99999999999 #<") L_R(R_ID) L_T(T0) L_PTS(P0),
	  { "sample 2", "key 'step'", "expected an integer" }, 0 },
	{ "hand_t has a string", HDR S0 S1 L_PLANE("0") L_GROUP("0") L_DIR("0") L_STEP("2") L_R(R_ID) L_T("[1, abc, 3] #<") L_PTS(P0),
	  { "sample 2", "key 'hand_t'[1]", "expected a number", "abc" }, 0 },
	{ "hand_R is a scalar", HDR S0 S1 L_PLANE("0") L_GROUP("0") L_DIR("0") L_STEP("2") L_R("1 #<") L_T(T0) L_PTS(P0),
	  { "sample 2", "key 'hand_R'", "9 numbers" }, 0 },
	{ "hand_R has 8 numbers", HDR S0 S1 L_PLANE("0") L_GROUP("0") L_DIR("0") L_STEP("2") L_R("[1, 0, 0, 0, 1, 0, 0, 0] #<") L_T(T0) L_PTS(P0),
	  { "sample 2", "key 'hand_R'", "9 numbers, got 8" }, 0 },
	{ "hand_t has 4 numbers", HDR S0 S1 L_PLANE("0") L_GROUP("0") L_DIR("0") L_STEP("2") L_R(R_ID) L_T("[1, 2, 3, 4] #<") L_PTS(P0),
	  { "sample 2", "key 'hand_t'", "3 numbers, got 4" }, 0 },
	{ "a point has 3 numbers", HDR S0 S1 L_PLANE("0") L_GROUP("0") L_DIR("0") L_STEP("2") L_R(R_ID) L_T(T0) L_PTS("[[1, 2], [1, 2, 3]] #<"),
	  { "sample 2", "key 'points'", "point 1", "2 numbers, got 3" }, 0 },
	{ "a point has 1 number (block style)", HDR S0 S1 L_PLANE("0") L_GROUP("0") L_DIR("0") L_STEP("2") L_R(R_ID) L_T(T0) "    points:\n      - [1, 2]\n      - [7] #<\n",
	  { "sample 2", "key 'points'", "point 1", "2 numbers, got 1" }, 0 },
	{ "points is a scalar", HDR S0 S1 L_PLANE("0") L_GROUP("0") L_DIR("0") L_STEP("2") L_R(R_ID) L_T(T0) L_PTS("5 #<"),
	  { "sample 2", "key 'points'", "expected a list" }, 0 },
	{ "a point coordinate is a string", HDR S0 S1 L_PLANE("0") L_GROUP("0") L_DIR("0") L_STEP("2") L_R(R_ID) L_T(T0) L_PTS("[[1, 2], [\"3\", 4]] #<"),
	  { "sample 2", "key 'points'", "point 1", "expected a number" }, 0 },
	{ "hand_t is NaN", HDR S0 S1 L_PLANE("0") L_GROUP("0") L_DIR("0") L_STEP("2") L_R(R_ID) L_T("[1, .nan, 3] #<") L_PTS(P0),
	  { "sample 2", "key 'hand_t'[1]", "NaN/inf" }, 0 },
	{ "hand_R has inf", HDR S0 S1 L_PLANE("0") L_GROUP("0") L_DIR("0") L_STEP("2") L_R("[1, 0, 0, 0, 1, 0, 0, 0, -.inf] #<") L_T(T0) L_PTS(P0),
	  { "sample 2", "key 'hand_R'[8]", "NaN/inf" }, 0 },
	{ "a point is inf", HDR S0 S1 L_PLANE("0") L_GROUP("0") L_DIR("0") L_STEP("2") L_R(R_ID) L_T(T0) L_PTS("[[1, 2], [3, .inf]] #<"),
	  { "sample 2", "key 'points'", "point 1", "NaN/inf" }, 0 },
	{ "a point overflows to inf", HDR S0 S1 L_PLANE("0") L_GROUP("0") L_DIR("0") L_STEP("2") L_R(R_ID) L_T(T0) L_PTS("[[1, 2], [3, 1e999]] #<"),
	  { "sample 2", "key 'points'", "point 1", "NaN/inf" }, 0 },
	{ "negative plane", HDR S0 S1 L_PLANE("-1 #<") L_GROUP("0") L_DIR("0") L_STEP("2") L_R(R_ID) L_T(T0) L_PTS(P0),
	  { "sample 2", "key 'plane'", "out of range" }, 0 },
	{ "plane beyond the maximum", HDR S0 S1 L_PLANE("16 #<") L_GROUP("0") L_DIR("0") L_STEP("2") L_R(R_ID) L_T(T0) L_PTS(P0),
	  { "sample 2", "key 'plane'", "out of range" }, 0 },
	{ "negative group", HDR S0 S1 L_PLANE("0") L_GROUP("-3 #<") L_DIR("0") L_STEP("2") L_R(R_ID) L_T(T0) L_PTS(P0),
	  { "sample 2", "key 'group'", "negative" }, 0 },
	{ "direction below -1", HDR S0 S1 L_PLANE("0") L_GROUP("0") L_DIR("-2 #<") L_STEP("2") L_R(R_ID) L_T(T0) L_PTS(P0),
	  { "sample 2", "key 'direction'", "-2" }, 0 },
	{ "start pose with step 1", HDR S0 S1 L_PLANE("0") L_GROUP("0") L_DIR("-1") L_STEP("1 #<") L_R(R_ID) L_T(T0) L_PTS(P0),
	  { "sample 2", "key 'step'", "start pose" }, 0 },
	{ "non-start sample with step 0", HDR S0 S1 L_PLANE("0") L_GROUP("0") L_DIR("1") L_STEP("0 #<") L_R(R_ID) L_T(T0) L_PTS(P0),
	  { "sample 2", "key 'step'", "step >= 1" }, 0 },
	{ "hand_R not orthonormal", HDR S0 S1 L_PLANE("0") L_GROUP("0") L_DIR("0") L_STEP("2") L_R("[1.00001, 0, 0, 0, 1, 0, 0, 0, 1] #<") L_T(T0) L_PTS(P0),
	  { "sample 2", "key 'hand_R'", "not a rotation", "tolerance 1e-6" }, 0 },
	{ "hand_R is a reflection", HDR S0 S1 L_PLANE("0") L_GROUP("0") L_DIR("0") L_STEP("2") L_R("[1, 0, 0, 0, 1, 0, 0, 0, -1] #<") L_T(T0) L_PTS(P0),
	  { "sample 2", "key 'hand_R'", "reflection" }, 0 },
	/* Rz(1 deg): cos = 0.99984769515639127, sin = 0.017452406437283512 */
	{ "group rotation differs by 1 deg", HDR S0 S1 L_PLANE("0") L_GROUP("0") L_DIR("1") L_STEP("1")
	  L_R("[0.99984769515639127, -0.017452406437283512, 0, 0.017452406437283512, 0.99984769515639127, 0, 0, 0, 1] #<") L_T(T0) L_PTS(P0),
	  { "sample 2", "key 'hand_R'", "sample 0 (line 5)", "0.5 deg" }, 0 },
	{ "group on two planes", HDR S0 S1 L_PLANE("1") L_GROUP("0 #<") L_DIR("1") L_STEP("1") L_R(R_ID) L_T(T0) L_PTS(P0),
	  { "sample 2", "key 'group'", "plane 0 at sample 0", "line 5" }, 0 },
	{ "image file missing", HDR S0 S1 L_PLANE("0") L_GROUP("0") L_DIR("0") L_STEP("2") L_R(R_ID) L_T(T0) L_IMG("frames/missing.pgm #<"),
	  { "sample 2", "key 'image'", "frames/missing.pgm", "No such file" }, 0 },
	{ "background file missing", HDR S0 S1 L_PLANE("0") L_GROUP("0") L_DIR("0") L_STEP("2") L_R(R_ID) L_T(T0) L_IMG("frames/000000.pgm") L_BG("\"frames/nope.pgm\" #<"),
	  { "sample 2", "key 'background'", "frames/nope.pgm", "No such file" }, 0 },
	{ "image is a directory", HDR S0 S1 L_PLANE("0") L_GROUP("0") L_DIR("0") L_STEP("2") L_R(R_ID) L_T(T0) L_IMG("frames #<"),
	  { "sample 2", "key 'image'", "not a regular file" }, 0 },
	{ "image is null", HDR S0 S1 L_PLANE("0") L_GROUP("0") L_DIR("0") L_STEP("2") L_R(R_ID) L_T(T0) L_IMG("~ #<"),
	  { "sample 2", "key 'image'", "expected a string" }, 0 },
	{ "duplicate key in a sample", HDR S0 S1 L_PLANE("0") L_GROUP("0") L_DIR("0") L_STEP("2") L_R(R_ID) L_T(T0) "    plane: 0 #<\n" L_PTS(P0),
	  { "sample 2", "duplicate key 'plane'", "first at line 19" }, 0 },
	{ "flow nesting deeper than 64 (libyaml is quadratic in depth)",
	  "lasercal_dataset: 1\nlaser: line\nfoo: " "[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[ #<\n",
	  { "nested deeper than 64" }, 0 },
	{ "duplicate key in a sample with many keys", HDR S0 S1 L_PLANE("0") L_GROUP("0") L_DIR("0") L_STEP("2") L_R(R_ID) L_T(T0) L_PTS(P0)
	  "    x0: 0\n    x1: 1\n    x2: 2\n    x3: 3\n    x4: 4\n    x5: 5\n    x6: 6\n    x7: 7\n    x8: 8\n    x9: 9\n    x10: 10\n    x11: 11\n    x12: 12\n    x13: 13\n    x14: 14\n    x15: 15\n    x16: 16\n    x17: 17\n    x3: again #<\n",
	  { "sample 2", "duplicate key 'x3'", "first at line 29" }, 0 },
	{ "fast-path tag written by hand", HDR S0 S1 L_PLANE("0") L_GROUP("0") L_DIR("0") L_STEP("2") L_R(R_ID) L_T(T0) L_PTS("!lc7 #<"),
	  { "sample 2", "key 'points'", "unexpected tag" }, 0 },
};

static void test_bad_case(void **state)
{
	const bad_case *c = *state;
	char *dir = make_dataset(c->special == 3 ? NULL : c->text);
	char arg[1100];
	snprintf(arg, sizeof arg, "%s", dir);
	if (c->special == 1)
		snprintf(arg, sizeof arg, "%s/nonexistent", dir);
	if (c->special == 2)
		snprintf(arg, sizeof arg, "%s/frames/000000.pgm", dir);
	if (c->special == 3) {
		snprintf(arg, sizeof arg, "%s/dataset.yaml", dir);
		assert_int_equal(mkdir(arg, 0755), 0);
		snprintf(arg, sizeof arg, "%s", dir);
	}
	lc_dataset ds;
	lc_diag diag = { "" };
	int rc = lc_dataset_load(arg, &ds, &diag);
	print_message("[%s] -> %s\n", c->desc, diag.msg);
	assert_int_equal(rc, LC_EDATA);
	assert_int_equal(lc_exit_code(rc), 4);
	assert_null(ds.samples);
	assert_int_equal(ds.n_samples, 0);
	for (int i = 0; i < 4 && c->want[i]; i++) {
		if (!strstr(diag.msg, c->want[i]))
			fail_msg("[%s] message lacks \"%s\": %s", c->desc, c->want[i], diag.msg);
	}
	if (c->text && c->special == 0) {
		char where[64];
		int line = marker_line(c->text);
		if (line) {
			snprintf(where, sizeof where, "dataset.yaml:%d:", line);
			if (!strstr(diag.msg, where))
				fail_msg("[%s] message lacks \"%s\": %s", c->desc, where, diag.msg);
		}
		assert_non_null(strstr(diag.msg, dir)); /* the file is named in full */
	}
	lc_dataset_free(&ds);
	rm_tree(dir);
}

/* ------------------------------------------------------------ good input */

static void test_good_with_extras(void **state)
{
	(void)state;
	/* unknown keys (top level and per sample), comments, quoted file names,
	 * block-style points, CRLF on a points line, image-only sample */
	const char *text = "# recorded by hand\n"
			   "lasercal_dataset: 1\nlaser: line\nimage_size: [1280, 1024]\n"
			   "operator: somebody   # unknown key, ignored\n"
			   "future_block: {a: [1, 2], b: {c: d}}\n"
			   "samples:\n" S0
			   "  - plane: 0\n    group: 0\n    direction: 2\n    step: 3\n"
			   "    hand_R: [1, 0, 0, 0, 1, 0, 0, 0, 1]\n    hand_t: [-1.5e2, +0.25, 1e-3]\n"
			   "    image: \"frames/000000.pgm\"\n    background: frames/000000_off.pgm\n"
			   "    exposure_us: 1200\n"
			   "    points:\n      - [10.5, 20.25]\n      - [-0.0, 3]\n"
			   "  - plane: 1\n    group: 4\n    direction: -1\n    step: 0\n"
			   "    hand_R: [0, -1, 0, 1, 0, 0, 0, 0, 1]\n    hand_t: [1, 2, 3]\n"
			   "    image: frames/000000.pgm\n"
			   "  - {plane: 1, group: 4, direction: 0, step: 1, hand_R: [0, -1, 0, 1, 0, 0, 0, 0, 1],\n"
			   "     hand_t: [1, 2, 4], points: []}\n"
			   "  - plane: 1\n    group: 4\n    direction: 1\n    step: 1\n"
			   "    hand_R: [0, -1, 0, 1, 0, 0, 0, 0, 1]\n    hand_t: [1, 2, 5]\n"
			   "    points: [[100, 200], [1.0e+2, 2.5E-1]]   # comment after the list\r\n";
	char *dir = make_dataset(text);
	lc_dataset ds;
	lc_diag diag = { "" };
	int rc = lc_dataset_load(dir, &ds, &diag);
	if (rc)
		fail_msg("%s", diag.msg);
	assert_int_equal(ds.n_samples, 5);
	assert_int_equal(ds.image_width, 1280);
	assert_int_equal(ds.image_height, 1024);
	assert_string_equal(ds.laser, "line");
	assert_string_equal(ds.dir, dir);
	const lc_sample *s = ds.samples;
	assert_int_equal(s[0].direction, -1);
	assert_int_equal(s[0].n_points, 2);
	assert_true(s[0].has_points);
	assert_true(s[0].points[0] == 1.5 && s[0].points[3] == 4);
	assert_null(s[0].image);
	assert_int_equal(s[1].direction, 2);
	assert_int_equal(s[1].step, 3);
	assert_true(s[1].hand.t[0] == -150 && s[1].hand.t[1] == 0.25 && s[1].hand.t[2] == 1e-3);
	assert_string_equal(s[1].image, "frames/000000.pgm");
	assert_string_equal(s[1].background, "frames/000000_off.pgm");
	assert_int_equal(s[1].n_points, 2);
	assert_true(s[1].points[1] == 20.25 && s[1].points[2] == 0 && signbit(s[1].points[2]));
	assert_false(s[2].has_points);
	assert_null(s[2].points);
	assert_int_equal(s[2].group, 4);
	assert_true(s[2].hand.R[1] == -1 && s[2].hand.R[3] == 1);
	assert_true(s[3].has_points);
	assert_int_equal(s[3].n_points, 0);
	assert_int_equal(s[4].n_points, 2);
	assert_true(s[4].points[2] == 100 && s[4].points[3] == 0.25);
	lc_dataset_free(&ds);
	lc_dataset_free(&ds); /* idempotent */
	rm_tree(dir);
}

/* ------------------------------------------------------------ writer */

static uint64_t rng_state;
static double rnd(void)
{
	/* splitmix64: deterministic in the printed seed */
	uint64_t z = (rng_state += 0x9e3779b97f4a7c15ULL);
	z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
	z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
	z ^= z >> 31;
	return (double)(z >> 11) / 9007199254740992.0;
}

static void random_rotation(double R[9])
{
	double axis[3] = { rnd() - 0.5, rnd() - 0.5, rnd() - 0.5 + 1e-3 };
	lc_rot_axis_angle_deg(axis, 360 * rnd() - 180, R);
}

/* n samples in groups of (1 start + 2 directions x 2 steps). */
static lc_sample *make_samples(size_t n, size_t n_points, int with_images)
{
	lc_sample *s = calloc(n, sizeof *s);
	assert_non_null(s);
	double R[9];
	for (size_t i = 0; i < n; i++) {
		int k = (int)(i % 5);
		if (k == 0)
			random_rotation(R);
		s[i].group = (int)(i / 5);
		s[i].plane = (int)(i / 15) % 3;
		s[i].direction = k == 0 ? -1 : (k - 1) / 2;
		s[i].step = k == 0 ? 0 : 1 + (k - 1) % 2;
		memcpy(s[i].hand.R, R, sizeof R);
		for (int j = 0; j < 3; j++)
			s[i].hand.t[j] = 1000 * rnd() - 500;
		s[i].n_points = n_points;
		s[i].has_points = 1;
		s[i].points = malloc(2 * n_points * sizeof(double) + 1);
		for (size_t j = 0; j < 2 * n_points; j++)
			s[i].points[j] = (j % 7 == 3) ? (double)(j % 640) : 640 * rnd();
		if (with_images && i % 2 == 0) {
			s[i].image = strdup("frames/000000.pgm");
			s[i].background = strdup("frames/000000_off.pgm");
		}
	}
	return s;
}

static void free_samples(lc_sample *s, size_t n)
{
	for (size_t i = 0; i < n; i++) {
		free(s[i].points);
		free(s[i].image);
		free(s[i].background);
	}
	free(s);
}

static void assert_same_sample(const lc_sample *a, const lc_sample *b, size_t i)
{
	if (a->plane != b->plane || a->group != b->group || a->direction != b->direction ||
	    a->step != b->step)
		fail_msg("sample %zu: indices differ", i);
	if (memcmp(a->hand.R, b->hand.R, sizeof a->hand.R) || memcmp(a->hand.t, b->hand.t, sizeof a->hand.t))
		fail_msg("sample %zu: pose differs", i);
	assert_int_equal(a->n_points, b->n_points);
	assert_int_equal(!!a->has_points, !!b->has_points);
	if (a->n_points && memcmp(a->points, b->points, 2 * a->n_points * sizeof(double)))
		fail_msg("sample %zu: points differ", i);
	if ((a->image == NULL) != (b->image == NULL) || (a->image && strcmp(a->image, b->image)))
		fail_msg("sample %zu: image differs", i);
	if ((a->background == NULL) != (b->background == NULL) ||
	    (a->background && strcmp(a->background, b->background)))
		fail_msg("sample %zu: background differs", i);
}

static void test_writer_round_trip(void **state)
{
	(void)state;
	rng_state = lasercal_test_seed();
	char *dir = make_tmpdir("dataset"), sub[1024];
	snprintf(sub, sizeof sub, "%s/runs/1/", dir); /* the writer creates DIR (-p) and DIR/frames */
	const size_t n = 20;
	lc_sample *s = make_samples(n, 7, 1);
	s[3].n_points = 0; /* an empty points list stays an empty list */
	/* values that need care: -0, tiny, huge, 17 digits */
	s[1].points[0] = -0.0;
	s[1].points[1] = 5e-324;
	s[1].points[2] = 1.7976931348623157e308;
	s[1].points[3] = 0.1 + 0.2;
	s[1].hand.t[0] = 1e22;
	s[1].hand.t[1] = 123456789012345678.0;

	lc_dataset_writer *w;
	lc_diag diag = { "" };
	if (lc_dataset_writer_open(sub, 640, 480, &w, &diag))
		fail_msg("%s", diag.msg);
	char frames[1100];
	snprintf(frames, sizeof frames, "%s/frames", sub);
	struct stat st;
	assert_int_equal(stat(frames, &st), 0);
	assert_true(S_ISDIR(st.st_mode));
	write_file(sub, "frames/000000.pgm", "P5\n1 1\n255\n\x80");
	write_file(sub, "frames/000000_off.pgm", "P5\n1 1\n255\n\x80");

	for (size_t i = 0; i < n; i++) {
		if (lc_dataset_writer_append(w, &s[i], &diag))
			fail_msg("%s", diag.msg);
		/* a run that dies here leaves a valid dataset with what it recorded */
		lc_dataset ds;
		if (lc_dataset_load(sub, &ds, &diag))
			fail_msg("after %zu appends: %s", i + 1, diag.msg);
		assert_int_equal(ds.n_samples, i + 1);
		assert_same_sample(&s[i], &ds.samples[i], i);
		lc_dataset_free(&ds);
	}
	assert_int_equal(lc_dataset_writer_close(w), 0);

	lc_dataset ds;
	if (lc_dataset_load(sub, &ds, &diag))
		fail_msg("%s", diag.msg);
	assert_int_equal(ds.n_samples, n);
	assert_int_equal(ds.image_width, 640);
	assert_int_equal(ds.image_height, 480);
	for (size_t i = 0; i < n; i++)
		assert_same_sample(&s[i], &ds.samples[i], i);
	lc_dataset_free(&ds);

	/* the file is plain YAML to libyaml alone (no fast path involved) */
	lc_yaml_doc doc;
	char path[1100];
	snprintf(path, sizeof path, "%s/dataset.yaml", sub);
	if (lc_yaml_load_file(&doc, path, &diag))
		fail_msg("%s", diag.msg);
	yaml_node_t *samples = lc_yaml_map_get(&doc, lc_yaml_root(&doc), "samples");
	assert_int_equal(lc_yaml_seq_len(samples), n);
	double pt[2];
	yaml_node_t *pts = lc_yaml_map_get(&doc, lc_yaml_seq_at(&doc, samples, 1), "points");
	assert_int_equal(lc_yaml_get_doubles(&doc, lc_yaml_seq_at(&doc, pts, 0), "p", 0, pt, 2, &diag), 0);
	assert_true(pt[0] == 0 && signbit(pt[0]) && pt[1] == 5e-324);
	lc_yaml_doc_free(&doc);

	free_samples(s, n);
	rm_tree(dir);
}

/* A point-laser dataset: `laser: point`, each spot as `spot: [u, v]` (or []
 * for none found), read back bit-identical as one point; a writer for spots
 * refuses a stripe; reopened (--resume) it goes on writing spots. */
static void test_point_round_trip(void **state)
{
	(void)state;
	rng_state = lasercal_test_seed();
	char *dir = make_tmpdir("dataset");
	const size_t n = 8;
	lc_sample *s = make_samples(n, 1, 0);
	s[2].n_points = 0; /* no spot found */
	s[3].points[0] = 0.1 + 0.2;
	lc_dataset_writer *w;
	lc_diag diag = { "" };
	if (lc_dataset_writer_open_laser(dir, 640, 480, LC_LASER_POINT, &w, &diag))
		fail_msg("%s", diag.msg);
	for (size_t i = 0; i + 2 < n; i++)
		if (lc_dataset_writer_append(w, &s[i], &diag))
			fail_msg("%s", diag.msg);
	lc_sample stripe = s[0];
	double two[4] = { 1, 2, 3, 4 };
	stripe.points = two;
	stripe.n_points = 2;
	assert_int_equal(lc_dataset_writer_append(w, &stripe, &diag), LC_EINVAL);
	assert_non_null(strstr(diag.msg, "one spot"));
	assert_int_equal(lc_dataset_writer_close(w), 0);
	size_t kept = 0;
	if (lc_dataset_writer_reopen(dir, &w, &kept, &diag))
		fail_msg("%s", diag.msg);
	assert_int_equal(kept, n - 2);
	for (size_t i = n - 2; i < n; i++)
		if (lc_dataset_writer_append(w, &s[i], &diag))
			fail_msg("%s", diag.msg);
	assert_int_equal(lc_dataset_writer_close(w), 0);

	char path[1100];
	snprintf(path, sizeof path, "%s/dataset.yaml", dir);
	FILE *f = fopen(path, "r");
	assert_non_null(f);
	char text[65536];
	size_t len = fread(text, 1, sizeof text - 1, f);
	fclose(f);
	text[len] = 0;
	assert_non_null(strstr(text, "\nlaser: point\n"));
	assert_non_null(strstr(text, "    spot: []\n"));
	assert_null(strstr(text, "points:"));

	lc_dataset ds;
	if (lc_dataset_load(dir, &ds, &diag))
		fail_msg("%s", diag.msg);
	assert_int_equal(ds.laser_kind, LC_LASER_POINT);
	assert_string_equal(ds.laser, "point");
	assert_int_equal(ds.n_samples, n);
	for (size_t i = 0; i < n; i++)
		assert_same_sample(&s[i], &ds.samples[i], i);
	assert_true(ds.samples[2].has_points && ds.samples[2].n_points == 0);
	lc_dataset_free(&ds);
	free_samples(s, n);
	rm_tree(dir);
}

static void test_writer_errors(void **state)
{
	(void)state;
	char *dir = make_dataset(NULL), bad[1100];
	lc_dataset_writer *w = (lc_dataset_writer *)1;
	lc_diag diag = { "" };
	/* DIR below a regular file cannot be created */
	snprintf(bad, sizeof bad, "%s/frames/000000.pgm/run", dir);
	int rc = lc_dataset_writer_open(bad, 640, 480, &w, &diag);
	print_message("%s\n", diag.msg);
	assert_int_equal(rc, LC_EIO);
	assert_null(w);
	assert_non_null(strstr(diag.msg, bad));
	assert_int_equal(lc_dataset_writer_open(dir, 0, 480, &w, &diag), LC_EINVAL);

	assert_int_equal(lc_dataset_writer_open(dir, 64, 48, &w, &diag), 0);
	lc_sample s = { .direction = -1, .hand.R = { 1, 0, 0, 0, 1, 0, 0, 0, 1 } };
	s.hand.t[1] = NAN;
	assert_int_equal(lc_dataset_writer_append(w, &s, &diag), LC_EINVAL);
	assert_non_null(strstr(diag.msg, "sample 0"));
	/* what the reader would refuse is refused at once */
	s.hand.t[1] = 0;
	s.step = 1; /* a start pose has step 0 */
	assert_int_equal(lc_dataset_writer_append(w, &s, &diag), LC_EINVAL);
	s.step = 0;
	s.plane = LC_MAX_PLANES;
	assert_int_equal(lc_dataset_writer_append(w, &s, &diag), LC_EINVAL);
	s.plane = 0;
	s.hand.R[8] = -1; /* a reflection */
	assert_int_equal(lc_dataset_writer_append(w, &s, &diag), LC_EINVAL);
	assert_non_null(strstr(diag.msg, "hand_R"));
	s.hand.R[8] = 1;
	assert_int_equal(lc_dataset_writer_append(w, &s, &diag), LC_EINVAL); /* no points, no image */
	s.image = "frames/000000.pgm";
	assert_int_equal(lc_dataset_writer_append(w, &s, &diag), 0);
	lc_dataset ds;
	if (lc_dataset_load(dir, &ds, &diag))
		fail_msg("%s", diag.msg);
	assert_int_equal(ds.n_samples, 1); /* the refused ones left no trace */
	assert_false(ds.samples[0].has_points);
	lc_dataset_free(&ds);
	assert_int_equal(lc_dataset_writer_close(w), 0);
	assert_int_equal(lc_dataset_writer_close(NULL), 0);
	rm_tree(dir);
}

/* The fast path for flow lists of points and libyaml agree on every value. */
static void test_fast_path_matches_libyaml(void **state)
{
	(void)state;
	rng_state = lasercal_test_seed() ^ 0x5555;
	const char *fmts[] = { "%.17g", "%.16g", "%.15g", "%.3f", "%.1f", "%.0f", "%e", "%.20e", "%g" };
	char *flow = malloc(1 << 20), *block = malloc(1 << 20);
	size_t nf = 0, nb = 0;
	const size_t npts = 2000;
	nf += (size_t)sprintf(flow + nf, HDR S0 L_PLANE("0") L_GROUP("0") L_DIR("0") L_STEP("1") L_R(R_ID) L_T(T0) "    points: [");
	nb += (size_t)sprintf(block + nb, HDR S0 L_PLANE("0") L_GROUP("0") L_DIR("0") L_STEP("1") L_R(R_ID) L_T(T0) "    points:\n");
	for (size_t i = 0; i < npts; i++) {
		char u[64], v[64];
		double x = (rnd() - 0.3) * pow(10, (int)(rnd() * 12) - 6);
		snprintf(u, sizeof u, fmts[i % 9], x);
		snprintf(v, sizeof v, fmts[(i / 9) % 9], 1000 * rnd());
		nf += (size_t)sprintf(flow + nf, "%s[%s,  %s]", i ? ", " : "", u, v);
		nb += (size_t)sprintf(block + nb, "      - [%s, %s]\n", u, v);
	}
	sprintf(flow + nf, "]\n");
	char *d1 = make_dataset(flow), *d2 = make_dataset(block);
	lc_dataset a, b;
	lc_diag diag = { "" };
	if (lc_dataset_load(d1, &a, &diag) || lc_dataset_load(d2, &b, &diag))
		fail_msg("%s", diag.msg);
	assert_int_equal(a.samples[1].n_points, npts);
	assert_int_equal(b.samples[1].n_points, npts);
	assert_memory_equal(a.samples[1].points, b.samples[1].points, 2 * npts * sizeof(double));
	lc_dataset_free(&a);
	lc_dataset_free(&b);
	rm_tree(d1);
	rm_tree(d2);
	free(flow);
	free(block);
}

/* Number syntax: strict, and exactly strtod's value for what it accepts. */
static void test_number_syntax(void **state)
{
	(void)state;
	static const struct {
		const char *s;
		int ok;
	} cases[] = {
		{ "1", 1 }, { "-1", 1 }, { "+1.5", 1 }, { ".5", 1 }, { "5.", 1 }, { "1e3", 1 },
		{ "1.0e-05", 1 }, { "1E+2", 1 }, { ".nan", 1 }, { ".inf", 1 }, { "-.Inf", 1 },
		{ "0", 1 }, { "-0.0", 1 }, { "", 0 }, { ".", 0 }, { "-", 0 }, { "1e", 0 },
		{ "0x10", 0 }, { "nan", 0 }, { "inf", 0 }, { "infinity", 0 }, { "1_000", 0 },
		{ "1.5.2", 0 }, { " 1", 0 }, { "1 ", 0 }, { "-.nan", 0 }, { "e5", 0 },
	};
	for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
		double v;
		int ok = lc_yaml_parse_number(cases[i].s, strlen(cases[i].s), &v);
		if (ok != cases[i].ok)
			fail_msg("'%s': parse %d, want %d", cases[i].s, ok, cases[i].ok);
	}
	rng_state = lasercal_test_seed() ^ 0xaaaa;
	char buf[64];
	for (int i = 0; i < 200000; i++) {
		uint64_t bits = ((uint64_t)(rnd() * 4294967296.0) << 32) | (uint64_t)(rnd() * 4294967296.0);
		double x;
		if (i % 2) {
			memcpy(&x, &bits, sizeof x);
			if (!isfinite(x))
				continue;
		} else {
			x = (rnd() - 0.5) * pow(10, (int)(rnd() * 40) - 20);
		}
		static const char *fmts[] = { "%.17g", "%.16g", "%.15g", "%.6f", "%.19e" };
		snprintf(buf, sizeof buf, fmts[i % 5], x);
		double got, want = strtod(buf, NULL);
		if (!lc_yaml_parse_number(buf, strlen(buf), &got) || memcmp(&got, &want, sizeof got))
			fail_msg("'%s': %.17g, strtod %.17g", buf, got, want);
		/* and what the writer prints reads back bit-identical */
		char out[LC_YAML_NUM_MAX];
		lc_yaml_fmt_double(out, x);
		if (!lc_yaml_parse_number(out, strlen(out), &got) || memcmp(&got, &x, sizeof x))
			fail_msg("'%s' does not read back as %.17g", out, x);
		if (!strchr(out, '.'))
			fail_msg("'%s' has no '.' (YAML 1.1 would not see a float)", out);
	}
}

/* Random damage to a valid file: the loader returns 0 or LC_EDATA with the
 * file named, never crashes (run under valgrind for leaks). */
static void test_mutations(void **state)
{
	(void)state;
	rng_state = lasercal_test_seed() ^ 0x77;
	static const char base[] = HDR S0 S1
		"  - plane: 1\n    group: 1\n    direction: -1\n    step: 0\n"
		"    hand_R: [0, -1, 0, 1, 0, 0, 0, 0, 1]\n    hand_t: [1.0e+2, 2, 3]\n"
		"    image: \"frames/000000.pgm\"\n    background: frames/000000_off.pgm\n"
		"    points:\n      - [1, 2]\n      - [3.5, -4e-3]\n"
		"  - {plane: 1, group: 1, direction: 0, step: 1, hand_R: [0, -1, 0, 1, 0, 0, 0, 0, 1],\n"
		"     hand_t: [1, 2, 4], points: [[5, 6]]}\n";
	static const char alphabet[] = "[]{}:,-#\"'!&*|>? \n\t0123456789.eE+-abz~\\";
	char *dir = make_dataset(base), path[1100];
	snprintf(path, sizeof path, "%s/dataset.yaml", dir);
	char text[sizeof base * 3];
	int ok = 0, bad = 0;
	const char *env = getenv("LASERCAL_TEST_MUTATIONS"); /* longer campaigns by hand */
	int iterations = env ? atoi(env) : 3000;
	for (int it = 0; it < iterations; it++) {
		size_t n = sizeof base - 1;
		memcpy(text, base, n);
		int edits = 1 + (int)(rnd() * 4);
		for (int e = 0; e < edits; e++) {
			size_t at = (size_t)(rnd() * (double)n);
			double kind = rnd();
			if (kind < 0.5) { /* replace a byte */
				text[at] = alphabet[(size_t)(rnd() * (sizeof alphabet - 1))];
			} else if (kind < 0.75 && n > 10) { /* delete a run */
				size_t len = 1 + (size_t)(rnd() * 8);
				if (at + len > n)
					len = n - at;
				memmove(text + at, text + at + len, n - at - len);
				n -= len;
			} else if (n + 16 < sizeof text) { /* duplicate a run */
				size_t len = 1 + (size_t)(rnd() * 15);
				if (at + len > n)
					len = n - at;
				memmove(text + at + len, text + at, n - at);
				n += len;
			}
		}
		text[n] = 0;
		FILE *f = fopen(path, "wb");
		assert_non_null(f);
		fwrite(text, 1, n, f);
		fclose(f);
		lc_dataset ds;
		lc_diag diag = { "" };
		int rc = lc_dataset_load(dir, &ds, &diag);
		if (rc == 0) {
			ok++;
			assert_true(ds.n_samples > 0);
		} else {
			bad++;
			if (rc != LC_EDATA || !strstr(diag.msg, path))
				fail_msg("iteration %d: rc %d, message: %s\n%s", it, rc, diag.msg, text);
			assert_null(ds.samples);
		}
		lc_dataset_free(&ds);
	}
	print_message("mutations: %d loaded, %d refused\n", ok, bad);
	rm_tree(dir);
}

static void test_large_dataset_is_fast(void **state)
{
	(void)state;
	rng_state = lasercal_test_seed() ^ 0x1234;
	const size_t n = 210, np = 600;
	lc_sample *s = make_samples(n, np, 0);
	char *dir = make_tmpdir("dataset");
	lc_dataset_writer *w;
	lc_diag diag = { "" };
	assert_int_equal(lc_dataset_writer_open(dir, 640, 480, &w, &diag), 0);
	for (size_t i = 0; i < n; i++)
		assert_int_equal(lc_dataset_writer_append(w, &s[i], &diag), 0);
	assert_int_equal(lc_dataset_writer_close(w), 0);

	double best = 1e9;
	for (int rep = 0; rep < 3; rep++) {
		struct timespec t0, t1;
		lc_dataset ds;
		clock_gettime(CLOCK_MONOTONIC, &t0);
		int rc = lc_dataset_load(dir, &ds, &diag);
		clock_gettime(CLOCK_MONOTONIC, &t1);
		if (rc)
			fail_msg("%s", diag.msg);
		double ms = (double)(t1.tv_sec - t0.tv_sec) * 1e3 + (double)(t1.tv_nsec - t0.tv_nsec) / 1e6;
		print_message("load of %zu samples x %zu points: %.1f ms\n", n, np, ms);
		if (ms < best)
			best = ms;
		assert_int_equal(ds.n_samples, n);
		for (size_t i = 0; i < n; i++)
			assert_same_sample(&s[i], &ds.samples[i], i);
		lc_dataset_free(&ds);
	}
	/* a loose bound (sanitizer and valgrind builds run this too); the number
	 * that matters is the one printed */
	assert_true(best < 2000);
	free_samples(s, n);
	rm_tree(dir);
}

/* Dataset directories of runs started in one second: unique, named in the
 * order they were made, a removed name not reused (retention and --resume
 * take the last name as the newest run). */
static void test_unique_run_dirs(void **state)
{
	(void)state;
	char *root = make_tmpdir("unique"), dir[1024], want[1200];
	char *sub = lc_path_join(root, "datasets"); /* made by the call */
	lc_diag d;
	static const char *const stamp = "20261217T105925Z";
	static const char *const made[] = { "", "-1", "-2", "-3" };
	for (int i = 0; i < 3; i++) {
		assert_int_equal(lc_mkdir_unique(sub, stamp, dir, sizeof dir, &d), 0);
		snprintf(want, sizeof want, "%s/%s%s", sub, stamp, made[i]);
		assert_string_equal(dir, want);
	}
	/* the first two removed (retention): the next is -3, not the freed name */
	snprintf(want, sizeof want, "%s/%s", sub, stamp);
	assert_int_equal(rmdir(want), 0);
	snprintf(want, sizeof want, "%s/%s-1", sub, stamp);
	assert_int_equal(rmdir(want), 0);
	assert_int_equal(lc_mkdir_unique(sub, stamp, dir, sizeof dir, &d), 0);
	snprintf(want, sizeof want, "%s/%s%s", sub, stamp, made[3]);
	assert_string_equal(dir, want);
	/* other names (another second, a stray suffix) do not count */
	snprintf(want, sizeof want, "%s/%s-x9", sub, stamp);
	assert_int_equal(mkdir(want, 0755), 0);
	assert_int_equal(lc_mkdir_unique(sub, "20261217T105926Z", dir, sizeof dir, &d), 0);
	snprintf(want, sizeof want, "%s/20261217T105926Z", sub);
	assert_string_equal(dir, want);
	/* a root that cannot be made: the error names it */
	char bad[1100];
	snprintf(bad, sizeof bad, "%s/file", root);
	write_text(bad, "");
	snprintf(want, sizeof want, "%s/sub", bad);
	assert_int_equal(lc_mkdir_unique(want, stamp, dir, sizeof dir, &d), LC_EIO);
	assert_non_null(strstr(d.msg, bad));
	free(sub);
	rm_tree(root);
}

int main(void)
{
	enum { N_BAD = sizeof bad_cases / sizeof bad_cases[0] };
	struct CMUnitTest tests[N_BAD + 9];
	size_t n = 0;
	for (size_t i = 0; i < N_BAD; i++)
		tests[n++] = (struct CMUnitTest){ bad_cases[i].desc, test_bad_case, NULL, NULL,
						  (void *)&bad_cases[i] };
	tests[n++] = (struct CMUnitTest)cmocka_unit_test(test_good_with_extras);
	tests[n++] = (struct CMUnitTest)cmocka_unit_test(test_writer_round_trip);
	tests[n++] = (struct CMUnitTest)cmocka_unit_test(test_point_round_trip);
	tests[n++] = (struct CMUnitTest)cmocka_unit_test(test_writer_errors);
	tests[n++] = (struct CMUnitTest)cmocka_unit_test(test_fast_path_matches_libyaml);
	tests[n++] = (struct CMUnitTest)cmocka_unit_test(test_number_syntax);
	tests[n++] = (struct CMUnitTest)cmocka_unit_test(test_mutations);
	tests[n++] = (struct CMUnitTest)cmocka_unit_test(test_large_dataset_is_fast);
	tests[n++] = (struct CMUnitTest)cmocka_unit_test(test_unique_run_dirs);
	return _cmocka_run_group_tests("dataset", tests, n, NULL, NULL);
}
