/* Option values for the parsers that walk a driver's options mapping key by
 * key (the staubli driver, the transports): one value node checked against a
 * range or a list of names. Messages read "FILE:LINE: CTX: ..." (lc_yaml_fail);
 * every function returns 0 or LC_EDATA. */
#ifndef LASERCAL_OPTIONS_H
#define LASERCAL_OPTIONS_H

#include "lasercal/common.h"
#include "lasercal/yaml_util.h"

#ifdef __cplusplus
extern "C" {
#endif

/* A finite number in [lo, hi]. */
int lc_opt_double(lc_yaml_doc *d, yaml_node_t *n, const char *ctx, double lo, double hi,
		  double *out, lc_diag *diag);
/* An integer in [lo, hi]. */
int lc_opt_int(lc_yaml_doc *d, yaml_node_t *n, const char *ctx, int lo, int hi, int *out,
	       lc_diag *diag);
/* One of names[] (NULL-terminated): *out = its index; the message lists them. */
int lc_opt_choice(lc_yaml_doc *d, yaml_node_t *n, const char *ctx, const char *const *names,
		  int *out, lc_diag *diag);
/* A non-empty string shorter than size, copied into out. */
int lc_opt_string(lc_yaml_doc *d, yaml_node_t *n, const char *ctx, char *out, size_t size,
		  lc_diag *diag);

#ifdef __cplusplus
}
#endif
#endif
