/* The process's heap policy (include/lasercal/memory.h). */
#include "lasercal/memory.h"

#include <malloc.h>

void lc_memory_policy(void)
{
	mallopt(M_ARENA_MAX, 1);
}
