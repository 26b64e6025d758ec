/* Byte transports for the robot link: a serial line (libserialport) and TCP.
 * One ops table per transport; state behind a handle. Reads wait at most a
 * given time so the link layer owns every timeout. */
#ifndef LASERCAL_TRANSPORT_H
#define LASERCAL_TRANSPORT_H

#include <stddef.h>

#include "lasercal/common.h"
#include "lasercal/yaml_util.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef enum lc_transport_kind { LC_TRANSPORT_TCP = 0, LC_TRANSPORT_SERIAL = 1 } lc_transport_kind;
typedef enum lc_parity { LC_PARITY_NONE = 0, LC_PARITY_EVEN, LC_PARITY_ODD } lc_parity;
typedef enum lc_flow { LC_FLOW_NONE = 0, LC_FLOW_RTSCTS, LC_FLOW_XONXOFF, LC_FLOW_DTRDSR } lc_flow;

typedef struct lc_transport_config {
	lc_transport_kind kind;
	/* tcp */
	char host[256];
	int port;
	double connect_timeout_s;
	int keepalive;            /* SO_KEEPALIVE with short probe intervals */
	/* serial */
	char device[256];
	int baud;
	int databits;             /* 8 unless told */
	lc_parity parity;
	int stopbits;             /* 1 or 2 */
	lc_flow flow;
} lc_transport_config;

/* Defaults: tcp 127.0.0.1:5653, 3 s connect, keepalive; serial 115200 8N1, no flow. */
void lc_transport_config_default(lc_transport_config *cfg);
/* The transports' keys in the options mapping of the driver that uses one
 * (drivers/transport/options.c): transport, host, port, keepalive (tcp);
 * device, baud, parity, stopbits, flow (serial). */
int lc_transport_is_key(const char *key);
/* Read those keys of map (NULL: none) into cfg, which holds the defaults or
 * the caller's earlier settings, and check that they fit together (serial
 * needs a device; host/port only with tcp, device only with serial). The
 * mapping's other keys are the owner's ("staubli"), which refuses those that
 * are neither its own nor lc_transport_is_key. Opens nothing: the same checks
 * for --check-config and for open. LC_EDATA "FILE:LINE: OWNER: key 'K': ...". */
int lc_transport_options_parse(lc_yaml_doc *d, yaml_node_t *map, const char *owner,
			       lc_transport_config *cfg, lc_diag *diag);
/* "tcp 127.0.0.1:5653" / "serial /dev/ttyS0 115200 8N1" for messages. */
void lc_transport_describe(const lc_transport_config *cfg, char *buf, size_t size);

typedef struct lc_transport_ops {
	const char *name;
	int (*open)(const lc_transport_config *cfg, void **state, lc_diag *diag);
	/* Up to len bytes: returns the count (> 0) as soon as any arrived,
	 * LC_ETIMEOUT after timeout_ms without a byte, LC_ELINK on EOF/error. */
	int (*read)(void *state, void *buf, size_t len, int timeout_ms, lc_diag *diag);
	/* All len bytes, or LC_ETIMEOUT / LC_ELINK. */
	int (*write)(void *state, const void *buf, size_t len, int timeout_ms, lc_diag *diag);
	/* Drop whatever input is buffered (stale replies after a reconnect). */
	void (*discard_input)(void *state);
	void (*close)(void *state);
} lc_transport_ops;

extern const lc_transport_ops lc_transport_tcp;
extern const lc_transport_ops lc_transport_serial;

/* The table for cfg->kind. */
const lc_transport_ops *lc_transport_for(const lc_transport_config *cfg);

#ifdef __cplusplus
}
#endif
#endif
