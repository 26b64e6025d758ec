/* The libaravis calls the aravis camera driver makes, behind a table: the
 * real ones (aravis_sys.c, the only file that includes <arv.h>) by default;
 * unit tests open the driver over a fake camera (tests/unit/test_aravis.c)
 * to reach the error paths the simulator cannot produce on demand. Also the
 * driver's test and bench hooks (counters, values read back).
 *
 * A camera handle owns its device, its stream and the stream's buffers.
 * Aravis runs threads of its own (the GigE Vision stream receiver, the
 * heartbeat); the only state they share with us is behind the handle: the
 * buffer queues (thread-safe in Aravis) and the control-lost flag. */
#ifndef LASERCAL_ARAVIS_SYS_H
#define LASERCAL_ARAVIS_SYS_H

#include <stddef.h>
#include <stdint.h>

#include "lasercal/driver.h"

#ifdef __cplusplus
extern "C" {
#endif

/* What failed, as the driver needs to tell it apart (all negative). */
enum lc_arv_status {
	LC_ARV_OK = 0,
	LC_ARV_ENOTFOUND = -1, /* no such device, feature or enumeration entry (or not available now) */
	LC_ARV_EREFUSED = -2,  /* the value was refused: range, access mode, type, busy */
	LC_ARV_ELINK = -3,     /* no answer: timeout, transfer error, not connected */
	LC_ARV_EOTHER = -4,    /* anything else (the message says what) */
};

typedef struct lc_arv_error {
	char msg[256];
} lc_arv_error;

typedef struct lc_arv_device_info {
	char id[128];      /* "Aravis-Fake-LC01": what arv-tool-0.8 lists */
	char serial[64];
	char address[64];  /* "127.0.0.1" (GigE Vision), the USB path (USB3 Vision) */
	char vendor[64], model[64];
	char protocol[16]; /* "GigEVision", "USB3Vision", "Fake" */
} lc_arv_device_info;

typedef enum lc_arv_feature_kind {
	LC_ARV_FEATURE_NONE = 0, /* not in the camera's GenICam description */
	LC_ARV_FEATURE_INTEGER,
	LC_ARV_FEATURE_FLOAT,
	LC_ARV_FEATURE_BOOLEAN,
	LC_ARV_FEATURE_ENUMERATION,
	LC_ARV_FEATURE_STRING,
	LC_ARV_FEATURE_COMMAND,
	LC_ARV_FEATURE_OTHER,    /* a category, a register, ... */
} lc_arv_feature_kind;

/* Stream settings, applied when the stream is made (GigE Vision ones are
 * ignored on other transports; 0 keeps Aravis's default). */
typedef struct lc_arv_stream_cfg {
	int buffers;
	int packet_resend;            /* ask the camera to resend missing packets */
	unsigned packet_timeout_us;   /* wait for a missing packet before asking again */
	unsigned frame_retention_us;  /* give up an incomplete frame after this */
} lc_arv_stream_cfg;

enum lc_arv_buffer_status {
	LC_ARV_BUF_OK = 0,
	LC_ARV_BUF_INCOMPLETE, /* missing packets, wrong packet id, or timed out before the last packet */
	LC_ARV_BUF_SIZE_MISMATCH,
	LC_ARV_BUF_ABORTED,
	LC_ARV_BUF_NOT_IMAGE,  /* complete, but not an image payload */
	LC_ARV_BUF_OTHER,
};

typedef struct lc_arv_buffer_info {
	int status;            /* lc_arv_buffer_status */
	const void *data;      /* the image (status OK only) */
	size_t size;           /* bytes of data */
	int width, height, padding_x; /* padding_x: bytes after each row */
	uint32_t pixel_format; /* PFNC code (Mono8 0x01080001, ...) */
	uint64_t frame_id;     /* block id from the camera */
	int64_t system_ns;     /* host CLOCK_REALTIME when the frame's first packet came, ns */
} lc_arv_buffer_info;

typedef struct lc_arv_stream_stats {
	uint64_t completed, failures, underruns; /* buffers */
	uint64_t missing_packets, resend_requests, resent_packets; /* GigE Vision only */
} lc_arv_stream_stats;

/* Every call returns LC_ARV_OK or a negative lc_arv_status with err->msg
 * set; getters leave their output alone on failure. */
typedef struct lc_aravis_sys {
	/* Cameras the enabled interfaces see now (discovery); *n of at most max. */
	int (*list)(lc_arv_device_info *out, int max, int *n, lc_arv_error *err);
	/* By device ID as listed, or an IP address (opened directly). */
	int (*open)(const char *id, void **cam, lc_arv_error *err);
	/* Stops acquisition (unless stop is 0: a camera that no longer answers
	 * would make each command wait out its retries) and frees the stream,
	 * its buffers and the device. */
	void (*close)(void *cam, int stop);
	int (*info)(void *cam, lc_arv_device_info *info, lc_arv_error *err);
	int (*is_gv)(void *cam);
	/* 1 once Aravis has reported the control of the device lost. */
	int (*control_lost)(void *cam);

	/* GenICam features by name. */
	lc_arv_feature_kind (*feature_kind)(void *cam, const char *name);
	int (*set_integer)(void *cam, const char *name, int64_t v, lc_arv_error *err);
	int (*get_integer)(void *cam, const char *name, int64_t *v, lc_arv_error *err);
	int (*set_float)(void *cam, const char *name, double v, lc_arv_error *err);
	int (*get_float)(void *cam, const char *name, double *v, lc_arv_error *err);
	int (*set_boolean)(void *cam, const char *name, int v, lc_arv_error *err);
	int (*get_boolean)(void *cam, const char *name, int *v, lc_arv_error *err);
	/* Enumerations by entry name, and strings. */
	int (*set_string)(void *cam, const char *name, const char *v, lc_arv_error *err);
	int (*get_string)(void *cam, const char *name, char *out, size_t len, lc_arv_error *err);
	int (*execute)(void *cam, const char *name, lc_arv_error *err);

	/* Aravis's camera helpers: they know the standard feature and its older
	 * variants (ExposureTime or ExposureTimeAbs, Gain or GainRaw, ...). */
	int (*set_exposure_us)(void *cam, double v, lc_arv_error *err);
	int (*get_exposure_us)(void *cam, double *v, lc_arv_error *err);
	int (*set_gain)(void *cam, double v, lc_arv_error *err);
	int (*get_gain)(void *cam, double *v, lc_arv_error *err);
	int (*set_black_level)(void *cam, double v, lc_arv_error *err);
	int (*get_black_level)(void *cam, double *v, lc_arv_error *err);
	int (*set_frame_rate)(void *cam, double v, lc_arv_error *err);
	int (*get_frame_rate)(void *cam, double *v, lc_arv_error *err);
	int (*set_pixel_format)(void *cam, const char *name, lc_arv_error *err);
	int (*get_pixel_format)(void *cam, uint32_t *code, char *name, size_t len, lc_arv_error *err);
	int (*set_region)(void *cam, int x, int y, int w, int h, lc_arv_error *err);
	int (*get_region)(void *cam, int *x, int *y, int *w, int *h, lc_arv_error *err);
	/* Trigger: FrameStart from `source` ("Software", "Line0", ...); clear: free running. */
	int (*set_trigger)(void *cam, const char *source, lc_arv_error *err);
	int (*clear_triggers)(void *cam, lc_arv_error *err);
	int (*software_trigger)(void *cam, lc_arv_error *err);
	int (*payload)(void *cam, size_t *bytes, lc_arv_error *err);

	/* GigE Vision stream channel. */
	int (*gv_set_packet_size)(void *cam, int bytes, lc_arv_error *err);
	int (*gv_auto_packet_size)(void *cam, int *bytes, lc_arv_error *err);
	int (*gv_get_packet_size)(void *cam, int *bytes, lc_arv_error *err);
	int (*gv_set_packet_delay_ns)(void *cam, int64_t ns, lc_arv_error *err);
	int (*gv_get_packet_delay_ns)(void *cam, int64_t *ns, lc_arv_error *err);

	/* The stream: made with cfg->buffers buffers of the current payload. */
	int (*stream_open)(void *cam, const lc_arv_stream_cfg *cfg, lc_arv_error *err);
	int (*start)(void *cam, lc_arv_error *err);
	int (*stop)(void *cam, lc_arv_error *err);
	/* A filled buffer (*buf, 1), or 0 when none came within timeout_us. */
	int (*pop)(void *cam, uint64_t timeout_us, void **buf);
	void (*buffer_info)(void *buf, lc_arv_buffer_info *info);
	/* Give a popped buffer back to the stream. */
	void (*push)(void *cam, void *buf);
	void (*stream_stats)(void *cam, lc_arv_stream_stats *st);
} lc_aravis_sys;

extern const lc_aravis_sys lc_aravis_sys_real;

/* lc_camera_aravis_ops.open over another table (kept by the handle). */
int lc_aravis_open_with(const lc_driver_env *env, const lc_aravis_sys *sys, void **state, lc_diag *diag);

typedef struct lc_aravis_stats {
	uint64_t captured;        /* frames delivered by capture() */
	uint64_t stale;           /* popped but exposed (or arrived) before not_before: dropped */
	uint64_t incomplete;      /* missing packets or timed out before the last one: dropped */
	uint64_t bad;             /* size or format not as configured, not an image: dropped */
	uint64_t retriggers;      /* software triggers sent again after an incomplete frame */
	uint64_t timeouts;        /* captures that saw no frame within the timeout */
	lc_arv_stream_stats stream;
} lc_aravis_stats;

void lc_aravis_get_stats(void *state, lc_aravis_stats *st);
/* The value a configured setting has on the camera, read back after setting
 * it: "exposure_us", "gain", "black_level", "frame_rate", "packet_size",
 * "packet_delay_ns", or a name under features: (numbers; booleans 0/1;
 * enumerations and strings as LC_EINVAL). LC_EINVAL when not configured. */
int lc_aravis_setting_value(void *state, const char *name, double *value);
/* PFNC name of the pixel format delivered ("Mono12") and the acquisition
 * mode ("software trigger", "hardware trigger on Line0", "free running"). */
const char *lc_aravis_pixel_format(void *state);
const char *lc_aravis_mode(void *state);

#ifdef __cplusplus
}
#endif
#endif
