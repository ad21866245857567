/* landmarks_none.c - the landmark backend of builds without dlib: says so. */
#include <errno.h>

#include "host/landmarks/landmarks.h"

const char *landmarks_backend(void)
{
	return "none";
}

int landmarks_model_path(char *buf, size_t len, struct errbuf *eb)
{
	if (len)
		buf[0] = '\0';
	return errbuf_set(eb, -ENOTSUP, "automatic landmarks are not built in "
			  "(built without dlib: WITH_DLIB=0 or libdlib-dev missing)");
}

int landmarks_detect(const struct image *img, const char *model,
		     struct landmarks_result *out, struct errbuf *eb)
{
	(void)img;
	(void)model;
	(void)out;
	return landmarks_model_path(NULL, 0, eb);
}
