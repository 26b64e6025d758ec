#include "lasercal/positioning.h"

void lc_positioning_pixel(int width, int height, int k, double *u, double *v)
{
	int i = k / LC_POSITIONING_GRID, j = k % LC_POSITIONING_GRID;
	*u = (width - 1) * (0.05 + 0.9 * i / (LC_POSITIONING_GRID - 1));
	*v = (height - 1) * (0.05 + 0.9 * j / (LC_POSITIONING_GRID - 1));
}
