/* test_render.c - headless EGL rendering of a hand-made textured ellipsoid: coverage, colours, orientation. */
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "host/render/render.h"

#define W 200
#define H 240
#define NLON 48
#define NLAT 32

/* An ellipsoid "head" (x 8, y 11, z 9 units) with cylindrical UVs, u = 0.5
 * at the front (+Z), and a texture whose front half is red, back half blue,
 * top fifth green. */
static void make_scene(struct mesh *m, struct image *tex)
{
	uint32_t nv = (NLON + 1) * (NLAT + 1), nt = NLON * NLAT * 2, t = 0;

	assert_int_equal(mesh_alloc(m, nv, nt), 0);
	m->uv = calloc(2 * nv, sizeof(float));
	assert_non_null(m->uv);
	for (int j = 0; j <= NLAT; j++)
		for (int i = 0; i <= NLON; i++) {
			double th = M_PI * j / NLAT, ph = 2 * M_PI * i / NLON - M_PI;
			uint32_t v = j * (NLON + 1) + i;
			m->pos[3 * v] = (float)(8 * sin(th) * sin(ph));
			m->pos[3 * v + 1] = (float)(11 * cos(th));
			m->pos[3 * v + 2] = (float)(9 * sin(th) * cos(ph));
			m->uv[2 * v] = (float)i / NLON;
			m->uv[2 * v + 1] = 1.0f - (float)j / NLAT;
		}
	for (int j = 0; j < NLAT; j++)
		for (int i = 0; i < NLON; i++) {
			uint32_t a = j * (NLON + 1) + i, b = a + 1, c = a + NLON + 1, d = c + 1;
			uint32_t q[6] = { a, c, b, b, c, d };
			memcpy(&m->tris[3 * t], q, sizeof(q));
			t += 2;
		}
	assert_int_equal(image_alloc(tex, 256, 128, 3), 0);
	for (int y = 0; y < 128; y++)
		for (int x = 0; x < 256; x++) {
			uint8_t *p = &tex->pixels[(y * 256 + x) * 3];
			int front = x >= 64 && x < 192;
			if (y < 128 / 5) {
				p[1] = 220;
			} else if (front) {
				p[0] = 230;
			} else {
				p[2] = 230;
			}
			p[0] += 20;
			p[1] += 20;
			p[2] += 20;
		}
}

struct stats {
	double cover;			/* fraction not background */
	double red, blue, green;	/* fraction of covered pixels dominated by that colour */
	double red_cx, green_cy, red_cy;/* mean positions (0..1) */
};

static struct stats image_stats(const struct image *img)
{
	struct stats s = { 0 };
	double n = 0, nr = 0, ng = 0, nb = 0;

	for (int y = 0; y < img->height; y++)
		for (int x = 0; x < img->width; x++) {
			const uint8_t *p = &img->pixels[(y * img->width + x) * 3];
			if (p[0] == 0 && p[1] == 0 && p[2] == 0)
				continue;
			n++;
			if (p[0] > 2 * p[1] && p[0] > 2 * p[2]) {
				nr++;
				s.red_cx += (double)x / img->width;
				s.red_cy += (double)y / img->height;
			} else if (p[2] > 2 * p[0] && p[2] > 2 * p[1]) {
				nb++;
			} else if (p[1] > 2 * p[0] && p[1] > 2 * p[2]) {
				ng++;
				s.green_cy += (double)y / img->height;
			}
		}
	s.cover = n / ((double)img->width * img->height);
	s.red = n ? nr / n : 0;
	s.blue = n ? nb / n : 0;
	s.green = n ? ng / n : 0;
	s.red_cx = nr ? s.red_cx / nr : -1;
	s.red_cy = nr ? s.red_cy / nr : -1;
	s.green_cy = ng ? s.green_cy / ng : -1;
	return s;
}

static void test_views(void **state)
{
	struct mesh m = { 0 };
	struct image tex = { 0 }, img = { 0 };
	struct errbuf eb = { "" };
	struct render_egl *e;
	float pts[3] = { 0, 0, 9 };
	struct render_scene sc = { .mesh = &m, .texture = &tex, .points = pts, .npoints = 1 };
	struct render_view v = { .azimuth_deg = RENDER_AZ_FRONT };
	struct stats s;

	(void)state;
	make_scene(&m, &tex);
	e = render_egl_open(W, H, &eb);
	if (!e) {
		printf("render_egl_open: %s\n", eb.msg);
		fail_msg("no headless GL: %s", eb.msg);
	}
	assert_int_equal(render_gl_set_scene(render_egl_gl(e), &sc, &eb), 0);

	assert_int_equal(render_egl_snapshot(e, &v, &img, &eb), 0);
	if (getenv("RENDER_TEST_OUT"))
		image_save(getenv("RENDER_TEST_OUT"), &img, NULL);
	s = image_stats(&img);
	printf("checked: front cover %.2f in [0.2,0.8], red %.2f >= 0.5, blue %.2f <= 0.05, "
	       "green centre y %.2f < red centre y %.2f\n", s.cover, s.red, s.blue,
	       s.green_cy, s.red_cy);
	assert_true(s.cover > 0.2 && s.cover < 0.8);
	assert_true(s.red >= 0.5);
	assert_true(s.blue <= 0.05);
	assert_true(s.green_cy >= 0 && s.green_cy < s.red_cy);
	/* the overlay point at the front centre is drawn in pure-ish red */
	{
		const uint8_t *c = &img.pixels[((H / 2) * W + W / 2) * 3];
		printf("checked: centre pixel %u,%u,%u lit (sum > 150)\n", c[0], c[1], c[2]);
		assert_true(c[0] + c[1] + c[2] > 150);
	}
	image_free(&img);

	v.azimuth_deg = RENDER_AZ_PROFILE;
	assert_int_equal(render_egl_snapshot(e, &v, &img, &eb), 0);
	s = image_stats(&img);
	/* camera on +X: the front (+Z) is on the image's left */
	printf("checked: profile red %.2f and blue %.2f both >= 0.2, red centre x %.2f < 0.5\n",
	       s.red, s.blue, s.red_cx);
	assert_true(s.red >= 0.2 && s.blue >= 0.2);
	assert_true(s.red_cx < 0.5);
	image_free(&img);

	v.azimuth_deg = RENDER_AZ_THREE_QUARTER;
	assert_int_equal(render_egl_snapshot(e, &v, &img, &eb), 0);
	s = image_stats(&img);
	printf("checked: three-quarter red %.2f > blue %.2f\n", s.red, s.blue);
	assert_true(s.red > s.blue);
	image_free(&img);

	render_egl_close(e);
	mesh_free(&m);
	image_free(&tex);
}

/* The camera the GUI picks and places things with is the one that draws:
 * an overlay point on the blue back half lands, drawn red, at the pixel
 * render_camera_project says, and the ray through that pixel passes
 * through the point. */
static void test_camera(void **state)
{
	struct mesh m = { 0 };
	struct image tex = { 0 }, img = { 0 };
	struct errbuf eb = { "" };
	struct render_egl *e;
	double th = M_PI / 3, ph = M_PI * 150 / 180, px, py, o[3], d[3], cx, cy;
	float p[3] = { (float)(8 * sin(th) * sin(ph)), (float)(11 * cos(th)),
		       (float)(9 * sin(th) * cos(ph)) };
	float front[3] = { 0, 0, 9 };
	struct render_scene sc = { .mesh = &m, .texture = &tex, .points = p, .npoints = 1 };
	struct render_view v = { .azimuth_deg = 150, .elevation_deg = 20 };
	struct render_camera cam;

	(void)state;
	make_scene(&m, &tex);
	e = render_egl_open(W, H, &eb);
	assert_non_null(e);
	assert_int_equal(render_gl_set_scene(render_egl_gl(e), &sc, &eb), 0);
	assert_int_equal(render_gl_camera(render_egl_gl(e), &v, W, H, &cam), 0);
	assert_int_equal(render_camera_project(&cam, p, W, H, &px, &py), 0);
	assert_int_equal(render_egl_snapshot(e, &v, &img, &eb), 0);
	{
		const uint8_t *c = &img.pixels[((int)py * W + (int)px) * 3];
		printf("checked: the point projects to (%.1f, %.1f), drawn %u,%u,%u there "
		       "(overlay red on the blue back half)\n", px, py, c[0], c[1], c[2]);
		assert_true(px > 10 && px < W - 10 && py > 10 && py < H - 10);
		assert_true(c[0] > 200 && c[1] < 90 && c[2] < 90);
	}
	render_camera_ray(&cam, px, py, W, H, o, d);
	{
		double w[3] = { p[0] - o[0], p[1] - o[1], p[2] - o[2] };
		double dd = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
		double t = (w[0] * d[0] + w[1] * d[1] + w[2] * d[2]) / dd, dist2 = 0;
		for (int k = 0; k < 3; k++)
			dist2 += (w[k] - t * d[k]) * (w[k] - t * d[k]);
		printf("checked: the ray through that pixel passes %.2g units from the point "
		       "(<= 1e-4), in front of the camera (t %.2f > 0)\n", sqrt(dist2), t);
		assert_true(sqrt(dist2) <= 1e-4 && t > 0);
	}
	/* the front view looks at the bounds' centre: (0, 0, 9) is the image centre */
	v.azimuth_deg = 0;
	v.elevation_deg = 0;
	assert_int_equal(render_gl_camera(render_egl_gl(e), &v, W, H, &cam), 0);
	assert_int_equal(render_camera_project(&cam, front, W, H, &cx, &cy), 0);
	printf("checked: front view: (0, 0, 9) at (%.3f, %.3f), the centre (%d, %d) +- 1e-3\n",
	       cx, cy, W / 2, H / 2);
	assert_true(fabs(cx - W / 2.0) < 1e-3 && fabs(cy - H / 2.0) < 1e-3);
	image_free(&img);
	render_egl_close(e);
	mesh_free(&m);
	image_free(&tex);
}

/* An edit re-sets the scene with texture_unchanged: the image on the GPU
 * stays (not uploaded again), so a texture whose pixels did change in
 * memory still draws the old ones; without the flag the new ones show. */
static void test_texture_unchanged(void **state)
{
	struct mesh m = { 0 };
	struct image tex = { 0 }, img = { 0 };
	struct errbuf eb = { "" };
	struct render_egl *e;
	struct render_scene sc = { .mesh = &m, .texture = &tex };
	struct render_view v = { .azimuth_deg = 0 };
	const uint8_t *c;

	(void)state;
	make_scene(&m, &tex);
	e = render_egl_open(W, H, &eb);
	assert_non_null(e);
	assert_int_equal(render_gl_set_scene(render_egl_gl(e), &sc, &eb), 0);
	/* the front half turns blue in memory only */
	for (int y = 128 / 5; y < 128; y++)
		for (int x = 64; x < 192; x++) {
			uint8_t *p = &tex.pixels[(y * 256 + x) * 3];
			p[0] = 20;
			p[2] = 250;
		}
	sc.texture_unchanged = 1;
	assert_int_equal(render_gl_set_scene(render_egl_gl(e), &sc, &eb), 0);
	assert_int_equal(render_egl_snapshot(e, &v, &img, &eb), 0);
	c = &img.pixels[(H / 2 * W + W / 2) * 3];
	printf("checked: texture_unchanged keeps the uploaded image: front centre %u,%u,%u "
	       "(red, not the new blue)\n", c[0], c[1], c[2]);
	assert_true(c[0] > 150 && c[2] < 100);
	image_free(&img);
	sc.texture_unchanged = 0;
	assert_int_equal(render_gl_set_scene(render_egl_gl(e), &sc, &eb), 0);
	assert_int_equal(render_egl_snapshot(e, &v, &img, &eb), 0);
	c = &img.pixels[(H / 2 * W + W / 2) * 3];
	printf("checked: without it the new pixels are uploaded: front centre %u,%u,%u (blue)\n",
	       c[0], c[1], c[2]);
	assert_true(c[2] > 150 && c[0] < 100);
	image_free(&img);
	render_egl_close(e);
	mesh_free(&m);
	image_free(&tex);
}

static void test_bad_args(void **state)
{
	struct errbuf eb = { "" };
	struct render_egl *e;

	(void)state;
	e = render_egl_open(0, 10, &eb);
	printf("checked: 0x10 refused: %s\n", eb.msg);
	assert_null(e);
	assert_non_null(strstr(eb.msg, "out of range"));
	e = render_egl_open(32, 32, &eb);
	assert_non_null(e);
	struct mesh empty = { 0 };
	struct render_scene sc = { .mesh = &empty };
	assert_int_not_equal(render_gl_set_scene(render_egl_gl(e), &sc, &eb), 0);
	printf("checked: empty mesh refused: %s\n", eb.msg);
	assert_non_null(strstr(eb.msg, "empty mesh"));
	render_egl_close(e);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_views),
		cmocka_unit_test(test_camera),
		cmocka_unit_test(test_texture_unchanged),
		cmocka_unit_test(test_bad_args),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
