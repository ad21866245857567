/* test_texmap.c - texture mapping: marked points exact, barycentric inside
 * (against a brute-force reference), base mapping outside, a continuous
 * blend band, seam triangles unwrapped, incremental == full recomputation,
 * bad input. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <errno.h>
#include <math.h>
#include <cmocka.h>

#include "host/mesh/mesh.h"
#include "host/geom/project.h"
#include "host/fit/texmap.h"

#define NLAT 60
#define NLON 120

/* A UV sphere of radius 100 mm without poles, CCW from outside. */
static void sphere(struct mesh *m)
{
	uint32_t nv = NLAT * NLON, nt = 2 * (NLAT - 1) * NLON, k = 0;

	assert_int_equal(mesh_alloc(m, nv, nt), 0);
	m->unit_mm = 1;
	for (uint32_t i = 0; i < NLAT; i++) {
		double lat = (-80.0 + 160.0 * i / (NLAT - 1)) * M_PI / 180;
		for (uint32_t j = 0; j < NLON; j++) {
			double lon = 2 * M_PI * j / NLON;	/* angle from +Z toward +X */
			float *p = m->pos + 3 * (i * NLON + j);
			p[0] = (float)(100 * cos(lat) * sin(lon));
			p[1] = (float)(100 * sin(lat));
			p[2] = (float)(100 * cos(lat) * cos(lon));
		}
	}
	for (uint32_t i = 0; i + 1 < NLAT; i++)
		for (uint32_t j = 0; j < NLON; j++) {
			uint32_t a = i * NLON + j, b = i * NLON + (j + 1) % NLON;
			uint32_t c = a + NLON, d = b + NLON;
			/* outward CCW: a (low lat, lon j), b (lon j+1 = toward +X) */
			m->tris[3 * k] = a; m->tris[3 * k + 1] = b; m->tris[3 * k + 2] = d; k++;
			m->tris[3 * k] = a; m->tris[3 * k + 1] = d; m->tris[3 * k + 2] = c; k++;
		}
}

static void scan(struct project *p)
{
	struct scan_meta meta;

	memset(&meta, 0, sizeof(meta));
	meta.columns = 1024;
	meta.rows = 512;
	meta.range_deg = 360;
	meta.start_deg = -180;
	meta.deg_per_column = 360.0 / 1024;
	meta.row0_height_mm = 1256;
	meta.mm_per_row = 1.0;
	meta.camera.height_mm = 1000;
	assert_int_equal(project_cylinder_init(p, &meta, 1.0, NULL), 0);
}

/* Features on the front: lat rows 20..40 step 4, lon -40..40 deg step 10. */
static uint32_t features(const struct mesh *m, const struct project *p,
			 struct texmap_feature *f)
{
	uint32_t n = 0;

	for (uint32_t i = 20; i <= 40; i += 4)
		for (int dj = -12; dj <= 12; dj += 3) {
			uint32_t v = i * NLON + (uint32_t)((dj + NLON) % NLON);
			double q[2];

			project_point(p, m->pos + 3 * v, q);
			f[n].vertex = v;
			f[n].px[0] = project_wrap_x(p, q[0] + 12 * sin(q[1] / 40.0));
			f[n].px[1] = q[1] + 8 * cos(q[0] / 50.0);
			f[n].landmark = TEXMAP_NO_LANDMARK;
			n++;
		}
	return n;
}

struct fx {
	struct mesh m;
	struct project p;
	struct texmap_params tp;
	struct texmap_feature f[128];
	uint32_t nf;
	struct texmap *tm;
};

static int setup(void **state)
{
	struct fx *x = calloc(1, sizeof(*x));
	struct errbuf eb = {""};

	sphere(&x->m);
	scan(&x->p);
	texmap_params_default(&x->tp, &x->p);
	x->nf = features(&x->m, &x->p, x->f);
	x->tm = texmap_new(&x->m, &x->p, &x->tp, &eb);
	assert_non_null(x->tm);
	assert_int_equal(texmap_set_features(x->tm, x->f, x->nf, &eb), 0);
	assert_int_equal(texmap_full(x->tm, &x->m, &eb), 0);
	*state = x;
	return 0;
}

static int teardown(void **state)
{
	struct fx *x = *state;

	texmap_free(x->tm);
	mesh_free(&x->m);
	free(x);
	return 0;
}

static double xdiff(const struct project *p, double a, double b)
{
	return fabs(project_unwrap_near(p, a, b) - b);
}

static void test_marked_and_barycentric(void **state)
{
	struct fx *x = *state;
	const double *px = texmap_pixels(x->tm), *pr = texmap_projected(x->tm);
	uint32_t nd, ninside = 0, nfar = 0, exact = 0;
	const uint32_t *dt = texmap_delaunay(x->tm, &nd);
	double maxerr = 0, farerr = 0;
	struct texmap_stats st;

	for (uint32_t i = 0; i < x->nf; i++)
		exact += px[2 * x->f[i].vertex] == x->f[i].px[0] &&
			 px[2 * x->f[i].vertex + 1] == x->f[i].px[1];
	assert_int_equal(exact, x->nf);
	for (uint32_t v = 0; v < x->m.nverts; v++) {
		const double *q = pr + 2 * v;
		int found = 0;

		for (uint32_t t = 0; t < nd && !found; t++) {
			const double *A = pr + 2 * x->f[dt[3 * t]].vertex,
				     *B = pr + 2 * x->f[dt[3 * t + 1]].vertex,
				     *C = pr + 2 * x->f[dt[3 * t + 2]].vertex;
			double det = (B[0] - A[0]) * (C[1] - A[1]) - (B[1] - A[1]) * (C[0] - A[0]);
			double l1 = ((q[0] - A[0]) * (C[1] - A[1]) - (q[1] - A[1]) * (C[0] - A[0])) / det;
			double l2 = ((B[0] - A[0]) * (q[1] - A[1]) - (B[1] - A[1]) * (q[0] - A[0])) / det;
			double l0 = 1 - l1 - l2, ex, ey;
			const struct texmap_feature *fa = &x->f[dt[3 * t]], *fb = &x->f[dt[3 * t + 1]],
						    *fc = &x->f[dt[3 * t + 2]];

			if (l0 < -1e-9 || l1 < -1e-9 || l2 < -1e-9)
				continue;
			found = 1;
			ninside++;
			ex = l0 * project_unwrap_near(&x->p, fa->px[0], A[0]) +
			     l1 * project_unwrap_near(&x->p, fb->px[0], B[0]) +
			     l2 * project_unwrap_near(&x->p, fc->px[0], C[0]);
			ey = l0 * fa->px[1] + l1 * fb->px[1] + l2 * fc->px[1];
			maxerr = fmax(maxerr, fmax(xdiff(&x->p, px[2 * v], ex), fabs(px[2 * v + 1] - ey)));
		}
		if (!found && fabs(q[0] - x->p.xc) > 300) {	/* far from the patch */
			nfar++;
			farerr = fmax(farerr, fmax(xdiff(&x->p, px[2 * v], q[0]),
						   fabs(px[2 * v + 1] - q[1])));
		}
	}
	texmap_get_stats(x->tm, &st);
	printf("checked: %u marked vertices exact; %u inside vertices vs brute-force barycentric: max err %.3g px; %u far vertices = base mapping (max err %.3g); %u Delaunay triangles\n",
	       exact, ninside, maxerr, nfar, farerr, nd);
	assert_true(ninside > 100);
	/* vertices exactly on a hull edge may fall either way: the band
	 * formula agrees with the barycentric one there */
	assert_true(abs((int)ninside - (int)st.ninside) <= 4);
	assert_true(maxerr < 1e-6);
	assert_true(nfar > 1000);
	assert_true(farerr == 0);
}

static void test_band_continuous(void **state)
{
	struct fx *x = *state;
	const double *px = texmap_pixels(x->tm), *pr = texmap_projected(x->tm);
	double maxjump = 0, maxcorr = 0;
	struct texmap_stats st;

	for (uint32_t t = 0; t < x->m.ntris; t++)
		for (int k = 0; k < 3; k++) {
			uint32_t a = x->m.tris[3 * t + k], b = x->m.tris[3 * t + (k + 1) % 3];
			double ca[2] = {project_unwrap_near(&x->p, px[2 * a], pr[2 * a]) - pr[2 * a],
					px[2 * a + 1] - pr[2 * a + 1]};
			double cb[2] = {project_unwrap_near(&x->p, px[2 * b], pr[2 * b]) - pr[2 * b],
					px[2 * b + 1] - pr[2 * b + 1]};
			maxcorr = fmax(maxcorr, hypot(ca[0], ca[1]));
			maxjump = fmax(maxjump, hypot(ca[0] - cb[0], ca[1] - cb[1]));
		}
	texmap_get_stats(x->tm, &st);
	printf("checked: correction up to %.2f px, largest change along a mesh edge %.2f px (%u band vertices, band %.0f px)\n",
	       maxcorr, maxjump, st.nband, x->tp.band_px);
	assert_true(st.nband > 50);
	assert_true(maxcorr > 8);
	assert_true(maxjump < 0.5 * maxcorr);
}

static void test_seam(void **state)
{
	struct fx *x = *state;
	uint32_t nseam, bad = 0;
	const uint32_t *s = texmap_seam_tris(x->tm, &nseam);

	assert_non_null(x->m.corner_uv);
	for (uint32_t t = 0; t < x->m.ntris; t++) {
		const float *c = x->m.corner_uv + 6 * t;
		float lo = fminf(c[0], fminf(c[2], c[4])), hi = fmaxf(c[0], fmaxf(c[2], c[4]));
		bad += hi - lo > 0.5f;
	}
	printf("checked: %u seam triangles (of %u), %u triangles with corner u span > 0.5 after unwrapping\n",
	       nseam, x->m.ntris, bad);
	assert_true(nseam >= NLAT - 1 && s != NULL);
	assert_int_equal(bad, 0);
}

/* Deferred corner_uv: the full pass leaves it NULL, texmap_write_corner_uv
 * then produces exactly what the eager full pass wrote; per-vertex results
 * are the same either way. */
static void test_deferred_corners(void **state)
{
	struct fx *x = *state;
	size_t nc = 6 * (size_t)x->m.ntris;
	float *eager = malloc(nc * sizeof(float));
	float *uv = malloc(2 * (size_t)x->m.nverts * sizeof(float));
	uint32_t ndiff = 0, nuvdiff = 0, nseam;

	assert_non_null(eager);
	assert_non_null(uv);
	assert_non_null(x->m.corner_uv);
	memcpy(eager, x->m.corner_uv, nc * sizeof(float));
	memcpy(uv, x->m.uv, 2 * (size_t)x->m.nverts * sizeof(float));
	texmap_set_defer_corner_uv(x->tm, 1);
	assert_int_equal(texmap_full(x->tm, &x->m, NULL), 0);
	assert_null(x->m.corner_uv);
	texmap_seam_tris(x->tm, &nseam);
	for (size_t i = 0; i < 2 * (size_t)x->m.nverts; i++)
		nuvdiff += uv[i] != x->m.uv[i];
	assert_int_equal(texmap_write_corner_uv(x->tm, &x->m, NULL), 0);
	assert_non_null(x->m.corner_uv);
	for (size_t i = 0; i < nc; i++)
		ndiff += eager[i] != x->m.corner_uv[i];
	printf("checked: deferred corner_uv: NULL after the full pass, %u seam triangles, %u of %zu per-vertex values and %u of %zu corner values differ from the eager pass\n",
	       nseam, nuvdiff, 2 * (size_t)x->m.nverts, ndiff, nc);
	assert_true(nseam > 0);
	assert_int_equal(nuvdiff, 0);
	assert_int_equal(ndiff, 0);
	texmap_set_defer_corner_uv(x->tm, 0);
	free(eager);
	free(uv);
}

/* Compares the incremental state with a fresh full computation. */
static double compare_full(struct fx *x)
{
	struct mesh m2;
	struct texmap *t2;
	struct texmap_feature f2[128];
	uint32_t nf = x->nf;
	double maxd = 0;
	const double *a, *b;

	assert_int_equal(mesh_copy(&m2, &x->m), 0);
	memcpy(f2, x->f, sizeof(f2));
	t2 = texmap_new(&m2, &x->p, &x->tp, NULL);
	assert_non_null(t2);
	assert_int_equal(texmap_set_features(t2, f2, nf, NULL), 0);
	assert_int_equal(texmap_full(t2, &m2, NULL), 0);
	a = texmap_pixels(x->tm);
	b = texmap_pixels(t2);
	for (uint32_t v = 0; v < m2.nverts; v++)
		maxd = fmax(maxd, fmax(xdiff(&x->p, a[2 * v], b[2 * v]), fabs(a[2 * v + 1] - b[2 * v + 1])));
	/* u wraps (0 and 1 are the same column): compare it modulo 1; v does not */
	for (uint32_t v = 0; v < m2.nverts; v++) {
		double du = fmod(fabs((double)x->m.uv[2 * v] - m2.uv[2 * v]), 1.0);
		double dv = fabs((double)x->m.uv[2 * v + 1] - m2.uv[2 * v + 1]);
		maxd = fmax(maxd, fmax(fmin(du, 1.0 - du), dv) * 1024);
	}
	texmap_free(t2);
	mesh_free(&m2);
	return maxd;
}

static void test_incremental_equals_full(void **state)
{
	struct fx *x = *state;
	struct texmap_stats st;
	double d;
	uint32_t moved[64], nm = 0, nd, incident = 0;
	const uint32_t *dt = texmap_delaunay(x->tm, &nd);

	for (uint32_t t = 0; t < 3 * nd; t++)
		incident += dt[t] == 20;

	/* 1: a texture position moves (interior feature) */
	x->f[20].px[1] += 5;
	x->f[20].px[0] = project_wrap_x(&x->p, x->f[20].px[0] - 4);
	assert_int_equal(texmap_move_feature(x->tm, &x->m, 20, x->f[20].px, x->f[20].vertex, NULL), 0);
	texmap_get_stats(x->tm, &st);
	d = compare_full(x);
	printf("checked: texture point moved: %u triangles changed (%u incident, removed + re-added), %u vertices recomputed (of %u), max diff to full %.3g px\n",
	       st.tris_changed, incident, st.verts_recomputed, x->m.nverts, d);
	assert_true(d < 1e-9);
	assert_true(st.verts_recomputed < x->m.nverts / 20);
	assert_int_equal(st.tris_changed, 2 * incident);
	/* 2: a hull feature's texture point moves */
	x->f[0].px[1] -= 6;
	assert_int_equal(texmap_move_feature(x->tm, &x->m, 0, x->f[0].px, x->f[0].vertex, NULL), 0);
	texmap_get_stats(x->tm, &st);
	d = compare_full(x);
	printf("checked: hull texture point moved: %u triangles changed, %u vertices recomputed, max diff %.3g px\n",
	       st.tris_changed, st.verts_recomputed, d);
	assert_true(d < 1e-9);
	/* 3: a feature's model vertex changes (one column over) */
	x->f[30].vertex += 1;
	assert_int_equal(texmap_move_feature(x->tm, &x->m, 30, x->f[30].px, x->f[30].vertex, NULL), 0);
	texmap_get_stats(x->tm, &st);
	d = compare_full(x);
	printf("checked: feature vertex changed: %u triangles changed, %u recomputed, max diff %.3g px\n",
	       st.tris_changed, st.verts_recomputed, d);
	assert_true(d < 1e-9);
	/* 4: vertices move in 3D (around feature 25, including it) */
	for (uint32_t v = 0; v < x->m.nverts && nm < 64; v++) {
		float *p = x->m.pos + 3 * v, *c = x->m.pos + 3 * x->f[25].vertex;
		double dd = (p[0] - c[0]) * (p[0] - c[0]) + (p[1] - c[1]) * (p[1] - c[1]) +
			    (p[2] - c[2]) * (p[2] - c[2]);
		if (dd < 15 * 15)
			moved[nm++] = v;
	}
	for (uint32_t i = 0; i < nm; i++) {
		x->m.pos[3 * moved[i]] += 2.0f;
		x->m.pos[3 * moved[i] + 1] += 1.5f;
	}
	assert_int_equal(texmap_update_vertices(x->tm, &x->m, moved, nm, NULL), 0);
	texmap_get_stats(x->tm, &st);
	d = compare_full(x);
	printf("checked: %u vertices moved in 3D: %u triangles changed, %u recomputed, max diff %.3g px\n",
	       nm, st.tris_changed, st.verts_recomputed, d);
	assert_true(d < 1e-9);
	/* 5: a hull feature's vertex moves outward (hull grows) */
	moved[0] = x->f[0].vertex;
	x->m.pos[3 * moved[0] + 1] -= 6.0f;
	assert_int_equal(texmap_update_vertices(x->tm, &x->m, moved, 1, NULL), 0);
	texmap_get_stats(x->tm, &st);
	d = compare_full(x);
	printf("checked: hull vertex moved out: %u triangles changed, %u recomputed, max diff %.3g px\n",
	       st.tris_changed, st.verts_recomputed, d);
	assert_true(d < 1e-9);
}

static void test_bad_input(void **state)
{
	struct fx *x = *state;
	struct texmap_feature f[16];
	struct errbuf eb = {""};
	struct texmap *tm = texmap_new(&x->m, &x->p, &x->tp, NULL);

	memcpy(f, x->f, sizeof(f));
	assert_int_equal(texmap_set_features(tm, f, 2, &eb), -EINVAL);
	printf("checked: 2 correspondences -> \"%s\"\n", eb.msg);
	assert_non_null(strstr(eb.msg, "at least 3"));
	f[3].px[1] = NAN;
	assert_int_equal(texmap_set_features(tm, f, 8, &eb), -EINVAL);
	printf("checked: NaN texture point -> \"%s\"\n", eb.msg);
	assert_non_null(strstr(eb.msg, "correspondence 3"));
	memcpy(f, x->f, sizeof(f));
	f[5].vertex = f[2].vertex;
	assert_int_equal(texmap_set_features(tm, f, 8, &eb), -EINVAL);
	printf("checked: vertex twice -> \"%s\"\n", eb.msg);
	f[5].vertex = x->m.nverts;
	assert_int_equal(texmap_set_features(tm, f, 8, &eb), -EINVAL);
	printf("checked: vertex out of range -> \"%s\"\n", eb.msg);
	/* collinear: all on one latitude ring -> equal projected y */
	for (int i = 0; i < 8; i++) {
		f[i].vertex = 30 * NLON + (uint32_t)(i + NLON - 4) % NLON;
		f[i].px[0] = 500 + i;
		f[i].px[1] = 200;
	}
	assert_int_equal(texmap_set_features(tm, f, 8, &eb), 0);
	assert_int_equal(texmap_full(tm, &x->m, &eb), -EINVAL);
	printf("checked: collinear projected features -> \"%s\"\n", eb.msg);
	assert_non_null(strstr(eb.msg, "collinear"));
	/* incremental before full is refused; a move that makes the set
	 * degenerate keeps the previous mapping */
	assert_int_equal(texmap_move_feature(tm, &x->m, 0, f[0].px, f[0].vertex, &eb), -EINVAL);
	texmap_free(tm);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test_setup_teardown(test_marked_and_barycentric, setup, teardown),
		cmocka_unit_test_setup_teardown(test_band_continuous, setup, teardown),
		cmocka_unit_test_setup_teardown(test_seam, setup, teardown),
		cmocka_unit_test_setup_teardown(test_incremental_equals_full, setup, teardown),
		cmocka_unit_test_setup_teardown(test_deferred_corners, setup, teardown),
		cmocka_unit_test_setup_teardown(test_bad_input, setup, teardown),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
