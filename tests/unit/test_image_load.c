/* test_image_load.c - image_load through the sandboxed decoder: pixels round-trip, truncated files, size bombs and bad headers are refused with the file named. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>
#include <cmocka.h>

#include "common/image.h"

static char dir[] = "/tmp/test_image_load_XXXXXX";

static void make_image(struct image *img)
{
	assert_int_equal(image_alloc(img, 97, 61, 3), 0);
	for (size_t i = 0; i < (size_t)97 * 61 * 3; i++)
		img->pixels[i] = (uint8_t)(i * 7 + i / 291);
}

/* Writes the first `keep` bytes of src to dst. */
static void cut_file(const char *src, const char *dst, double frac)
{
	FILE *f = fopen(src, "rb"), *g = fopen(dst, "wb");
	struct stat st;
	char *buf;

	assert_non_null(f);
	assert_non_null(g);
	assert_int_equal(stat(src, &st), 0);
	buf = malloc((size_t)st.st_size);
	assert_int_equal(fread(buf, 1, (size_t)st.st_size, f), (size_t)st.st_size);
	fwrite(buf, 1, (size_t)(st.st_size * frac), g);
	free(buf);
	fclose(f);
	fclose(g);
}

static void test_round_trip_and_truncation(void **state)
{
	static const char *const exts[] = { "png", "tif", "ppm", "jpg" };
	struct image img, back;
	struct errbuf eb = { "" };
	char path[256], half[256];

	(void)state;
	make_image(&img);
	for (int i = 0; i < 4; i++) {
		snprintf(path, sizeof(path), "%s/a.%s", dir, exts[i]);
		snprintf(half, sizeof(half), "%s/half.%s", dir, exts[i]);
		assert_int_equal(image_save(path, &img, &eb), 0);
		assert_int_equal(image_load(path, &back, &eb), 0);
		assert_int_equal(back.width, 97);
		assert_int_equal(back.height, 61);
		if (i < 3)	/* lossless formats: every byte */
			assert_memory_equal(back.pixels, img.pixels, (size_t)97 * 61 * 3);
		image_free(&back);
		cut_file(path, half, 0.5);
		assert_int_equal(image_load(half, &back, &eb), -EINVAL);
		assert_null(back.pixels);
		if (!strstr(eb.msg, half) || !strstr(eb.msg, "truncated"))
			fail_msg("%s: %s", exts[i], eb.msg);
		printf("checked: %s 97x61 round-trips%s; cut to half -> \"%s\"\n", exts[i],
		       i < 3 ? " byte for byte" : "", eb.msg);
	}
	image_free(&img);
}

static void put(const char *path, const void *data, size_t n)
{
	FILE *f = fopen(path, "wb");

	assert_non_null(f);
	assert_int_equal(fwrite(data, 1, n, f), n);
	fclose(f);
}

static void test_limits_before_decoding(void **state)
{
	/* a PNG whose IHDR says 30000 x 30000 (2.7 GB of RGB) */
	static const uint8_t png[] = { 0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n', 0, 0, 0, 13,
				       'I', 'H', 'D', 'R', 0, 0, 0x75, 0x30, 0, 0, 0x75, 0x30,
				       8, 2, 0, 0, 0, 0, 0, 0, 0 };
	struct image img;
	struct errbuf eb = { "" };
	char path[256];

	(void)state;
	snprintf(path, sizeof(path), "%s/bomb.png", dir);
	put(path, png, sizeof(png));
	assert_int_equal(image_load(path, &img, &eb), -EINVAL);
	assert_non_null(strstr(eb.msg, path));
	assert_non_null(strstr(eb.msg, "30000x30000"));
	assert_non_null(strstr(eb.msg, "refused before decoding"));
	printf("checked: 30000x30000 PNG header -> \"%s\"\n", eb.msg);
	snprintf(path, sizeof(path), "%s/bomb.ppm", dir);
	put(path, "P6\n16385 16385\n255\n", 19);
	assert_int_equal(image_load(path, &img, &eb), -EINVAL);
	assert_non_null(strstr(eb.msg, "16385x16385"));
	printf("checked: 16385x16385 PPM (just over 2^28 px) -> \"%s\"\n", eb.msg);
	snprintf(path, sizeof(path), "%s/maxval.ppm", dir);
	put(path, "P6\n2 2\n0\n012345678901", 21);
	assert_int_equal(image_load(path, &img, &eb), -EINVAL);
	assert_non_null(strstr(eb.msg, "maxval 0"));
	printf("checked: PPM maxval 0 -> \"%s\"\n", eb.msg);
	snprintf(path, sizeof(path), "%s/empty.png", dir);
	put(path, "", 0);
	assert_int_equal(image_load(path, &img, &eb), -EINVAL);
	assert_non_null(strstr(eb.msg, "empty"));
	printf("checked: empty file -> \"%s\"\n", eb.msg);
	assert_true(IMAGE_MAX_PIXELS == 1ull << 28);
}

static int setup(void **state)
{
	(void)state;
	return mkdtemp(dir) ? 0 : -1;
}

static int teardown(void **state)
{
	char cmd[128];

	(void)state;
	snprintf(cmd, sizeof(cmd), "rm -rf %s", dir);
	return system(cmd) == 0 ? 0 : -1;
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_round_trip_and_truncation),
		cmocka_unit_test(test_limits_before_decoding),
	};

	return cmocka_run_group_tests(tests, setup, teardown);
}
