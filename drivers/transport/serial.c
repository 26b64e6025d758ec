/* Serial transport over libserialport: 8 data bits unless told, parity, stop
 * bits and flow control from config. Reads wait for the first byte with
 * sp_wait and then take what is buffered, so a reply line is never split by
 * a whole-buffer timeout. */
#include "lasercal/transport.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <libserialport.h>

typedef struct serial_state {
	struct sp_port *port;
	struct sp_event_set *rx;
	char name[300];
} serial_state;

static int sp_fail(lc_diag *diag, const char *dev, const char *what, enum sp_return r)
{
	char *m = r == SP_ERR_FAIL ? sp_last_error_message() : NULL;
	lc_fail(diag, LC_ELINK, "serial %s: %s: %s", dev, what,
		m ? m : r == SP_ERR_ARG ? "invalid argument or not a serial port" :
		r == SP_ERR_SUPP ? "not supported by this port" : r == SP_ERR_MEM ? "out of memory" :
		"failed");
	if (m)
		sp_free_error_message(m);
	return LC_ELINK;
}

static void serial_close(void *state)
{
	serial_state *s = state;
	if (!s)
		return;
	if (s->rx)
		sp_free_event_set(s->rx);
	if (s->port) {
		sp_close(s->port);
		sp_free_port(s->port);
	}
	free(s);
}

static int serial_open(const lc_transport_config *cfg, void **state, lc_diag *diag)
{
	serial_state *s = calloc(1, sizeof *s);
	if (!s)
		return lc_fail(diag, LC_ENOMEM, "serial: out of memory");
	snprintf(s->name, sizeof s->name, "serial %s", cfg->device);
	enum sp_return r = sp_get_port_by_name(cfg->device, &s->port);
	if (r != SP_OK) {
		s->port = NULL;
		serial_close(s);
		return sp_fail(diag, cfg->device, "no such port", r);
	}
	if ((r = sp_open(s->port, SP_MODE_READ_WRITE)) != SP_OK) {
		sp_free_port(s->port);
		s->port = NULL;
		serial_close(s);
		return sp_fail(diag, cfg->device, "open", r);
	}
	static const enum sp_parity par[] = { SP_PARITY_NONE, SP_PARITY_EVEN, SP_PARITY_ODD };
	static const enum sp_flowcontrol fl[] = { SP_FLOWCONTROL_NONE, SP_FLOWCONTROL_RTSCTS,
						  SP_FLOWCONTROL_XONXOFF, SP_FLOWCONTROL_DTRDSR };
	const char *what = "baud rate";
	if ((r = sp_set_baudrate(s->port, cfg->baud)) != SP_OK ||
	    (what = "data bits", r = sp_set_bits(s->port, cfg->databits ? cfg->databits : 8)) != SP_OK ||
	    (what = "parity", r = sp_set_parity(s->port, par[cfg->parity])) != SP_OK ||
	    (what = "stop bits", r = sp_set_stopbits(s->port, cfg->stopbits)) != SP_OK ||
	    (what = "flow control", r = sp_set_flowcontrol(s->port, fl[cfg->flow])) != SP_OK ||
	    (what = "event set", r = sp_new_event_set(&s->rx)) != SP_OK ||
	    (what = "event set", r = sp_add_port_events(s->rx, s->port, SP_EVENT_RX_READY)) != SP_OK) {
		int rc = sp_fail(diag, cfg->device, what, r);
		serial_close(s);
		return rc;
	}
	sp_flush(s->port, SP_BUF_BOTH);
	*state = s;
	return 0;
}

static int serial_read(void *state, void *buf, size_t len, int timeout_ms, lc_diag *diag)
{
	serial_state *s = state;
	enum sp_return r = sp_nonblocking_read(s->port, buf, len);
	if (r == 0 && timeout_ms > 0) {
		if ((r = sp_wait(s->rx, (unsigned)timeout_ms)) < 0)
			return sp_fail(diag, s->name + 7, "wait", r);
		r = sp_nonblocking_read(s->port, buf, len);
	}
	if (r < 0)
		return sp_fail(diag, s->name + 7, "read", r);
	return r == 0 ? LC_ETIMEOUT : (int)r;
}

static int serial_write(void *state, const void *buf, size_t len, int timeout_ms, lc_diag *diag)
{
	serial_state *s = state;
	enum sp_return r = sp_blocking_write(s->port, buf, len, (unsigned)(timeout_ms > 0 ? timeout_ms : 1));
	if (r < 0)
		return sp_fail(diag, s->name + 7, "write", r);
	if ((size_t)r < len)
		return lc_fail(diag, LC_ETIMEOUT, "%s: write timed out (flow control held?)", s->name);
	return 0;
}

static void serial_discard_input(void *state)
{
	serial_state *s = state;
	sp_flush(s->port, SP_BUF_INPUT);
}

const lc_transport_ops lc_transport_serial = {
	.name = "serial",
	.open = serial_open,
	.read = serial_read,
	.write = serial_write,
	.discard_input = serial_discard_input,
	.close = serial_close,
};
