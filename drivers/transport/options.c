/* The transports' own option keys (transport, host, port, keepalive; device,
 * baud, parity, stopbits, flow), read from the options mapping of the driver
 * that uses a transport, and the option value checks those key-by-key parsers
 * share (lasercal/options.h). Opening a transport (tcp.c, serial.c) takes the
 * parsed lc_transport_config; nothing here touches a device or the network,
 * so --check-config and the driver's open run the same checks. */
#include "lasercal/options.h"
#include "lasercal/transport.h"

#include <stdio.h>
#include <string.h>

/* ---- option values ---- */

int lc_opt_choice(lc_yaml_doc *d, yaml_node_t *n, const char *ctx, const char *const *names,
		  int *out, lc_diag *diag)
{
	const char *s;
	LC_TRY(lc_yaml_get_string(d, n, ctx, &s, diag));
	char all[128] = "";
	for (int i = 0; names[i]; i++) {
		if (!strcmp(s, names[i]))
			return *out = i, 0;
		snprintf(all + strlen(all), sizeof all - strlen(all), "%s%s", i ? ", " : "", names[i]);
	}
	return lc_yaml_fail(d, n, ctx, diag, "'%s' is not one of %s", s, all);
}

int lc_opt_double(lc_yaml_doc *d, yaml_node_t *n, const char *ctx, double lo, double hi,
		  double *out, lc_diag *diag)
{
	LC_TRY(lc_yaml_get_double(d, n, ctx, LC_YAML_FINITE, out, diag));
	if (*out < lo || *out > hi)
		return lc_yaml_fail(d, n, ctx, diag, "%g is outside [%g, %g]", *out, lo, hi);
	return 0;
}

int lc_opt_int(lc_yaml_doc *d, yaml_node_t *n, const char *ctx, int lo, int hi, int *out,
	       lc_diag *diag)
{
	LC_TRY(lc_yaml_get_int(d, n, ctx, out, diag));
	if (*out < lo || *out > hi)
		return lc_yaml_fail(d, n, ctx, diag, "%d is outside [%d, %d]", *out, lo, hi);
	return 0;
}

int lc_opt_string(lc_yaml_doc *d, yaml_node_t *n, const char *ctx, char *out, size_t size,
		  lc_diag *diag)
{
	const char *s;
	LC_TRY(lc_yaml_get_string(d, n, ctx, &s, diag));
	if (!*s || strlen(s) >= size)
		return lc_yaml_fail(d, n, ctx, diag, "empty or too long (at most %zu bytes)", size - 1);
	snprintf(out, size, "%s", s);
	return 0;
}

/* ---- the transports' keys ---- */

static const char *const transport_keys[] = { "transport", "host", "port", "keepalive", "device",
					      "baud", "parity", "stopbits", "flow", NULL };

int lc_transport_is_key(const char *key)
{
	for (int i = 0; transport_keys[i]; i++)
		if (!strcmp(key, transport_keys[i]))
			return 1;
	return 0;
}

static int transport_key(lc_yaml_doc *d, const char *key, yaml_node_t *v, const char *ctx,
			 lc_transport_config *t, lc_diag *diag)
{
	static const char *const kinds[] = { "tcp", "serial", NULL };
	static const char *const parities[] = { "none", "even", "odd", NULL };
	static const char *const flows[] = { "none", "rtscts", "xonxoff", "dtrdsr", NULL };
	int iv;
	if (!strcmp(key, "transport")) {
		LC_TRY(lc_opt_choice(d, v, ctx, kinds, &iv, diag));
		t->kind = (lc_transport_kind)iv;
	} else if (!strcmp(key, "host")) {
		LC_TRY(lc_opt_string(d, v, ctx, t->host, sizeof t->host, diag));
	} else if (!strcmp(key, "port")) {
		LC_TRY(lc_opt_int(d, v, ctx, 1, 65535, &t->port, diag));
	} else if (!strcmp(key, "keepalive")) {
		LC_TRY(lc_yaml_get_bool(d, v, ctx, &t->keepalive, diag));
	} else if (!strcmp(key, "device")) {
		LC_TRY(lc_opt_string(d, v, ctx, t->device, sizeof t->device, diag));
	} else if (!strcmp(key, "baud")) {
		LC_TRY(lc_opt_int(d, v, ctx, 50, 4000000, &t->baud, diag));
	} else if (!strcmp(key, "parity")) {
		LC_TRY(lc_opt_choice(d, v, ctx, parities, &iv, diag));
		t->parity = (lc_parity)iv;
	} else if (!strcmp(key, "stopbits")) {
		LC_TRY(lc_opt_int(d, v, ctx, 1, 2, &t->stopbits, diag));
	} else if (!strcmp(key, "flow")) {
		LC_TRY(lc_opt_choice(d, v, ctx, flows, &iv, diag));
		t->flow = (lc_flow)iv;
	}
	return 0;
}

int lc_transport_options_parse(lc_yaml_doc *d, yaml_node_t *map, const char *owner,
			       lc_transport_config *t, lc_diag *diag)
{
	if (!map)
		return 0;
	char where[64];
	snprintf(where, sizeof where, "%s options", owner);
	LC_TRY(lc_yaml_check_map(d, map, where, diag));
	for (yaml_node_pair_t *p = map->data.mapping.pairs.start; p < map->data.mapping.pairs.top; p++) {
		yaml_node_t *k = yaml_document_get_node(&d->doc, p->key);
		yaml_node_t *v = yaml_document_get_node(&d->doc, p->value);
		const char *key = k && k->type == YAML_SCALAR_NODE ? (const char *)k->data.scalar.value : "";
		if (!lc_transport_is_key(key))
			continue; /* the owner's key: it checks those */
		char ctx[96];
		snprintf(ctx, sizeof ctx, "%.40s: key '%.40s'", owner, key);
		LC_TRY(transport_key(d, key, v, ctx, t, diag));
	}
	if (t->kind == LC_TRANSPORT_SERIAL && !t->device[0])
		return lc_yaml_fail(d, map, where, diag,
				    "transport serial needs 'device' (e.g. device: /dev/ttyUSB0)");
	if (t->kind == LC_TRANSPORT_TCP && lc_yaml_map_get(d, map, "device"))
		return lc_yaml_fail(d, lc_yaml_map_key(d, map, "device"), where, diag,
				    "'device' is for transport: serial; this is transport: tcp "
				    "(set transport: serial, or use host and port)");
	if (t->kind == LC_TRANSPORT_SERIAL && (lc_yaml_map_get(d, map, "host") || lc_yaml_map_get(d, map, "port")))
		return lc_yaml_fail(d, lc_yaml_map_key(d, map, lc_yaml_map_get(d, map, "host") ? "host" : "port"),
				    where, diag,
				    "'host' and 'port' are for transport: tcp; this is transport: serial "
				    "(set transport: tcp, or use device)");
	return 0;
}
