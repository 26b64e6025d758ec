/* Paths and directories: one join and one mkdir -p for every module. */
#ifndef LASERCAL_FS_H
#define LASERCAL_FS_H

#include <sys/types.h>

#include "lasercal/common.h"

#ifdef __cplusplus
extern "C" {
#endif

/* "DIR/NAME" in a new string (no second '/' when DIR ends in one); NULL when
 * out of memory. The caller frees it. */
char *lc_path_join(const char *dir, const char *name);

/* mkdir -p PATH with `mode` for the directories it creates; an existing
 * directory is fine. LC_EIO ("DIR: cannot create directory: <errno text>",
 * DIR the component that failed; errno kept) or LC_ENOMEM. */
int lc_mkdir_p(const char *path, mode_t mode, lc_diag *diag);

/* mkdir ROOT/STAMP, or ROOT/STAMP-N when that is taken (ROOT made first):
 * N one above the highest in use (names sort in creation order, a removed
 * name is not reused). The path in DIR (LEN bytes). LC_EIO naming the
 * directory. */
int lc_mkdir_unique(const char *root, const char *stamp, char *dir, size_t len, lc_diag *diag);

#ifdef __cplusplus
}
#endif
#endif
