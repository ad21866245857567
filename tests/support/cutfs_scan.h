/* cutfs_scan.h - a small valid scan (metadata + RGB texture whose every
 * byte depends on a seed) for the power-cut tests on the cut file system. */
#ifndef TESTS_SUPPORT_CUTFS_SCAN_H
#define TESTS_SUPPORT_CUTFS_SCAN_H

#include <stdint.h>

#include "common/image.h"
#include "common/scanmeta.h"

#define CUTFS_SCAN_W 64
#define CUTFS_SCAN_H 48

/* Fills m and img (img->pixels malloc'd: the caller frees it). 0 or -ENOMEM. */
int cutfs_scan_make(uint32_t seed, struct scan_meta *m, struct image *img);

#endif
