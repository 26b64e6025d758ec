/* Input files: regular, bounded, opened without blocking (include/lasercal/infile.h). */
#include "lasercal/infile.h"

#include <errno.h>
#include <fcntl.h>
#include <libgen.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

static const char *kind_of(mode_t m)
{
	if (S_ISDIR(m))
		return "a directory";
	if (S_ISFIFO(m))
		return "a FIFO";
	if (S_ISCHR(m))
		return "a character device";
	if (S_ISBLK(m))
		return "a block device";
	if (S_ISSOCK(m))
		return "a socket";
	return "something other than a regular file";
}

int lc_infile_open(const char *path, const char *what, size_t max_bytes, int *fd_out, size_t *size,
		   lc_diag *diag)
{
	*fd_out = -1;
	*size = 0;
	int fd = open(path, O_RDONLY | O_NONBLOCK | O_NOCTTY | O_CLOEXEC);
	if (fd < 0)
		return lc_fail(diag, LC_EIO, "%s: cannot open: %s", path, strerror(errno));
	struct stat st;
	if (fstat(fd, &st) != 0) {
		int e = errno;
		close(fd);
		return lc_fail(diag, LC_EIO, "%s: cannot read: %s", path, strerror(e));
	}
	if (!S_ISREG(st.st_mode)) {
		close(fd);
		return lc_fail(diag, LC_EDATA, "%s: cannot read: is %s (%s files must be regular files)",
			       path, kind_of(st.st_mode), what);
	}
	if ((uintmax_t)st.st_size > max_bytes) {
		close(fd);
		return lc_fail(diag, LC_EDATA, "%s: %jd bytes, over the limit of %zu bytes for %s files", path,
			       (intmax_t)st.st_size, max_bytes, what);
	}
	int fl = fcntl(fd, F_GETFL);
	if (fl < 0 || fcntl(fd, F_SETFL, fl & ~O_NONBLOCK) != 0) {
		int e = errno;
		close(fd);
		return lc_fail(diag, LC_EIO, "%s: %s", path, strerror(e));
	}
	*fd_out = fd;
	*size = (size_t)st.st_size;
	return 0;
}

int lc_infile_read(const char *path, const char *what, size_t max_bytes, unsigned char **buf,
		   size_t *len, lc_diag *diag)
{
	*buf = NULL;
	*len = 0;
	int fd;
	size_t size;
	LC_TRY(lc_infile_open(path, what, max_bytes, &fd, &size, diag));
	/* one byte more than the size seen, to notice a file that grew since */
	size_t cap = size + 2, n = 0;
	unsigned char *b = malloc(cap);
	int rc = 0;
	if (!b) {
		rc = lc_fail(diag, LC_ENOMEM, "%s: out of memory (%zu bytes)", path, cap);
		goto out;
	}
	for (;;) {
		if (n + 1 == cap) { /* full: the file grew since fstat */
			if (n > max_bytes) {
				rc = lc_fail(diag, LC_EDATA,
					     "%s: grew past the limit of %zu bytes for %s files while being read",
					     path, max_bytes, what);
				goto out;
			}
			size_t ncap = cap > (max_bytes + 2) / 2 ? max_bytes + 2 : cap * 2;
			unsigned char *nb = realloc(b, ncap);
			if (!nb) {
				rc = lc_fail(diag, LC_ENOMEM, "%s: out of memory", path);
				goto out;
			}
			b = nb;
			cap = ncap;
		}
		ssize_t got = read(fd, b + n, cap - n - 1);
		if (got < 0 && errno == EINTR)
			continue;
		if (got < 0) {
			rc = lc_fail(diag, LC_EIO, "%s: cannot read: %s", path, strerror(errno));
			goto out;
		}
		if (got == 0)
			break;
		n += (size_t)got;
	}
	b[n] = 0;
	*buf = b;
	*len = n;
	b = NULL;
out:
	free(b);
	close(fd);
	return rc;
}

int lc_outfile_check(const char *path, const char *what, lc_diag *diag)
{
	if (!path || !*path)
		return lc_fail(diag, LC_EINVAL, "%s: empty file name", what);
	struct stat st;
	if (stat(path, &st) == 0) {
		if (S_ISDIR(st.st_mode))
			return lc_fail(diag, LC_EINVAL,
				       "%s %s: is a directory; the result is a file (e.g. %s/lasercal-result.yaml)",
				       what, path, path);
		if (!S_ISREG(st.st_mode))
			return lc_fail(diag, LC_EINVAL, "%s %s: is %s; the result is written to a regular file",
				       what, path, kind_of(st.st_mode));
		return 0;
	}
	if (errno != ENOENT)
		return lc_fail(diag, LC_EINVAL, "%s %s: %s", what, path, strerror(errno));
	char *copy = strdup(path);
	if (!copy)
		return lc_fail(diag, LC_ENOMEM, "out of memory");
	const char *dir = dirname(copy);
	int rc = 0;
	if (stat(dir, &st) != 0)
		rc = lc_fail(diag, LC_EINVAL, "%s %s: directory %s: %s", what, path, dir, strerror(errno));
	else if (!S_ISDIR(st.st_mode))
		rc = lc_fail(diag, LC_EINVAL, "%s %s: %s is not a directory", what, path, dir);
	free(copy);
	return rc;
}
