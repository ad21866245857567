/* image_header.h - reading the size an image file declares, before any decoder runs.
 *
 * image_load (common/image_oiio.cpp) calls this on the file's first bytes in the
 * caller's process: PNG (IHDR) and binary/ASCII PNM (P1-P6) headers are parsed here
 * and a size over IMAGE_MAX_DIM / IMAGE_MAX_PIXELS, a zero size or a bad PNM maxval
 * is refused at once. Other formats are left to the sandboxed decoder, which checks
 * the size its header reader found before decoding a pixel.
 */
#ifndef COMMON_IMAGE_HEADER_H
#define COMMON_IMAGE_HEADER_H

#include <stddef.h>
#include <stdint.h>

#include "common/errbuf.h"

#define IMAGE_HEADER_BYTES 4096	/* what the caller reads for the check */

/* Returns 0 (acceptable or not a format known here) or -EINVAL with eb
 * "name: problem". */
int image_header_check(const uint8_t *head, size_t len, const char *name, struct errbuf *eb);

#endif
