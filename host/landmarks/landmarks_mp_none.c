/* landmarks_mp_none.c - builds without OpenCV dnn: the face landmark network is not available. */
#include <errno.h>

#include "host/landmarks/landmarks_mp.h"

#define MP_NONE_MSG "the face landmark network needs OpenCV's dnn module, not in this " \
	"build (WITH_MEDIAPIPE=0 or libopencv-dnn-dev missing)"

const char *landmarks_mp_runtime(void)
{
	return "none";
}

int landmarks_mp_model_path(char *buf, size_t len, struct errbuf *eb)
{
	if (len)
		buf[0] = '\0';
	return errbuf_set(eb, -ENOTSUP, MP_NONE_MSG);
}

int landmarks_mp_infer(const float *rgb, float pts[LANDMARKS_MP_POINTS][3], double *logit,
		       struct errbuf *eb)
{
	(void)rgb;
	(void)pts;
	(void)logit;
	return errbuf_set(eb, -ENOTSUP, MP_NONE_MSG);
}
