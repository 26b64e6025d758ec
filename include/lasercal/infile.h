/* Input files: every reader (configuration, dataset, result, run manifest,
 * images) opens its file here, so that a FIFO, a device or an endless file
 * (/dev/zero) is refused at once with a message naming it, and no file is
 * read past the limit of its kind. */
#ifndef LASERCAL_INFILE_H
#define LASERCAL_INFILE_H

#include <stddef.h>

#include "lasercal/common.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Open path for reading without blocking (O_NONBLOCK: a FIFO would block in
 * open() until a writer came), require a regular file of at most max_bytes,
 * then clear O_NONBLOCK. `what` names the kind in messages ("dataset",
 * "configuration", "image"). Returns 0 with *fd and *size; LC_EIO when it
 * cannot be opened, LC_EDATA when it is not a regular file or too large. */
int lc_infile_open(const char *path, const char *what, size_t max_bytes, int *fd, size_t *size,
		   lc_diag *diag);

/* The whole file (opened as above) in a malloc'ed, NUL-terminated buffer;
 * a file that grows past max_bytes while it is read is refused too. */
int lc_infile_read(const char *path, const char *what, size_t max_bytes, unsigned char **buf,
		   size_t *len, lc_diag *diag);

/* An output file path (-o RESULT) that a run may replace: refused (LC_EINVAL)
 * when it exists and is not a regular file (a directory would be renamed to
 * RESULT.prev), or when its directory does not exist, so that nothing runs
 * and no robot moves for a result that cannot be written. `what` names the
 * option in messages ("-o"). */
int lc_outfile_check(const char *path, const char *what, lc_diag *diag);

#ifdef __cplusplus
}
#endif
#endif
