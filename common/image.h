/* image.h - the 8-bit interleaved image shared by station, emulator and host.
 *
 * Pixels are row-major, top row first, channels interleaved (1 = grey,
 * 3 = RGB, 4 = RGBA). Texture pixel coordinates used anywhere in the product
 * are (x right, y down) in pixels with (0,0) the top-left corner of the
 * top-left pixel, so the centre of pixel (i, j) is (i + 0.5, j + 0.5).
 *
 * Implemented in image.c (allocation, binary PPM/PGM, needs no library, used
 * by the station) and image_oiio.cpp (every other format through
 * OpenImageIO; linked by the host and the emulator only).
 */
#ifndef COMMON_IMAGE_H
#define COMMON_IMAGE_H

#include <stddef.h>
#include <stdint.h>

#include "common/errbuf.h"

/* Largest accepted dimension and pixel count: anything bigger is refused
 * as an impossible size before any allocation. */
#define IMAGE_MAX_DIM     65536
#define IMAGE_MAX_PIXELS  (1ull << 28)	/* 268 Mpx; README "Limits" */

struct image {
	int width;
	int height;
	int channels;
	uint8_t *pixels;	/* owned; width * height * channels bytes */
};

/* Allocates zeroed pixels; -EINVAL for impossible sizes, -ENOMEM. */
int image_alloc(struct image *img, int width, int height, int channels);
/* Frees pixels and zeroes the struct; accepts NULL and empty images. */
void image_free(struct image *img);

/* Binary PPM (P6, 3 channels) / PGM (P5, 1 channel), maxval 255. */
int image_write_pnm(const char *path, const struct image *img, struct errbuf *eb);
int image_read_pnm(const char *path, struct image *img, struct errbuf *eb);

/* Any format OpenImageIO knows, chosen by the file name's extension
 * (png, jpg, tif, exr, bmp, gif, ppm...). Loaded images are converted to
 * 8 bits per channel; channels is 1, 3 or 4. The decoder runs in a
 * sandboxed child (common/sandbox.h) writing into shared memory: a header
 * over IMAGE_MAX_DIM / IMAGE_MAX_PIXELS is refused before any pixel is
 * decoded, missing scanlines or tiles (a truncated file) are an error, and a
 * decoder crash, limit or timeout is an error naming the file. */
int image_load(const char *path, struct image *img, struct errbuf *eb);
int image_save(const char *path, const struct image *img, struct errbuf *eb);

#endif
