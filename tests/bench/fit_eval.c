/* fit_eval.c - `fit_eval`: a fitted model (scanfit's OBJ export) against a
 * fit_truth subject: 3D landmark error after the best similarity alignment
 * and the texture error of the landmarks that were not given to the fit,
 * for the fitted model and optionally the unfitted baseline. */
#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cjson/cJSON.h>

#include "common/scanmeta.h"
#include "host/head/annot.h"
#include "host/head/headgen.h"
#include "host/mesh/mesh.h"
#include "host/mesh/mesh_io.h"

#define NL ANNOT_LANDMARKS

static void usage(FILE *f)
{
	fprintf(f,
		"fit_eval - a fitted model against a fit_truth subject\n"
		"\n"
		"SYNOPSIS\n"
		"    fit_eval --truth DIR --fitted OBJ [--baseline OBJ] [--given CORR.json]\n"
		"             [--model-landmarks FILE]\n"
		"\n"
		"    OBJ is what 'scanfit export SESSION --obj OBJ' writes (vertex order of the\n"
		"    model, per-corner texture coordinates). Prints one JSON object:\n"
		"      landmarks_3d: the 68 model landmarks against the subject's true ones\n"
		"        (DIR/truth.json world_mm) after the best similarity (rotation,\n"
		"        translation, one scale; Horn/Umeyama): median_mm, max_mm, rms_mm\n"
		"      held_out: the visible landmarks NOT in --given (all visible ones\n"
		"        without it): the model's texture coordinate at each landmark vertex\n"
		"        in DIR/texture.png pixels against the truth pixel (median_px, max_px)\n"
		"        and their 3D error under the same alignment (median_mm, max_mm)\n"
		"      baseline: the same for --baseline (the unfitted head: 'scanfit fit'\n"
		"        without correspondences), and improvement_3d = baseline median /\n"
		"        fitted median\n"
		"\n"
		"OPTIONS\n"
		"    --truth DIR            fit_truth's output directory\n"
		"    --fitted OBJ           the fitted model\n"
		"    --baseline OBJ         the unfitted model (optional)\n"
		"    --given FILE           the correspondence file the fit was given\n"
		"    --model-landmarks FILE the model's 68 landmark vertex ids: an annotation\n"
		"                           file ({\"landmarks\": [...]}), {\"indices\": [...]}\n"
		"                           (ICT landmarks68.json), a plain array, or a\n"
		"                           truth.json (the subject's own ids); default:\n"
		"                           the built-in head's (host/headgen defaults)\n"
		"    -h, --help             this text\n"
		"\n"
		"EXIT STATUS\n"
		"    0 done, 1 failure (the message names the file and problem), 2 bad usage\n");
}

static cJSON *load_json(const char *path)
{
	struct errbuf eb = { { 0 } };
	char *buf;
	size_t len;

	if (mesh_io_read_file(path, 1 << 26, &buf, &len, &eb)) {
		fprintf(stderr, "fit_eval: %s\n", eb.msg);
		return NULL;
	}
	cJSON *j = cJSON_ParseWithLength(buf, len);
	free(buf);
	if (!j)
		fprintf(stderr, "fit_eval: %s: not JSON\n", path);
	return j;
}

struct truth {
	double world[NL][3];
	double px[NL], py[NL];
	bool visible[NL];
	unsigned columns, rows;
};

static int num3(const cJSON *a, double out[3])
{
	if (cJSON_GetArraySize(a) != 3)
		return -1;
	for (int k = 0; k < 3; k++) {
		const cJSON *e = cJSON_GetArrayItem(a, k);
		if (!cJSON_IsNumber(e))
			return -1;
		out[k] = e->valuedouble;
	}
	return 0;
}

static int truth_load(const char *dir, struct truth *t)
{
	char path[4096];
	struct scan_meta m;
	struct errbuf eb = { { 0 } };

	snprintf(path, sizeof(path), "%s/scan.json", dir);
	if (scanmeta_load(path, &m, &eb)) {
		fprintf(stderr, "fit_eval: %s\n", eb.msg);
		return -1;
	}
	t->columns = m.columns;
	t->rows = m.rows;
	snprintf(path, sizeof(path), "%s/truth.json", dir);
	cJSON *j = load_json(path), *e;
	if (!j)
		return -1;
	const cJSON *a = cJSON_GetObjectItemCaseSensitive(j, "landmarks");
	int n = 0, rc = cJSON_GetArraySize(a) == NL ? 0 : -1;
	cJSON_ArrayForEach(e, a) {
		const cJSON *x = cJSON_GetObjectItemCaseSensitive(e, "x");
		const cJSON *y = cJSON_GetObjectItemCaseSensitive(e, "y");
		const cJSON *v = cJSON_GetObjectItemCaseSensitive(e, "visible");
		if (n >= NL || !cJSON_IsNumber(x) || !cJSON_IsNumber(y) || !cJSON_IsBool(v) ||
		    num3(cJSON_GetObjectItemCaseSensitive(e, "world_mm"), t->world[n])) {
			rc = -1;
			break;
		}
		t->px[n] = x->valuedouble;
		t->py[n] = y->valuedouble;
		t->visible[n] = cJSON_IsTrue(v);
		n++;
	}
	cJSON_Delete(j);
	if (rc)
		fprintf(stderr, "fit_eval: %s: not 68 landmarks with x, y, visible, world_mm\n", path);
	return rc;
}

/* vertices of the model the ids belong to; 0: not known (a file) */
static uint32_t ids_nverts;

static int ids_load(const char *path, uint32_t ids[NL])
{
	if (!path) {
		struct headgen_params p;
		struct mesh m = { 0 };
		struct annotations a;
		struct errbuf eb = { { 0 } };

		headgen_params_default(&p);
		if (headgen_build(&p, &m, &a, &eb)) {
			fprintf(stderr, "fit_eval: built-in head: %s\n", eb.msg);
			return -1;
		}
		memcpy(ids, a.landmarks, sizeof(a.landmarks));
		ids_nverts = m.nverts;
		annot_free(&a);
		mesh_free(&m);
		return 0;
	}
	cJSON *j = load_json(path), *e;
	if (!j)
		return -1;
	const cJSON *a = cJSON_IsArray(j) ? j : cJSON_GetObjectItemCaseSensitive(j, "landmarks");
	if (!a)
		a = cJSON_GetObjectItemCaseSensitive(j, "indices");
	int n = 0, rc = cJSON_GetArraySize(a) == NL ? 0 : -1;
	cJSON_ArrayForEach(e, a) {
		/* fit_truth's truth.json: the subject's own ids */
		const cJSON *id = cJSON_IsObject(e) ? cJSON_GetObjectItemCaseSensitive(e, "vertex") : e;
		if (!cJSON_IsNumber(id) || id->valuedouble < 0 || n >= NL) {
			rc = -1;
			break;
		}
		ids[n++] = (uint32_t)id->valuedouble;
	}
	cJSON_Delete(j);
	if (rc)
		fprintf(stderr, "fit_eval: %s: not 68 vertex ids (landmarks, indices or an array)\n",
			path);
	return rc;
}

static int given_load(const char *path, bool given[NL])
{
	memset(given, 0, sizeof(bool) * NL);
	if (!path)
		return 0;
	cJSON *j = load_json(path), *e;
	if (!j)
		return -1;
	const cJSON *a = cJSON_GetObjectItemCaseSensitive(j, "correspondences");
	int rc = cJSON_IsArray(a) ? 0 : -1;
	cJSON_ArrayForEach(e, a) {
		const cJSON *l = cJSON_GetObjectItemCaseSensitive(e, "landmark");
		if (cJSON_IsNumber(l) && l->valuedouble >= 0 && l->valuedouble < NL)
			given[(int)l->valuedouble] = true;
	}
	cJSON_Delete(j);
	if (rc)
		fprintf(stderr, "fit_eval: %s: no \"correspondences\" array\n", path);
	return rc;
}

/* ---- similarity alignment (Horn's quaternion method, Umeyama's scale) ---- */

/* Eigenvector of the largest eigenvalue of symmetric 4x4 a (Jacobi). */
static void sym4_top_eigvec(double a[4][4], double q[4])
{
	double v[4][4] = { { 1, 0, 0, 0 }, { 0, 1, 0, 0 }, { 0, 0, 1, 0 }, { 0, 0, 0, 1 } };

	for (int sweep = 0; sweep < 60; sweep++) {
		double off = 0;
		for (int p = 0; p < 4; p++)
			for (int r = p + 1; r < 4; r++)
				off += a[p][r] * a[p][r];
		if (off < 1e-30)
			break;
		for (int p = 0; p < 4; p++)
			for (int r = p + 1; r < 4; r++) {
				if (fabs(a[p][r]) < 1e-300)
					continue;
				double th = (a[r][r] - a[p][p]) / (2 * a[p][r]);
				double t = (th >= 0 ? 1 : -1) / (fabs(th) + sqrt(th * th + 1));
				double c = 1 / sqrt(t * t + 1), s = t * c;
				for (int k = 0; k < 4; k++) {
					double akp = a[k][p], akr = a[k][r];
					a[k][p] = c * akp - s * akr;
					a[k][r] = s * akp + c * akr;
				}
				for (int k = 0; k < 4; k++) {
					double apk = a[p][k], ark = a[r][k];
					a[p][k] = c * apk - s * ark;
					a[r][k] = s * apk + c * ark;
				}
				for (int k = 0; k < 4; k++) {
					double vkp = v[k][p], vkr = v[k][r];
					v[k][p] = c * vkp - s * vkr;
					v[k][r] = s * vkp + c * vkr;
				}
			}
	}
	int best = 0;
	for (int k = 1; k < 4; k++)
		if (a[k][k] > a[best][best])
			best = k;
	for (int k = 0; k < 4; k++)
		q[k] = v[k][best];
}

/* Residual distances |s R a_i + t - b_i| of the best similarity a -> b. */
static void align_residuals(const double a[][3], const double b[][3], int n, double *res,
			    double *scale)
{
	double ca[3] = { 0 }, cb[3] = { 0 }, S[3][3] = { { 0 } }, va = 0;

	for (int i = 0; i < n; i++)
		for (int k = 0; k < 3; k++) {
			ca[k] += a[i][k] / n;
			cb[k] += b[i][k] / n;
		}
	for (int i = 0; i < n; i++)
		for (int r = 0; r < 3; r++) {
			va += (a[i][r] - ca[r]) * (a[i][r] - ca[r]);
			for (int c = 0; c < 3; c++)
				S[r][c] += (a[i][r] - ca[r]) * (b[i][c] - cb[c]);
		}
	double N[4][4] = {
		{ S[0][0] + S[1][1] + S[2][2], S[1][2] - S[2][1], S[2][0] - S[0][2], S[0][1] - S[1][0] },
		{ S[1][2] - S[2][1], S[0][0] - S[1][1] - S[2][2], S[0][1] + S[1][0], S[2][0] + S[0][2] },
		{ S[2][0] - S[0][2], S[0][1] + S[1][0], -S[0][0] + S[1][1] - S[2][2], S[1][2] + S[2][1] },
		{ S[0][1] - S[1][0], S[2][0] + S[0][2], S[1][2] + S[2][1], -S[0][0] - S[1][1] + S[2][2] },
	}, q[4];
	sym4_top_eigvec(N, q);
	double w = q[0], x = q[1], y = q[2], z = q[3];
	double R[3][3] = {
		{ w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y) },
		{ 2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x) },
		{ 2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z },
	};
	double num = 0;
	for (int i = 0; i < n; i++)
		for (int r = 0; r < 3; r++) {
			double ra = 0;
			for (int c = 0; c < 3; c++)
				ra += R[r][c] * (a[i][c] - ca[c]);
			num += ra * (b[i][r] - cb[r]);
		}
	double s = va > 0 ? num / va : 1;
	for (int i = 0; i < n; i++) {
		double d2 = 0;
		for (int r = 0; r < 3; r++) {
			double ra = 0;
			for (int c = 0; c < 3; c++)
				ra += R[r][c] * (a[i][c] - ca[c]);
			double d = s * ra + cb[r] - b[i][r];
			d2 += d * d;
		}
		res[i] = sqrt(d2);
	}
	*scale = s;
}

static int cmp_double(const void *a, const void *b)
{
	double x = *(const double *)a, y = *(const double *)b;

	return (x > y) - (x < y);
}

static double median(const double *v, int n)
{
	double *c = malloc(sizeof(double) * (n ? n : 1)), m;

	if (!n || !c) {
		free(c);
		return NAN;
	}
	memcpy(c, v, sizeof(double) * n);
	qsort(c, n, sizeof(double), cmp_double);
	m = n % 2 ? c[n / 2] : (c[n / 2 - 1] + c[n / 2]) / 2;
	free(c);
	return m;
}

static double vmax(const double *v, int n)
{
	double m = n ? v[0] : NAN;

	for (int i = 1; i < n; i++)
		m = fmax(m, v[i]);
	return m;
}

/* The model's texture pixel at vertex v: the mean of its corners' UVs (u
 * unwrapped across a seam), in pixels of a columns x rows texture. */
static int vertex_pixel(const struct mesh *m, uint32_t v, unsigned columns, unsigned rows,
			double *x, double *y)
{
	double su = 0, sv = 0, u0 = 0;
	int n = 0;

	for (uint32_t t = 0; t < m->ntris; t++)
		for (int k = 0; k < 3; k++) {
			if (m->tris[3 * t + k] != v)
				continue;
			float uv[2];
			mesh_corner_uv(m, t, k, uv);
			double u = uv[0];
			if (!n)
				u0 = u;
			u -= round(u - u0);	/* the same turn as the first corner */
			su += u;
			sv += uv[1];
			n++;
		}
	if (!n)
		return -1;
	*x = su / n * columns;
	*y = (1 - sv / n) * rows;
	return 0;
}

struct figures {
	int n3d, nheld;
	double res[NL];			/* 3D residual per landmark, mm */
	double px_err[NL];		/* texture error per landmark, px (NAN if not held out) */
	double med_mm, max_mm, rms_mm, scale;
	double held_med_px, held_max_px, held_med_mm, held_max_mm;
};

static int evaluate(const char *obj, const uint32_t ids[NL], const struct truth *t,
		    const bool given[NL], struct figures *f)
{
	struct mesh m = { 0 };
	struct errbuf eb = { { 0 } };
	double a[NL][3], hp[NL], hm[NL], rms = 0;

	memset(f, 0, sizeof(*f));
	if (mesh_load(obj, &m, &eb)) {
		fprintf(stderr, "fit_eval: %s\n", eb.msg);
		return -1;
	}
	if (ids_nverts && m.nverts != ids_nverts) {
		fprintf(stderr, "fit_eval: %s: %u vertices, the built-in head has %u: give the "
			"model's landmark ids with --model-landmarks\n", obj, m.nverts, ids_nverts);
		mesh_free(&m);
		return -1;
	}
	for (int i = 0; i < NL; i++) {
		if (ids[i] >= m.nverts) {
			fprintf(stderr, "fit_eval: %s: landmark %d's vertex %u beyond its %u vertices "
				"(wrong --model-landmarks?)\n", obj, i, ids[i], m.nverts);
			mesh_free(&m);
			return -1;
		}
		for (int k = 0; k < 3; k++)
			a[i][k] = m.pos[3 * (size_t)ids[i] + k];
	}
	align_residuals(a, t->world, NL, f->res, &f->scale);
	f->n3d = NL;
	for (int i = 0; i < NL; i++)
		rms += f->res[i] * f->res[i];
	f->rms_mm = sqrt(rms / NL);
	f->med_mm = median(f->res, NL);
	f->max_mm = vmax(f->res, NL);
	for (int i = 0; i < NL; i++) {
		double x, y;

		f->px_err[i] = NAN;
		if (given[i] || !t->visible[i] ||
		    vertex_pixel(&m, ids[i], t->columns, t->rows, &x, &y))
			continue;
		double dx = fabs(x - t->px[i]);
		dx = fmod(dx, t->columns);
		dx = fmin(dx, t->columns - dx);
		f->px_err[i] = hypot(dx, y - t->py[i]);
		hp[f->nheld] = f->px_err[i];
		hm[f->nheld] = f->res[i];
		f->nheld++;
	}
	f->held_med_px = median(hp, f->nheld);
	f->held_max_px = vmax(hp, f->nheld);
	f->held_med_mm = median(hm, f->nheld);
	f->held_max_mm = vmax(hm, f->nheld);
	mesh_free(&m);
	return 0;
}

static void put(cJSON *o, const char *k, double v)
{
	if (isfinite(v))
		cJSON_AddNumberToObject(o, k, v);
	else
		cJSON_AddNullToObject(o, k);
}

static cJSON *figures_json(const struct figures *f)
{
	cJSON *j = cJSON_CreateObject(), *l = cJSON_AddObjectToObject(j, "landmarks_3d");
	cJSON *h = cJSON_AddObjectToObject(j, "held_out");

	cJSON_AddNumberToObject(l, "n", f->n3d);
	put(l, "median_mm", f->med_mm);
	put(l, "max_mm", f->max_mm);
	put(l, "rms_mm", f->rms_mm);
	put(l, "alignment_scale", f->scale);
	cJSON_AddNumberToObject(h, "n", f->nheld);
	put(h, "median_px", f->held_med_px);
	put(h, "max_px", f->held_max_px);
	put(h, "median_mm", f->held_med_mm);
	put(h, "max_mm", f->held_max_mm);
	cJSON *pl = cJSON_AddArrayToObject(j, "per_landmark");
	for (int i = 0; i < NL; i++) {
		cJSON *e = cJSON_CreateObject();
		cJSON_AddNumberToObject(e, "landmark", i);
		put(e, "mm", f->res[i]);
		put(e, "px", f->px_err[i]);
		cJSON_AddItemToArray(pl, e);
	}
	return j;
}

int main(int argc, char **argv)
{
	static const struct option opts[] = {
		{ "truth", required_argument, NULL, 't' }, { "fitted", required_argument, NULL, 'f' },
		{ "baseline", required_argument, NULL, 'b' }, { "given", required_argument, NULL, 'g' },
		{ "model-landmarks", required_argument, NULL, 'm' },
		{ "help", no_argument, NULL, 'h' }, { 0 } };
	const char *dir = NULL, *fitted = NULL, *base = NULL, *givenf = NULL, *ml = NULL;
	int o;

	while ((o = getopt_long(argc, argv, "h", opts, NULL)) != -1) {
		switch (o) {
		case 't': dir = optarg; break;
		case 'f': fitted = optarg; break;
		case 'b': base = optarg; break;
		case 'g': givenf = optarg; break;
		case 'm': ml = optarg; break;
		case 'h': usage(stdout); return 0;
		default: usage(stderr); return 2;
		}
	}
	if (!dir || !fitted || optind != argc) {
		fprintf(stderr, "fit_eval: need --truth DIR and --fitted OBJ (fit_eval --help)\n");
		return 2;
	}
	struct truth t;
	uint32_t ids[NL];
	bool given[NL];
	struct figures ff, fb;
	if (truth_load(dir, &t) || ids_load(ml, ids) || given_load(givenf, given) ||
	    evaluate(fitted, ids, &t, given, &ff) || (base && evaluate(base, ids, &t, given, &fb)))
		return 1;

	cJSON *j = figures_json(&ff);
	int ngiven = 0;
	for (int i = 0; i < NL; i++)
		ngiven += given[i];
	cJSON_AddNumberToObject(j, "given", ngiven);
	if (base) {
		cJSON_AddItemToObject(j, "baseline", figures_json(&fb));
		put(j, "improvement_3d", fb.med_mm / ff.med_mm);
	}
	char *s = cJSON_Print(j);
	puts(s);
	free(s);
	cJSON_Delete(j);
	return 0;
}
