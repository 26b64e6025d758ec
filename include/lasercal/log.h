/* One levelled logging macro: the level is checked before anything is formatted. */
#ifndef LASERCAL_LOG_H
#define LASERCAL_LOG_H

#ifdef __cplusplus
extern "C" {
#endif

enum lc_log_level { LC_LOG_ERR = 0, LC_LOG_WARN = 1, LC_LOG_INFO = 2, LC_LOG_DEBUG = 3 };

extern int lc_log_level;
/* The program named at the start of every line ("lasercald"); a tool sets its own. */
extern const char *lc_log_ident;

void lc_log_write(int level, const char *fmt, ...) __attribute__((format(printf, 2, 3)));

/* The calling thread's messages above `level` are dropped (-1: none are):
 * a quiet phase of one thread (the run's running estimate) leaves the other
 * threads' log (the service's) alone. Returns the previous cap. */
int lc_log_thread_cap(int level);

#define LC_LOG(level, ...)                                           \
	do {                                                         \
		if ((level) <= lc_log_level)                         \
			lc_log_write((level), __VA_ARGS__);          \
	} while (0)

#ifdef __cplusplus
}
#endif
#endif
