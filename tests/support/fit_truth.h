/* fit_truth.h - the fit's truth harness: emulated subjects of known geometry
 * (headgen heads of other proportions, ICT-FaceKit identity mixes) wearing a
 * texture whose marks sit at their 68 landmarks, the perfect station's scan
 * of them, and where each landmark appears in that scan by the station's
 * physics (board/emu optics), independent of the host's fitting code.
 */
#ifndef TESTS_SUPPORT_FIT_TRUTH_H
#define TESTS_SUPPORT_FIT_TRUTH_H

#include <stdbool.h>
#include <stdint.h>

#include "board/emu/emu_scene.h"
#include "common/errbuf.h"
#include "common/image.h"
#include "common/scanmeta.h"
#include "host/head/annot.h"
#include "host/mesh/mesh.h"

#define FIT_TRUTH_ICT_MODES	10	/* identity000..identity009 */
#define FIT_TRUTH_TEX_SIZE	2048	/* subject texture, square */
#define FIT_TRUTH_COLUMNS	1024	/* scan columns per revolution */
#define FIT_TRUTH_DOT_MM	1.6	/* landmark dot radius on the skin */
#define FIT_TRUTH_LINE_MM	0.45	/* half-width of the contour lines */

/* Texture colours (bytes, read as linear values by the emulator). Lines
 * share the skin's green so that the green channel sees only the dots. */
#define FIT_TRUTH_SKIN_R 158
#define FIT_TRUTH_SKIN_G 112
#define FIT_TRUTH_SKIN_B 96
#define FIT_TRUTH_DOT_G  235
#define FIT_TRUTH_LINE_R 92
#define FIT_TRUTH_LINE_B 64

enum fit_truth_kind { FIT_TRUTH_HEADGEN, FIT_TRUTH_ICT };

struct fit_truth_subject {
	enum fit_truth_kind kind;
	unsigned seed;
	struct mesh mesh;			/* model units (cm), +Y up, face +Z, UVs */
	uint32_t landmarks[ANNOT_LANDMARKS];	/* vertex ids, Multi-PIE order */
	double factors[20];			/* headgen: parameter factors; ICT: weights */
	int nfactors;
	char factor_names[20][24];
};

struct fit_truth_landmark {
	double world[3];	/* station frame, mm (z up on the axis) */
	double theta_deg;	/* arm angle at which the slit centre sees it */
	double sensor_row;	/* continuous sensor row (pixel j spans [j, j+1)) */
	double px, py;		/* texture pixel (x right, y down, continuous) */
	bool visible;		/* the camera's ray reaches it unoccluded */
	double hit_gap_mm;	/* |distance of first hit - distance of the point| */
};

/* Builds a headgen head whose proportions are the default's times factors
 * drawn from seed (uniform within +-12 %, redrawn until headgen accepts).
 * Returns 0 or negative errno with eb. Free with fit_truth_subject_free. */
int fit_truth_subject_headgen(unsigned seed, struct fit_truth_subject *s, struct errbuf *eb);
/* ICT generic + sum_k w_k (identity_k - generic), w_k ~ N(0, 1) from seed.
 * shared_dir: the directory holding data/ict-facekit (NULL: $SHARED_DIR or
 * ../shared). -ENOENT (eb says which file) if the data is absent. */
int fit_truth_subject_ict(unsigned seed, const char *shared_dir, struct fit_truth_subject *s,
			  struct errbuf *eb);
void fit_truth_subject_free(struct fit_truth_subject *s);

/* Writes the mesh as OBJ (positions, per-corner UVs, faces), atomically not
 * needed (a fresh output directory). 0 or negative errno with eb. */
int fit_truth_write_obj(const char *path, const struct mesh *m, struct errbuf *eb);

/* Paints the subject's texture (size x size RGB): skin, a dot of radius
 * FIT_TRUTH_DOT_MM on the skin around each landmark, lines along the eye
 * and lip contours (landmarks 36-41, 42-47, 48-59, 60-67). */
int fit_truth_paint(const struct fit_truth_subject *s, int size, struct image *tex);

/* The station of board/emu's defaults (320 x 240 sensor, focal 2.5 mm,
 * pitch 6 um, camera at 500 mm from the axis, 1200 mm high, slit 159 + 2),
 * a 360-degree scan of `columns` columns from 0 deg, and the metadata the
 * station writes for it (scan_meta filled as the daemon does). */
void fit_truth_station(unsigned columns, struct emu_optics *o, struct emu_render_opts *r,
		       struct scan_meta *m);
/* Arm turn during one exposure (deg) at the station's top speed. */
double fit_truth_blur_deg(const struct scan_meta *m);

/* World position of model point p (model units) as emu_subject_mesh_new
 * places mesh m: bounding box centred on the axis, its middle at
 * centre_z_mm, model (X, Y, Z) -> world (Z, X, Y), scaled to mm. */
void fit_truth_world(const struct mesh *m, double centre_z_mm, const float p[3], double w[3]);

/* Where the station sees world point w (mm): the arm angle at which it
 * lies on the slit's centre column, its continuous sensor row, and its
 * texture pixel (x wraps at the columns per revolution). No occlusion. */
void fit_truth_pixel(const struct emu_optics *o, const struct scan_meta *meta,
		     const double w[3], double *theta_deg, double *row, double *px, double *py);

/* The oracle fit: the subject mesh with every vertex's UV its station
 * projection (per vertex; a perfect fit to judge fit_eval by). */
int fit_truth_write_oracle(const char *path, const struct fit_truth_subject *s,
			   const struct emu_optics *o, const struct scan_meta *meta,
			   struct errbuf *eb);

/* The truth of the 68 landmarks of s in the scan described by (o, meta):
 * projection by the station's optics, visibility by the emulator's ray cast
 * on subj (the emulated subject built from the same mesh). */
void fit_truth_project(const struct fit_truth_subject *s, const struct emu_subject *subj,
		       const struct emu_optics *o, const struct scan_meta *meta,
		       struct fit_truth_landmark out[ANNOT_LANDMARKS]);

/* Centroid (px) of the dot's green excess in tex inside the window
 * |x - px| <= wx, |y - py| <= wy (pixel (i, j) centred at i + .5, j + .5).
 * Returns the summed weight (0: no dot there). */
double fit_truth_find_dot(const struct image *tex, double px, double py, double wx, double wy,
			  double *cx, double *cy);

/* The dot check: for each visible landmark whose dot is isolated in the
 * scan (no other landmark within the search window plus a dot's size), the
 * centroid of its dot in tex and the offset from the truth pixel. columns:
 * the scan's columns per revolution (x wraps). Returns how many were
 * checked; out[i].checked says which. */
#define FIT_TRUTH_DOT_WX 5.0	/* search half-window, px */
#define FIT_TRUTH_DOT_WY 3.5
struct fit_truth_dot {
	bool checked;
	double cx, cy;		/* centroid found */
	double err_px;		/* distance from the truth pixel */
	double weight;		/* summed dot fraction (about the dot's area in px) */
};
int fit_truth_check_dots(const struct image *tex, unsigned columns,
			 const struct fit_truth_landmark lm[ANNOT_LANDMARKS],
			 struct fit_truth_dot out[ANNOT_LANDMARKS]);

#endif
