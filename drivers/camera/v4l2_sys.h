/* The system calls the v4l2 camera driver makes, behind a table: the real
 * ones by default; unit tests open the driver over a fake device
 * (tests/unit/test_v4l2.c) to reach the error paths no real device shows on
 * demand. Also the driver's test/bench hooks (counters, accepted controls). */
#ifndef LASERCAL_V4L2_SYS_H
#define LASERCAL_V4L2_SYS_H

#include <poll.h>
#include <stddef.h>
#include <stdint.h>
#include <sys/types.h>

#include "lasercal/driver.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Same contracts as the libc calls: -1 with errno set on failure. */
typedef struct lc_v4l2_sys {
	int (*open)(const char *path, int flags);
	int (*close)(int fd);
	int (*ioctl)(int fd, unsigned long request, void *arg);
	void *(*mmap)(void *addr, size_t len, int prot, int flags, int fd, off_t offset);
	int (*munmap)(void *addr, size_t len);
	int (*poll)(struct pollfd *fds, nfds_t nfds, int timeout_ms);
} lc_v4l2_sys;

extern const lc_v4l2_sys lc_v4l2_sys_real;

/* lc_camera_v4l2_ops.open with another syscall table (kept by the handle). */
int lc_v4l2_open_with(const lc_driver_env *env, const lc_v4l2_sys *sys, void **state, lc_diag *diag);

typedef struct lc_v4l2_stats {
	uint64_t captured;       /* frames delivered by capture() */
	uint64_t dropped_stale;  /* exposed before not_before */
	uint64_t dropped_corrupt;/* V4L2_BUF_FLAG_ERROR, short bytesused, DQBUF EIO, bad JPEG */
} lc_v4l2_stats;

void lc_v4l2_get_stats(void *state, lc_v4l2_stats *st);
/* The value the device reports for a configured control (by its config name),
 * read back after setting it; LC_EINVAL when that control was not configured. */
int lc_v4l2_control_value(void *state, const char *name, int64_t *value);
/* Negotiated format: fourcc and the frame interval in s (0 if unknown). */
void lc_v4l2_format(void *state, uint32_t *fourcc, double *interval_s);

#ifdef __cplusplus
}
#endif
#endif
