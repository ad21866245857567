/* bench_texmap.c - timings of the texture mapping on the ICT head (68
 * landmarks) and on its midpoint subdivision to about 1M vertices (two full
 * rounds, then a third on a hashed subset of triangle blocks, at most
 * 1,000,000; the count is in the JSON): full update (best of BENCH_RUNS, wall
 * and CPU; with corner_uv written and with it deferred), single-point
 * incremental update, one template parameter change (deform + remap), and
 * scipy doing the same full work (projection included, best of the same
 * number of runs) in the same run. The mapping runs one thread, as scipy
 * does, and the goal compares CPU times (speedup_cpu_1thread_*).
 *
 * usage: bench_texmap OUT.json SCIPY_SCRIPT   (data from $SHARED_DIR)
 * SCIPY_SCRIPT "-" skips the scipy side (for profiling only; the scipy keys
 * are then -1). A failing scipy run (e.g. no python3-scipy) is an error.
 *
 * Where a vertex's pixels differ from scipy's by more than 1e-3 px, the
 * triangle scipy put it in is checked: a Delaunay triangulation is not
 * unique where four features are cocircular (a face's symmetric landmarks
 * make isosceles trapezoids, which always are), so a difference inside a
 * scipy triangle that our triangulation lacks and whose circumcircle passes
 * through a fourth feature (|incircle| <= 1e-9 of its scale) is a tie that
 * both sides resolve correctly. Any other difference is a disagreement, and
 * it fails the run (exit 1) after the JSON is written. */
#include <cjson/cJSON.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "host/head/annot.h"
#include "host/head/annot_derive.h"
#include "host/fit/deform.h"
#include "host/mesh/mesh.h"
#include "host/mesh/mesh_io.h"
#include "host/geom/predicates.h"
#include "host/geom/project.h"
#include "host/fit/template.h"
#include "host/fit/texmap.h"

#define BENCH_MESH1M_VERTS 1000000u
#define BENCH_RUNS 7	/* full updates timed per mesh, on either side: best of */

static double now_ms(void)
{
	struct timespec ts;

	clock_gettime(CLOCK_MONOTONIC, &ts);
	return ts.tv_sec * 1e3 + ts.tv_nsec / 1e6;
}

/* CPU time of the whole process (all threads). */
static double cpu_ms(void)
{
	struct timespec ts;

	clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
	return ts.tv_sec * 1e3 + ts.tv_nsec / 1e6;
}

/* Load average over the last minute: the timings are wall clock on a
 * machine shared with others. */
static double loadavg(void)
{
	double l = -1;
	FILE *f = fopen("/proc/loadavg", "r");

	if (f) {
		if (fscanf(f, "%lf", &l) != 1)
			l = -1;
		fclose(f);
	}
	return l;
}

static int cmpd(const void *a, const void *b)
{
	double x = *(const double *)a, y = *(const double *)b;
	return (x > y) - (x < y);
}

static double median(double *v, int n)
{
	qsort(v, n, sizeof(double), cmpd);
	return v[n / 2];
}

/* Best (smallest) of n: the machine is shared, the minimum is the least
 * disturbed run. */
static double best(const double *v, int n)
{
	double b = v[0];

	for (int i = 1; i < n; i++)
		b = fmin(b, v[i]);
	return b;
}

static int load_landmarks(const char *path, uint32_t lm[68])
{
	char *buf;
	size_t len;
	cJSON *root, *ind;
	int n = 0;

	if (mesh_io_read_file(path, 1 << 20, &buf, &len, NULL))
		return -1;
	root = cJSON_ParseWithLength(buf, len);
	free(buf);
	ind = cJSON_GetObjectItem(root, "indices");
	for (cJSON *e = ind ? ind->child : NULL; e && n < 68; e = e->next)
		lm[n++] = (uint32_t)e->valuedouble;
	cJSON_Delete(root);
	return n == 68 ? 0 : -1;
}

/* Midpoint subdivision of triangles into four, one new vertex per edge.
 * q == 1: every triangle. Otherwise a fraction q of them, chosen in blocks
 * of 16 consecutive triangles by a fixed hash of the block number (a larger
 * q selects a superset, so the count grows with q), in index order so that
 * the vertex numbering keeps the mesh's locality; the rest are copied whole.
 * Where a split triangle meets a whole one there is a T-junction, which the
 * per-vertex mapping does not care about. */
static int subdivide(const struct mesh *in, struct mesh *out, double q)
{
	uint64_t cap = 1;
	uint64_t *keys;
	uint32_t *vals, nv = in->nverts, nt = 0;

	while (cap < 4ull * in->ntris)
		cap <<= 1;
	keys = malloc(cap * sizeof(uint64_t));
	vals = malloc(cap * sizeof(uint32_t));
	if (!keys || !vals || mesh_alloc(out, in->nverts + 3 * in->ntris / 2 + in->ntris, 4 * in->ntris))
		return -ENOMEM;
	memset(keys, 0xff, cap * sizeof(uint64_t));
	memcpy(out->pos, in->pos, 12 * (size_t)in->nverts);
	for (uint32_t t = 0; t < in->ntris; t++) {
		const uint32_t *v = in->tris + 3 * (size_t)t;
		uint32_t m[3];
		uint64_t hs[3];

		for (int k = 0; k < 3; k++) {
			uint32_t a = v[k], b = v[(k + 1) % 3];
			uint64_t key = a < b ? ((uint64_t)a << 32) | b : ((uint64_t)b << 32) | a;
			uint64_t h = (key * 0x9e3779b97f4a7c15ull) & (cap - 1);

			while (keys[h] != UINT64_MAX && keys[h] != key)
				h = (h + 1) & (cap - 1);
			hs[k] = h;
		}
		if (q < 1 && (double)(uint32_t)(((t / 16) + 1) * 0x9e3779b1u) >= q * 4294967296.0) {
			memcpy(out->tris + 3 * (size_t)nt++, v, 3 * sizeof(uint32_t));
			continue;
		}
		for (int k = 0; k < 3; k++) {
			uint32_t a = v[k], b = v[(k + 1) % 3];
			uint64_t key = a < b ? ((uint64_t)a << 32) | b : ((uint64_t)b << 32) | a;
			uint64_t h = hs[k];

			/* an earlier edge of this triangle may have taken slot h */
			while (keys[h] != UINT64_MAX && keys[h] != key)
				h = (h + 1) & (cap - 1);
			if (keys[h] != key) {
				keys[h] = key;
				vals[h] = nv;
				for (int j = 0; j < 3; j++)
					out->pos[3 * (size_t)nv + j] = 0.5f * (in->pos[3 * (size_t)a + j] +
									 in->pos[3 * (size_t)b + j]);
				nv++;
			}
			m[k] = vals[h];
		}
		uint32_t *o = out->tris + 3 * (size_t)nt;
		nt += 4;
		o[0] = v[0]; o[1] = m[0]; o[2] = m[2];
		o[3] = m[0]; o[4] = v[1]; o[5] = m[1];
		o[6] = m[2]; o[7] = m[1]; o[8] = v[2];
		o[9] = m[0]; o[10] = m[1]; o[11] = m[2];
	}
	out->nverts = nv;
	out->ntris = nt;
	out->unit_mm = in->unit_mm;
	free(keys);
	free(vals);
	return 0;
}

static void make_features(const struct mesh *m, const struct project *p,
			  const uint32_t lm[68], struct texmap_feature *f)
{
	for (int i = 0; i < 68; i++) {
		double q[2];

		project_point(p, m->pos + 3 * (size_t)lm[i], q);
		f[i].vertex = lm[i];
		f[i].landmark = (uint32_t)i;
		f[i].px[0] = project_wrap_x(p, q[0] + 6 * sin(q[1] / 50.0));
		f[i].px[1] = q[1] + 4 * cos(q[0] / 60.0);
	}
}

struct run {
	double full_ms, full_cpu_ms, full_med_ms, eager_ms, eager_cpu_ms, corners_ms, inc_first_ms, inc_ms, incv_ms, setup_ms;
	struct texmap *tm;
	struct texmap_stats st;
};

static int time_mapping(struct mesh *m, const struct project *p,
			const struct texmap_feature *f, int nfull, struct run *r)
{
	struct texmap_params tp;
	struct errbuf eb = {""};
	double t[64], tc[64], tw[64], t0;
	struct texmap_feature g = f[30];
	uint32_t v = f[33].vertex;
	float *pv = m->pos + 3 * (size_t)v;

	texmap_params_default(&tp, p);
	tp.threads = 1;		/* like with like: scipy runs one thread */
	t0 = now_ms();
	r->tm = texmap_new(m, p, &tp, &eb);
	r->setup_ms = now_ms() - t0;
	if (!r->tm || texmap_set_features(r->tm, f, 68, &eb) || texmap_full(r->tm, m, &eb)) {
		fprintf(stderr, "bench_texmap: %s\n", eb.msg);
		return -1;
	}
	for (int i = 0; i < nfull; i++) {
		double c0 = cpu_ms();
		t0 = now_ms();
		texmap_full(r->tm, m, &eb);
		t[i] = now_ms() - t0;
		tc[i] = cpu_ms() - c0;
	}
	r->eager_ms = best(t, nfull);
	r->eager_cpu_ms = best(tc, nfull);
	/* the same with m->corner_uv deferred: texture coordinates for every
	 * vertex plus the seam list (the work scipy does, and more); then
	 * the deferred corner_uv on its own */
	texmap_set_defer_corner_uv(r->tm, 1);
	texmap_full(r->tm, m, &eb);	/* drops corner_uv once, untimed */
	for (int i = 0; i < nfull; i++) {
		double c0 = cpu_ms();
		t0 = now_ms();
		texmap_full(r->tm, m, &eb);
		t[i] = now_ms() - t0;
		tc[i] = cpu_ms() - c0;
	}
	r->full_ms = best(t, nfull);
	r->full_cpu_ms = best(tc, nfull);
	r->full_med_ms = median(t, nfull);
	for (int i = 0; i < nfull; i++) {	/* the first allocates */
		t0 = now_ms();
		texmap_write_corner_uv(r->tm, m, &eb);
		tw[i] = now_ms() - t0;
	}
	r->corners_ms = best(tw, nfull);
	texmap_get_stats(r->tm, &r->st);
	texmap_set_defer_corner_uv(r->tm, 0);
	for (int i = 0; i < 64; i++) {	/* nose tip texture point moves */
		g.px[0] += (i & 1) ? -1.5 : 1.5;
		t0 = now_ms();
		texmap_move_feature(r->tm, m, 30, g.px, g.vertex, &eb);
		t[i] = now_ms() - t0;
	}
	r->inc_first_ms = t[0];	/* builds the incremental lists */
	r->inc_ms = median(t, 64);
	for (int i = 0; i < 64; i++) {	/* a feature's model vertex moves */
		pv[1] += (i & 1) ? -0.05f : 0.05f;
		t0 = now_ms();
		texmap_update_vertices(r->tm, m, &v, 1, &eb);
		t[i] = now_ms() - t0;
	}
	r->incv_ms = median(t, 64);
	return 0;
}

static int dump_for_scipy(const char *path, const struct mesh *m, const struct project *p,
			  const struct texmap_feature *f)
{
	FILE *o = fopen(path, "wb");
	uint32_t hdr[2] = {m->nverts, 68}, fv[68];
	double prm[10] = {p->xc, p->deg_per_column, p->row0_height_mm, p->mm_per_row,
			  p->height0_mm, p->height_scale, p->unit_mm, p->axis_x, p->axis_z, p->width};
	double ft[136];

	if (!o)
		return -1;
	for (int i = 0; i < 68; i++) {
		fv[i] = f[i].vertex;
		ft[2 * i] = f[i].px[0];
		ft[2 * i + 1] = f[i].px[1];
	}
	fwrite(hdr, 4, 2, o);
	fwrite(prm, 8, 10, o);
	fwrite(m->pos, 12, m->nverts, o);
	fwrite(fv, 4, 68, o);
	fwrite(ft, 8, 136, o);
	return fclose(o);
}

/* Is scipy's triangle t (feature indices) explained by a cocircular tie:
 * not one of ours, and a fourth feature on its circumcircle? fp: the
 * features' projections (2 per feature), canon: each feature's first
 * duplicate (the triangulation merges exact duplicates). */
static int cocircular_tie(const int32_t t[3], const double *fp, const uint32_t *canon,
			  uint32_t nf, const uint32_t *ours, uint32_t nours)
{
	uint32_t a = canon[t[0]], b = canon[t[1]], c = canon[t[2]];
	double scale = 0;

	for (uint32_t k = 0; k < nours; k++) {
		uint32_t x = canon[ours[3 * k]], y = canon[ours[3 * k + 1]], z = canon[ours[3 * k + 2]];
		if ((x == a || x == b || x == c) && (y == a || y == b || y == c) &&
		    (z == a || z == b || z == c))
			return 0;	/* the same triangle: no tie explains it */
	}
	for (int i = 0; i < 3; i++)
		for (int j = 0; j < 3; j++)
			scale = fmax(scale, fmax(fabs(fp[2 * t[i]] - fp[2 * t[j]]),
						 fabs(fp[2 * t[i] + 1] - fp[2 * t[j] + 1])));
	for (uint32_t d = 0; d < nf; d++) {
		if (canon[d] == a || canon[d] == b || canon[d] == c)
			continue;
		if (fabs(pred_incircle(&fp[2 * a], &fp[2 * b], &fp[2 * c], &fp[2 * d])) <=
		    1e-9 * pow(scale, 4))
			return 1;
	}
	return 0;
}

/* Runs the scipy script; returns its time and compares its pixels, counting
 * the differences (*ndiff) and those no cocircular tie explains (*nbad). */
static double run_scipy(const char *script, const char *data, const struct texmap *tm,
			uint32_t nv, const struct project *p, const struct texmap_feature *f,
			double *maxdiff, uint32_t *inside, double *cpu, uint32_t *ndiff,
			uint32_t *nbad)
{
	char cmd[1024], line[512], path[600];
	FILE *pp;
	double ms = -1;
	cJSON *j;

	snprintf(cmd, sizeof(cmd), "/usr/bin/python3 %s %s %d", script, data, BENCH_RUNS);
	pp = popen(cmd, "r");
	if (pp) {
		int got = fgets(line, sizeof(line), pp) != NULL;

		if (pclose(pp) != 0 || !got)
			pp = NULL;
	}
	if (!pp) {
		unlink(data);	/* large: do not leave it behind */
		return -1;
	}
	j = cJSON_Parse(line);
	if (j && cJSON_GetObjectItem(j, "scipy_ms") && cJSON_GetObjectItem(j, "inside") &&
	    cJSON_GetObjectItem(j, "scipy_cpu_ms")) {
		ms = cJSON_GetObjectItem(j, "scipy_ms")->valuedouble;
		*inside = (uint32_t)cJSON_GetObjectItem(j, "inside")->valuedouble;
		*cpu = cJSON_GetObjectItem(j, "scipy_cpu_ms")->valuedouble;
		cJSON_Delete(j);
	}
	{
		double *px = malloc(16 * (size_t)nv);
		uint8_t *in = malloc(nv);
		int32_t *simp = malloc(12 * (size_t)nv);
		FILE *a, *b, *c;
		const double *ours = texmap_pixels(tm), *proj = texmap_projected(tm);
		uint32_t nours, canon[68];
		const uint32_t *otri = texmap_delaunay(tm, &nours);
		double fp[136], worst_bad = 0;

		for (uint32_t i = 0; i < 68; i++) {
			fp[2 * i] = proj[2 * f[i].vertex];
			fp[2 * i + 1] = proj[2 * f[i].vertex + 1];
			canon[i] = i;
			for (uint32_t j = 0; j < i; j++)
				if (fp[2 * j] == fp[2 * i] && fp[2 * j + 1] == fp[2 * i + 1]) {
					canon[i] = canon[j];
					break;
				}
		}
		snprintf(path, sizeof(path), "%s.out", data);
		a = fopen(path, "rb");
		snprintf(path, sizeof(path), "%s.inside", data);
		b = fopen(path, "rb");
		snprintf(path, sizeof(path), "%s.simplex", data);
		c = fopen(path, "rb");
		*ndiff = 0;
		*nbad = 0;
		*maxdiff = -1;
		if (px && in && simp && otri && a && b && c && fread(px, 16, nv, a) == nv &&
		    fread(in, 1, nv, b) == nv && fread(simp, 12, nv, c) == nv) {
			*maxdiff = 0;
			for (uint32_t v = 0; v < nv; v++) {
				if (!in[v])
					continue;
				double dx = fabs(project_unwrap_near(p, ours[2 * v], px[2 * v]) - px[2 * v]);
				double dy = fabs(ours[2 * v + 1] - px[2 * v + 1]);
				double d = fmax(dx, dy);
				*maxdiff = fmax(*maxdiff, d);
				if (d <= 1e-3)
					continue;
				(*ndiff)++;
				if (!cocircular_tie(&simp[3 * v], fp, canon, 68, otri, nours)) {
					(*nbad)++;
					worst_bad = fmax(worst_bad, d);
				}
			}
		} else {
			*nbad = nv;	/* nothing to compare with: a disagreement */
		}
		printf("scipy comparison (%u vertices): %u of scipy's inside vertices differ by > 1e-3 px "
		       "(max %.3g px); %u of them not explained by a cocircular tie (max %.3g px)\n",
		       nv, *ndiff, *maxdiff, *nbad, worst_bad);
		if (a)
			fclose(a);
		if (b)
			fclose(b);
		if (c)
			fclose(c);
		free(px);
		free(in);
		free(simp);
		/* the exchange files are large: remove them */
		unlink(data);
		snprintf(path, sizeof(path), "%s.out", data);
		unlink(path);
		snprintf(path, sizeof(path), "%s.inside", data);
		unlink(path);
		snprintf(path, sizeof(path), "%s.simplex", data);
		unlink(path);
	}
	return ms;
}

int main(int argc, char **argv)
{
	const char *shared = getenv("SHARED_DIR") ? getenv("SHARED_DIR") : "../shared";
	char path[512], data[600];
	struct mesh ict, big[3];
	struct annotations an;
	struct scan_meta meta;
	struct project p;
	struct texmap_feature f[68];
	uint32_t lm[68], ins_ict = 0, ins_big = 0, nd_ict = 0, nd_big = 0, nb_ict = 0, nb_big = 0;
	struct errbuf eb = {""};
	float bmin[3], bmax[3];
	struct run ri, rb;
	int noscipy;
	double tpl_ms = -1, t[64], sc_ict = -1, sc_big = -1, md_ict = -1, md_big = -1, scc_ict = -1, scc_big = -1;
	FILE *out;
	cJSON *js;
	char *txt;

	if (argc < 3) {
		fprintf(stderr, "usage: bench_texmap OUT.json SCIPY_SCRIPT\n");
		return 2;
	}
	snprintf(path, sizeof(path), "%s/data/ict-facekit/generic_neutral_mesh.obj", shared);
	if (mesh_load(path, &ict, &eb)) {
		fprintf(stderr, "bench_texmap: %s\n", eb.msg);
		return 1;
	}
	free(ict.uv);
	free(ict.corner_uv);
	ict.uv = ict.corner_uv = NULL;
	ict.unit_mm = 10;	/* ICT-FaceKit is in cm */
	snprintf(path, sizeof(path), "%s/data/ict-facekit/landmarks68.json", shared);
	if (load_landmarks(path, lm)) {
		fprintf(stderr, "bench_texmap: cannot read %s\n", path);
		return 1;
	}
	memset(&meta, 0, sizeof(meta));
	meta.columns = 4096;
	meta.rows = 2048;
	meta.start_deg = -180;
	meta.deg_per_column = 360.0 / 4096;
	meta.row0_height_mm = 1450;
	meta.mm_per_row = 0.2;
	meta.camera.height_mm = 1250;
	project_cylinder_init(&p, &meta, ict.unit_mm, NULL);
	mesh_bounds(&ict, bmin, bmax);
	p.axis_x = 0.5 * (bmin[0] + bmax[0]);
	p.axis_z = 0.5 * (bmin[2] + bmax[2]);
	p.height0_mm = 1250 - 10 * 0.5 * (bmin[1] + bmax[1]);
	make_features(&ict, &p, lm, f);

	if (time_mapping(&ict, &p, f, 3 * BENCH_RUNS, &ri))
		return 1;
	/* one template parameter change on the mouth: deform + remap */
	annot_init(&an);
	for (int i = 0; i < 68; i++)
		an.landmarks[i] = lm[i];
	if (annot_derive_contours(&ict, &an, &eb) == 0) {
		struct template_organ_params tp, cur;
		struct deform *d;
		const uint32_t *moved;
		uint32_t nmoved = 0;

		template_init(&tp, TEMPLATE_MOUTH, an.mouth_closed);
		if (template_fit_organ(&tp, &ict, &an, &eb) == 0 &&
		    (d = deform_new(&ict, &an, &tp, 1, 0, &eb))) {
			cur = tp;
			for (int i = 0; i < 64; i++) {
				double t0 = now_ms();
				cur.curves[tp.ncurves - 1].w_rel = tp.curves[tp.ncurves - 1].w_rel + ((i & 1) ? 0.02 : 0.04);
				deform_apply(d, 0, &cur, &ict, &moved, &nmoved, &eb);
				texmap_update_vertices(ri.tm, &ict, moved, nmoved, &eb);
				t[i] = now_ms() - t0;
			}
			tpl_ms = median(t, 64);
			printf("template change: %u vertices moved per change\n", nmoved);
			deform_free(d);
		} else {
			fprintf(stderr, "bench_texmap: template: %s\n", eb.msg);
		}
	} else {
		fprintf(stderr, "bench_texmap: contours: %s\n", eb.msg);
	}
	annot_free(&an);
	/* reset the ICT mapping for the scipy comparison */
	texmap_free(ri.tm);
	mesh_free(&ict);
	snprintf(path, sizeof(path), "%s/data/ict-facekit/generic_neutral_mesh.obj", shared);
	mesh_load(path, &ict, &eb);
	free(ict.corner_uv);
	ict.corner_uv = NULL;
	ict.unit_mm = 10;
	{
		struct texmap_params tp;
		texmap_params_default(&tp, &p);
		ri.tm = texmap_new(&ict, &p, &tp, &eb);
		texmap_set_features(ri.tm, f, 68, &eb);
		texmap_full(ri.tm, &ict, &eb);
	}
	snprintf(data, sizeof(data), "%s.ict.bin", argv[1]);
	noscipy = strcmp(argv[2], "-") == 0;
	dump_for_scipy(data, &ict, &p, f);
	if (!noscipy) {
		sc_ict = run_scipy(argv[2], data, ri.tm, ict.nverts, &p, f, &md_ict, &ins_ict, &scc_ict,
				   &nd_ict, &nb_ict);
		if (sc_ict < 0) {
			fprintf(stderr, "bench_texmap: the scipy reference failed (Debian's python3-numpy and python3-scipy are needed: apt-get install python3-scipy)\n");
			return 1;
		}
	} else {
		unlink(data);
	}

	/* about 1M vertices: two full midpoint subdivisions (~420k), then a
	 * third one of a spread-out subset of triangles up to 1,000,000 */
	free(ict.uv);
	ict.uv = NULL;
	if (subdivide(&ict, &big[0], 1) || subdivide(&big[0], &big[1], 1))
		return 1;
	{	/* the largest fraction q that stays <= 1M vertices */
		double lo = 0, hi = 1;

		for (int i = 0; i < 20; i++) {
			double mid = 0.5 * (lo + hi);

			if (subdivide(&big[1], &big[2], mid))
				return 1;
			if (big[2].nverts <= BENCH_MESH1M_VERTS)
				lo = mid;
			else
				hi = mid;
			mesh_free(&big[2]);
		}
		if (subdivide(&big[1], &big[2], lo))
			return 1;
		printf("1M mesh: 2 full subdivisions, then %.4f of the triangles: %u vertices, %u triangles\n",
		       lo, big[2].nverts, big[2].ntris);
	}
	if (time_mapping(&big[2], &p, f, BENCH_RUNS, &rb))
		return 1;
	texmap_full(rb.tm, &big[2], &eb);	/* undo the incremental moves' state */
	snprintf(data, sizeof(data), "%s.1m.bin", argv[1]);
	{
		/* the incremental runs moved a vertex: compare on the same positions */
		dump_for_scipy(data, &big[2], &p, f);
	}
	if (!noscipy) {
		sc_big = run_scipy(argv[2], data, rb.tm, big[2].nverts, &p, f, &md_big, &ins_big, &scc_big,
				   &nd_big, &nb_big);
		if (sc_big < 0) {
			fprintf(stderr, "bench_texmap: the scipy reference failed on the 1M mesh\n");
			return 1;
		}
	} else {
		unlink(data);
	}

	js = cJSON_CreateObject();
	cJSON_AddNumberToObject(js, "ict_vertices", ict.nverts);
	cJSON_AddNumberToObject(js, "correspondences", 68);
	cJSON_AddNumberToObject(js, "ict_full_ms", ri.full_ms);
	cJSON_AddNumberToObject(js, "ict_incremental_ms", ri.inc_ms);
	cJSON_AddNumberToObject(js, "ict_incremental_vertex_ms", ri.incv_ms);
	cJSON_AddNumberToObject(js, "template_change_ms", tpl_ms);
	cJSON_AddNumberToObject(js, "scipy_ict_full_ms", sc_ict);
	cJSON_AddNumberToObject(js, "mesh1m_vertices", big[2].nverts);
	cJSON_AddNumberToObject(js, "mesh1m_setup_ms", rb.setup_ms);
	cJSON_AddNumberToObject(js, "mesh1m_full_ms", rb.full_ms);
	cJSON_AddNumberToObject(js, "mesh1m_full_cpu_ms", rb.full_cpu_ms);
	cJSON_AddNumberToObject(js, "mesh1m_full_median_ms", rb.full_med_ms);
	cJSON_AddNumberToObject(js, "mesh1m_full_with_corner_uv_ms", rb.eager_ms);
	cJSON_AddNumberToObject(js, "mesh1m_full_with_corner_uv_cpu_ms", rb.eager_cpu_ms);
	cJSON_AddNumberToObject(js, "mesh1m_corner_uv_deferred_ms", rb.corners_ms);
	cJSON_AddNumberToObject(js, "ict_full_with_corner_uv_ms", ri.eager_ms);
	cJSON_AddNumberToObject(js, "ict_full_median_ms", ri.full_med_ms);
	cJSON_AddNumberToObject(js, "mesh1m_triangles", big[2].ntris);
	cJSON_AddNumberToObject(js, "mesh1m_inside_vertices", rb.st.ninside);
	cJSON_AddNumberToObject(js, "mesh1m_band_vertices", rb.st.nband);
	cJSON_AddNumberToObject(js, "mesh1m_seam_triangles", rb.st.nseam);
	cJSON_AddNumberToObject(js, "runs_best_of", BENCH_RUNS);
	cJSON_AddNumberToObject(js, "ict_full_cpu_ms", ri.full_cpu_ms);
	cJSON_AddNumberToObject(js, "loadavg_1min", loadavg());
	cJSON_AddNumberToObject(js, "mesh1m_incremental_ms", rb.inc_ms);
	cJSON_AddNumberToObject(js, "mesh1m_first_incremental_ms", rb.inc_first_ms);
	cJSON_AddNumberToObject(js, "ict_first_incremental_ms", ri.inc_first_ms);
	cJSON_AddNumberToObject(js, "scipy_mesh1m_full_ms", sc_big);
	cJSON_AddNumberToObject(js, "scipy_mesh1m_full_cpu_ms", scc_big);
	cJSON_AddNumberToObject(js, "scipy_ict_full_cpu_ms", scc_ict);
	cJSON_AddNumberToObject(js, "speedup_vs_scipy_mesh1m", sc_big > 0 ? sc_big / rb.full_ms : -1);
	cJSON_AddNumberToObject(js, "speedup_vs_scipy_ict", sc_ict > 0 ? sc_ict / ri.full_ms : -1);
	/* the goal's figure: CPU time, one thread each side, same best-of count */
	cJSON_AddNumberToObject(js, "speedup_cpu_1thread_vs_scipy_mesh1m",
				scc_big > 0 ? scc_big / rb.full_cpu_ms : -1);
	cJSON_AddNumberToObject(js, "speedup_cpu_1thread_vs_scipy_ict",
				scc_ict > 0 ? scc_ict / ri.full_cpu_ms : -1);
	cJSON_AddNumberToObject(js, "scipy_inside_vertices_mesh1m", ins_big);
	cJSON_AddNumberToObject(js, "max_diff_vs_scipy_px", fmax(md_ict, md_big));
	cJSON_AddNumberToObject(js, "max_diff_vs_scipy_ict_px", md_ict);
	cJSON_AddNumberToObject(js, "max_diff_vs_scipy_mesh1m_px", md_big);
	cJSON_AddNumberToObject(js, "differ_vs_scipy_ict_vertices", nd_ict);
	cJSON_AddNumberToObject(js, "differ_vs_scipy_mesh1m_vertices", nd_big);
	cJSON_AddNumberToObject(js, "differ_vs_scipy_cocircular_vertices",
				nd_ict - nb_ict + nd_big - nb_big);
	cJSON_AddNumberToObject(js, "disagree_vs_scipy_vertices", nb_ict + nb_big);
	cJSON_AddBoolToObject(js, "agrees_with_scipy", nb_ict + nb_big == 0);
	cJSON_AddNumberToObject(js, "scipy_inside_vertices_ict", ins_ict);
	cJSON_AddNumberToObject(js, "threads", 2);
	cJSON_AddBoolToObject(js, "goal_ict_incremental_1ms", ri.inc_ms <= 1.0);
	cJSON_AddBoolToObject(js, "goal_mesh1m_full_50ms", rb.full_ms <= 50.0);
	cJSON_AddBoolToObject(js, "goal_10x_scipy", scc_big > 0 && scc_big / rb.full_cpu_ms >= 10);
	cJSON_AddBoolToObject(js, "goal_template_16ms", tpl_ms >= 0 && tpl_ms <= 16);
	txt = cJSON_Print(js);
	out = fopen(argv[1], "w");
	if (!out || fputs(txt, out) < 0 || fclose(out)) {
		fprintf(stderr, "bench_texmap: cannot write %s\n", argv[1]);
		return 1;
	}
	printf("%s\n", txt);
	free(txt);
	cJSON_Delete(js);
	texmap_free(ri.tm);
	texmap_free(rb.tm);
	mesh_free(&ict);
	for (int i = 0; i < 3; i++)
		mesh_free(&big[i]);
	if (nb_ict + nb_big) {
		fprintf(stderr, "bench_texmap: %u vertices disagree with scipy where no cocircular tie "
			"explains it: the mapping is wrong there\n", nb_ict + nb_big);
		return 1;
	}
	return 0;
}
