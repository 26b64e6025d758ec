/* The process's heap policy (src/util/memory.c). */
#ifndef LASERCAL_MEMORY_H
#define LASERCAL_MEMORY_H

#ifdef __cplusplus
extern "C" {
#endif

/* One malloc arena for every thread. glibc gives a thread that allocates
 * while another holds the lock an arena of its own and keeps what it freed
 * there resident for that arena alone: the running estimate's solves left
 * ~23 MB in theirs that the final solve, in the run's thread, could not
 * reuse (doc/reliability.md). The threads here (the estimate's solve, the
 * stop watcher, Ceres's workers) allocate little in their loops, so sharing
 * the lock costs nothing measurable. Call once, before any thread starts. */
void lc_memory_policy(void);

#ifdef __cplusplus
}
#endif
#endif
