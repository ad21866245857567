/* test_mesh_assimp.c - model import: the ICT-FaceKit head (own OBJ reader and assimp), OBJ errors, assimp formats. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <cmocka.h>

#include <assimp/cexport.h>
#include <assimp/cimport.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include "host/render/export.h"
#include "host/head/headgen.h"
#include "host/mesh/mesh_io.h"
#include "tests/support/ict.h"

static void test_ict_obj(void **state)
{
	char path[4096];
	struct mesh m;
	struct errbuf eb;
	float mn[3], mx[3];
	uint32_t lm30 = 4857;

	(void)state;
	if (ict_path("generic_neutral_mesh.obj", path, sizeof(path))) {
		printf("SKIP: ICT-FaceKit data not found at %s\n", path);
		skip();
	}
	assert_int_equal(mesh_load(path, &m, &eb), 0);
	assert_int_equal(m.nverts, ICT_NVERTS);
	/* 25836 quads + 548 triangles */
	assert_int_equal(m.ntris, 25836 * 2 + 548);
	assert_non_null(m.corner_uv);
	assert_non_null(m.uv);
	const float *p = m.pos + 3 * lm30;
	assert_float_equal(p[0], 0, 1e-4);
	assert_float_equal(p[1], 0.405942, 1e-4);
	assert_float_equal(p[2], 13.0691, 1e-3);
	mesh_bounds(&m, mn, mx);
	assert_float_equal(mx[2], 13.0882, 1e-3);
	assert_float_equal(mn[1], -19.3084, 1e-3);
	/* ICT lays its materials out as UV tiles side by side: u in [0, 7], v in [0, 1] */
	for (size_t i = 0; i < (size_t)m.ntris * 3; i++) {
		assert_true(m.corner_uv[2 * i] >= 0 && m.corner_uv[2 * i] <= 7);
		assert_true(m.corner_uv[2 * i + 1] >= 0 && m.corner_uv[2 * i + 1] <= 1);
	}
	printf("checked: ICT head %u vertices, %u triangles (25836 quads x2 + 548), landmark 30 = (%.4f, %.4f, %.4f), z max %.4f\n",
	       m.nverts, m.ntris, p[0], p[1], p[2], mx[2]);
	mesh_free(&m);
}

static void test_ict_through_assimp(void **state)
{
	char path[4096];
	struct mesh a, b;
	struct errbuf eb;
	float amn[3], amx[3], bmn[3], bmx[3];

	(void)state;
	if (ict_path("generic_neutral_mesh.obj", path, sizeof(path))) {
		printf("SKIP: ICT-FaceKit data not found at %s\n", path);
		skip();
	}
	assert_int_equal(mesh_obj_load(path, &a, &eb), 0);
	assert_int_equal(mesh_assimp_load(path, &b, &eb), 0);
	mesh_bounds(&a, amn, amx);
	mesh_bounds(&b, bmn, bmx);
	for (int k = 0; k < 3; k++) {
		assert_float_equal(amn[k], bmn[k], 1e-4);
		assert_float_equal(amx[k], bmx[k], 1e-4);
	}
	assert_int_equal(b.ntris, a.ntris);
	/* assimp loses the file's vertex order; welding by position gives back
	 * at most as many vertices as the file has (ICT's stitched parts share
	 * a few hundred positions, which welding merges). */
	assert_true(b.nverts <= a.nverts && b.nverts > a.nverts * 95 / 100);
	printf("checked: assimp import (aiProcess_Triangulate) of the ICT head: %u triangles = ours, %u welded vertices (file %u), same bounds\n",
	       b.ntris, b.nverts, a.nverts);
	mesh_free(&a);
	mesh_free(&b);
}

struct bad {
	const char *text, *want;
};

static const struct bad bads[] = {
	{ "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", "bad.obj:4: face corner 3: vertex index 4 out of range (3 vertices so far)" },
	{ "v 0 0 0\nv 1 nan 0\nv 0 1 0\nf 1 2 3\n", "bad.obj:2: vertex 2: coordinate is not a finite number" },
	{ "v 0 0 0\nv 1 0\n", "bad.obj:2: vertex 2: expected 3 coordinates" },
	{ "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\n", "bad.obj:4: face with 2 corners" },
	{ "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x\n", "bad.obj:4: face corner 3: expected a vertex index" },
	{ "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/2 3/1\n", "texture index 2 out of range" },
	{ "v 0 0 0\nv 1 0 0\nv 0 1 0\n", "bad.obj: no faces" },
	{ "garbage \x01\x02\n", "bad.obj: no vertices" },
	{ "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 2\n", "bad.obj:4: face repeats vertex" },
};

static void test_obj_malformed(void **state)
{
	(void)state;
	for (size_t i = 0; i < sizeof(bads) / sizeof(bads[0]); i++) {
		struct mesh m;
		struct errbuf eb = { { 0 } };
		int rc = mesh_obj_parse(bads[i].text, strlen(bads[i].text), "bad.obj", &m, &eb);

		if (rc != -EINVAL || !strstr(eb.msg, bads[i].want))
			fail_msg("case %zu: rc %d \"%s\", wanted \"%s\"", i, rc, eb.msg, bads[i].want);
		assert_null(m.pos);
		printf("checked: OBJ case %zu -> \"%s\"\n", i, eb.msg);
	}
}

static void test_obj_quads_negative_seams(void **state)
{
	const char *t = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvt 0.5 0.5\n"
			"f -4/1 -3/2 -2/3 -1/4\nf 1/5 3/3 4/4\n";
	struct mesh m;
	struct errbuf eb;

	(void)state;
	assert_int_equal(mesh_obj_parse(t, strlen(t), "q.obj", &m, &eb), 0);
	assert_int_equal(m.nverts, 4);
	assert_int_equal(m.ntris, 3);
	/* vertex 0 has uv (0,0) in the quad and (0.5,0.5) in the last face */
	assert_float_equal(m.corner_uv[0], 0, 0);
	assert_float_equal(m.corner_uv[12], 0.5, 0);
	assert_float_equal(m.uv[0], 0, 0);
	printf("checked: quad with negative indices -> 2 triangles; seam: vertex 0 corner UVs (%.1f,%.1f) and (%.1f,%.1f)\n",
	       m.corner_uv[0], m.corner_uv[1], m.corner_uv[12], m.corner_uv[13]);
	mesh_free(&m);
}

static void test_assimp_formats_and_errors(void **state)
{
	char dir[] = "/tmp/test_assimp_XXXXXX", path[256];
	const char *ply = "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
			  "property float z\nelement face 1\nproperty list uchar int vertex_indices\n"
			  "end_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n";
	struct mesh m;
	struct errbuf eb;
	FILE *f;

	(void)state;
	assert_non_null(mkdtemp(dir));
	snprintf(path, sizeof(path), "%s/quad.ply", dir);
	f = fopen(path, "w");
	fputs(ply, f);
	fclose(f);
	assert_int_equal(mesh_load(path, &m, &eb), 0);
	assert_int_equal(m.ntris, 2);
	assert_int_equal(m.nverts, 4);
	printf("checked: ASCII PLY quad through assimp -> %u triangles, %u vertices\n", m.ntris,
	       m.nverts);
	mesh_free(&m);
	f = fopen(path, "w");
	fputs("ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nend_header\n0\n", f);
	fclose(f);
	assert_int_equal(mesh_load(path, &m, &eb), -EINVAL);
	assert_non_null(strstr(eb.msg, "quad.ply"));
	printf("checked: truncated PLY -> \"%s\"\n", eb.msg);
	unlink(path);
	snprintf(path, sizeof(path), "%s/garbage.fbx", dir);
	f = fopen(path, "w");
	fputs("this is not a model at all\n", f);
	fclose(f);
	assert_int_equal(mesh_load(path, &m, &eb), -EINVAL);
	assert_non_null(strstr(eb.msg, "garbage.fbx: "));
	printf("checked: garbage .fbx -> \"%s\"\n", eb.msg);
	unlink(path);
	/* a face that references a vertex the file does not have: refused, not dropped */
	snprintf(path, sizeof(path), "%s/badface.ply", dir);
	f = fopen(path, "w");
	fputs("ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
	      "property float z\nelement face 2\nproperty list uchar int vertex_indices\n"
	      "end_header\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n3 0 1 2\n3 0 2 7\n", f);
	fclose(f);
	assert_int_equal(mesh_load(path, &m, &eb), -EINVAL);
	assert_null(m.pos);
	assert_non_null(strstr(eb.msg, "badface.ply: "));
	assert_non_null(strstr(eb.msg, "face 1 references vertex 7, but the file has only 4 vertices"));
	printf("checked: PLY face with a missing vertex -> \"%s\"\n", eb.msg);
	unlink(path);
	assert_int_equal(mesh_load("noextension", &m, &eb), -EINVAL);
	assert_non_null(strstr(eb.msg, "no file extension"));
	rmdir(dir);
}

/* An OFF header claiming 1e9 vertices: assimp allocates for them in the
 * child, which hits its address-space limit; the caller gets a message. */
static void test_assimp_memory_limit(void **state)
{
	char dir[] = "/tmp/test_assimp_XXXXXX", path[256];
	struct mesh m;
	struct errbuf eb = { "" };
	FILE *f;

	(void)state;
#if defined(__SANITIZE_ADDRESS__)
	printf("SKIP: the sanitizer build sets no address-space limit on the importer child (its shadow memory exceeds any), so a 1e9-vertex OFF runs into the 90 s timeout instead\n");
	skip();
#endif
	assert_non_null(mkdtemp(dir));
	snprintf(path, sizeof(path), "%s/big.off", dir);
	f = fopen(path, "w");
	fputs("OFF\n1000000000 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", f);
	fclose(f);
	assert_int_equal(mesh_load(path, &m, &eb), -EINVAL);
	assert_null(m.pos);
	assert_non_null(strstr(eb.msg, "big.off: the OFF importer ran out of memory"));
	printf("checked: 1e9-vertex OFF -> \"%s\"\n", eb.msg);
	unlink(path);
	rmdir(dir);
}

/* FBX, glTF and COLLADA files made by assimp's own exporters from our OBJ
 * come back through mesh_load with the same triangles and bounds. FBX is the
 * ASCII flavour: assimp 5.2 cannot re-import its own binary FBX export
 * ("FBX-Tokenize ... block offset is out of range"), an assimp limitation. */
static void test_fbx_gltf_from_assimp_exporter(void **state)
{
	const char *fmts[][2] = { { "fbxa", "fbx" }, { "gltf2", "gltf" }, { "collada", "dae" } };
	char dir[] = "/tmp/test_fbx_XXXXXX", obj[256], out[256];
	struct headgen_params p;
	struct mesh m, b;
	struct errbuf eb;
	const struct aiScene *sc;
	float amn[3], amx[3], bmn[3], bmx[3];

	(void)state;
	assert_non_null(mkdtemp(dir));
	headgen_params_default(&p);
	assert_int_equal(headgen_build(&p, &m, NULL, &eb), 0);
	snprintf(obj, sizeof(obj), "%s/head.obj", dir);
	assert_int_equal(export_mesh(obj, &m, NULL, &eb), 0);
	sc = aiImportFile(obj, aiProcess_Triangulate);
	assert_non_null(sc);
	mesh_bounds(&m, amn, amx);
	for (size_t i = 0; i < sizeof(fmts) / sizeof(fmts[0]); i++) {
		snprintf(out, sizeof(out), "%s/head.%s", dir, fmts[i][1]);
		if (aiExportScene(sc, fmts[i][0], out, 0) != aiReturn_SUCCESS)
			fail_msg("assimp cannot export %s: %s", fmts[i][0], aiGetErrorString());
		if (mesh_load(out, &b, &eb))
			fail_msg("%s", eb.msg);
		mesh_bounds(&b, bmn, bmx);
		assert_int_equal(b.ntris, m.ntris);
		for (int k = 0; k < 3; k++) {
			/* FBX may carry a unit scale: compare shapes relative to size */
			float s = (bmx[1] - bmn[1]) / (amx[1] - amn[1]);

			assert_float_equal(bmn[k], amn[k] * s, 1e-3 * s);
			assert_float_equal(bmx[k], amx[k] * s, 1e-3 * s);
		}
		printf("checked: %s written by assimp, read by mesh_load: %u triangles (= %u), %u vertices, same bounds (scale %.3g)\n",
		       fmts[i][1], b.ntris, m.ntris, b.nverts, (bmx[1] - bmn[1]) / (amx[1] - amn[1]));
		mesh_free(&b);
		unlink(out);
	}
	aiReleaseImport(sc);
	mesh_free(&m);
	snprintf(out, sizeof(out), "rm -rf '%s'", dir);
	assert_int_equal(system(out), 0);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_ict_obj),
		cmocka_unit_test(test_ict_through_assimp),
		cmocka_unit_test(test_obj_malformed),
		cmocka_unit_test(test_obj_quads_negative_seams),
		cmocka_unit_test(test_assimp_formats_and_errors),
		cmocka_unit_test(test_assimp_memory_limit),
		cmocka_unit_test(test_fbx_gltf_from_assimp_exporter),
	};

	return cmocka_run_group_tests(tests, NULL, NULL);
}
