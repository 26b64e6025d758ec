/* The real libaravis calls of the aravis camera driver (see aravis_sys.h):
 * thin wrappers that turn GErrors into lc_arv_status codes and messages. */
#include "aravis_sys.h"

#include <stdio.h>
#include <string.h>

#include <arv.h>

typedef struct arv_handle {
	ArvCamera *camera;
	ArvDevice *device; /* the camera's, not a reference of ours */
	ArvStream *stream;
	gulong lost_handler;
	gint lost;         /* set by Aravis's heartbeat thread: atomic */
} arv_handle;

/* GError -> status: which errors mean "not there", "refused", "no answer". */
static int fail(GError *e, lc_arv_error *err, const char *what)
{
	int kind = LC_ARV_EOTHER;
	if (e && e->domain == ARV_DEVICE_ERROR) {
		switch (e->code) {
		case ARV_DEVICE_ERROR_FEATURE_NOT_FOUND:
		case ARV_DEVICE_ERROR_NOT_FOUND:
		case ARV_DEVICE_ERROR_GENICAM_NOT_FOUND:
		case ARV_DEVICE_ERROR_NO_STREAM_CHANNEL:
			kind = LC_ARV_ENOTFOUND;
			break;
		case ARV_DEVICE_ERROR_NOT_CONNECTED:
		case ARV_DEVICE_ERROR_TRANSFER_ERROR:
		case ARV_DEVICE_ERROR_TIMEOUT:
		case ARV_DEVICE_ERROR_PROTOCOL_ERROR:
			kind = LC_ARV_ELINK;
			break;
		case ARV_DEVICE_ERROR_UNKNOWN:
			break;
		default: /* wrong feature type, invalid parameter, write protect, access denied, busy, ... */
			kind = LC_ARV_EREFUSED;
			break;
		}
	} else if (e && e->domain == ARV_GC_ERROR) {
		switch (e->code) {
		case ARV_GC_ERROR_NODE_NOT_FOUND:
		case ARV_GC_ERROR_ENUM_ENTRY_NOT_FOUND:
		case ARV_GC_ERROR_PROPERTY_NOT_DEFINED:
		case ARV_GC_ERROR_PVALUE_NOT_DEFINED:
		case ARV_GC_ERROR_EMPTY_ENUMERATION:
			kind = LC_ARV_ENOTFOUND;
			break;
		default: /* out of range, read only, invalid length, ... */
			kind = LC_ARV_EREFUSED;
			break;
		}
	}
	if (err)
		snprintf(err->msg, sizeof err->msg, "%s: %s", what, e ? e->message : "failed");
	g_clear_error(&e);
	return kind;
}

#define CALL(what, expr)                                  \
	do {                                              \
		GError *e_ = NULL;                        \
		expr;                                     \
		if (e_)                                   \
			return fail(e_, err, what);       \
	} while (0)

static void copy_str(char *dst, size_t len, const char *src)
{
	snprintf(dst, len, "%s", src ? src : "");
}

static int sys_list(lc_arv_device_info *out, int max, int *n, lc_arv_error *err)
{
	(void)err;
	arv_update_device_list();
	unsigned count = arv_get_n_devices();
	*n = 0;
	for (unsigned i = 0; i < count && *n < max; i++) {
		lc_arv_device_info *d = &out[(*n)++];
		copy_str(d->id, sizeof d->id, arv_get_device_id(i));
		copy_str(d->serial, sizeof d->serial, arv_get_device_serial_nbr(i));
		copy_str(d->address, sizeof d->address, arv_get_device_address(i));
		copy_str(d->vendor, sizeof d->vendor, arv_get_device_vendor(i));
		copy_str(d->model, sizeof d->model, arv_get_device_model(i));
		copy_str(d->protocol, sizeof d->protocol, arv_get_device_protocol(i));
	}
	return LC_ARV_OK;
}

static void on_control_lost(ArvDevice *device, gpointer data)
{
	(void)device;
	g_atomic_int_set(&((arv_handle *)data)->lost, 1);
}

static int sys_open(const char *id, void **cam, lc_arv_error *err)
{
	*cam = NULL;
	arv_handle *h = g_new0(arv_handle, 1);
	GError *e = NULL;
	h->camera = arv_camera_new(id, &e);
	if (!h->camera) {
		g_free(h);
		return fail(e, err, "arv_camera_new");
	}
	h->device = arv_camera_get_device(h->camera);
	/* a value out of a feature's range, or a write to a read-only one, is an
	 * error here, not something the camera may or may not catch */
	arv_camera_set_range_check_policy(h->camera, ARV_RANGE_CHECK_POLICY_ENABLE);
	arv_camera_set_access_check_policy(h->camera, ARV_ACCESS_CHECK_POLICY_ENABLE);
	h->lost_handler = g_signal_connect(h->device, "control-lost", G_CALLBACK(on_control_lost), h);
	*cam = h;
	return LC_ARV_OK;
}

static void sys_close(void *cam, int stop)
{
	arv_handle *h = cam;
	if (!h)
		return;
	if (h->stream) {
		if (stop && !g_atomic_int_get(&h->lost))
			arv_camera_stop_acquisition(h->camera, NULL);
		/* stops the receiver thread, frees the queued buffers */
		g_object_unref(h->stream);
	}
	g_signal_handler_disconnect(h->device, h->lost_handler);
	g_object_unref(h->camera);
	g_free(h);
}

static int sys_info(void *cam, lc_arv_device_info *d, lc_arv_error *err)
{
	arv_handle *h = cam;
	memset(d, 0, sizeof *d);
	const char *s;
	CALL("DeviceID", s = arv_camera_get_device_id(h->camera, &e_));
	copy_str(d->id, sizeof d->id, s);
	CALL("DeviceSerialNumber", s = arv_camera_get_device_serial_number(h->camera, &e_));
	copy_str(d->serial, sizeof d->serial, s);
	CALL("DeviceVendorName", s = arv_camera_get_vendor_name(h->camera, &e_));
	copy_str(d->vendor, sizeof d->vendor, s);
	CALL("DeviceModelName", s = arv_camera_get_model_name(h->camera, &e_));
	copy_str(d->model, sizeof d->model, s);
	if (arv_camera_is_gv_device(h->camera)) {
		copy_str(d->protocol, sizeof d->protocol, "GigEVision");
		GSocketAddress *a = arv_gv_device_get_device_address(ARV_GV_DEVICE(h->device));
		if (a) {
			char *ip = g_inet_address_to_string(g_inet_socket_address_get_address(G_INET_SOCKET_ADDRESS(a)));
			copy_str(d->address, sizeof d->address, ip);
			g_free(ip);
		}
	} else {
		copy_str(d->protocol, sizeof d->protocol, arv_camera_is_uv_device(h->camera) ? "USB3Vision" : "other");
	}
	return LC_ARV_OK;
}

static int sys_is_gv(void *cam)
{
	return arv_camera_is_gv_device(((arv_handle *)cam)->camera);
}

static int sys_control_lost(void *cam)
{
	return g_atomic_int_get(&((arv_handle *)cam)->lost);
}

/* ----------------------------------------------------------- features --- */

static lc_arv_feature_kind sys_feature_kind(void *cam, const char *name)
{
	ArvGcNode *n = arv_device_get_feature(((arv_handle *)cam)->device, name);
	if (!n)
		return LC_ARV_FEATURE_NONE;
	/* enumerations are integers too: the most specific first */
	if (ARV_IS_GC_ENUMERATION(n))
		return LC_ARV_FEATURE_ENUMERATION;
	if (ARV_IS_GC_COMMAND(n))
		return LC_ARV_FEATURE_COMMAND;
	if (ARV_IS_GC_BOOLEAN(n))
		return LC_ARV_FEATURE_BOOLEAN;
	if (ARV_IS_GC_INTEGER(n))
		return LC_ARV_FEATURE_INTEGER;
	if (ARV_IS_GC_FLOAT(n))
		return LC_ARV_FEATURE_FLOAT;
	if (ARV_IS_GC_STRING(n))
		return LC_ARV_FEATURE_STRING;
	return LC_ARV_FEATURE_OTHER;
}

#define CAM(c) (((arv_handle *)(c))->camera)

static int sys_set_integer(void *cam, const char *name, int64_t v, lc_arv_error *err)
{
	CALL(name, arv_camera_set_integer(CAM(cam), name, v, &e_));
	return LC_ARV_OK;
}

static int sys_get_integer(void *cam, const char *name, int64_t *v, lc_arv_error *err)
{
	gint64 x;
	CALL(name, x = arv_camera_get_integer(CAM(cam), name, &e_));
	*v = x;
	return LC_ARV_OK;
}

static int sys_set_float(void *cam, const char *name, double v, lc_arv_error *err)
{
	CALL(name, arv_camera_set_float(CAM(cam), name, v, &e_));
	return LC_ARV_OK;
}

static int sys_get_float(void *cam, const char *name, double *v, lc_arv_error *err)
{
	double x;
	CALL(name, x = arv_camera_get_float(CAM(cam), name, &e_));
	*v = x;
	return LC_ARV_OK;
}

static int sys_set_boolean(void *cam, const char *name, int v, lc_arv_error *err)
{
	CALL(name, arv_camera_set_boolean(CAM(cam), name, v ? TRUE : FALSE, &e_));
	return LC_ARV_OK;
}

static int sys_get_boolean(void *cam, const char *name, int *v, lc_arv_error *err)
{
	gboolean x;
	CALL(name, x = arv_camera_get_boolean(CAM(cam), name, &e_));
	*v = x ? 1 : 0;
	return LC_ARV_OK;
}

static int sys_set_string(void *cam, const char *name, const char *v, lc_arv_error *err)
{
	CALL(name, arv_camera_set_string(CAM(cam), name, v, &e_));
	return LC_ARV_OK;
}

static int sys_get_string(void *cam, const char *name, char *out, size_t len, lc_arv_error *err)
{
	const char *s;
	CALL(name, s = arv_camera_get_string(CAM(cam), name, &e_));
	copy_str(out, len, s);
	return LC_ARV_OK;
}

static int sys_execute(void *cam, const char *name, lc_arv_error *err)
{
	CALL(name, arv_camera_execute_command(CAM(cam), name, &e_));
	return LC_ARV_OK;
}

/* ------------------------------------------------------------ helpers --- */

#define SET_DOUBLE(fn, what)                                                   \
	static int sys_set_##fn(void *cam, double v, lc_arv_error *err)        \
	{                                                                      \
		CALL(what, arv_camera_set_##fn(CAM(cam), v, &e_));             \
		return LC_ARV_OK;                                              \
	}                                                                      \
	static int sys_get_##fn(void *cam, double *v, lc_arv_error *err)       \
	{                                                                      \
		double x;                                                      \
		CALL(what, x = arv_camera_get_##fn(CAM(cam), &e_));            \
		*v = x;                                                        \
		return LC_ARV_OK;                                              \
	}
SET_DOUBLE(exposure_time, "exposure time")
SET_DOUBLE(gain, "gain")
SET_DOUBLE(black_level, "black level")
SET_DOUBLE(frame_rate, "frame rate")

static int sys_set_pixel_format(void *cam, const char *name, lc_arv_error *err)
{
	CALL("PixelFormat", arv_camera_set_pixel_format_from_string(CAM(cam), name, &e_));
	return LC_ARV_OK;
}

static int sys_get_pixel_format(void *cam, uint32_t *code, char *name, size_t len, lc_arv_error *err)
{
	ArvPixelFormat f;
	const char *s;
	CALL("PixelFormat", f = arv_camera_get_pixel_format(CAM(cam), &e_));
	CALL("PixelFormat", s = arv_camera_get_pixel_format_as_string(CAM(cam), &e_));
	*code = (uint32_t)f;
	copy_str(name, len, s);
	return LC_ARV_OK;
}

static int sys_set_region(void *cam, int x, int y, int w, int h, lc_arv_error *err)
{
	CALL("region (OffsetX, OffsetY, Width, Height)", arv_camera_set_region(CAM(cam), x, y, w, h, &e_));
	return LC_ARV_OK;
}

static int sys_get_region(void *cam, int *x, int *y, int *w, int *h, lc_arv_error *err)
{
	CALL("region (OffsetX, OffsetY, Width, Height)", arv_camera_get_region(CAM(cam), x, y, w, h, &e_));
	return LC_ARV_OK;
}

static int sys_set_trigger(void *cam, const char *source, lc_arv_error *err)
{
	CALL("trigger (TriggerSelector FrameStart, TriggerMode, TriggerSource)",
	     arv_camera_set_trigger(CAM(cam), source, &e_));
	return LC_ARV_OK;
}

static int sys_clear_triggers(void *cam, lc_arv_error *err)
{
	CALL("TriggerMode Off", arv_camera_clear_triggers(CAM(cam), &e_));
	return LC_ARV_OK;
}

static int sys_software_trigger(void *cam, lc_arv_error *err)
{
	CALL("TriggerSoftware", arv_camera_software_trigger(CAM(cam), &e_));
	return LC_ARV_OK;
}

static int sys_payload(void *cam, size_t *bytes, lc_arv_error *err)
{
	guint p;
	CALL("PayloadSize", p = arv_camera_get_payload(CAM(cam), &e_));
	*bytes = p;
	return LC_ARV_OK;
}

static int sys_gv_set_packet_size(void *cam, int bytes, lc_arv_error *err)
{
	CALL("GevSCPSPacketSize", arv_camera_gv_set_packet_size(CAM(cam), bytes, &e_));
	return LC_ARV_OK;
}

static int sys_gv_auto_packet_size(void *cam, int *bytes, lc_arv_error *err)
{
	guint p;
	CALL("packet size negotiation", p = arv_camera_gv_auto_packet_size(CAM(cam), &e_));
	*bytes = (int)p;
	return LC_ARV_OK;
}

static int sys_gv_get_packet_size(void *cam, int *bytes, lc_arv_error *err)
{
	guint p;
	CALL("GevSCPSPacketSize", p = arv_camera_gv_get_packet_size(CAM(cam), &e_));
	*bytes = (int)p;
	return LC_ARV_OK;
}

static int sys_gv_set_packet_delay_ns(void *cam, int64_t ns, lc_arv_error *err)
{
	CALL("GevSCPD", arv_camera_gv_set_packet_delay(CAM(cam), ns, &e_));
	return LC_ARV_OK;
}

static int sys_gv_get_packet_delay_ns(void *cam, int64_t *ns, lc_arv_error *err)
{
	gint64 x;
	CALL("GevSCPD", x = arv_camera_gv_get_packet_delay(CAM(cam), &e_));
	*ns = x;
	return LC_ARV_OK;
}

/* ------------------------------------------------------------- stream --- */

static int sys_stream_open(void *cam, const lc_arv_stream_cfg *cfg, lc_arv_error *err)
{
	arv_handle *h = cam;
	GError *e = NULL;
	size_t payload = 0;
	int rc = sys_payload(cam, &payload, err);
	if (rc < 0)
		return rc;
	h->stream = arv_camera_create_stream(h->camera, NULL, NULL, &e);
	if (!h->stream)
		return fail(e, err, "arv_camera_create_stream");
	if (ARV_IS_GV_STREAM(h->stream)) {
		g_object_set(h->stream, "packet-resend",
			     cfg->packet_resend ? ARV_GV_STREAM_PACKET_RESEND_ALWAYS : ARV_GV_STREAM_PACKET_RESEND_NEVER,
			     NULL);
		if (cfg->packet_timeout_us)
			g_object_set(h->stream, "packet-timeout", (guint)cfg->packet_timeout_us, NULL);
		if (cfg->frame_retention_us)
			g_object_set(h->stream, "frame-retention", (guint)cfg->frame_retention_us, NULL);
	}
	for (int i = 0; i < cfg->buffers; i++)
		arv_stream_push_buffer(h->stream, arv_buffer_new_allocate(payload));
	return LC_ARV_OK;
}

static int sys_start(void *cam, lc_arv_error *err)
{
	CALL("AcquisitionMode Continuous", arv_camera_set_acquisition_mode(CAM(cam), ARV_ACQUISITION_MODE_CONTINUOUS, &e_));
	CALL("AcquisitionStart", arv_camera_start_acquisition(CAM(cam), &e_));
	return LC_ARV_OK;
}

static int sys_stop(void *cam, lc_arv_error *err)
{
	CALL("AcquisitionStop", arv_camera_stop_acquisition(CAM(cam), &e_));
	return LC_ARV_OK;
}

static int sys_pop(void *cam, uint64_t timeout_us, void **buf)
{
	ArvBuffer *b = arv_stream_timeout_pop_buffer(((arv_handle *)cam)->stream, timeout_us);
	*buf = b;
	return b != NULL;
}

static void sys_buffer_info(void *buf, lc_arv_buffer_info *info)
{
	ArvBuffer *b = buf;
	memset(info, 0, sizeof *info);
	info->frame_id = arv_buffer_get_frame_id(b);
	info->system_ns = (int64_t)arv_buffer_get_system_timestamp(b);
	switch (arv_buffer_get_status(b)) {
	case ARV_BUFFER_STATUS_SUCCESS:
		break;
	case ARV_BUFFER_STATUS_TIMEOUT:
	case ARV_BUFFER_STATUS_MISSING_PACKETS:
	case ARV_BUFFER_STATUS_WRONG_PACKET_ID:
		info->status = LC_ARV_BUF_INCOMPLETE;
		return;
	case ARV_BUFFER_STATUS_SIZE_MISMATCH:
		info->status = LC_ARV_BUF_SIZE_MISMATCH;
		return;
	case ARV_BUFFER_STATUS_ABORTED:
		info->status = LC_ARV_BUF_ABORTED;
		return;
	default:
		info->status = LC_ARV_BUF_OTHER;
		return;
	}
	ArvBufferPayloadType t = arv_buffer_get_payload_type(b);
	if (t != ARV_BUFFER_PAYLOAD_TYPE_IMAGE && t != ARV_BUFFER_PAYLOAD_TYPE_EXTENDED_CHUNK_DATA) {
		info->status = LC_ARV_BUF_NOT_IMAGE;
		return;
	}
	info->data = arv_buffer_get_image_data(b, &info->size);
	info->width = arv_buffer_get_image_width(b);
	info->height = arv_buffer_get_image_height(b);
	info->pixel_format = (uint32_t)arv_buffer_get_image_pixel_format(b);
	gint px = 0, py = 0;
	arv_buffer_get_image_padding(b, &px, &py);
	info->padding_x = px;
}

static void sys_push(void *cam, void *buf)
{
	arv_stream_push_buffer(((arv_handle *)cam)->stream, buf);
}

static void sys_stream_stats(void *cam, lc_arv_stream_stats *st)
{
	arv_handle *h = cam;
	memset(st, 0, sizeof *st);
	if (!h->stream)
		return;
	guint64 c = 0, f = 0, u = 0;
	arv_stream_get_statistics(h->stream, &c, &f, &u);
	st->completed = c;
	st->failures = f;
	st->underruns = u;
	if (ARV_IS_GV_STREAM(h->stream)) {
		st->missing_packets = arv_stream_get_info_uint64_by_name(h->stream, "n_missing_packets");
		st->resend_requests = arv_stream_get_info_uint64_by_name(h->stream, "n_resend_requests");
		st->resent_packets = arv_stream_get_info_uint64_by_name(h->stream, "n_resent_packets");
	}
}

const lc_aravis_sys lc_aravis_sys_real = {
	.list = sys_list,
	.open = sys_open,
	.close = sys_close,
	.info = sys_info,
	.is_gv = sys_is_gv,
	.control_lost = sys_control_lost,
	.feature_kind = sys_feature_kind,
	.set_integer = sys_set_integer,
	.get_integer = sys_get_integer,
	.set_float = sys_set_float,
	.get_float = sys_get_float,
	.set_boolean = sys_set_boolean,
	.get_boolean = sys_get_boolean,
	.set_string = sys_set_string,
	.get_string = sys_get_string,
	.execute = sys_execute,
	.set_exposure_us = sys_set_exposure_time,
	.get_exposure_us = sys_get_exposure_time,
	.set_gain = sys_set_gain,
	.get_gain = sys_get_gain,
	.set_black_level = sys_set_black_level,
	.get_black_level = sys_get_black_level,
	.set_frame_rate = sys_set_frame_rate,
	.get_frame_rate = sys_get_frame_rate,
	.set_pixel_format = sys_set_pixel_format,
	.get_pixel_format = sys_get_pixel_format,
	.set_region = sys_set_region,
	.get_region = sys_get_region,
	.set_trigger = sys_set_trigger,
	.clear_triggers = sys_clear_triggers,
	.software_trigger = sys_software_trigger,
	.payload = sys_payload,
	.gv_set_packet_size = sys_gv_set_packet_size,
	.gv_auto_packet_size = sys_gv_auto_packet_size,
	.gv_get_packet_size = sys_gv_get_packet_size,
	.gv_set_packet_delay_ns = sys_gv_set_packet_delay_ns,
	.gv_get_packet_delay_ns = sys_gv_get_packet_delay_ns,
	.stream_open = sys_stream_open,
	.start = sys_start,
	.stop = sys_stop,
	.pop = sys_pop,
	.buffer_info = sys_buffer_info,
	.push = sys_push,
	.stream_stats = sys_stream_stats,
};
