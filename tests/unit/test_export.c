/* test_export.c - exporters: OBJ+MTL+PNG, PLY, thesis text and .glb (Khronos glTF-Validator) round trips and errors. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <dirent.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <cmocka.h>

#include "common/image.h"
#include "host/render/export.h"
#include "host/head/headgen.h"
#include "host/mesh/mesh_io.h"
#include "tests/support/ict.h"

struct fx {
	char dir[64];
	struct mesh m;
	struct image tex;
};

static int setup(void **state)
{
	struct fx *f = calloc(1, sizeof(*f));
	struct headgen_params p;
	struct errbuf eb;

	strcpy(f->dir, "/tmp/test_export_XXXXXX");
	headgen_params_default(&p);
	if (!mkdtemp(f->dir) || headgen_build(&p, &f->m, NULL, &eb) ||
	    image_alloc(&f->tex, 256, 128, 3))
		return -1;
	for (int y = 0; y < 128; y++)
		for (int x = 0; x < 256; x++) {
			uint8_t *px = f->tex.pixels + 3 * (y * 256 + x);

			px[0] = (uint8_t)x;
			px[1] = (uint8_t)(2 * y);
			px[2] = (uint8_t)((x ^ y) & 0xff);
		}
	*state = f;
	return 0;
}

static int teardown(void **state)
{
	struct fx *f = *state;
	DIR *d = opendir(f->dir);
	struct dirent *e;
	char p[512];

	while (d && (e = readdir(d)))
		if (e->d_name[0] != '.') {
			snprintf(p, sizeof(p), "%s/%s", f->dir, e->d_name);
			unlink(p);
		}
	if (d)
		closedir(d);
	rmdir(f->dir);
	mesh_free(&f->m);
	image_free(&f->tex);
	free(f);
	return 0;
}

/* Files in the directory whose name contains "tmp" (left-over temporaries). */
static int count_tmp(const char *dir)
{
	DIR *d = opendir(dir);
	struct dirent *e;
	int n = 0;

	while (d && (e = readdir(d)))
		n += strstr(e->d_name, "tmp") != NULL;
	if (d)
		closedir(d);
	return n;
}

static void test_obj(void **state)
{
	struct fx *f = *state;
	char path[256], mtl[256], png[256];
	struct mesh b;
	struct image t;
	struct errbuf eb;
	char *text;
	size_t len;

	snprintf(path, sizeof(path), "%s/head.obj", f->dir);
	assert_int_equal(export_mesh(path, &f->m, &f->tex, &eb), 0);
	assert_int_equal(mesh_load(path, &b, &eb), 0);
	assert_int_equal(b.nverts, f->m.nverts);
	assert_int_equal(b.ntris, f->m.ntris);
	assert_memory_equal(b.pos, f->m.pos, f->m.nverts * 3 * sizeof(float));
	assert_memory_equal(b.tris, f->m.tris, f->m.ntris * 3 * sizeof(uint32_t));
	assert_memory_equal(b.corner_uv, f->m.corner_uv, f->m.ntris * 6 * sizeof(float));
	snprintf(mtl, sizeof(mtl), "%s/head.mtl", f->dir);
	assert_int_equal(mesh_io_read_file(mtl, 1 << 20, &text, &len, &eb), 0);
	assert_non_null(strstr(text, "map_Kd head.png"));
	free(text);
	snprintf(png, sizeof(png), "%s/head.png", f->dir);
	assert_int_equal(image_load(png, &t, &eb), 0);
	assert_int_equal(t.width, 256);
	assert_int_equal(t.height, 128);
	assert_memory_equal(t.pixels, f->tex.pixels, 256 * 128 * 3);
	image_free(&t);
	assert_int_equal(count_tmp(f->dir), 0);
	printf("checked: OBJ round trip bit-exact (%u vertices, %u triangles, %u corner UVs), MTL map_Kd head.png, PNG 256x128 identical, no temporaries left\n",
	       b.nverts, b.ntris, b.ntris * 3);
	mesh_free(&b);
}

static void test_ply_and_thesis(void **state)
{
	struct fx *f = *state;
	char path[256];
	struct mesh b;
	struct errbuf eb;
	float amn[3], amx[3], bmn[3], bmx[3];

	snprintf(path, sizeof(path), "%s/head.ply", f->dir);
	assert_int_equal(export_mesh(path, &f->m, NULL, &eb), 0);
	assert_int_equal(mesh_load(path, &b, &eb), 0);
	assert_int_equal(b.ntris, f->m.ntris);
	assert_int_equal(b.nverts, f->m.nverts);
	mesh_bounds(&f->m, amn, amx);
	mesh_bounds(&b, bmn, bmx);
	for (int k = 0; k < 3; k++)
		assert_true(amn[k] == bmn[k] && amx[k] == bmx[k]);
	printf("checked: binary PLY read back through assimp: %u triangles, %u vertices, same bounds\n",
	       b.ntris, b.nverts);
	mesh_free(&b);
	snprintf(path, sizeof(path), "%s/head.mesh", f->dir);
	assert_int_equal(export_mesh(path, &f->m, NULL, &eb), 0);
	assert_int_equal(mesh_load(path, &b, &eb), 0);
	assert_memory_equal(b.pos, f->m.pos, f->m.nverts * 3 * sizeof(float));
	assert_memory_equal(b.tris, f->m.tris, f->m.ntris * 3 * sizeof(uint32_t));
	printf("checked: thesis format export round trip bit-exact (%u vertices)\n", b.nverts);
	mesh_free(&b);
}

static void test_errors(void **state)
{
	struct fx *f = *state;
	char path[256];
	struct errbuf eb;
	struct mesh bad;

	snprintf(path, sizeof(path), "%s/head.xyz", f->dir);
	assert_int_equal(export_mesh(path, &f->m, NULL, &eb), -EINVAL);
	assert_non_null(strstr(eb.msg, "unknown export format"));
	printf("checked: \"%s\"\n", eb.msg);
	assert_int_equal(export_mesh("/nonexistent-dir/head.glb", &f->m, NULL, &eb), -ENOENT);
	assert_non_null(strstr(eb.msg, "/nonexistent-dir/head.glb: cannot create"));
	printf("checked: \"%s\"\n", eb.msg);
	assert_int_equal(mesh_copy(&bad, &f->m), 0);
	bad.pos[5] = NAN;
	snprintf(path, sizeof(path), "%s/bad.obj", f->dir);
	assert_int_equal(export_mesh(path, &bad, NULL, &eb), -EINVAL);
	assert_non_null(strstr(eb.msg, "non-finite"));
	assert_int_equal(access(path, F_OK), -1);
	printf("checked: invalid mesh refused, nothing written: \"%s\"\n", eb.msg);
	mesh_free(&bad);
}

static const char validator_js[] =
	"const v = require(process.argv[2]);\n"
	"const data = new Uint8Array(require('fs').readFileSync(process.argv[3]));\n"
	"v.validateBytes(data, {maxIssues: 50}).then((r) => {\n"
	"  const i = r.issues;\n"
	"  console.log('RESULT ' + i.numErrors + ' ' + i.numWarnings + ' ' + i.numInfos + ' ' + i.numHints);\n"
	"  for (const m of i.messages) console.log('ISSUE ' + m.severity + ' ' + m.code + ' ' + (m.pointer || '') + ' ' + m.message);\n"
	"}).catch((e) => { console.log('FATAL ' + e); process.exit(2); });\n";

static int find_validator(char *out, size_t sz)
{
	const char *bd = getenv("BUILDDIR");
	const char *rel[] = { "/npm", "/../npm", "/../../npm" };

	for (int i = 0; i < 3; i++) {
		snprintf(out, sz, "%s%s/node_modules/gltf-validator", bd && *bd ? bd : "build", rel[i]);
		if (!access(out, R_OK)) {
			char *r = realpath(out, NULL);

			if (r) {
				snprintf(out, sz, "%s", r);
				free(r);
			}
			return 0;
		}
	}
	return -1;
}

static void validate(const char *glb, int *errors, int *warnings)
{
	char mod[4096], js[256], cmd[8192], line[1024];
	struct fx *dummy = NULL;
	FILE *p, *f;

	(void)dummy;
	*errors = *warnings = -1;
	if (find_validator(mod, sizeof(mod)) || system("node --version > /dev/null 2>&1")) {
		printf("SKIP: gltf-validator not installed (make deps puts it in $BUILDDIR/npm) or node missing\n");
		skip();
	}
	snprintf(js, sizeof(js), "%s.validate.js", glb);
	f = fopen(js, "w");
	assert_non_null(f);
	fputs(validator_js, f);
	fclose(f);
	snprintf(cmd, sizeof(cmd), "node '%s' '%s' '%s' 2>&1", js, mod, glb);
	p = popen(cmd, "r");
	assert_non_null(p);
	while (fgets(line, sizeof(line), p)) {
		printf("validator: %s", line);
		sscanf(line, "RESULT %d %d", errors, warnings);
	}
	pclose(p);
	unlink(js);
}

static void test_glb(void **state)
{
	struct fx *f = *state;
	char path[256];
	struct mesh b;
	struct errbuf eb;
	int errors, warnings;

	snprintf(path, sizeof(path), "%s/head.glb", f->dir);
	assert_int_equal(export_mesh(path, &f->m, &f->tex, &eb), 0);
	assert_int_equal(count_tmp(f->dir), 0);
	assert_int_equal(mesh_load(path, &b, &eb), 0);
	assert_int_equal(b.ntris, f->m.ntris);
	assert_non_null(b.corner_uv);
	{
		/* same triangle order; v flipped on write and back by assimp */
		double worst = 0;

		for (uint32_t t = 0; t < b.ntris; t++)
			for (int k = 0; k < 3; k++) {
				float u0[2], u1[2];

				mesh_corner_uv(&f->m, t, k, u0);
				mesh_corner_uv(&b, t, k, u1);
				worst = fmax(worst, fmax(fabs(u0[0] - u1[0]), fabs(u0[1] - u1[1])));
				for (int c = 0; c < 3; c++)
					assert_true(f->m.pos[3 * f->m.tris[3 * t + k] + c] ==
						    b.pos[3 * b.tris[3 * t + k] + c]);
			}
		assert_true(worst < 1e-6);
		printf("checked: .glb read back through assimp: %u triangles, same corner positions, corner UVs within %.1g\n",
		       b.ntris, worst);
	}
	mesh_free(&b);
	validate(path, &errors, &warnings);
	assert_int_equal(errors, 0);
	assert_int_equal(warnings, 0);
	printf("checked: glTF-Validator on the textured head: %d errors, %d warnings\n", errors,
	       warnings);
	assert_int_equal(export_mesh(path, &f->m, NULL, &eb), 0);
	validate(path, &errors, &warnings);
	assert_int_equal(errors, 0);
	assert_int_equal(warnings, 0);
	printf("checked: glTF-Validator without texture: %d errors, %d warnings\n", errors, warnings);
	/* the check can fail: a truncated file must be reported */
	{
		char *buf, cut[300];
		size_t len;

		assert_int_equal(mesh_io_read_file(path, 1 << 28, &buf, &len, &eb), 0);
		snprintf(cut, sizeof(cut), "%s/cut.glb", f->dir);
		assert_int_equal(export_write_atomic(cut, buf, len - 1000, &eb), 0);
		free(buf);
		validate(cut, &errors, &warnings);
		assert_true(errors > 0);
		printf("checked: glTF-Validator on a truncated copy: %d errors\n", errors);
	}
}

/* The real third-party head (mixed quads/triangles, UV seams and tiles). */
static void test_ict_glb(void **state)
{
	struct fx *f = *state;
	char path[256];
	struct mesh m;
	struct errbuf eb;
	int errors, warnings;

	if (ict_load(&m, NULL, &eb)) {
		printf("SKIP: ICT-FaceKit data not available: %s\n", eb.msg);
		skip();
	}
	snprintf(path, sizeof(path), "%s/ict.glb", f->dir);
	assert_int_equal(export_mesh(path, &m, &f->tex, &eb), 0);
	validate(path, &errors, &warnings);
	assert_int_equal(errors, 0);
	assert_int_equal(warnings, 0);
	printf("checked: ICT head (%u vertices, %u triangles) as .glb: %d errors, %d warnings\n",
	       m.nverts, m.ntris, errors, warnings);
	mesh_free(&m);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_obj),
		cmocka_unit_test(test_ply_and_thesis),
		cmocka_unit_test(test_errors),
		cmocka_unit_test(test_glb),
		cmocka_unit_test(test_ict_glb),
	};

	return cmocka_run_group_tests(tests, setup, teardown);
}
