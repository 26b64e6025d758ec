/* Bounded YAML loading: the document is composed here from libyaml's events
 * rather than by yaml_parser_load, so that depth and node count are checked
 * as each event arrives (a lexical pre-check can be blinded by quotes, and a
 * loaded document has already taken its memory), aliases are refused (one
 * node reached twice from a tree the readers walk), and anything after the
 * first document is an error instead of being ignored. */
#include "lasercal/yaml_util.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "lasercal/infile.h"

/* A dataset of 210 samples x 600 points is ~5 MB and, with every point
 * written as a list (nothing for the points fast path), ~380 000 nodes. */
const lc_yaml_limits lc_yaml_limits_config = { "configuration", 1u << 20, 64, 100000, LC_EINVAL };
const lc_yaml_limits lc_yaml_limits_dataset = { "dataset", 64u << 20, 64, 1000000, LC_EDATA };
const lc_yaml_limits lc_yaml_limits_result = { "result", 1u << 20, 64, 100000, LC_EDATA };
const lc_yaml_limits lc_yaml_limits_manifest = { "run manifest", 64u << 10, 64, 1000, LC_EDATA };
const lc_yaml_limits lc_yaml_limits_any = { "YAML file", 16u << 20, 64, 1000000, LC_EDATA };

#define DEPTH_CAP 256 /* the stack below; every limit's max_depth is under it */

typedef struct composer {
	yaml_document_t *doc;
	const lc_yaml_limits *lim;
	const char *file;
	lc_diag *diag;
	size_t nodes;
	unsigned depth;
	int open[DEPTH_CAP];    /* node ids of the collections being filled */
	int key[DEPTH_CAP];     /* per open mapping: the key waiting for its value, 0 none */
} composer;

/* What is wrong with a malformed input is reported with its kind's code. */
static int bad_input(const lc_yaml_limits *lim)
{
	return lim->bad_input ? lim->bad_input : LC_EDATA;
}

static int fail_at(composer *c, const yaml_mark_t *m, const char *what)
{
	return lc_fail(c->diag, bad_input(c->lim), "%s:%zu: not accepted: %s", c->file, m->line + 1, what);
}

/* Count a node against the limit before it is allocated. */
static int count_node(composer *c, const yaml_event_t *ev)
{
	if (++c->nodes <= c->lim->max_nodes)
		return 0;
	char what[128];
	snprintf(what, sizeof what, "more than %zu YAML nodes (the limit for %s files)", c->lim->max_nodes,
		 c->lim->what);
	return fail_at(c, &ev->start_mark, what);
}

/* Hang node id on the collection being filled (or make it the root). */
static int attach(composer *c, int id)
{
	if (c->depth == 0)
		return 0; /* the root: the first node added */
	int parent = c->open[c->depth - 1];
	yaml_node_t *p = yaml_document_get_node(c->doc, parent);
	int ok;
	if (p->type == YAML_SEQUENCE_NODE) {
		ok = yaml_document_append_sequence_item(c->doc, parent, id);
	} else if (!c->key[c->depth - 1]) {
		c->key[c->depth - 1] = id;
		return 0;
	} else {
		ok = yaml_document_append_mapping_pair(c->doc, parent, c->key[c->depth - 1], id);
		c->key[c->depth - 1] = 0;
	}
	return ok ? 0 : lc_fail(c->diag, LC_ENOMEM, "%s: out of memory while parsing", c->file);
}

static void set_marks(composer *c, int id, const yaml_event_t *ev)
{
	yaml_node_t *n = yaml_document_get_node(c->doc, id);
	n->start_mark = ev->start_mark;
	n->end_mark = ev->end_mark;
}

/* A tag as the document stores it: the parser's non-specific "!" and no tag
 * at all both become the default tag (as yaml_parser_load does). */
static const yaml_char_t *node_tag(const yaml_char_t *tag)
{
	return tag && strcmp((const char *)tag, "!") != 0 ? tag : NULL;
}

static int on_scalar(composer *c, yaml_event_t *ev)
{
	LC_TRY(count_node(c, ev));
	int id = yaml_document_add_scalar(c->doc, node_tag(ev->data.scalar.tag), ev->data.scalar.value,
					  (int)ev->data.scalar.length, ev->data.scalar.style);
	if (!id)
		return lc_fail(c->diag, LC_ENOMEM, "%s: out of memory while parsing", c->file);
	set_marks(c, id, ev);
	return attach(c, id);
}

static int on_collection_start(composer *c, yaml_event_t *ev)
{
	if (c->depth >= c->lim->max_depth) {
		char what[128];
		snprintf(what, sizeof what, "lists and mappings nested deeper than %u (the limit for %s files)",
			 c->lim->max_depth, c->lim->what);
		return fail_at(c, &ev->start_mark, what);
	}
	LC_TRY(count_node(c, ev));
	int id = ev->type == YAML_SEQUENCE_START_EVENT
			 ? yaml_document_add_sequence(c->doc, node_tag(ev->data.sequence_start.tag),
						      ev->data.sequence_start.style)
			 : yaml_document_add_mapping(c->doc, node_tag(ev->data.mapping_start.tag),
						     ev->data.mapping_start.style);
	if (!id)
		return lc_fail(c->diag, LC_ENOMEM, "%s: out of memory while parsing", c->file);
	set_marks(c, id, ev);
	LC_TRY(attach(c, id));
	c->open[c->depth] = id;
	c->key[c->depth] = 0;
	c->depth++;
	return 0;
}

static int on_collection_end(composer *c, yaml_event_t *ev)
{
	if (c->depth == 0)
		return fail_at(c, &ev->start_mark, "unbalanced YAML events");
	c->depth--;
	yaml_document_get_node(c->doc, c->open[c->depth])->end_mark = ev->end_mark;
	return 0;
}

static int parse_error(yaml_parser_t *p, const char *file, int err, lc_diag *diag)
{
	if (p->error == YAML_MEMORY_ERROR)
		return lc_fail(diag, LC_ENOMEM, "%s: out of memory while parsing", file);
	if (p->context)
		return lc_fail(diag, err, "%s:%zu: not valid YAML: %s (%s at line %zu)", file,
			       p->problem_mark.line + 1, p->problem ? p->problem : "error", p->context,
			       p->context_mark.line + 1);
	return lc_fail(diag, err, "%s:%zu: not valid YAML: %s", file, p->problem_mark.line + 1,
		       p->problem ? p->problem : "error");
}

/* Events to d->doc until the stream ends. */
static int compose(composer *c, yaml_parser_t *p, int *have_doc)
{
	int docs = 0;
	for (;;) {
		yaml_event_t ev;
		if (!yaml_parser_parse(p, &ev))
			return parse_error(p, c->file, bad_input(c->lim), c->diag);
		int rc = 0, done = 0;
		switch (ev.type) {
		case YAML_DOCUMENT_START_EVENT:
			if (docs++) {
				rc = fail_at(c, &ev.start_mark,
					     "a second YAML document starts here (a lasercal file holds one)");
				break;
			}
			if (!yaml_document_initialize(c->doc, NULL, NULL, NULL, ev.data.document_start.implicit,
						      1)) {
				rc = lc_fail(c->diag, LC_ENOMEM, "%s: out of memory while parsing", c->file);
				break;
			}
			*have_doc = 1;
			break;
		case YAML_SCALAR_EVENT: rc = on_scalar(c, &ev); break;
		case YAML_SEQUENCE_START_EVENT:
		case YAML_MAPPING_START_EVENT: rc = on_collection_start(c, &ev); break;
		case YAML_SEQUENCE_END_EVENT:
		case YAML_MAPPING_END_EVENT: rc = on_collection_end(c, &ev); break;
		case YAML_ALIAS_EVENT: {
			char what[160];
			snprintf(what, sizeof what,
				 "alias '*%.64s': lasercal files do not use YAML anchors and aliases; write the value out",
				 (const char *)ev.data.alias.anchor);
			rc = fail_at(c, &ev.start_mark, what);
			break;
		}
		case YAML_STREAM_END_EVENT: done = 1; break;
		default: break; /* stream start, document end */
		}
		yaml_event_delete(&ev);
		if (rc < 0)
			return rc;
		if (done)
			return 0;
	}
}

int lc_yaml_load_buffer_limited(lc_yaml_doc *d, const char *file, const unsigned char *buf,
				size_t len, const lc_yaml_limits *lim, lc_diag *diag)
{
	memset(d, 0, sizeof *d);
	if (!(d->file = strdup(file ? file : "(yaml)")))
		return lc_fail(diag, LC_ENOMEM, "out of memory");
	if (len > lim->max_bytes) {
		int rc = lc_fail(diag, bad_input(lim), "%s: %zu bytes, over the limit of %zu bytes for %s files", d->file,
				 len, lim->max_bytes, lim->what);
		lc_yaml_doc_free(d);
		return rc;
	}
	yaml_parser_t p;
	if (!yaml_parser_initialize(&p)) {
		lc_yaml_doc_free(d);
		return lc_fail(diag, LC_ENOMEM, "%s: cannot initialise the YAML parser", file);
	}
	yaml_parser_set_input_string(&p, buf, len);
	composer *c = calloc(1, sizeof *c);
	int rc = c ? 0 : lc_fail(diag, LC_ENOMEM, "out of memory");
	if (c) {
		*c = (composer){ .doc = &d->doc, .lim = lim, .file = d->file, .diag = diag };
		rc = compose(c, &p, &d->loaded);
		free(c);
	}
	yaml_parser_delete(&p);
	if (rc == 0 && !lc_yaml_root(d))
		rc = lc_fail(diag, bad_input(lim), "%s:1: empty document", d->file);
	if (rc < 0)
		lc_yaml_doc_free(d);
	else
		d->bad_input = bad_input(lim);
	return rc;
}

int lc_yaml_load_buffer(lc_yaml_doc *d, const char *file, const unsigned char *buf, size_t len,
			lc_diag *diag)
{
	return lc_yaml_load_buffer_limited(d, file, buf, len, &lc_yaml_limits_any, diag);
}

int lc_yaml_read_file_limited(const char *path, const lc_yaml_limits *lim, unsigned char **buf,
			      size_t *len, lc_diag *diag)
{
	int rc = lc_infile_read(path, lim->what, lim->max_bytes, buf, len, diag);
	/* a YAML input that cannot be read is its kind's error: a data error, or
	 * a configuration error for a configuration */
	return rc == LC_EIO || rc == LC_EDATA ? bad_input(lim) : rc;
}

int lc_yaml_read_file(const char *path, unsigned char **buf, size_t *len, lc_diag *diag)
{
	return lc_yaml_read_file_limited(path, &lc_yaml_limits_any, buf, len, diag);
}

int lc_yaml_load_file_limited(lc_yaml_doc *d, const char *path, const lc_yaml_limits *lim,
			      lc_diag *diag)
{
	unsigned char *buf;
	size_t len;
	memset(d, 0, sizeof *d);
	LC_TRY(lc_yaml_read_file_limited(path, lim, &buf, &len, diag));
	int rc = lc_yaml_load_buffer_limited(d, path, buf, len, lim, diag);
	free(buf);
	return rc;
}

int lc_yaml_load_file(lc_yaml_doc *d, const char *path, lc_diag *diag)
{
	return lc_yaml_load_file_limited(d, path, &lc_yaml_limits_any, diag);
}
