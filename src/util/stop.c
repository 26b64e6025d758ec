/* The stop request (lasercal/stop.h): an atomic flag and a self-pipe. */
#include "lasercal/stop.h"

#include <errno.h>
#include <fcntl.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

int lc_stop_init(lc_stop *s, lc_diag *diag)
{
	atomic_init(&s->requested, 0);
	atomic_init(&s->claimed, 0);
	s->t_request = 0;
	if (pipe2(s->pipe, O_CLOEXEC | O_NONBLOCK) != 0) {
		s->pipe[0] = s->pipe[1] = -1;
		return lc_fail(diag, LC_EIO, "stop request: cannot make a pipe: %s", strerror(errno));
	}
	return 0;
}

void lc_stop_fini(lc_stop *s)
{
	for (int i = 0; i < 2; i++)
		if (s->pipe[i] >= 0) {
			close(s->pipe[i]);
			s->pipe[i] = -1;
		}
}

void lc_stop_request(lc_stop *s)
{
	int was = 0;
	if (!atomic_compare_exchange_strong(&s->claimed, &was, 1))
		return;
	/* clock_gettime and write are async-signal-safe */
	struct timespec ts;
	clock_gettime(CLOCK_MONOTONIC, &ts);
	s->t_request = (double)ts.tv_sec + ts.tv_nsec * 1e-9;
	atomic_store(&s->requested, 1);
	int e = errno;
	if (s->pipe[1] >= 0 && write(s->pipe[1], "s", 1) < 0) {
		/* full or closed: the flag is set, the watcher polls it too */
	}
	errno = e;
}

int lc_stop_requested(lc_stop *s)
{
	return atomic_load(&s->requested);
}

int lc_stop_fd(const lc_stop *s)
{
	return s->pipe[0];
}

void lc_stop_reset(lc_stop *s)
{
	char buf[16];
	while (s->pipe[0] >= 0 && read(s->pipe[0], buf, sizeof buf) > 0)
		;
	atomic_store(&s->requested, 0);
	s->t_request = 0;
	atomic_store(&s->claimed, 0);
}
