/* landmarks_mediapipe.c - the licence-clean landmark detector: finds the face
 * with MediaPipe's landmark network's own presence score, then tracks it to
 * the crop MediaPipe's pipeline would use, and maps its points to the texture.
 *
 * A photo is searched by square crops at a few sizes and positions; a
 * 360-degree scan by virtual frontal views (landmarks_view.h) at a few yaw
 * angles and heights around the subject's front, keeping the best presence
 * score. The best crop is then re-centred on its own points (bounding box of
 * the 468, side 1.5 x its longer edge, as MediaPipe's landmarks-to-ROI step)
 * and, for a scan, the virtual camera turned to face the face's centre;
 * the final points go back to texture pixels through the view's own map.
 */
#include "host/landmarks/landmarks.h"

#include <errno.h>
#include <stdbool.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "host/landmarks/landmarks_mp.h"
#include "host/landmarks/landmarks_mp68.h"
#include "host/landmarks/landmarks_view.h"

#define MP_N		LANDMARKS_MP_INPUT
#define MP_ROI_SCALE	1.5	/* MediaPipe's landmarks-to-ROI scale */
#define MP_REFINE	8	/* most re-centring rounds */
#define MP_CONVERGED	0.01	/* ... until the crop moves less than this (of its side) */
/* The proxy: a head's front radius and half-width (an elliptic cylinder;
 * of 60-140 mm tried on the bench's first subject, these gave the smallest
 * median error) */
#define MP_PROXY_MM	110.0
#define MP_PROXY_SIDE_MM 90.0
/* First views: a whole head wide. Of 200 to 320 mm, smaller first crops let
 * the tracking lock onto a face-like place (nostrils as eyes) on the bench. */
#define MP_SCAN_SIDE_MM	320.0
/* The best coarse views, each tracked; the best end is kept (2 or more let
 * a face-like false track win on the bench: its presence logit is as high) */
#define MP_STARTS	1
/* A face: presence logit at least this (probability 0.993); faces give 15 to
 * 40, a blank texture about 0, face-like clothing up to ~5. */
#define MP_FACE_LOGIT	5.0
#define MP_OTHER_FACE_LOGIT 15.0 /* a second face in a photo: presence logit */
#define MP_MIN_FACE_PX	24.0	/* smallest face accepted (eye-to-mouth box side in the texture) */

static const double scan_yaws[] = { 0, -20, 20 };

static double sigmoid(double x)
{
	return 1.0 / (1.0 + exp(-x));
}

void landmarks_mp68_apply(const float mp[LANDMARKS_MP_POINTS][3], double out[LANDMARKS_COUNT][2])
{
	for (int i = 0; i < LANDMARKS_COUNT; i++) {
		const struct landmarks_mp68 *m = &landmarks_mp68_table[i];

		out[i][0] = out[i][1] = 0;
		for (int k = 0; k < 3; k++) {
			out[i][0] += m->w[k] * mp[m->idx[k]][0];
			out[i][1] += m->w[k] * mp[m->idx[k]][1];
		}
	}
}

struct mp_try {
	struct landmarks_view view;
	float pts[LANDMARKS_MP_POINTS][3];
	double logit;
};

static int mp_run(const struct image *img, struct mp_try *t, float *rgb, struct errbuf *eb)
{
	landmarks_view_render(&t->view, img, rgb);
	return landmarks_mp_infer(rgb, t->pts, &t->logit, eb);
}

/* The crop MediaPipe would take next from these points: centre and side (crop px). */
static void mp_roi(const struct mp_try *t, double *uc, double *vc, double *side)
{
	double x0 = 1e9, y0 = 1e9, x1 = -1e9, y1 = -1e9;

	for (int i = 0; i < LANDMARKS_MP_POINTS; i++) {
		x0 = fmin(x0, t->pts[i][0]);
		x1 = fmax(x1, t->pts[i][0]);
		y0 = fmin(y0, t->pts[i][1]);
		y1 = fmax(y1, t->pts[i][1]);
	}
	*uc = (x0 + x1) / 2;
	*vc = (y0 + y1) / 2;
	*side = fmax(x1 - x0, y1 - y0) * MP_ROI_SCALE;
}

/* Moves the view onto the crop (uc, vc, side) of itself. */
static bool mp_recentre(struct landmarks_view *v, double uc, double vc, double side)
{
	if (!(side > 8))
		return false;
	if (v->kind == LANDMARKS_VIEW_PHOTO) {
		double c[2];

		landmarks_view_map(v, uc, vc, c);
		v->cx = c[0];
		v->cy = c[1];
		v->side *= side / v->n;
		return true;
	}
	double ang, z;

	if (!landmarks_view_proxy(v, uc, vc, &ang, &z, NULL))
		return false;
	v->yaw_deg = ang;
	v->height_mm = z;
	v->side_mm *= side / v->n;
	return true;
}

static bool win_apart(const double *c, const double box[4])
{
	double h = c[2] / 2;

	return c[0] + h < box[0] || c[0] - h > box[2] || c[1] + h < box[1] || c[1] - h > box[3];
}

/* A point beyond the proxy's outline (a jaw point on the face's silhouette):
 * the outline's point on the way to the crop's centre, by bisection. */
static bool mp_to_silhouette(const struct landmarks_view *v, const double p[2], double tx[2])
{
	double in = 0, out = 1, c = v->n / 2.0;

	if (!landmarks_view_map(v, c, c, tx))
		return false;
	for (int k = 0; k < 30; k++) {
		double f = (in + out) / 2;

		if (landmarks_view_map(v, c + f * (p[0] - c), c + f * (p[1] - c), tx))
			in = f;
		else
			out = f;
	}
	return landmarks_view_map(v, c + in * (p[0] - c), c + in * (p[1] - c), tx);
}

/* Inserts t into the MP_STARTS best tries by presence, best first. */
static void keep_top(struct mp_try *top, int *n, const struct mp_try *t)
{
	int i;

	if (*n == MP_STARTS) {
		if (top[MP_STARTS - 1].logit >= t->logit)
			return;
		i = MP_STARTS - 1;
	} else {
		i = (*n)++;
	}
	while (i > 0 && top[i - 1].logit < t->logit) {
		top[i] = top[i - 1];
		i--;
	}
	top[i] = *t;
}

/* Tracks t to the crop MediaPipe's pipeline would settle on: re-centred on
 * its own points until the crop stops moving (or the face is lost: t keeps
 * the last view that saw one). */
static int mp_track(const struct image *img, struct mp_try *t, float *rgb, struct errbuf *eb)
{
	struct mp_try next;
	int rc;

	for (int r = 0; r < MP_REFINE; r++) {
		double uc, vc, side;

		next = *t;
		mp_roi(t, &uc, &vc, &side);
		if (!mp_recentre(&next.view, uc, vc, side))
			break;
		if (hypot(uc - MP_N / 2.0, vc - MP_N / 2.0) < MP_CONVERGED * MP_N &&
		    fabs(side - MP_N) < MP_CONVERGED * MP_N)
			break;
		if ((rc = mp_run(img, &next, rgb, eb)))
			return rc;
		if (next.logit < MP_FACE_LOGIT)
			break;
		*t = next;
	}
	return 0;
}

/* Faces: the one found (box x0 y0 x1 y1) plus each group of overlapping
 * confident crops (centre x, y, side, logit) that does not touch its box.
 * The presence logit also fires (to ~5) on face-like clothing; faces give
 * over 20. */
static int count_faces(const double (*c)[4], int n, const double box[4])
{
	int seeds[64], nseeds = 0;

	for (int i = 0; i < n; i++) {
		bool joined = false;

		if (c[i][3] < MP_OTHER_FACE_LOGIT || !win_apart(c[i], box))
			continue;
		for (int k = 0; k < nseeds && !joined; k++) {
			const double *q = c[seeds[k]];
			double qb[4] = { q[0] - q[2] / 2, q[1] - q[2] / 2, q[0] + q[2] / 2, q[1] + q[2] / 2 };

			joined = !win_apart(c[i], qb);
		}
		if (!joined)
			seeds[nseeds++] = i;
	}
	return 1 + nseeds;
}

int landmarks_mp_detect(const struct image *img, const struct scan_meta *meta,
			struct landmarks_result *out, struct errbuf *eb)
{
	struct mp_try best, t, starts[MP_STARTS];
	int ntop = 0;
	float *rgb;
	double hits[64][4];
	int nhits = 0, rc = 0, have = 0;
	bool scan = meta && meta->range_deg >= 359.0 && meta->deg_per_column > 0 &&
		    meta->mm_per_row > 0 && (uint32_t)img->width == meta->columns;

	if (!img || !img->pixels || img->width <= 0 || img->height <= 0 ||
	    (img->channels != 1 && img->channels != 3 && img->channels != 4))
		return errbuf_set(eb, -EINVAL, "landmarks: empty or unsupported image");
	rgb = malloc(sizeof(float) * MP_N * MP_N * 3);
	if (!rgb)
		return errbuf_set(eb, -ENOMEM, "landmarks: out of memory");
	memset(&t, 0, sizeof(t));
	t.view.n = MP_N;
	if (scan) {
		double top = meta->row0_height_mm, bottom = top - img->height * meta->mm_per_row;

		t.view.kind = LANDMARKS_VIEW_SCAN;
		t.view.meta = meta;
		t.view.proxy_mm = MP_PROXY_MM;
		t.view.proxy_side_mm = MP_PROXY_SIDE_MM;
		t.view.dist_mm = meta->camera.radius_mm > 2 * MP_PROXY_MM ? meta->camera.radius_mm
			: 500.0;
		t.view.side_mm = MP_SCAN_SIDE_MM;
		for (size_t y = 0; y < sizeof(scan_yaws) / sizeof(scan_yaws[0]); y++)
			for (double h = (top + bottom) / 2, k = 0; k < 3; k++) {
				/* heights: the middle, then +-1/4 of a crop */
				double dh = (k == 0 ? 0 : 0.25) * MP_SCAN_SIDE_MM * ((int)k % 2 ? 1 : -1);

				t.view.yaw_deg = scan_yaws[y];
				t.view.height_mm = h + dh;
				if (t.view.height_mm > top || t.view.height_mm < bottom)
					continue;
				if ((rc = mp_run(img, &t, rgb, eb)))
					goto out;
				keep_top(starts, &ntop, &t);
			}
	} else {
		double m = fmin(img->width, img->height);
		static const double sizes[] = { 1.0, 0.7, 0.5, 0.35 };

		t.view.kind = LANDMARKS_VIEW_PHOTO;
		for (size_t s = 0; s < sizeof(sizes) / sizeof(sizes[0]); s++) {
			double side = sizes[s] * m, step = side / 2;
			int nx = (int)floor((img->width - side) / step + 1e-9) + 1;
			int ny = (int)floor((img->height - side) / step + 1e-9) + 1;

			for (int j = 0; j < ny; j++)
				for (int i = 0; i < nx; i++) {
					t.view.side = side;
					t.view.cx = side / 2 + i * step + (img->width - side - (nx - 1) * step) / 2;
					t.view.cy = side / 2 + j * step + (img->height - side - (ny - 1) * step) / 2;
					if ((rc = mp_run(img, &t, rgb, eb)))
						goto out;
					keep_top(starts, &ntop, &t);
					if (t.logit >= MP_FACE_LOGIT && nhits < 64) {
						hits[nhits][0] = t.view.cx;
						hits[nhits][1] = t.view.cy;
						hits[nhits][2] = side;
						hits[nhits++][3] = t.logit;
					}
				}
		}
	}
	if (!ntop || starts[0].logit < MP_FACE_LOGIT) {
		rc = errbuf_set(eb, -ESRCH, "landmarks: no face found in the %dx%d %s (best "
				"presence %.2f)", img->width, img->height, scan ? "scan" : "image",
				ntop ? sigmoid(starts[0].logit) : 0.0);
		goto out;
	}
	for (int k = 0; k < ntop; k++) {
		struct mp_try cur = starts[k];

		if (cur.logit < MP_FACE_LOGIT)
			break;
		if ((rc = mp_track(img, &cur, rgb, eb)))
			goto out;
		if (!have || cur.logit > best.logit)
			best = cur, have = 1;
	}
	double p68[LANDMARKS_COUNT][2], x0 = 1e18, x1 = -1e18, y0 = 1e18, y1 = -1e18;

	landmarks_mp68_apply(best.pts, p68);
	for (int i = 0; i < LANDMARKS_COUNT; i++) {
		double tx[2];

		if (!landmarks_view_map(&best.view, p68[i][0], p68[i][1], tx) &&
		    !mp_to_silhouette(&best.view, p68[i], tx)) {
			rc = errbuf_set(eb, -ESRCH, "landmarks: the face runs off the scan's proxy");
			goto out;
		}
		out->pts[i][0] = tx[0];
		out->pts[i][1] = tx[1];
		x0 = fmin(x0, tx[0]);
		x1 = fmax(x1, tx[0]);
		y0 = fmin(y0, tx[1]);
		y1 = fmax(y1, tx[1]);
	}
	/* eye corners to mouth corners: the face's core, in texture pixels */
	double core = fmax(hypot(out->pts[36][0] - out->pts[45][0], out->pts[36][1] - out->pts[45][1]),
			   hypot(out->pts[39][0] - out->pts[57][0], out->pts[39][1] - out->pts[57][1]));
	if (core < MP_MIN_FACE_PX) {
		rc = errbuf_set(eb, -ERANGE, "landmarks: the face is too small (%.0f px from eye to "
				"eye or eye to chin, at least %.0f needed)", core, MP_MIN_FACE_PX);
		goto out;
	}
	for (int i = 0; i < LANDMARKS_COUNT; i++)
		out->pts[i][0] = landmarks_view_wrap_x(&best.view, img, out->pts[i][0]);
	out->box[0] = landmarks_view_wrap_x(&best.view, img, x0);
	out->box[1] = y0;
	out->box[2] = landmarks_view_wrap_x(&best.view, img, x1);
	out->box[3] = y1;
	out->confidence = sigmoid(best.logit);
	/* photos only: a scan holds one head */
	out->nfaces = scan ? 1 : count_faces((const double (*)[4])hits, nhits, out->box);
	if (out->nfaces > 1) {
		rc = errbuf_set(eb, -EEXIST, "landmarks: %d faces found; one face at a time",
				out->nfaces);
		goto out;
	}
	out->view_yaw_deg = best.view.kind == LANDMARKS_VIEW_SCAN ? best.view.yaw_deg : 0;
out:
	free(rgb);
	return rc;
}
