/* The pixels positioning errors are measured at, measured (lc_positioning_error)
 * and predicted (the plan's and the result's positioning sigma) alike: a
 * LC_POSITIONING_GRID x LC_POSITIONING_GRID grid over the image, 5 % in from
 * each border. C and C++. */
#ifndef LASERCAL_POSITIONING_H
#define LASERCAL_POSITIONING_H

#ifdef __cplusplus
extern "C" {
#endif

#define LC_POSITIONING_GRID 21
#define LC_POSITIONING_PIXELS (LC_POSITIONING_GRID * LC_POSITIONING_GRID)

/* Pixel k (0 <= k < LC_POSITIONING_PIXELS) of the grid of a width x height
 * image; k runs down the columns (k / GRID the column, k % GRID the row). */
void lc_positioning_pixel(int width, int height, int k, double *u, double *v);

#ifdef __cplusplus
}
#endif
#endif
