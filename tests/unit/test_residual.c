/* test_residual.c - residuals in texture pixels: known offsets give known
 * per-organ and overall RMS, the short way round the cylinder's cut, and
 * bad input is named. */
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
#include "host/fit/residual.h"

static void test_known_offsets(void **state)
{
	struct scan_meta meta;
	struct project p;
	struct mesh m;
	struct texmap_feature f[6];
	struct residual_report r;
	/* offsets: mouth (3,4) and (0,0) -> rms sqrt(12.5); nose (6,8) -> 10;
	 * eye_left (1,0), (0,1), (-1,0) -> 1 */
	static const double off[6][2] = {{3, 4}, {0, 0}, {6, 8}, {1, 0}, {0, 1}, {-1, 0}};
	static const uint32_t lm[6] = {50, 60, 30, 42, 43, 44};

	(void)state;
	memset(&meta, 0, sizeof(meta));
	meta.columns = 2000;
	meta.rows = 1000;
	meta.start_deg = 0;	/* the cut runs through the front */
	meta.deg_per_column = 0.18;
	meta.row0_height_mm = 1000;
	meta.mm_per_row = 0.5;
	meta.camera.height_mm = 800;
	assert_int_equal(project_cylinder_init(&p, &meta, 1, NULL), 0);
	assert_int_equal(mesh_alloc(&m, 6, 1), 0);
	for (int i = 0; i < 6; i++) {
		double q[2];
		m.pos[3 * i] = (float)(i - 2.5);	/* straddles angle 0 */
		m.pos[3 * i + 1] = (float)(10 * i);
		m.pos[3 * i + 2] = 100;
		project_point(&p, m.pos + 3 * i, q);
		f[i].vertex = (uint32_t)i;
		f[i].px[0] = project_wrap_x(&p, q[0] + off[i][0]);
		f[i].px[1] = q[1] + off[i][1];
		f[i].landmark = lm[i];
	}
	assert_int_equal(residual_compute(&p, &m, f, 6, &r, NULL), 0);
	printf("checked: mouth rms %.6f (sqrt 12.5 = %.6f), nose %.6f (10), eye_left %.6f (1), all %.6f, max %.6f\n",
	       r.rms[RESIDUAL_MOUTH], sqrt(12.5), r.rms[RESIDUAL_NOSE], r.rms[RESIDUAL_EYE_LEFT],
	       r.rms_all, r.max_all);
	assert_true(fabs(r.rms[RESIDUAL_MOUTH] - sqrt(12.5)) < 1e-6);
	assert_true(fabs(r.rms[RESIDUAL_NOSE] - 10) < 1e-6);
	assert_true(fabs(r.rms[RESIDUAL_EYE_LEFT] - 1) < 1e-6);
	assert_true(fabs(r.rms_all - sqrt((25 + 0 + 100 + 3) / 6.0)) < 1e-6);
	assert_true(fabs(r.px[0] - 5) < 1e-6 && fabs(r.max_all - 10) < 1e-6);
	assert_int_equal(r.count[RESIDUAL_JAW], 0);
	assert_true(r.rms[RESIDUAL_JAW] == 0);
	assert_string_equal(residual_group_name(residual_group_of(48)), "mouth");
	assert_string_equal(residual_group_name(residual_group_of(TEXMAP_NO_LANDMARK)), "other");
	residual_free(&r);
	{
		struct errbuf eb = {""};
		f[2].vertex = 9;
		assert_int_equal(residual_compute(&p, &m, f, 6, &r, &eb), -EINVAL);
		printf("checked: bad vertex -> \"%s\"\n", eb.msg);
		assert_non_null(strstr(eb.msg, "correspondence 2"));
		f[2].vertex = 2;
		f[4].px[0] = NAN;
		assert_int_equal(residual_compute(&p, &m, f, 6, &r, &eb), -EINVAL);
		printf("checked: NaN -> \"%s\"\n", eb.msg);
		assert_int_equal(residual_compute(&p, &m, f, 0, &r, &eb), -EINVAL);
		printf("checked: none -> \"%s\"\n", eb.msg);
		residual_free(&r);
	}
	mesh_free(&m);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_known_offsets),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
