/* raster.h - a tiny software rasteriser for test previews of meshes (shaded, z-buffered, orthographic). */
#ifndef TESTS_SUPPORT_RASTER_H
#define TESTS_SUPPORT_RASTER_H

#include <stdint.h>

#include "common/image.h"
#include "host/mesh/mesh.h"

/* Renders m seen from azimuth yaw_deg (0 = from +Z, 90 = from +X) and
 * elevation pitch_deg into a new w x h RGB image (caller frees with
 * image_free), Lambert-shaded grey on a dark background, scaled to fit.
 * marks (may be NULL): nmarks vertex ids drawn as red dots in front.
 * Returns 0 or negative errno. *coverage gets the fraction of pixels the
 * mesh covers (may be NULL). */
int raster_render(const struct mesh *m, float yaw_deg, float pitch_deg, int w, int h,
		  const uint32_t *marks, int nmarks, struct image *out, double *coverage);

#endif
