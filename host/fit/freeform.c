/* freeform.c - biharmonic displacement field to marked targets, factored once with CHOLMOD, solved per change. */
#include "host/fit/freeform.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include <suitesparse/cholmod.h>

#define FREEFORM_MODIFY_MAX 16	/* marks added or removed by up/downdates, not a refactor */

#define SCALE_STEPS 8		/* halvings tried against flips */

struct freeform {
	uint32_t nverts, ntris;
	uint32_t *tris;
	double unit_mm;
	cholmod_common cc;
	cholmod_sparse *K;		/* L M^-1 L + eps M, symmetric (upper) */
	double kscale;			/* mean diagonal of K */
	cholmod_factor *F;
	uint32_t nmarks, *marks;	/* factored set (sorted, unique) */
	uint32_t *slot;			/* given index -> position in marks */
	uint32_t ngiven;
	/* columns of A^-1 at vertices the robust pull examined, for the
	 * factor as it is (dropped when it changes) */
	uint32_t nz, *zvert;
	double *zcol;			/* nz columns of nverts */
};

static void drop_columns(struct freeform *f)
{
	free(f->zvert);
	free(f->zcol);
	f->zvert = NULL;
	f->zcol = NULL;
	f->nz = 0;
}

static double cot(const float *a, const float *b, const float *c)
{
	/* cotangent of the angle at a in triangle a b c */
	double u[3], v[3], d = 0, x[3], s;

	for (int k = 0; k < 3; k++) {
		u[k] = b[k] - a[k];
		v[k] = c[k] - a[k];
		d += u[k] * v[k];
	}
	x[0] = u[1] * v[2] - u[2] * v[1];
	x[1] = u[2] * v[0] - u[0] * v[2];
	x[2] = u[0] * v[1] - u[1] * v[0];
	s = sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2]);
	return s > 1e-20 ? d / s : 0;
}

static int build_operator(struct freeform *f, const struct mesh *m)
{
	size_t nz = 12 * (size_t)m->ntris + m->nverts;
	cholmod_triplet *T = cholmod_allocate_triplet(m->nverts, m->nverts, nz, 0, CHOLMOD_REAL, &f->cc);
	double *mass = calloc(m->nverts, sizeof(double)), eps, l_model;
	cholmod_sparse *L = NULL, *K = NULL, *D = NULL, *KD = NULL;
	int rc = -ENOMEM;

	if (!T || !mass)
		goto out;
	int *ti = T->i, *tj = T->j;
	double *tx = T->x;
	for (uint32_t t = 0; t < m->ntris; t++) {
		const uint32_t *v = &m->tris[3 * t];
		const float *p[3] = { &m->pos[3 * v[0]], &m->pos[3 * v[1]], &m->pos[3 * v[2]] };
		double u[3], w[3], x[3], area;
		for (int k = 0; k < 3; k++) {
			u[k] = p[1][k] - p[0][k];
			w[k] = p[2][k] - p[0][k];
		}
		x[0] = u[1] * w[2] - u[2] * w[1];
		x[1] = u[2] * w[0] - u[0] * w[2];
		x[2] = u[0] * w[1] - u[1] * w[0];
		area = 0.5 * sqrt(x[0] * x[0] + x[1] * x[1] + x[2] * x[2]);
		for (int k = 0; k < 3; k++) {
			int a = k, b = (k + 1) % 3, c = (k + 2) % 3;
			double wt = 0.5 * cot(p[a], p[b], p[c]);
			if (wt < 0)
				wt = 0;		/* clamped: keeps the operator an M-matrix */
			mass[v[k]] += area / 3;
			/* edge b-c */
			ti[T->nnz] = (int)v[b]; tj[T->nnz] = (int)v[c]; tx[T->nnz++] = -wt;
			ti[T->nnz] = (int)v[c]; tj[T->nnz] = (int)v[b]; tx[T->nnz++] = -wt;
			ti[T->nnz] = (int)v[b]; tj[T->nnz] = (int)v[b]; tx[T->nnz++] = wt;
			ti[T->nnz] = (int)v[c]; tj[T->nnz] = (int)v[c]; tx[T->nnz++] = wt;
		}
	}
	{
		double msum = 0;
		for (uint32_t i = 0; i < m->nverts; i++)
			msum += mass[i];
		double mmin = 1e-6 * (msum > 0 ? msum / m->nverts : 1);
		for (uint32_t i = 0; i < m->nverts; i++)
			if (mass[i] < mmin)
				mass[i] = mmin;	/* vertices of no triangle */
	}
	L = cholmod_triplet_to_sparse(T, 0, &f->cc);
	if (!L)
		goto out;
	/* columns scaled by M^-1/2: L M^-1 L = A A^T */
	{
		int *Lp = L->p;
		double *Lx = L->x;
		for (size_t j = 0; j < L->ncol; j++)
			for (int q = Lp[j]; q < Lp[j + 1]; q++)
				Lx[q] /= sqrt(mass[j]);
	}
	K = cholmod_aat(L, NULL, 0, 1, &f->cc);
	if (!K)
		goto out;
	l_model = FREEFORM_REACH_MM / (f->unit_mm > 0 ? f->unit_mm : 1.0);
	eps = 1.0 / (l_model * l_model * l_model * l_model);
	D = cholmod_speye(m->nverts, m->nverts, CHOLMOD_REAL, &f->cc);
	if (!D)
		goto out;
	for (uint32_t i = 0; i < m->nverts; i++)
		((double *)D->x)[i] = eps * mass[i];
	{
		double one[2] = { 1, 0 };
		KD = cholmod_add(K, D, one, one, 1, 1, &f->cc);
	}
	if (!KD)
		goto out;
	f->K = cholmod_copy(KD, 1, 1, &f->cc);	/* symmetric, upper part */
	if (!f->K)
		goto out;
	{
		int *Kp = f->K->p, *Ki = f->K->i;
		double *Kx = f->K->x, s = 0;
		for (size_t j = 0; j < f->K->ncol; j++)
			for (int q = Kp[j]; q < Kp[j + 1]; q++)
				if ((size_t)Ki[q] == j)
					s += Kx[q];
		f->kscale = s / m->nverts;
	}
	rc = f->kscale > 0 ? 0 : -EDOM;
out:
	cholmod_free_triplet(&T, &f->cc);
	cholmod_free_sparse(&L, &f->cc);
	cholmod_free_sparse(&K, &f->cc);
	cholmod_free_sparse(&D, &f->cc);
	cholmod_free_sparse(&KD, &f->cc);
	free(mass);
	return rc;
}

struct freeform *freeform_new(const struct mesh *rest, struct errbuf *eb)
{
	struct freeform *f;
	int rc;

	if (!rest || !rest->nverts || !rest->ntris) {
		errbuf_set(eb, -EINVAL, "free-form: empty mesh");
		errno = EINVAL;
		return NULL;
	}
	f = calloc(1, sizeof(*f));
	if (!f)
		goto nomem;
	f->nverts = rest->nverts;
	f->ntris = rest->ntris;
	f->unit_mm = rest->unit_mm > 0 ? rest->unit_mm : 1.0;
	f->tris = malloc(3 * sizeof(uint32_t) * rest->ntris);
	if (!f->tris) {
		free(f);
		goto nomem;
	}
	memcpy(f->tris, rest->tris, 3 * sizeof(uint32_t) * rest->ntris);
	cholmod_start(&f->cc);
	f->cc.print = 0;
	f->cc.error_handler = NULL;
	rc = build_operator(f, rest);
	if (rc) {
		errbuf_set(eb, rc, "free-form: cannot build the smoothness operator (%s)",
			   rc == -ENOMEM ? "out of memory" : "degenerate mesh");
		freeform_free(f);
		errno = -rc;
		return NULL;
	}
	return f;
nomem:
	errbuf_set(eb, -ENOMEM, "free-form: out of memory");
	errno = ENOMEM;
	return NULL;
}

void freeform_free(struct freeform *f)
{
	if (!f)
		return;
	cholmod_free_factor(&f->F, &f->cc);
	cholmod_free_sparse(&f->K, &f->cc);
	cholmod_finish(&f->cc);
	drop_columns(f);
	free(f->marks);
	free(f->slot);
	free(f->tris);
	free(f);
}

static int cmp_u32(const void *a, const void *b)
{
	uint32_t x = *(const uint32_t *)a, y = *(const uint32_t *)b;
	return (x > y) - (x < y);
}

/* Builds K + the marks' weights and factors it. */
static int refactor(struct freeform *f, struct errbuf *eb)
{
	cholmod_sparse *A, *D = cholmod_spzeros(f->nverts, f->nverts, f->nmarks, CHOLMOD_REAL, &f->cc);
	double one[2] = { 1, 0 };

	if (!D)
		return errbuf_set(eb, -ENOMEM, "free-form: out of memory");
	{
		int *Dp = D->p, *Di = D->i;
		double *Dx = D->x;
		uint32_t q = 0;
		for (uint32_t j = 0; j < f->nverts; j++) {
			Dp[j] = (int)q;
			if (q < f->nmarks && f->marks[q] == j) {
				Di[q] = (int)j;
				Dx[q] = FREEFORM_PIN * f->kscale;
				q++;
			}
		}
		Dp[f->nverts] = (int)q;
		D->stype = 1;
	}
	A = cholmod_add(f->K, D, one, one, 1, 1, &f->cc);
	cholmod_free_sparse(&D, &f->cc);
	if (!A)
		return errbuf_set(eb, -ENOMEM, "free-form: out of memory");
	if (!f->F)
		f->F = cholmod_analyze(A, &f->cc);
	if (!f->F || !cholmod_factorize(A, f->F, &f->cc) || f->cc.status != CHOLMOD_OK) {
		cholmod_free_sparse(&A, &f->cc);
		cholmod_free_factor(&f->F, &f->cc);
		f->nmarks = 0;
		return errbuf_set(eb, -EDOM, "free-form: the factorisation failed");
	}
	cholmod_free_sparse(&A, &f->cc);
	return 0;
}

/* A mark set that differs from the factored one by a few vertices: each
 * added mark is a rank-1 update of the factor (its pin weight on the
 * diagonal), each removed one a downdate, in place of a new factorisation
 * (one drag that moves a mark across the pull threshold costs a few ms, not
 * a whole refactor). Returns 0 when done, -1 to refactor instead. */
static int modify_marks(struct freeform *f, const uint32_t *m, uint32_t nm)
{
	uint32_t add[FREEFORM_MODIFY_MAX], del[FREEFORM_MODIFY_MAX], na = 0, nd = 0, i = 0, j = 0;
	const int *perm;
	int *iperm, rc = 0;

	while (i < nm || j < f->nmarks) {
		if (j == f->nmarks || (i < nm && m[i] < f->marks[j])) {
			if (na == FREEFORM_MODIFY_MAX)
				return -1;
			add[na++] = m[i++];
		} else if (i == nm || f->marks[j] < m[i]) {
			if (nd == FREEFORM_MODIFY_MAX)
				return -1;
			del[nd++] = f->marks[j++];
		} else {
			i++;
			j++;
		}
	}
	if (!nm || !f->F->Perm)
		return -1;
	iperm = malloc(sizeof(int) * f->nverts);
	if (!iperm)
		return -1;
	perm = f->F->Perm;
	for (uint32_t k = 0; k < f->nverts; k++)
		iperm[perm[k]] = (int)k;
	for (int pass = 0; pass < 2 && !rc; pass++) {
		const uint32_t *v = pass ? del : add;
		uint32_t nv = pass ? nd : na;
		if (!nv)
			continue;
		/* C = sqrt(w) e_v, one column per vertex, rows in the factor's order */
		cholmod_sparse *C = cholmod_allocate_sparse(f->nverts, nv, nv, 1, 1, 0, CHOLMOD_REAL,
							    &f->cc);
		if (!C) {
			rc = -1;
			break;
		}
		int *Cp = C->p, *Ci = C->i;
		double *Cx = C->x;
		for (uint32_t k = 0; k < nv; k++) {
			Cp[k] = (int)k;
			Ci[k] = iperm[v[k]];
			Cx[k] = sqrt(FREEFORM_PIN * f->kscale);
		}
		Cp[nv] = (int)nv;
		if (!cholmod_updown(!pass, C, f->F, &f->cc) || f->cc.status != CHOLMOD_OK)
			rc = -1;
		cholmod_free_sparse(&C, &f->cc);
	}
	free(iperm);
	if (rc)
		cholmod_free_factor(&f->F, &f->cc);	/* half-modified: refactor from scratch */
	return rc;
}

int freeform_set_marks(struct freeform *f, const uint32_t *verts, uint32_t n, struct errbuf *eb)
{
	uint32_t *m, nm = 0, *slot;

	if (!n)
		return errbuf_set(eb, -EINVAL, "free-form: no marked vertices");
	m = malloc(n * sizeof(uint32_t));
	slot = malloc(n * sizeof(uint32_t));
	if (!m || !slot) {
		free(m);
		free(slot);
		return errbuf_set(eb, -ENOMEM, "free-form: out of memory");
	}
	for (uint32_t i = 0; i < n; i++) {
		if (verts[i] >= f->nverts) {
			free(m);
			free(slot);
			return errbuf_set(eb, -EINVAL, "free-form: mark %u: vertex %u out of range "
					  "(%u vertices)", i, verts[i], f->nverts);
		}
		m[i] = verts[i];
	}
	qsort(m, n, sizeof(uint32_t), cmp_u32);
	for (uint32_t i = 0; i < n; i++)
		if (!nm || m[nm - 1] != m[i])
			m[nm++] = m[i];
	for (uint32_t i = 0; i < n; i++) {
		uint32_t *hit = bsearch(&verts[i], m, nm, sizeof(uint32_t), cmp_u32);
		slot[i] = (uint32_t)(hit - m);
	}
	free(f->slot);
	f->slot = slot;
	f->ngiven = n;
	if (f->F && nm == f->nmarks && !memcmp(m, f->marks, nm * sizeof(uint32_t))) {
		free(m);
		return 0;
	}
	drop_columns(f);	/* the factor changes below */
	if (f->F && !modify_marks(f, m, nm)) {
		free(f->marks);
		f->marks = m;
		f->nmarks = nm;
		return 0;
	}
	cholmod_free_factor(&f->F, &f->cc);
	free(f->marks);
	f->marks = m;
	f->nmarks = nm;
	return refactor(f, eb);
}

static void tri_normal(const float *pos, const uint32_t *t, double n[3])
{
	const float *a = &pos[3 * t[0]], *b = &pos[3 * t[1]], *c = &pos[3 * t[2]];
	double u[3], v[3];

	for (int k = 0; k < 3; k++) {
		u[k] = b[k] - a[k];
		v[k] = c[k] - a[k];
	}
	n[0] = u[1] * v[2] - u[2] * v[1];
	n[1] = u[2] * v[0] - u[0] * v[2];
	n[2] = u[0] * v[1] - u[1] * v[0];
}

/* A needle: its smallest altitude under FREEFORM_SLIVER of its longest
 * edge. Its normal turns over under any shear of a fraction of a
 * millimetre, which is no fold anyone sees, so it is not counted. */
static int sliver(const float *pos, const uint32_t *t)
{
	double n[3], l2max = 0, area2;

	tri_normal(pos, t, n);
	area2 = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);	/* twice the area */
	for (int k = 0; k < 3; k++) {
		const float *a = &pos[3 * t[k]], *b = &pos[3 * t[(k + 1) % 3]];
		double l2 = (a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) +
			    (a[2] - b[2]) * (a[2] - b[2]);
		l2max = l2 > l2max ? l2 : l2max;
	}
	/* smallest altitude = 2 area / longest edge */
	return area2 < FREEFORM_SLIVER * l2max;
}

static uint32_t count_flips(const struct freeform *f, const float *base, const float *def)
{
	uint32_t nf = 0;

	for (uint32_t t = 0; t < f->ntris; t++) {
		double a[3], b[3];
		tri_normal(base, &f->tris[3 * t], a);
		tri_normal(def, &f->tris[3 * t], b);
		if (a[0] * b[0] + a[1] * b[1] + a[2] * b[2] < 0 && !sliver(base, &f->tris[3 * t]))
			nf++;
	}
	return nf;
}

/* Solves with the current weights into the displacement x (3 columns). */
static cholmod_dense *solve_once(struct freeform *f, const float *base, const double *tgt)
{
	cholmod_dense *B = cholmod_zeros(f->nverts, 3, CHOLMOD_REAL, &f->cc), *X;
	uint32_t n = f->nverts, *cnt;
	double *bx, *acc;

	if (!B)
		return NULL;
	bx = B->x;
	cnt = calloc(f->nmarks, sizeof(uint32_t));
	acc = calloc(3 * (size_t)f->nmarks, sizeof(double));
	if (!cnt || !acc) {
		free(cnt);
		free(acc);
		cholmod_free_dense(&B, &f->cc);
		return NULL;
	}
	/* duplicates of a vertex: their targets averaged */
	for (uint32_t i = 0; i < f->ngiven; i++) {
		uint32_t s = f->slot[i];
		for (int k = 0; k < 3; k++)
			acc[3 * s + k] += tgt[3 * i + k];
		cnt[s]++;
	}
	for (uint32_t s = 0; s < f->nmarks; s++) {
		uint32_t v = f->marks[s];
		double w = FREEFORM_PIN * f->kscale;
		for (int k = 0; k < 3; k++)
			bx[v + (size_t)k * n] = w * (acc[3 * s + k] / cnt[s] - base[3 * v + k]);
	}
	free(cnt);
	free(acc);
	X = cholmod_solve(CHOLMOD_A, f->F, B, &f->cc);
	cholmod_free_dense(&B, &f->cc);
	return X;
}

/* Damps the displacement xx (3 columns of n) smoothly to zero around the
 * triangles that fold in def: a vertex at distance d from the nearest folded
 * triangle keeps (d / radius)^2 of it (all of it from radius on). Returns
 * how many triangles folded. */
static uint32_t damp_folds(const struct freeform *f, const float *base, const float *def,
			   double *xx, double radius)
{
	uint32_t n = f->nverts, nf = 0, nc = 0;
	double *c = NULL;

	for (uint32_t t = 0; t < f->ntris; t++) {
		const uint32_t *tr = &f->tris[3 * t];
		double a[3], b[3];
		tri_normal(base, tr, a);
		tri_normal(def, tr, b);
		if (a[0] * b[0] + a[1] * b[1] + a[2] * b[2] >= 0 || sliver(base, tr))
			continue;
		nf++;
		double *cc = realloc(c, 3 * sizeof(double) * (nc + 1));
		if (!cc)
			break;
		c = cc;
		for (int q = 0; q < 3; q++)
			c[3 * nc + q] = (base[3 * tr[0] + q] + base[3 * tr[1] + q] + base[3 * tr[2] + q]) / 3;
		nc++;
	}
	for (uint32_t i = 0; i < n && nc; i++) {
		const float *p = &base[3 * i];
		double d2 = INFINITY, g;
		for (uint32_t j = 0; j < nc; j++) {
			double e = (p[0] - c[3 * j]) * (p[0] - c[3 * j]) +
				   (p[1] - c[3 * j + 1]) * (p[1] - c[3 * j + 1]) +
				   (p[2] - c[3 * j + 2]) * (p[2] - c[3 * j + 2]);
			d2 = e < d2 ? e : d2;
		}
		if (d2 >= radius * radius)
			continue;
		g = d2 / (radius * radius);
		for (int k = 0; k < 3; k++)
			xx[i + (size_t)k * n] *= g;
	}
	free(c);
	return nf;
}

int freeform_solve_linear(struct freeform *f, const float *base, const double *tgt, float *out,
			  struct errbuf *eb)
{
	cholmod_dense *X;
	const double *xx;
	uint32_t n = f->nverts;

	if (!f->F || !f->nmarks)
		return errbuf_set(eb, -EINVAL, "free-form: no marked vertices set");
	X = solve_once(f, base, tgt);
	if (!X)
		return errbuf_set(eb, -EDOM, "free-form: the solve failed");
	xx = X->x;
	for (uint32_t i = 0; i < n; i++)
		for (int k = 0; k < 3; k++)
			out[3 * i + k] = (float)(base[3 * i + k] + xx[i + (size_t)k * n]);
	cholmod_free_dense(&X, &f->cc);
	return 0;
}

static int solve_field(struct freeform *f, const float *base, const double *tgt, cholmod_dense *X,
		       float *out, struct freeform_report *r, struct errbuf *eb);

/* The columns of A^-1 at vertices v[0..nv) (from the cache, the missing
 * ones solved for together and added); col[j] points into the cache.
 * Returns 0 or -1. */
static int columns(struct freeform *f, const uint32_t *v, uint32_t nv, const double **col)
{
	uint32_t n = f->nverts, nmiss = 0, *miss = malloc(nv * sizeof(uint32_t));
	cholmod_dense *E = NULL, *Z = NULL;
	int rc = -1;

	if (!miss)
		return -1;
	for (uint32_t j = 0; j < nv; j++) {
		uint32_t q = 0;
		while (q < f->nz && f->zvert[q] != v[j])
			q++;
		if (q == f->nz)
			miss[nmiss++] = v[j];
	}
	if (nmiss) {
		uint32_t *zv = realloc(f->zvert, (f->nz + nmiss) * sizeof(uint32_t));
		double *zc;
		if (!zv)
			goto out;
		f->zvert = zv;
		zc = realloc(f->zcol, (size_t)(f->nz + nmiss) * n * sizeof(double));
		if (!zc)
			goto out;
		f->zcol = zc;
		E = cholmod_zeros(n, nmiss, CHOLMOD_REAL, &f->cc);
		if (!E)
			goto out;
		for (uint32_t j = 0; j < nmiss; j++)
			((double *)E->x)[miss[j] + (size_t)j * n] = 1;
		Z = cholmod_solve(CHOLMOD_A, f->F, E, &f->cc);
		if (!Z)
			goto out;
		memcpy(f->zcol + (size_t)f->nz * n, Z->x, (size_t)nmiss * n * sizeof(double));
		memcpy(f->zvert + f->nz, miss, nmiss * sizeof(uint32_t));
		f->nz += nmiss;
	}
	for (uint32_t j = 0; j < nv; j++) {
		uint32_t q = 0;
		while (f->zvert[q] != v[j])
			q++;
		col[j] = f->zcol + (size_t)q * n;
	}
	rc = 0;
out:
	cholmod_free_dense(&E, &f->cc);
	cholmod_free_dense(&Z, &f->cc);
	free(miss);
	return rc;
}

/* The robust pull (see freeform.h). With every mark pinned, the field x
 * solves A x = b, A = K + w sum e_s e_s^T, b = w sum g_s e_s (g: target
 * displacements). Without mark s (Sherman-Morrison on A) the vertex would
 * be at x'_s = (x_s - h g_s) / (1 - h), h = w (A^-1)_ss: what the other
 * marks' field predicts there. A mark farther than c from that prediction
 * is pulled only c beyond it, towards its target (Huber). Only when
 * pulling every mark all the way folds the mesh (or exceeds the bound), and
 * only the marks whose whole pull exceeds c: a pull of at most c does
 * little harm. */
int freeform_solve_robust(struct freeform *f, const float *base, const double *tgt,
			  const double *dir, double c, float *out, struct freeform_report *r,
			  double *omega, struct errbuf *eb)
{
	uint32_t n = f->nverts, nm = f->nmarks, ns = 0, ndown = 0, *cnt = NULL, *sus = NULL;
	double *g = NULL, *t2 = NULL, w = FREEFORM_PIN * f->kscale;
	cholmod_dense *X = NULL;
	struct freeform_report rr;
	const double **zc = NULL;
	double *dg = NULL;
	float *first = NULL;
	int rc = 0;

	if (!f->F || !nm)
		return errbuf_set(eb, -EINVAL, "free-form: no marked vertices set");
	g = calloc(3 * (size_t)nm, sizeof(double));
	cnt = calloc(nm, sizeof(uint32_t));
	sus = malloc(nm * sizeof(uint32_t));
	if (!g || !cnt || !sus) {
		rc = errbuf_set(eb, -ENOMEM, "free-form: out of memory");
		goto out;
	}
	for (uint32_t i = 0; i < f->ngiven; i++) {
		uint32_t sl = f->slot[i];
		for (int k = 0; k < 3; k++)
			g[3 * sl + k] += tgt[3 * i + k];
		cnt[sl]++;
	}
	for (uint32_t sl = 0; sl < nm; sl++) {
		uint32_t v = f->marks[sl];
		double d2 = 0;
		for (int k = 0; k < 3; k++) {
			g[3 * sl + k] = g[3 * sl + k] / cnt[sl] - base[3 * v + k];
			d2 += g[3 * sl + k] * g[3 * sl + k];
		}
		if (d2 > c * c)
			sus[ns++] = sl;
	}
	if (omega)
		for (uint32_t i = 0; i < f->ngiven; i++)
			omega[i] = 1;
	if (!ns)
		goto solve;
	/* first every mark all the way: weights only where that folds the mesh
	 * or exceeds the bound */
	X = solve_once(f, base, tgt);
	first = malloc(3 * sizeof(float) * n);
	if (!X || !first) {
		rc = errbuf_set(eb, X ? -ENOMEM : -EDOM, "free-form: %s",
				X ? "out of memory" : "the solve failed");
		goto out;
	}
	{
		const double *xx = X->x;
		double maxd2 = 0;
		for (uint32_t i = 0; i < n; i++) {
			double d2 = 0;
			for (int k = 0; k < 3; k++) {
				first[3 * i + k] = (float)(base[3 * i + k] + xx[i + (size_t)k * n]);
				d2 += xx[i + (size_t)k * n] * xx[i + (size_t)k * n];
			}
			maxd2 = fmax(maxd2, d2);
		}
		if (sqrt(maxd2) * f->unit_mm <= FREEFORM_MAX_MM && !count_flips(f, base, first)) {
			rc = solve_field(f, base, tgt, X, out, &rr, eb);
			X = NULL;	/* consumed */
			if (!rc) {
				rr.nexamined = ns;
				if (r)
					*r = rr;
			}
			goto out;
		}
	}
	zc = malloc(ns * (sizeof(double *) + sizeof(uint32_t)));
	if (!zc) {
		rc = errbuf_set(eb, -ENOMEM, "free-form: out of memory");
		goto out;
	}
	{
		uint32_t *zv = (uint32_t *)(zc + ns);
		for (uint32_t j = 0; j < ns; j++)
			zv[j] = f->marks[sus[j]];
		if (columns(f, zv, ns, zc)) {
			rc = errbuf_set(eb, -EDOM, "free-form: the solve failed");
			goto out;
		}
	}
	t2 = malloc(3 * sizeof(double) * f->ngiven);
	if (!t2) {
		rc = errbuf_set(eb, -ENOMEM, "free-form: out of memory");
		goto out;
	}
	memcpy(t2, tgt, 3 * sizeof(double) * f->ngiven);
	dg = calloc(3 * (size_t)ns, sizeof(double));
	if (!dg) {
		rc = errbuf_set(eb, -ENOMEM, "free-form: out of memory");
		goto out;
	}
	for (uint32_t j = 0; j < ns; j++) {
		uint32_t sl = sus[j], v = f->marks[sl];
		double h = w * zc[j][v], pred[3], e[3], e2 = 0, om, ud = 0;
		const double *xx = X->x, *u = NULL;
		if (!(h < 1))
			continue;	/* no other mark reaches it: nothing to compare with */
		for (uint32_t i = 0; dir && i < f->ngiven && !u; i++)
			if (f->slot[i] == sl)
				u = &dir[3 * i];
		for (int k = 0; k < 3; k++) {
			pred[k] = (xx[v + (size_t)k * n] - h * g[3 * sl + k]) / (1 - h);
			e[k] = g[3 * sl + k] - pred[k];
			ud += u ? e[k] * u[k] : 0;
		}
		for (int k = 0; k < 3; k++) {
			e[k] -= ud * (u ? u[k] : 0);	/* across the ray only */
			e2 += e[k] * e[k];
		}
		if (e2 <= c * c)
			continue;
		om = c / sqrt(e2);
		ndown++;
		for (int k = 0; k < 3; k++)	/* the new target minus the old, as a displacement */
			dg[3 * j + k] = pred[k] + om * e[k] - g[3 * sl + k];
		for (uint32_t i = 0; i < f->ngiven; i++) {
			if (f->slot[i] != sl)
				continue;
			for (int k = 0; k < 3; k++)
				t2[3 * i + k] = base[3 * v + k] + pred[k] + om * e[k];
			if (omega)
				omega[i] = om;
		}
	}
	/* the field for the new targets: x + sum_j A^-1 e_j w dg_j (linear in them) */
	{
		double *xx = X->x;
		for (uint32_t j = 0; j < ns; j++)
			for (int k = 0; k < 3; k++) {
				double a = w * dg[3 * j + k];
				if (a == 0)
					continue;
				for (uint32_t i = 0; i < n; i++)
					xx[i + (size_t)k * n] += a * zc[j][i];
			}
	}
	rc = solve_field(f, base, t2, X, out, r, eb);
	X = NULL;	/* consumed */
	if (!rc && r) {
		r->ndown = ndown;
		r->nexamined = ns;
	}
	goto out;
solve:
	rc = freeform_solve(f, base, t2 ? t2 : tgt, out, r, eb);
	if (!rc && r) {
		r->ndown = ndown;
		r->nexamined = ns;
	}
out:
	cholmod_free_dense(&X, &f->cc);
	free(zc);
	free(dg);
	free(g);
	free(cnt);
	free(sus);
	free(t2);
	free(first);
	return rc;
}

/* The field X (solve_once's, consumed) made safe: damped around folds,
 * scaled back against what still folds or exceeds the bound, into out. */
static int solve_field(struct freeform *f, const float *base, const double *tgt, cholmod_dense *X,
		       float *out, struct freeform_report *r, struct errbuf *eb)
{
	double *xx, scale = 1, maxd = 0, sumd = 0, maxe = 0;
	uint32_t n = f->nverts, flips0 = 0, ndamp = 0;
	float *tmp;

	if (!X)
		return errbuf_set(eb, -EDOM, "free-form: the solve failed");
	tmp = malloc(3 * sizeof(float) * n);
	if (!tmp) {
		cholmod_free_dense(&X, &f->cc);
		return errbuf_set(eb, -ENOMEM, "free-form: out of memory");
	}
	xx = X->x;
	for (int round = 0; round <= FREEFORM_DAMP_ROUNDS; round++) {
		uint32_t nf;
		for (uint32_t i = 0; i < n; i++)
			for (int k = 0; k < 3; k++)
				tmp[3 * i + k] = (float)(base[3 * i + k] + xx[i + (size_t)k * n]);
		if (round == FREEFORM_DAMP_ROUNDS)
			break;
		nf = damp_folds(f, base, tmp, xx, (round + 1) * FREEFORM_DAMP_MM / f->unit_mm);
		if (!round)
			flips0 = nf;
		if (!nf)
			break;
		ndamp++;
	}
	for (int step = 0; step <= SCALE_STEPS; step++) {
		uint32_t nf;
		maxd = 0;
		for (uint32_t i = 0; i < n; i++) {
			double d2 = 0;
			for (int k = 0; k < 3; k++) {
				double d = scale * xx[i + (size_t)k * n];
				tmp[3 * i + k] = (float)(base[3 * i + k] + d);
				d2 += d * d;
			}
			maxd = fmax(maxd, sqrt(d2));
		}
		nf = count_flips(f, base, tmp);
		if ((!nf && maxd * f->unit_mm <= FREEFORM_MAX_MM) || step == SCALE_STEPS)
			break;
		scale *= maxd * f->unit_mm > FREEFORM_MAX_MM && !nf
			? FREEFORM_MAX_MM / (maxd * f->unit_mm) : 0.5;
	}
	for (uint32_t i = 0; i < n; i++) {
		double d2 = 0;
		for (int k = 0; k < 3; k++) {
			double d = tmp[3 * i + k] - base[3 * i + k];
			d2 += d * d;
		}
		sumd += sqrt(d2);
	}
	for (uint32_t i = 0; i < f->ngiven; i++) {
		uint32_t v = f->marks[f->slot[i]];
		double e2 = 0;
		for (int k = 0; k < 3; k++)
			e2 += (tmp[3 * v + k] - tgt[3 * i + k]) * (tmp[3 * v + k] - tgt[3 * i + k]);
		maxe = fmax(maxe, sqrt(e2));
	}
	memcpy(out, tmp, 3 * sizeof(float) * n);
	free(tmp);
	cholmod_free_dense(&X, &f->cc);
	if (r) {
		r->nmarks = f->nmarks;
		r->max_disp_mm = maxd * f->unit_mm;
		r->mean_disp_mm = sumd / n * f->unit_mm;
		r->max_mark_err_mm = maxe * f->unit_mm;
		r->scale = scale;
		r->flipped = flips0;
		r->ndamped = ndamp;
		r->ndown = r->nexamined = 0;
	}
	return 0;
}

int freeform_solve(struct freeform *f, const float *base, const double *tgt, float *out,
		   struct freeform_report *r, struct errbuf *eb)
{
	if (!f->F || !f->nmarks)
		return errbuf_set(eb, -EINVAL, "free-form: no marked vertices set");
	return solve_field(f, base, tgt, solve_once(f, base, tgt), out, r, eb);
}
