/* Small helpers over libyaml shared by the dataset and result readers/writers:
 * load a document with the file name kept for messages, typed getters that
 * name the file, the line of the offending node and a caller-given context
 * ("sample 3: key 'hand_R'"), and number/string formatting for writers. */
#ifndef LASERCAL_YAML_UTIL_H
#define LASERCAL_YAML_UTIL_H

#include <stddef.h>
#include <stdio.h>

#include <yaml.h>

#include "lasercal/common.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ---- writing ---- */

/* Enough room for any double formatted by lc_yaml_fmt_double. */
#define LC_YAML_NUM_MAX 40

/* Format v so that it reads back bit-identical (the shortest of %.15g..%.17g)
 * and is a float to YAML 1.1 and 1.2 resolvers alike (always a '.', signed
 * exponent): 1 -> "1.0", 1e-05 -> "1.0e-05"; NaN -> ".nan", inf -> ".inf". */
const char *lc_yaml_fmt_double(char buf[LC_YAML_NUM_MAX], double v);
/* A flow sequence of doubles: "[1.0, 2.5, 3.0]". */
void lc_yaml_put_doubles(FILE *f, const double *v, size_t n);
/* A double-quoted YAML string with escapes. */
void lc_yaml_put_string(FILE *f, const char *s);

/* ---- reading ---- */

typedef struct lc_yaml_doc {
	yaml_document_t doc;
	char *file;  /* shown in messages */
	int loaded;
	int bad_input; /* the code of a malformed value in it (0: LC_EDATA), as loaded */
} lc_yaml_doc;

/* Bounds on one kind of YAML input, enforced while the file is read and
 * while its events arrive from the parser (src/formats/yaml_load.c), so that
 * no input can take more than about max_bytes + 200 bytes per node of memory
 * nor nest deep enough to make the scanner slow. */
typedef struct lc_yaml_limits {
	const char *what;   /* "configuration", "dataset", ... in messages */
	size_t max_bytes;   /* the file or buffer */
	unsigned max_depth; /* lists and mappings nested inside each other */
	size_t max_nodes;   /* scalars, lists and mappings */
	/* The code of what is wrong with a malformed input of this kind, from the
	 * lowest layer up: 0 = LC_EDATA for a data file (a dataset, a result:
	 * exit 4), LC_EINVAL for a configuration (exit 2). The getters and
	 * lc_yaml_fail use the loaded document's. LC_ENOMEM stays LC_ENOMEM. */
	int bad_input;
} lc_yaml_limits;
extern const lc_yaml_limits lc_yaml_limits_config;   /* -c FILE, the built-in cell */
extern const lc_yaml_limits lc_yaml_limits_dataset;  /* DIR/dataset.yaml */
extern const lc_yaml_limits lc_yaml_limits_result;   /* result files, truth.yaml */
extern const lc_yaml_limits lc_yaml_limits_manifest; /* DIR/run.yaml */
extern const lc_yaml_limits lc_yaml_limits_any;      /* anything else (tools, tests) */

/* Parse buf (len bytes), which must hold exactly one document: a second one,
 * an alias (*name), or a limit exceeded is LC_EDATA naming FILE:LINE, as is
 * anything that is not YAML or an empty document. `file` names it in
 * messages. The _limited forms take the limits of the input's kind; the
 * others use lc_yaml_limits_any. */
int lc_yaml_load_buffer_limited(lc_yaml_doc *d, const char *file, const unsigned char *buf,
				size_t len, const lc_yaml_limits *lim, lc_diag *diag);
int lc_yaml_load_buffer(lc_yaml_doc *d, const char *file, const unsigned char *buf, size_t len,
			lc_diag *diag);
/* Read the whole file into a malloc'ed, NUL-terminated buffer: a regular file
 * of at most lim->max_bytes, opened without blocking (lasercal/infile.h).
 * LC_EDATA when it cannot be opened or read, is not a regular file or is too
 * large (the message names the file). */
int lc_yaml_read_file_limited(const char *path, const lc_yaml_limits *lim, unsigned char **buf,
			      size_t *len, lc_diag *diag);
int lc_yaml_read_file(const char *path, unsigned char **buf, size_t *len, lc_diag *diag);
int lc_yaml_load_file_limited(lc_yaml_doc *d, const char *path, const lc_yaml_limits *lim,
			      lc_diag *diag);
int lc_yaml_load_file(lc_yaml_doc *d, const char *path, lc_diag *diag);
void lc_yaml_doc_free(lc_yaml_doc *d);

yaml_node_t *lc_yaml_root(lc_yaml_doc *d);
/* 1-based line of the node's start. */
int lc_yaml_line(const yaml_node_t *n);
/* The value of `key` in mapping map, or NULL. */
yaml_node_t *lc_yaml_map_get(lc_yaml_doc *d, yaml_node_t *map, const char *key);
/* The key node of `key` in mapping map (for its line), or NULL. */
yaml_node_t *lc_yaml_map_key(lc_yaml_doc *d, yaml_node_t *map, const char *key);
/* Require n to be a mapping whose scalar keys are all distinct. */
int lc_yaml_check_map(lc_yaml_doc *d, yaml_node_t *n, const char *ctx, lc_diag *diag);
/* Items of a sequence node; NULL/0 when n is not a sequence. */
size_t lc_yaml_seq_len(const yaml_node_t *n);
yaml_node_t *lc_yaml_seq_at(lc_yaml_doc *d, const yaml_node_t *n, size_t i);

/* Whether a plain scalar spells null (~, null, empty). */
int lc_yaml_is_null(const yaml_node_t *n);
/* "a mapping", "a string", "a number", ... for messages. */
const char *lc_yaml_kind(const yaml_node_t *n);

/* Typed getters. ctx (may be NULL) says where in the document, e.g.
 * "sample 3: key 'hand_R'"; messages read "FILE:LINE: CTX: expected ...". */
#define LC_YAML_FINITE 0      /* reject NaN and infinities */
#define LC_YAML_ALLOW_NAN 1   /* .nan/.inf accepted */
int lc_yaml_get_double(lc_yaml_doc *d, yaml_node_t *n, const char *ctx, int flags, double *out,
		       lc_diag *diag);
int lc_yaml_get_int(lc_yaml_doc *d, yaml_node_t *n, const char *ctx, int *out, lc_diag *diag);
int lc_yaml_get_bool(lc_yaml_doc *d, yaml_node_t *n, const char *ctx, int *out, lc_diag *diag);
/* A sequence of exactly `count` numbers. */
int lc_yaml_get_doubles(lc_yaml_doc *d, yaml_node_t *n, const char *ctx, int flags, double *out,
			size_t count, lc_diag *diag);
/* Any non-null scalar, as text (a plain 123 is the string "123"); returns a pointer into the document, valid until lc_yaml_doc_free. */
int lc_yaml_get_string(lc_yaml_doc *d, yaml_node_t *n, const char *ctx, const char **out,
		       lc_diag *diag);

/* Strict number syntax shared by every reader (no hex, no bare "nan"):
 * [-+]?(digits[.digits*]|.digits)([eE][-+]?digits)? or .nan/.inf forms.
 * Returns 1 and *out when s[0..len) is a number, 0 otherwise. */
int lc_yaml_parse_number(const char *s, size_t len, double *out);
/* The longest number of that syntax at s (not past end): returns the end of it,
 * or NULL when s does not start with one. */
const char *lc_yaml_scan_number(const char *s, const char *end, double *out);
/* [-+]?digits within int range. */
int lc_yaml_parse_int(const char *s, size_t len, int *out);

/* Fail with "FILE:LINE: CTX: <fmt>" (line of node n, 0 when n is NULL). */
int lc_yaml_fail(lc_yaml_doc *d, const yaml_node_t *n, const char *ctx, lc_diag *diag,
		 const char *fmt, ...) __attribute__((format(printf, 5, 6)));

#ifdef __cplusplus
}
#endif
#endif
