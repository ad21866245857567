/* fit_shape.c - the head's shape space (the generator's proportions, extended over the mesh) and its robust least-squares fit to the marks. */
#include "host/fit/fit_shape.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "host/fit/fit_place.h"
#include "host/fit/freeform.h"
#include "host/head/headgen_basis.h"
#include "host/geom/linalg.h"
#include "host/geom/project.h"

#define HUBER_ROUNDS 4
_Static_assert(FIT_SHAPE_MAX_MODES >= HEADGEN_NPARAMS, "a mode per headgen proportion");

/* Mean of landmarks a..b of positions lm (known[i] says which exist). */
static int lm_centre(const float (*lm)[3], const int *known, int a, int b, double out[3])
{
	int n = 0;

	out[0] = out[1] = out[2] = 0;
	for (int i = a; i <= b; i++) {
		if (!known[i])
			continue;
		for (int k = 0; k < 3; k++)
			out[k] += lm[i][k];
		n++;
	}
	for (int k = 0; k < 3 && n; k++)
		out[k] /= n;
	return n;
}

static double eye_spacing(const float (*lm)[3], const int *known)
{
	double r[3], l[3];

	if (!lm_centre(lm, known, 36, 41, r) || !lm_centre(lm, known, 42, 47, l))
		return 0;
	return sqrt((l[0] - r[0]) * (l[0] - r[0]) + (l[1] - r[1]) * (l[1] - r[1]) +
		    (l[2] - r[2]) * (l[2] - r[2]));
}

int fit_shape_build(struct fit_shape *fs, const struct mesh *m, const struct annotations *a,
		    struct errbuf *eb)
{
	static const int all[ANNOT_LANDMARKS] = { [0 ... ANNOT_LANDMARKS - 1] = 1 };
	float lm[ANNOT_LANDMARKS][3];
	int known[ANNOT_LANDMARKS];
	uint32_t verts[ANNOT_LANDMARKS], nl = 0;
	double ratio, tgt[3 * ANNOT_LANDMARKS];
	struct headgen_params p0;
	struct freeform *ff;
	float *out;
	int rc = 0;

	memset(fs, 0, sizeof(*fs));
	for (int i = 0; i < ANNOT_LANDMARKS; i++) {
		uint32_t v = a->landmarks[i];
		known[i] = v != ANNOT_NO_VERTEX && v < m->nverts;
		if (!known[i])
			continue;
		memcpy(lm[i], &m->pos[3 * v], sizeof(lm[i]));
		verts[nl++] = v;
	}
	ratio = eye_spacing((const float (*)[3])lm, known) /
		eye_spacing(headgen_basis_rest, all);
	if (!(ratio > 0) || nl < FIT_SHAPE_MIN)
		return errbuf_set(eb, -EINVAL, "shape: the model lacks the eye landmarks (36-47) "
				  "or has fewer than %d landmarks", FIT_SHAPE_MIN);
	fs->nverts = m->nverts;
	fs->d = calloc((size_t)HEADGEN_NPARAMS * 3 * m->nverts, sizeof(float));
	out = malloc(3 * sizeof(float) * m->nverts);
	ff = freeform_new(m, eb);
	if (!fs->d || !out || !ff) {
		rc = ff ? errbuf_set(eb, -ENOMEM, "shape: out of memory") : -errno;
		goto out;
	}
	rc = freeform_set_marks(ff, verts, nl, eb);
	headgen_params_default(&p0);
	for (int k = 0; !rc && k < HEADGEN_NPARAMS; k++) {
		const struct headgen_param *hp = &headgen_param_table[k];
		struct fit_shape_mode *md = &fs->mode[fs->nmodes];
		float *d = fs->d + (size_t)fs->nmodes * 3 * m->nverts;
		double def = *headgen_param_ref(&p0, k);
		uint32_t j = 0;

		/* one model unit of the proportion moves the landmarks by the
		 * generator's own derivative; the rest of the mesh follows */
		for (int i = 0; i < ANNOT_LANDMARKS; i++) {
			if (!known[i])
				continue;
			for (int c = 0; c < 3; c++)
				tgt[3 * j + c] = lm[i][c] + headgen_basis_d[k][i][c];
			j++;
		}
		rc = freeform_solve_linear(ff, m->pos, tgt, out, eb);
		if (rc)
			break;
		for (size_t q = 0; q < 3 * (size_t)m->nverts; q++)
			d[q] = out[q] - m->pos[q];
		snprintf(md->name, sizeof(md->name), "%s", hp->name);
		md->measure = def * ratio;
		md->lo = (hp->lo - def) * ratio;
		md->hi = (hp->hi - def) * ratio;
		md->sigma = FIT_SHAPE_SIGMA_REL * def * ratio;
		fs->nmodes++;
	}
out:
	freeform_free(ff);
	free(out);
	if (rc)
		fit_shape_free(fs);
	return rc;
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
		    const double *applied, double *coef, struct errbuf *eb)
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
		/* prior and bounds on the total (what pos already has + coef) */
		for (uint32_t j = 0; j < K; j++) {
			double row[FIT_SHAPE_MAX_MODES] = { 0 }, g = 1.0 / (fs->mode[j].sigma * unit);
			double tot = coef[j] + (applied ? applied[j] : 0);
			row[j] = g * unit;	/* 1 mm of residual per sigma */
			linalg_normal_add(A, b, row, -g * unit * tot, 1.0, K);
		}
		if (linalg_normal_solve(A, b, x, K))
			return errbuf_set(eb, -EDOM, "shape: the marks do not determine the shape");
		for (uint32_t j = 0; j < K; j++) {
			double a0 = applied ? applied[j] : 0;
			coef[j] += x[j];
			if (a0 + coef[j] < fs->mode[j].lo)
				coef[j] = fs->mode[j].lo - a0;
			if (a0 + coef[j] > fs->mode[j].hi)
				coef[j] = fs->mode[j].hi - a0;
		}
	}
	return 0;
}
