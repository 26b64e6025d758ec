/* The aravis camera driver's parts (drivers/camera/aravis.c: options, open,
 * ops table; aravis_setup.c: finding the camera and writing the settings;
 * aravis_capture.c: capture and freshness): the handle they share. */
#ifndef LASERCAL_ARAVIS_INTERNAL_H
#define LASERCAL_ARAVIS_INTERNAL_H

#include "aravis_pixels.h"
#include "aravis_sys.h"
#include "lasercal/driver.h"

#define OPT_PATH "camera.options"
#define MAX_FEATURES 32
#define FEATURE_LEN 64

enum trigger_mode { TRIG_SOFTWARE, TRIG_HARDWARE, TRIG_FREE };

typedef struct feature_cfg {
	char name[FEATURE_LEN];
	char value[FEATURE_LEN]; /* as written */
	int line;
	double readback;         /* numbers and booleans */
	int numeric;
} feature_cfg;

typedef struct arv_opts {
	char device[128];
	int width, height;           /* 0: the camera's */
	int has_offset, offset_x, offset_y;
	const lc_arv_format *format; /* NULL: the camera's, if the driver handles it */
	int has_exposure, has_gain, has_black, has_rate;
	double exposure_us, gain, black_level, frame_rate;
	int trigger;
	char trigger_source[FEATURE_LEN];
	int packet_size;             /* 0: the camera's; -1: negotiated (auto) */
	int has_delay;
	int64_t packet_delay_ns;
	int has_resend, packet_resend;
	double packet_timeout_ms, frame_retention_ms; /* 0: Aravis's */
	int buffers, retries;
	double timeout, latency;     /* s; latency < 0: one frame interval */
	feature_cfg feat[MAX_FEATURES];
	int n_feat;
	char config[256];
	int line[24];                /* config lines of the keys below, for messages */
} arv_opts;

/* Indices into arv_opts.line. */
enum { L_DEVICE, L_SIZE, L_OFFSET, L_FORMAT, L_EXPOSURE, L_GAIN, L_BLACK, L_RATE, L_TRIGGER, L_SOURCE,
       L_PSIZE, L_PDELAY, L_RESEND, L_PTIMEOUT, L_RETENTION };

typedef struct arv_camera {
	const lc_aravis_sys *sys;
	arv_opts o;
	void *cam;
	char name[400];              /* "'device' (vendor model, serial S, address)", for messages */
	const lc_arv_format *fmt;
	char fmt_name[32], mode[96];
	int width, height;
	size_t row_bytes;
	double exposure_s, latency_s;
	double set_val[6];           /* read back: exposure, gain, black level, frame rate, packet size, delay */
	int has_val[6];
	int unanswered;              /* a software trigger whose frame never came */
	int gone;                    /* the camera stopped answering */
	lc_image img;
	lc_aravis_stats stats;
} arv_camera;

enum { V_EXPOSURE, V_GAIN, V_BLACK, V_RATE, V_PSIZE, V_PDELAY };

/* The settings read back, by lc_aravis_setting_value's names (V_*). */
extern const char *const lc_arv_value_names[];

/* An lc error from an lc_arv_status: no answer is a link error (and the
 * camera counts as gone), a feature the camera lacks or refuses a
 * configuration error, the rest I/O; the message names the camera and
 * says, after `fmt`, what Aravis said. */
int lc_arv_fail(arv_camera *c, lc_diag *diag, int status, const lc_arv_error *err, const char *fmt, ...)
	__attribute__((format(printf, 5, 6)));
/* " (FILE:LINE)" of a config line for messages, or "" (buf of 300). */
const char *lc_arv_at_line(const arv_camera *c, int line, char buf[300]);
/* Find and open c->o.device (c->cam, c->name). */
int lc_arv_open_device(arv_camera *c, lc_diag *diag);
/* Write every configured setting, read them back, learn format and size. */
int lc_arv_configure(arv_camera *c, lc_diag *diag);
/* lc_camera_ops.capture. */
int lc_arv_capture(void *state, double not_before, lc_frame *frame, lc_diag *diag);

#endif
