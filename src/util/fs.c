#include "lasercal/fs.h"

#include <dirent.h>
#include <errno.h>
#include <stdio.h>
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

/* The highest suffix among ROOT's entries named STAMP (0) or STAMP-N (N);
 * -1 if there are none. */
static int highest_suffix(const char *root, const char *stamp)
{
	DIR *d = opendir(root);
	if (!d)
		return -1;
	size_t n = strlen(stamp);
	int hi = -1;
	for (struct dirent *de; (de = readdir(d));) {
		if (strncmp(de->d_name, stamp, n))
			continue;
		const char *rest = de->d_name + n;
		char *end;
		long k = 0;
		if (*rest == '-') {
			errno = 0;
			k = strtol(rest + 1, &end, 10);
			if (errno || *end || end == rest + 1 || k < 1 || k > 1000000)
				continue;
		} else if (*rest) {
			continue;
		}
		if (k > hi)
			hi = (int)k;
	}
	closedir(d);
	return hi;
}

/* The suffix goes above every one in use, never back to a freed name, so
 * that the names sort (strverscmp) in the order the directories were made:
 * retention's "newest" and --resume's newest run go by that order even after
 * older runs of the same second were removed. */
int lc_mkdir_unique(const char *root, const char *stamp, char *dir, size_t len, lc_diag *diag)
{
	LC_TRY(lc_mkdir_p(root, 0755, diag));
	int first = highest_suffix(root, stamp) + 1;
	for (int k = first; k < first + 100; k++) {
		if (k == 0)
			snprintf(dir, len, "%s/%s", root, stamp);
		else
			snprintf(dir, len, "%s/%s-%d", root, stamp, k);
		if (mkdir(dir, 0755) == 0)
			return 0;
		if (errno != EEXIST)
			return lc_fail(diag, LC_EIO, "%s: cannot create: %s", dir, strerror(errno));
	}
	return lc_fail(diag, LC_EIO, "%s: too many runs named %s", root, stamp);
}
