/* The drivers' meeting point of one run (include/lasercal/driver.h): a few
 * named objects, the run's position, a reference cell. Small and fixed in
 * size: a run has two drivers. */
#include "lasercal/driver.h"

#include <stdlib.h>
#include <string.h>

#define HUB_SLOTS 8

struct lc_driver_hub {
	struct {
		char name[32];
		void *obj;
		void (*release)(void *obj);
	} slot[HUB_SLOTS];
	int n_slots;
	int have_position;
	lc_run_position position;
	int have_reference;
	lc_cell reference;
};

lc_driver_hub *lc_driver_hub_new(void)
{
	return calloc(1, sizeof(lc_driver_hub));
}

void lc_driver_hub_free(lc_driver_hub *hub)
{
	if (!hub)
		return;
	for (int i = hub->n_slots - 1; i >= 0; i--)
		if (hub->slot[i].release)
			hub->slot[i].release(hub->slot[i].obj);
	free(hub);
}

int lc_driver_hub_leave(lc_driver_hub *hub, const char *name, void *obj, void (*release)(void *obj))
{
	if (!hub || !name || strlen(name) >= sizeof hub->slot[0].name || lc_driver_hub_find(hub, name))
		return LC_EINVAL;
	if (hub->n_slots == HUB_SLOTS)
		return LC_ENOMEM;
	int i = hub->n_slots++;
	strcpy(hub->slot[i].name, name);
	hub->slot[i].obj = obj;
	hub->slot[i].release = release;
	return 0;
}

void *lc_driver_hub_find(const lc_driver_hub *hub, const char *name)
{
	for (int i = 0; hub && i < hub->n_slots; i++)
		if (!strcmp(hub->slot[i].name, name))
			return hub->slot[i].obj;
	return NULL;
}

void lc_driver_hub_tell(lc_driver_hub *hub, const lc_run_position *pos)
{
	if (!hub)
		return;
	hub->position = *pos;
	hub->have_position = 1;
}

const lc_run_position *lc_driver_hub_position(const lc_driver_hub *hub)
{
	return hub && hub->have_position ? &hub->position : NULL;
}

void lc_driver_hub_set_reference(lc_driver_hub *hub, const lc_cell *cell)
{
	if (!hub)
		return;
	hub->reference = *cell;
	hub->have_reference = 1;
}

const lc_cell *lc_driver_hub_reference(const lc_driver_hub *hub)
{
	return hub && hub->have_reference ? &hub->reference : NULL;
}
