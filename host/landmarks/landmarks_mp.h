/* landmarks_mp.h - MediaPipe's 468-point face landmark network on one crop.
 *
 * The network (models/face_landmark.onnx, converted at build time from the
 * Apache-2.0 face_landmark.tflite that `make deps` extracts and verifies;
 * host/landmarks/model/) runs through OpenCV 4.6's dnn module
 * (landmarks_mp_opencv.cpp), or is absent (landmarks_mp_none.c). Its input
 * is a 192 x 192 RGB crop around a face; it returns 468 points (x, y in crop
 * pixels, z relative depth) and a face-presence logit.
 * Not thread-safe: the network is loaded once and kept (one per process).
 */
#ifndef HOST_LANDMARKS_MP_H
#define HOST_LANDMARKS_MP_H

#include <stddef.h>

#include "common/errbuf.h"

#define LANDMARKS_MP_POINTS 468
#define LANDMARKS_MP_INPUT  192	/* crop side, px */
/* Environment variable naming another ONNX file. */
#define LANDMARKS_MP_MODEL_ENV "SCANFIT_FACE_MODEL"
#define LANDMARKS_MP_MODEL_FILE "face_landmark.onnx"
/* Installed location (make install would put it there). */
#define LANDMARKS_MP_SYSTEM_DIR "/usr/share/scanfit/models"

/* "opencv-dnn X.Y.Z" or "none". */
const char *landmarks_mp_runtime(void);

/* The ONNX file: $SCANFIT_FACE_MODEL, else the tree's models/ (where make
 * deps puts it; compiled in), else LANDMARKS_MP_SYSTEM_DIR. Returns 0,
 * -ENOENT (eb names the paths and says `make deps`), -ENOTSUP (no runtime). */
int landmarks_mp_model_path(char *buf, size_t len, struct errbuf *eb);

/* Runs the network on rgb: LANDMARKS_MP_INPUT^2 pixels, RGB interleaved,
 * row-major, values in [0, 1]. pts: x, y in crop pixels in the host's
 * convention (the crop spans [0, 192]: MediaPipe divides by the input size
 * to get [0, 1] of the crop's extent), z relative depth in the same units.
 * logit: face presence (sigmoid > 0.5: a face). Loads the model on the
 * first call. Returns 0, -ENOENT, -ENOTSUP, -EINVAL (the model does not
 * load or has other outputs; eb says why). */
int landmarks_mp_infer(const float *rgb, float pts[LANDMARKS_MP_POINTS][3], double *logit,
		       struct errbuf *eb);

#endif
