#include "lasercal/fs.h"

#include <errno.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

char *lc_path_join(const char *dir, const char *name)
{
	size_t a = strlen(dir), b = strlen(name);
	char *p = malloc(a + b + 2);
	if (!p)
		return NULL;
	memcpy(p, dir, a);
	if (a == 0 || dir[a - 1] != '/')
		p[a++] = '/';
	memcpy(p + a, name, b + 1);
	return p;
}

static int make_one(const char *path, mode_t mode, lc_diag *diag)
{
	if (mkdir(path, mode) == 0)
		return 0;
	int e = errno;
	struct stat st;
	if (e == EEXIST && stat(path, &st) == 0 && S_ISDIR(st.st_mode))
		return 0;
	lc_fail(diag, LC_EIO, "%s: cannot create directory: %s", path, strerror(e));
	errno = e;
	return LC_EIO;
}

int lc_mkdir_p(const char *path, mode_t mode, lc_diag *diag)
{
	char *p = strdup(path);
	if (!p)
		return lc_fail(diag, LC_ENOMEM, "out of memory");
	int rc = 0;
	for (char *q = p + 1; *q && rc == 0; q++) {
		if (*q != '/')
			continue;
		*q = 0;
		if (mkdir(p, mode) != 0 && errno != EEXIST) {
			int e = errno;
			rc = lc_fail(diag, LC_EIO, "%s: cannot create directory: %s", p, strerror(e));
			errno = e;
		}
		*q = '/';
	}
	if (rc == 0)
		rc = make_one(path, mode, diag);
	int e = errno;
	free(p);
	errno = e;
	return rc;
}
