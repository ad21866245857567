/* landmarks.h - automatic 68-point face landmark suggestion on a texture.
 *
 * Two detectors, chosen per call (landmarks_find):
 * - mediapipe (the default): MediaPipe's 468-point face landmark network
 *   (Apache-2.0; landmarks_mediapipe.c, run by OpenCV dnn in
 *   landmarks_mp_opencv.cpp), on virtual camera views of a 360-degree scan
 *   (landmarks_view.h), mapped to the 68 by landmarks_mp68.h;
 * - dlib, for comparison only: dlib's HOG frontal face detector + the
 *   68-point shape predictor of Debian's libdlib-data (landmarks_dlib.cpp,
 *   or landmarks_none.c without dlib, WITH_DLIB in host/host.mk), on the
 *   scan's unwrap (landmarks_scan.c). Its licence excludes commercial use
 *   (its training data), so nothing in the product depends on it.
 * Correspondences can always be given by hand.
 *
 * Points are in texture pixels (x right, y down, common/image.h) in the
 * Multi-PIE 68-point order, 0-based, the same ids as annot.h's landmarks.
 * Not thread-safe against itself (dlib loads its model per call; the
 * mediapipe network is loaded once per process and kept).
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
	double confidence;		/* mediapipe: face presence probability of the
					 * final crop; dlib: its detector score */
	int nfaces;			/* faces found (dlib: the most confident is
					 * used; mediapipe refuses more than one) */
	double view_yaw_deg;		/* mediapipe on a scan: the virtual camera's yaw */
};

enum landmarks_detector { LANDMARKS_MEDIAPIPE = 0, LANDMARKS_DLIB };
#define LANDMARKS_DETECTOR_DEFAULT LANDMARKS_MEDIAPIPE
/* Below this confidence (mediapipe: face presence probability) points are
 * flagged as doubtful to the user, never used silently. The presence score
 * says "a face is in the crop", not how good each point is: the model has no
 * per-point confidence, so this flag is coarse. */
#define LANDMARKS_LOW_CONFIDENCE 0.9

/* "mediapipe" / "dlib"; parse returns -EINVAL for other names. */
const char *landmarks_detector_name(enum landmarks_detector d);
int landmarks_detector_parse(const char *name, enum landmarks_detector *d);
/* One line describing the detector's model and licence. */
const char *landmarks_detector_source(enum landmarks_detector d);

/* The 68 landmarks of the one face in img (a photo, or a scan texture with
 * its metadata meta) with detector d, in texture pixels. Returns 0,
 * -ENOTSUP (detector not built in), -ENOENT (no model file), -ESRCH (no
 * face), -EEXIST (more than one face), -ERANGE (face too small), -EINVAL
 * (bad image or model), -ENOMEM; eb says which in words. */
int landmarks_find(enum landmarks_detector d, const struct image *img,
		   const struct scan_meta *meta, struct landmarks_result *out,
		   struct errbuf *eb);

/* The mediapipe detector itself (landmarks_mediapipe.c). */
int landmarks_mp_detect(const struct image *img, const struct scan_meta *meta,
			struct landmarks_result *out, struct errbuf *eb);

/* The dlib backend: "dlib" or "none". */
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
