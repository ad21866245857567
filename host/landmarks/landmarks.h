/* landmarks.h - optional automatic 68-point face landmark suggestion on a texture.
 *
 * Backends chosen at build time (WITH_DLIB in host/host.mk): landmarks_dlib.cpp
 * (dlib's HOG frontal face detector + the 68-point shape predictor of
 * Debian's libdlib-data) or landmarks_none.c. The predictor's licence
 * excludes commercial use (its training data), so nothing in the product
 * depends on it: correspondences can always be given by hand.
 *
 * Points are in texture pixels (x right, y down, common/image.h) in the
 * Multi-PIE 68-point order, 0-based, the same ids as annot.h's landmarks.
 * Not thread-safe against itself (the model is loaded per call).
 */
#ifndef HOST_LANDMARKS_H
#define HOST_LANDMARKS_H

#include <stddef.h>

#include "common/errbuf.h"
#include "common/image.h"
#include "common/scanmeta.h"

#define LANDMARKS_COUNT 68
/* The predictor shipped by libdlib-data (maybe as .bz2). */
#define LANDMARKS_DEFAULT_MODEL "/usr/share/dlib/shape_predictor_68_face_landmarks.dat"
/* Environment variable naming another predictor file. */
#define LANDMARKS_MODEL_ENV "SCANFIT_DLIB_MODEL"
#define LANDMARKS_LICENCE_NOTE \
	"dlib's 68-point model (libdlib-data) is trained on data whose licence " \
	"excludes commercial use"

struct landmarks_result {
	double pts[LANDMARKS_COUNT][2];	/* texture pixels */
	double box[4];			/* face box: left, top, right, bottom */
	double confidence;		/* detector score of the chosen face */
	int nfaces;			/* faces found; the most confident is used */
};

/* "dlib" or "none". */
const char *landmarks_backend(void);

/* Finds the predictor: $SCANFIT_DLIB_MODEL, else the default path; when only
 * "<path>.bz2" exists it is decompressed once (atomically) into
 * $XDG_CACHE_HOME/scanfit/ (or ~/.cache/scanfit/). Writes the usable path
 * into buf. Returns 0, -ENOENT (eb names the paths tried), -EIO. */
int landmarks_model_path(char *buf, size_t len, struct errbuf *eb);

/* Detects the most confident face in img and predicts its 68 points.
 * model: predictor path or NULL for landmarks_model_path().
 * Returns 0, -ENOTSUP (built without dlib), -ENOENT (no model file),
 * -ESRCH (no face found), -EINVAL (bad image or model), -ENOMEM. */
int landmarks_detect(const struct image *img, const char *model,
		     struct landmarks_result *out, struct errbuf *eb);

/* The same on a scan texture with its metadata (meta may be NULL: a plain
 * photo): a 360-degree texture is turned so that angle 0, the subject's
 * front, is in the middle for detection; points come back in the texture's
 * own columns (landmarks_scan.c). */
int landmarks_detect_scan(const struct image *img, const struct scan_meta *meta,
			  const char *model, struct landmarks_result *out, struct errbuf *eb);

#endif
