/* cutfs_scan.c - a small valid scan for the power-cut tests. */
#include "tests/support/cutfs_scan.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

int cutfs_scan_make(uint32_t seed, struct scan_meta *m, struct image *img)
{
	size_t n = (size_t)CUTFS_SCAN_W * CUTFS_SCAN_H * 3;
	uint32_t x = seed * 2654435761u + 1;

	memset(m, 0, sizeof(*m));
	m->time_unix = 1766000000 + (int64_t)seed;	/* ids unique per seed */
	m->range_deg = 360;
	m->columns = CUTFS_SCAN_W;
	m->rows = CUTFS_SCAN_H;
	m->columns_per_rev = CUTFS_SCAN_W;
	m->deg_per_column = 360.0 / CUTFS_SCAN_W;
	m->row0_height_mm = 1250;
	m->mm_per_row = 0.375;
	snprintf(m->camera.device, sizeof(m->camera.device), "/dev/video0");
	snprintf(m->camera.pixel_format, sizeof(m->camera.pixel_format), "RGB3");
	m->camera.frame_width = 640;
	m->camera.frame_height = CUTFS_SCAN_H;
	m->camera.slit_x = 319;
	m->camera.slit_width = 2;
	m->camera.exposure_us = 2000;
	m->camera.focal_mm = 4;
	m->camera.pixel_pitch_um = 3;
	m->camera.height_mm = 1200;
	m->camera.radius_mm = 500;
	m->motor.steps_per_rev = 3200;
	m->motor.max_speed_dps = 30;
	m->motor.accel_dps2 = 60;
	snprintf(m->board_id, sizeof(m->board_id), "cutfs");
	memset(img, 0, sizeof(*img));
	img->width = CUTFS_SCAN_W;
	img->height = CUTFS_SCAN_H;
	img->channels = 3;
	img->pixels = malloc(n);
	if (!img->pixels)
		return -ENOMEM;
	for (size_t i = 0; i < n; i++) {
		x ^= x << 13;
		x ^= x >> 17;
		x ^= x << 5;
		img->pixels[i] = (uint8_t)x;
	}
	return 0;
}
