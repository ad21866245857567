/* landmarks_find.c - the choice of landmark detector (mediapipe by default, dlib for comparison). */
#include "host/landmarks/landmarks.h"

#include <errno.h>
#include <string.h>

static const char *const detector_names[] = {
	[LANDMARKS_MEDIAPIPE] = "mediapipe",
	[LANDMARKS_DLIB] = "dlib",
};

const char *landmarks_detector_name(enum landmarks_detector d)
{
	return d == LANDMARKS_DLIB ? detector_names[LANDMARKS_DLIB]
				   : detector_names[LANDMARKS_MEDIAPIPE];
}

int landmarks_detector_parse(const char *name, enum landmarks_detector *d)
{
	for (int i = 0; i < (int)(sizeof(detector_names) / sizeof(detector_names[0])); i++)
		if (name && !strcmp(name, detector_names[i])) {
			*d = (enum landmarks_detector)i;
			return 0;
		}
	return -EINVAL;
}

const char *landmarks_detector_source(enum landmarks_detector d)
{
	return d == LANDMARKS_DLIB
		? "dlib 68-point shape predictor (non-commercial: " LANDMARKS_LICENCE_NOTE ")"
		: "MediaPipe face landmark model (Apache-2.0), 468 points mapped to 68";
}

int landmarks_find(enum landmarks_detector d, const struct image *img,
		   const struct scan_meta *meta, struct landmarks_result *out,
		   struct errbuf *eb)
{
	memset(out, 0, sizeof(*out));
	if (d == LANDMARKS_DLIB)
		return landmarks_detect_scan(img, meta, NULL, out, eb);
	return landmarks_mp_detect(img, meta, out, eb);
}
