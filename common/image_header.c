/* image_header.c - the declared size of PNG and PNM files, checked before decoding (see image_header.h). */
#include "common/image_header.h"

#include <errno.h>
#include <string.h>

#include "common/image.h"

static int size_check(unsigned long long w, unsigned long long h, const char *kind,
		      const char *name, struct errbuf *eb)
{
	if (!w || !h)
		return errbuf_set(eb, -EINVAL, "%s: the %s header declares a %llux%llu image", name,
				  kind, w, h);
	if (w > IMAGE_MAX_DIM || h > IMAGE_MAX_DIM || w * h > IMAGE_MAX_PIXELS)
		return errbuf_set(eb, -EINVAL, "%s: the %s header declares %llux%llu pixels: over "
				  "the limit of %d per side and %llu pixels in all, refused before "
				  "decoding", name, kind, w, h, IMAGE_MAX_DIM, IMAGE_MAX_PIXELS);
	return 0;
}

/* PNM header number: skips white space and # comments. -1 at a non-digit. */
static long long pnm_number(const uint8_t *p, size_t len, size_t *at)
{
	long long v = 0;
	int digits = 0;

	for (;;) {
		while (*at < len && (p[*at] == ' ' || p[*at] == '\t' || p[*at] == '\n' ||
				     p[*at] == '\r'))
			(*at)++;
		if (*at < len && p[*at] == '#') {
			while (*at < len && p[*at] != '\n')
				(*at)++;
			continue;
		}
		break;
	}
	while (*at < len && p[*at] >= '0' && p[*at] <= '9' && digits < 12) {
		v = v * 10 + (p[*at] - '0');
		(*at)++;
		digits++;
	}
	return digits && !(*at < len && p[*at] >= '0' && p[*at] <= '9') ? v : -1;
}

int image_header_check(const uint8_t *head, size_t len, const char *name, struct errbuf *eb)
{
	if (len >= 24 && !memcmp(head, "\x89PNG\r\n\x1a\n", 8)) {
		const uint8_t *d = head + 16;	/* length, "IHDR", then width and height */

		if (memcmp(head + 12, "IHDR", 4))
			return errbuf_set(eb, -EINVAL, "%s: PNG without an IHDR chunk first", name);
		return size_check((unsigned long long)d[0] << 24 | d[1] << 16 | d[2] << 8 | d[3],
				  (unsigned long long)d[4] << 24 | d[5] << 16 | d[6] << 8 | d[7],
				  "PNG", name, eb);
	}
	if (len >= 2 && head[0] == 'P' && head[1] >= '1' && head[1] <= '6') {
		size_t at = 2;
		long long w = pnm_number(head, len, &at), h = pnm_number(head, len, &at), maxval;
		int rc;

		if (w < 0 || h < 0)
			return errbuf_set(eb, -EINVAL, "%s: malformed PNM header (width and height)",
					  name);
		if ((rc = size_check((unsigned long long)w, (unsigned long long)h, "PNM", name, eb)))
			return rc;
		if (head[1] == '1' || head[1] == '4')
			return 0;	/* bitmaps have no maxval */
		maxval = pnm_number(head, len, &at);
		if (maxval < 1 || maxval > 65535)
			return errbuf_set(eb, -EINVAL, "%s: PNM maxval %lld (must be 1..65535)", name,
					  maxval);
	}
	return 0;
}
