/* Transport config defaults and lookup shared by both transports. */
#include "lasercal/transport.h"

#include <stdio.h>
#include <string.h>

void lc_transport_config_default(lc_transport_config *cfg)
{
	memset(cfg, 0, sizeof *cfg);
	cfg->kind = LC_TRANSPORT_TCP;
	snprintf(cfg->host, sizeof cfg->host, "127.0.0.1");
	cfg->port = 5653;
	cfg->connect_timeout_s = 3.0;
	cfg->keepalive = 1;
	cfg->baud = 115200;
	cfg->databits = 8;
	cfg->parity = LC_PARITY_NONE;
	cfg->stopbits = 1;
	cfg->flow = LC_FLOW_NONE;
}

void lc_transport_describe(const lc_transport_config *cfg, char *buf, size_t size)
{
	if (cfg->kind == LC_TRANSPORT_TCP)
		snprintf(buf, size, "tcp %s:%d", cfg->host, cfg->port);
	else
		snprintf(buf, size, "serial %s %d %d%c%d", cfg->device, cfg->baud,
			 cfg->databits ? cfg->databits : 8, "NEO"[cfg->parity], cfg->stopbits);
}

const lc_transport_ops *lc_transport_for(const lc_transport_config *cfg)
{
	return cfg->kind == LC_TRANSPORT_SERIAL ? &lc_transport_serial : &lc_transport_tcp;
}
