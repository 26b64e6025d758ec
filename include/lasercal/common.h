/* Error codes, the TRY macro and the diagnostic buffer shared by every module. */
#ifndef LASERCAL_COMMON_H
#define LASERCAL_COMMON_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

#define LC_VERSION "0.1.0"

/* Functions return 0 or one of these (negative), and pass a callee's code up
 * unchanged (LC_TRY), adding what they know to the callee's message in an
 * lc_diag; lc_exit_code maps a code to the exit code, once, at the top. */
enum lc_err {
	LC_OK = 0,
	LC_ENOMEM = -1,      /* out of memory */
	LC_EIO = -2,         /* file or device I/O failed */
	LC_EDATA = -3,       /* malformed input data (dataset, image, reply) */
	LC_EINVAL = -4,      /* bad argument or configuration */
	LC_EDEGENERATE = -5, /* the data cannot determine the solution */
	LC_ENOCONV = -6,     /* the solver did not converge */
	LC_ELINK = -7,       /* robot link or camera failure */
	LC_ETIMEOUT = -8,    /* an operation timed out */
	LC_EINTERNAL = -9,   /* a bug or an unexpected library failure */
	LC_EABORTED = -10,   /* stopped on request (signal, control socket, operator) */
};

/* Process exit codes (command-line contract). */
enum lc_exit {
	LC_EXIT_OK = 0,
	LC_EXIT_FAILED = 1,   /* calibration failed or did not converge */
	LC_EXIT_USAGE = 2,    /* usage or configuration error */
	LC_EXIT_HW = 3,       /* hardware or link error */
	LC_EXIT_DATA = 4,     /* data error (dataset, image) */
};

const char *lc_strerror(int err);

/* "a,b,c..." -> up to max finite numbers into out; their count, or -1 when
 * s holds anything else or more than max (the command lines' lists). */
int lc_parse_number_list(const char *s, double *out, int max);
/* Map an error code to the contract's exit code. */
int lc_exit_code(int err);

/* Pass an error up unchanged. */
#define LC_TRY(expr)                                                   \
	do {                                                           \
		int lc_try_rc_ = (expr);                               \
		if (lc_try_rc_ < 0)                                    \
			return lc_try_rc_;                             \
	} while (0)

/* UTC time as a file-name stamp, "20261213T120000Z" (buf of at least 17 bytes). */
void lc_utc_stamp(char *buf, size_t len);

/* Where low-level code leaves a human-readable account of what failed
 * (file, line, sample index, key); the caller decides how to report it. */
typedef struct lc_diag {
	char msg[512];
} lc_diag;

/* printf-style: fill diag (if not NULL) and return err, so that a parser can
 * write `return lc_fail(diag, LC_EDATA, "sample %zu: key 'hand_R' ...", i);` */
int lc_fail(lc_diag *diag, int err, const char *fmt, ...)
	__attribute__((format(printf, 3, 4)));

#ifdef __cplusplus
}
#endif
#endif
