/* landmarks_scan.c - landmark suggestion on a 360-degree scan texture: the
 * face sits at angle 0, which a scan may put at its left/right edge (the
 * cylinder's cut), so the texture is turned to put the front in the middle
 * before detection and the points are turned back after. A cylindrical
 * texture's columns are not as wide as its rows are high, so the detector
 * (trained on photos) is tried at a few horizontal scales, starting with the
 * metric one at a nominal face radius. */
#include "host/landmarks/landmarks.h"

#include <errno.h>
#include <math.h>
#include <string.h>

/* Column (real, pixel units) where angle 0 (the subject's front) falls. */
#define FACE_RADIUS_MM 90.0	/* nominal: where the columns' width is taken */

static const double extra_scales[] = { 0.85, 0.7, 0.6, 0.5, 1.0 };

/* Resamples src horizontally by scale s (nearest column) into dst. */
static int scale_columns(const struct image *src, double s, struct image *dst)
{
	int w = (int)lround(src->width * s), rc;
	size_t px = (size_t)src->channels;

	rc = image_alloc(dst, w, src->height, src->channels);
	if (rc)
		return rc;
	for (int x = 0; x < w; x++) {
		int sx = (int)lround((x + 0.5) / s - 0.5);

		sx = sx < 0 ? 0 : sx >= src->width ? src->width - 1 : sx;
		for (int y = 0; y < src->height; y++)
			memcpy(dst->pixels + ((size_t)y * w + x) * px,
			       src->pixels + ((size_t)y * src->width + sx) * px, px);
	}
	return 0;
}

/* Tries the metric scale, then a few others; points come back in img's columns. */
static int detect_scaled(const struct image *img, const struct scan_meta *m, const char *model,
			 struct landmarks_result *out, struct errbuf *eb)
{
	double metric = FACE_RADIUS_MM * m->deg_per_column * M_PI / 180.0 / m->mm_per_row;
	double tried[8];
	int ntried = 0, rc = -ESRCH;

	for (int i = -1; i < (int)(sizeof(extra_scales) / sizeof(extra_scales[0])); i++) {
		double s = i < 0 ? metric : extra_scales[i];
		struct image sc;
		int seen = 0;

		if (!(s > 0.2 && s < 4))
			continue;
		for (int j = 0; j < ntried; j++)
			seen |= fabs(tried[j] - s) < 0.03;
		if (seen)
			continue;
		tried[ntried++] = s;
		if (fabs(s - 1.0) < 0.03) {
			rc = landmarks_detect(img, model, out, eb);
		} else {
			if (scale_columns(img, s, &sc))
				return errbuf_set(eb, -ENOMEM, "no memory to scale the texture");
			rc = landmarks_detect(&sc, model, out, eb);
			image_free(&sc);
			if (rc == 0) {
				for (int k = 0; k < LANDMARKS_COUNT; k++)
					out->pts[k][0] /= s;
				out->box[0] /= s;
				out->box[2] /= s;
			}
		}
		if (rc != -ESRCH)
			return rc;
	}
	return rc;
}

static double front_column(const struct scan_meta *m)
{
	double c = (0.0 - m->start_deg) / m->deg_per_column;

	return fmod(fmod(c, m->columns) + m->columns, m->columns);
}

int landmarks_detect_scan(const struct image *img, const struct scan_meta *meta,
			  const char *model, struct landmarks_result *out, struct errbuf *eb)
{
	struct image rolled;
	size_t row_bytes, px;
	int shift, rc;

	if (!meta || meta->range_deg < 359.0 || meta->deg_per_column <= 0 ||
	    meta->mm_per_row <= 0 || (uint32_t)img->width != meta->columns)
		return landmarks_detect(img, model, out, eb);
	/* new column x shows old column (x + shift) mod W, front -> W/2 */
	shift = (int)lround(front_column(meta)) - img->width / 2;
	shift = ((shift % img->width) + img->width) % img->width;
	if (shift == 0)
		return detect_scaled(img, meta, model, out, eb);
	rc = image_alloc(&rolled, img->width, img->height, img->channels);
	if (rc)
		return errbuf_set(eb, rc, "no memory to turn the %dx%d texture", img->width,
				  img->height);
	px = (size_t)img->channels;
	row_bytes = (size_t)img->width * px;
	for (int y = 0; y < img->height; y++) {
		const uint8_t *src = img->pixels + y * row_bytes;
		uint8_t *dst = rolled.pixels + y * row_bytes;

		memcpy(dst, src + shift * px, (img->width - shift) * px);
		memcpy(dst + (img->width - shift) * px, src, shift * px);
	}
	rc = detect_scaled(&rolled, meta, model, out, eb);
	image_free(&rolled);
	if (rc)
		return rc;
	for (int i = 0; i < LANDMARKS_COUNT; i++)
		out->pts[i][0] = fmod(out->pts[i][0] + shift, img->width);
	out->box[0] = fmod(out->box[0] + shift, img->width);
	out->box[2] = fmod(out->box[2] + shift, img->width);
	return 0;
}
