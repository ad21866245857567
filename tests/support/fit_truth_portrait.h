/* fit_truth_portrait.h - a truth subject wearing a face photo: the photo is
 * warped onto the subject's texture so that its 68 given points (photo
 * pixels) fall on the subject mesh's own 68 landmark vertices, so a face
 * detector sees a face whose landmarks are where the truth says. */
#ifndef TESTS_SUPPORT_FIT_TRUTH_PORTRAIT_H
#define TESTS_SUPPORT_FIT_TRUTH_PORTRAIT_H

#include "tests/support/fit_truth.h"

/* Paints tex (size x size RGB) from photo: each texel's surface point seen
 * from the front (model X, Y) goes through the thin-plate spline that takes
 * the landmark vertices' (X, Y) to pts (photo pixels, Multi-PIE order);
 * surfaces turned away from the front fade to skin. 0, -EINVAL (singular
 * points), -ENOMEM. */
int fit_truth_paint_portrait(const struct fit_truth_subject *s, const struct image *photo,
			     const double pts[ANNOT_LANDMARKS][2], int size, struct image *tex);

/* Turns the subject's mesh about its vertical (model Y) axis through its
 * bounding-box centre by yaw_deg (positive: the face turns toward the
 * subject's left, +X). */
void fit_truth_turn(struct fit_truth_subject *s, double yaw_deg);

#endif
