/* Test-only LD_PRELOAD shim so libserialport 0.1.1 accepts a pseudo-terminal
 * (shared/notes/platform-facts.md): its port lookup wants
 * /sys/class/tty/pts/N, which does not exist, and sp_open fails on TIOCMGET
 * because a pty has no modem lines. We answer those two checks for ptys only
 * and pass everything else through. Build:
 *   cc -shared -fPIC -O2 -o build/tests/pty_shim.so tests/shim/pty_shim.c -ldl */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <errno.h>
#include <stdarg.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <sys/types.h>
#include <unistd.h>

#define SYS_PTS "/sys/class/tty/pts/"

static int is_sys_pts(const char *p)
{
	return p && strncmp(p, SYS_PTS, sizeof SYS_PTS - 1) == 0;
}

/* libserialport is built against the pre-2.33 stat ABI */
int __lxstat(int ver, const char *path, struct stat *st)
{
	static int (*real)(int, const char *, struct stat *);
	if (is_sys_pts(path)) {
		memset(st, 0, sizeof *st);
		st->st_mode = S_IFLNK | 0777;
		return 0;
	}
	if (!real)
		real = (int (*)(int, const char *, struct stat *))dlsym(RTLD_NEXT, "__lxstat");
	return real(ver, path, st);
}

ssize_t readlink(const char *path, char *buf, size_t size)
{
	static ssize_t (*real)(const char *, char *, size_t);
	if (is_sys_pts(path)) {
		static const char target[] = "../../devices/virtual/tty/pts";
		size_t n = sizeof target - 1 < size ? sizeof target - 1 : size;
		memcpy(buf, target, n);
		return (ssize_t)n;
	}
	if (!real)
		real = (ssize_t (*)(const char *, char *, size_t))dlsym(RTLD_NEXT, "readlink");
	return real(path, buf, size);
}

static int fd_is_pty(int fd)
{
	struct stat st;
	/* UNIX98 pty slaves: majors 136..143 */
	return fstat(fd, &st) == 0 && S_ISCHR(st.st_mode) && major(st.st_rdev) >= 136 &&
	       major(st.st_rdev) <= 143;
}

int ioctl(int fd, unsigned long req, ...)
{
	static int (*real)(int, unsigned long, ...);
	va_list ap;
	va_start(ap, req);
	void *arg = va_arg(ap, void *);
	va_end(ap);
	if (!real)
		real = (int (*)(int, unsigned long, ...))dlsym(RTLD_NEXT, "ioctl");
	int r = real(fd, req, arg);
	if (r < 0 && (req == TIOCMGET || req == TIOCMSET || req == TIOCMBIS || req == TIOCMBIC) &&
	    fd_is_pty(fd)) {
		if (req == TIOCMGET && arg)
			*(int *)arg = TIOCM_DTR | TIOCM_RTS | TIOCM_CTS | TIOCM_DSR | TIOCM_CAR;
		errno = 0;
		return 0;
	}
	return r;
}
