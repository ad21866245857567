/* fit_shape.c - the head's shape space as smooth landmark-built displacement modes, and their robust least-squares fit to the marks' rays. */
#include "host/fit_shape.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "host/fit_place.h"
#include "host/linalg.h"
#include "host/project.h"

#define HUBER_ROUNDS 4
_Static_assert(FIT_SHAPE_MAX_MODES >= 17, "fit_shape_build adds up to 17 modes");

/* Smooth compact bump: 1 at the centre, 0 from distance r on. */
static double bump(const float *v, const double c[3], double r)
{
	double d2 = 0;

	for (int k = 0; k < 3; k++)
		d2 += (v[k] - c[k]) * (v[k] - c[k]);
	d2 /= r * r;
	return d2 >= 1 ? 0 : (1 - d2) * (1 - d2);
}

static double bump1(double x, double c, double r)
{
	double d2 = (x - c) * (x - c) / (r * r);
	return d2 >= 1 ? 0 : (1 - d2) * (1 - d2);
}

static double smoothstep(double t)
{
	t = t < 0 ? 0 : t > 1 ? 1 : t;
	return t * t * (3 - 2 * t);
}

/* Landmark geometry the modes are built on (model units). */
struct face_frame {
	const struct mesh *m;
	const struct annotations *a;
	int ok[ANNOT_LANDMARKS];
	double lm[ANNOT_LANDMARKS][3];
	double er[3], el[3], mid[3], s;	/* eye centres, their midpoint, eye spacing */
};

static int lm_mean(struct face_frame *f, int a, int b, double out[3])
{
	int n = 0;

	out[0] = out[1] = out[2] = 0;
	for (int i = a; i <= b; i++) {
		if (!f->ok[i])
			continue;
		for (int k = 0; k < 3; k++)
			out[k] += f->lm[i][k];
		n++;
	}
	if (!n)
		return 0;
	for (int k = 0; k < 3; k++)
		out[k] /= n;
	return 1;
}

static double lm_dist(const struct face_frame *f, int a, int b)
{
	double d = 0;

	for (int k = 0; k < 3; k++)
		d += (f->lm[a][k] - f->lm[b][k]) * (f->lm[a][k] - f->lm[b][k]);
	return sqrt(d);
}

enum mode_kind { MK_SHIFT, MK_SPREAD, MK_SCALE_X, MK_SCALE_Y };

/* One mode: a field of kind k along axis ax with weight w(v). */
struct mode_def {
	const char *name;
	enum mode_kind kind;
	int ax;
	int needs[4];			/* landmarks it needs (-1: none) */
};

static float *mode_slot(struct fit_shape *fs, uint32_t k)
{
	return fs->d + (size_t)k * 3 * fs->nverts;
}

static void add_mode(struct fit_shape *fs, const char *name, double measure, double bound,
		     double sigma)
{
	struct fit_shape_mode *md = &fs->mode[fs->nmodes++];	/* < FIT_SHAPE_MAX_MODES: the
								 * builder adds at most 17 */

	snprintf(md->name, sizeof(md->name), "%s", name);
	md->measure = measure;
	md->lo = -bound;
	md->hi = bound;
	md->sigma = sigma;
}

int fit_shape_build(struct fit_shape *fs, const struct mesh *m, const struct annotations *a,
		    struct errbuf *eb)
{
	struct face_frame f = { m, a, { 0 }, { { 0 } }, { 0 }, { 0 }, { 0 }, 0 };
	double nb[3], n30[3], mo[3], ch[3], brr[3], brl[3], c[3];
	uint32_t nv = m->nverts;

	memset(fs, 0, sizeof(*fs));
	for (int i = 0; i < ANNOT_LANDMARKS; i++) {
		uint32_t v = a->landmarks[i];
		f.ok[i] = v != ANNOT_NO_VERTEX && v < nv;
		if (f.ok[i])
			for (int k = 0; k < 3; k++)
				f.lm[i][k] = m->pos[3 * v + k];
	}
	if (!lm_mean(&f, 36, 41, f.er) || !lm_mean(&f, 42, 47, f.el))
		return errbuf_set(eb, -EINVAL, "shape: the model has no eye landmarks (36-47)");
	for (int k = 0; k < 3; k++)
		f.mid[k] = 0.5 * (f.er[k] + f.el[k]);
	f.s = sqrt((f.el[0] - f.er[0]) * (f.el[0] - f.er[0]) + (f.el[1] - f.er[1]) * (f.el[1] - f.er[1]) +
		   (f.el[2] - f.er[2]) * (f.el[2] - f.er[2]));
	if (!(f.s > 0))
		return errbuf_set(eb, -EINVAL, "shape: the two eyes' landmarks coincide");
	fs->nverts = nv;
	fs->d = calloc((size_t)FIT_SHAPE_MAX_MODES * 3 * nv, sizeof(float));
	if (!fs->d)
		return errbuf_set(eb, -ENOMEM, "shape: out of memory for the modes");

	double s = f.s, B = FIT_SHAPE_BOUND_REL;
	/* eye spacing: each eye region moves outward by half the change */
	{
		float *d = mode_slot(fs, fs->nmodes);
		for (uint32_t i = 0; i < nv; i++) {
			const float *v = &m->pos[3 * i];
			d[3 * i] = (float)(0.5 * (bump(v, f.el, 0.5 * s) - bump(v, f.er, 0.5 * s)));
		}
		add_mode(fs, "eye_spacing", s, B * s, 0.08 * s);
	}
	/* eye width: each eye scaled about its centre in x */
	if (f.ok[36] && f.ok[39] && f.ok[42] && f.ok[45]) {
		double ew = 0.5 * (lm_dist(&f, 36, 39) + lm_dist(&f, 42, 45));
		float *d = mode_slot(fs, fs->nmodes);
		for (uint32_t i = 0; i < nv; i++) {
			const float *v = &m->pos[3 * i];
			d[3 * i] = (float)(((v[0] - f.el[0]) * bump(v, f.el, 0.45 * s) +
					    (v[0] - f.er[0]) * bump(v, f.er, 0.45 * s)) / ew);
		}
		add_mode(fs, "eye_width", ew, B * ew, 0.1 * ew);
	}
	/* eye height (the eyes up or down in the face) */
	{
		float *d = mode_slot(fs, fs->nmodes);
		for (uint32_t i = 0; i < nv; i++) {
			const float *v = &m->pos[3 * i];
			d[3 * i + 1] = (float)(bump(v, f.el, 0.55 * s) + bump(v, f.er, 0.55 * s));
		}
		add_mode(fs, "eye_height", 0, 0.25 * s, 0.06 * s);
	}
	if (lm_mean(&f, 17, 21, brr) && lm_mean(&f, 22, 26, brl)) {
		float *d = mode_slot(fs, fs->nmodes);
		for (uint32_t i = 0; i < nv; i++) {
			const float *v = &m->pos[3 * i];
			d[3 * i + 1] = (float)(bump(v, brl, 0.5 * s) + bump(v, brr, 0.5 * s));
		}
		add_mode(fs, "brow_height", 0, 0.25 * s, 0.06 * s);
	}
	if (f.ok[33] && f.ok[30] && f.ok[27]) {
		double nl = f.lm[27][1] - f.lm[33][1];
		float *d;
		for (int k = 0; k < 3; k++) {
			nb[k] = f.lm[33][k];
			n30[k] = f.lm[30][k];
		}
		d = mode_slot(fs, fs->nmodes);
		for (uint32_t i = 0; i < nv; i++)
			d[3 * i + 1] = (float)-bump(&m->pos[3 * i], nb, 0.5 * s);
		add_mode(fs, "nose_length", nl, B * nl, 0.1 * nl);
		if (f.ok[31] && f.ok[35]) {
			double nw = lm_dist(&f, 31, 35);
			d = mode_slot(fs, fs->nmodes);
			for (uint32_t i = 0; i < nv; i++) {
				const float *v = &m->pos[3 * i];
				d[3 * i] = (float)((v[0] - nb[0]) / nw * bump(v, nb, 0.45 * s));
			}
			add_mode(fs, "nose_width", nw, B * nw, 0.1 * nw);
		}
		d = mode_slot(fs, fs->nmodes);
		for (uint32_t i = 0; i < nv; i++)
			d[3 * i + 2] = (float)bump(&m->pos[3 * i], n30, 0.55 * s);
		add_mode(fs, "nose_projection", 0, 0.3 * s, 0.06 * s);
	}
	if (lm_mean(&f, 48, 59, mo) && f.ok[48] && f.ok[54] && f.ok[51] && f.ok[57]) {
		double mw = lm_dist(&f, 48, 54), mh = lm_dist(&f, 51, 57);
		float *d = mode_slot(fs, fs->nmodes);
		for (uint32_t i = 0; i < nv; i++) {
			const float *v = &m->pos[3 * i];
			d[3 * i] = (float)((v[0] - mo[0]) / mw * bump(v, mo, 0.75 * s));
		}
		add_mode(fs, "mouth_width", mw, B * mw, 0.1 * mw);
		d = mode_slot(fs, fs->nmodes);
		for (uint32_t i = 0; i < nv; i++)
			d[3 * i + 1] = (float)bump(&m->pos[3 * i], mo, 0.75 * s);
		add_mode(fs, "mouth_position", 0, 0.25 * s, 0.06 * s);
		d = mode_slot(fs, fs->nmodes);
		for (uint32_t i = 0; i < nv; i++) {
			const float *v = &m->pos[3 * i];
			d[3 * i + 1] = (float)((v[1] - mo[1]) / mh * bump(v, mo, 0.6 * s));
		}
		add_mode(fs, "mouth_height", mh, B * mh, 0.12 * mh);
		/* lip fullness: the lips forward */
		d = mode_slot(fs, fs->nmodes);
		for (uint32_t i = 0; i < nv; i++)
			d[3 * i + 2] = (float)bump(&m->pos[3 * i], mo, 0.55 * s);
		add_mode(fs, "lip_fullness", 0, 0.2 * s, 0.05 * s);
	}
	if (f.ok[8] && f.ok[33]) {
		double lh = f.lm[33][1] - f.lm[8][1];
		float *d = mode_slot(fs, fs->nmodes);
		for (int k = 0; k < 3; k++)
			ch[k] = f.lm[8][k];
		for (uint32_t i = 0; i < nv; i++) {
			double t = (f.lm[33][1] - m->pos[3 * i + 1]) / lh;
			d[3 * i + 1] = (float)-smoothstep(t);
		}
		add_mode(fs, "chin_height", lh, B * lh, 0.08 * lh);
		d = mode_slot(fs, fs->nmodes);
		for (uint32_t i = 0; i < nv; i++)
			d[3 * i + 2] = (float)bump(&m->pos[3 * i], ch, 0.9 * s);
		add_mode(fs, "chin_projection", 0, 0.3 * s, 0.08 * s);
		if (f.ok[6] && f.ok[10]) {
			double cw = lm_dist(&f, 6, 10);
			d = mode_slot(fs, fs->nmodes);
			for (uint32_t i = 0; i < nv; i++) {
				const float *v = &m->pos[3 * i];
				d[3 * i] = (float)((v[0] - ch[0]) / cw * bump(v, ch, 0.7 * s));
			}
			add_mode(fs, "chin_width", cw, B * cw, 0.1 * cw);
		}
		if (f.ok[4] && f.ok[12]) {
			double jw = lm_dist(&f, 4, 12), jy = 0.5 * (f.lm[4][1] + f.lm[12][1]);
			d = mode_slot(fs, fs->nmodes);
			for (uint32_t i = 0; i < nv; i++) {
				const float *v = &m->pos[3 * i];
				d[3 * i] = (float)((v[0] - f.mid[0]) / jw * bump1(v[1], jy, 1.2 * lh));
			}
			add_mode(fs, "jaw_width", jw, B * jw, 0.08 * jw);
		}
	}
	if (f.ok[1] && f.ok[15] && f.ok[33]) {
		double fw = lm_dist(&f, 1, 15), cy = 0.5 * (f.mid[1] + f.lm[33][1]);
		float *d = mode_slot(fs, fs->nmodes);
		for (uint32_t i = 0; i < nv; i++) {
			const float *v = &m->pos[3 * i];
			d[3 * i] = (float)((v[0] - f.mid[0]) / fw * bump1(v[1], cy, 0.9 * s));
		}
		add_mode(fs, "face_width", fw, B * fw, 0.08 * fw);
	}
	if (f.ok[30] && lm_mean(&f, 48, 59, mo)) {
		/* the whole face forward or back against the skull */
		float *d = mode_slot(fs, fs->nmodes);
		c[0] = f.mid[0];
		c[1] = 0.5 * (f.mid[1] + mo[1]);
		c[2] = f.lm[30][2] - 0.6 * s;
		for (uint32_t i = 0; i < nv; i++)
			d[3 * i + 2] = (float)bump(&m->pos[3 * i], c, 1.5 * s);
		add_mode(fs, "face_depth", 0, 0.3 * s, 0.08 * s);
	}
	return 0;
}

void fit_shape_free(struct fit_shape *fs)
{
	if (!fs)
		return;
	free(fs->d);
	memset(fs, 0, sizeof(*fs));
}

void fit_shape_apply(const struct fit_shape *fs, const double *coef, float *pos)
{
	for (uint32_t k = 0; k < fs->nmodes; k++) {
		const float *d = fs->d + (size_t)k * 3 * fs->nverts;
		float c = (float)coef[k];
		if (c == 0)
			continue;
		for (size_t i = 0; i < 3 * (size_t)fs->nverts; i++)
			pos[i] += c * d[i];
	}
}

/* Reprojection error (px scaled to mm at the face) of mark i with the
 * coefficients c; see fit_place.c for why pixels and not ray distances. */
static void shape_residual(const struct fit_shape *fs, const struct project *p, const float *pos,
			   uint32_t v, const double px[2], const double *c, const double k[2],
			   double e[2])
{
	double m[3], q[2];

	for (int a = 0; a < 3; a++) {
		m[a] = pos[3 * v + a];
		for (uint32_t j = 0; j < fs->nmodes; j++)
			m[a] += c[j] * fs->d[(size_t)j * 3 * fs->nverts + 3 * v + a];
	}
	project_point_d(p, m, q);
	e[0] = (q[0] - project_unwrap_near(p, px[0], q[0])) * k[0];
	e[1] = (q[1] - px[1]) * k[1];
}

int fit_shape_solve(const struct fit_shape *fs, const struct project *p, const float *pos,
		    const uint32_t *verts, const double *px, uint32_t n, double huber_mm,
		    double *coef, struct errbuf *eb)
{
	uint32_t K = fs->nmodes;
	double unit = p->kind == PROJECT_CYLINDER ? p->unit_mm : 1.0, k[2] = { 1, 1 };

	if (huber_mm <= 0)
		huber_mm = FIT_HUBER_MM;
	if (n < FIT_SHAPE_MIN)
		return errbuf_set(eb, -EINVAL, "shape: needs at least %d marks, %u given",
				  FIT_SHAPE_MIN, n);
	memset(coef, 0, K * sizeof(double));
	if (!K)
		return 0;
	if (p->kind == PROJECT_CYLINDER)
		fit_px_to_mm(p, k);
	for (int round = 0; round < HUBER_ROUNDS; round++) {
		double A[FIT_SHAPE_MAX_MODES * FIT_SHAPE_MAX_MODES] = { 0 }, b[FIT_SHAPE_MAX_MODES] = { 0 };
		double x[FIT_SHAPE_MAX_MODES];

		for (uint32_t i = 0; i < n; i++) {
			double e[2], r, w, J[2][FIT_SHAPE_MAX_MODES];

			shape_residual(fs, p, pos, verts[i], &px[2 * i], coef, k, e);
			if (!isfinite(e[0]) || !isfinite(e[1]))
				return errbuf_set(eb, -EDOM, "shape: mark %u does not project", i);
			r = sqrt(e[0] * e[0] + e[1] * e[1]);
			w = r <= huber_mm ? 1.0 : huber_mm / r;
			for (uint32_t j = 0; j < K; j++) {
				double cp[FIT_SHAPE_MAX_MODES], ep[2], h = 1e-4 / unit * 10;
				memcpy(cp, coef, K * sizeof(double));
				cp[j] += h;
				shape_residual(fs, p, pos, verts[i], &px[2 * i], cp, k, ep);
				J[0][j] = (ep[0] - e[0]) / h;
				J[1][j] = (ep[1] - e[1]) / h;
			}
			for (int a = 0; a < 2; a++)
				linalg_normal_add(A, b, J[a], -e[a], w, K);
		}
		for (uint32_t j = 0; j < K; j++) {
			double row[FIT_SHAPE_MAX_MODES] = { 0 }, g = 1.0 / (fs->mode[j].sigma * unit);
			row[j] = g * unit;	/* 1 mm of residual per sigma */
			linalg_normal_add(A, b, row, -g * unit * coef[j], 1.0, K);
		}
		if (linalg_normal_solve(A, b, x, K))
			return errbuf_set(eb, -EDOM, "shape: the marks do not determine the shape");
		for (uint32_t j = 0; j < K; j++) {
			coef[j] += x[j];
			if (coef[j] < fs->mode[j].lo)
				coef[j] = fs->mode[j].lo;
			if (coef[j] > fs->mode[j].hi)
				coef[j] = fs->mode[j].hi;
		}
	}
	return 0;
}
