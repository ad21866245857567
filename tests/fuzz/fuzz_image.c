/* fuzz_image.c - libFuzzer target: image load through the header check and the sandboxed decoder.
 *
 * image_header_check runs on every input; then (one input in 4) it is written as a
 * .png, .tif, .ppm or .jpg (by its magic, else by its size) and loaded with image_load,
 * which decodes in a limited child into shared memory: a decoder crash, a
 * bomb or a truncation must come back as a message naming the file.
 */
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include <unistd.h>

#include "common/image.h"
#include "common/image_header.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static unsigned fuzz_hash(const uint8_t *d, size_t n)
{
	unsigned h = 2166136261u;

	for (size_t i = 0; i < n; i++)
		h = (h ^ d[i]) * 16777619u;
	return h;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
	static const char *const exts[] = { "png", "tif", "ppm", "jpg" };
	struct errbuf eb = { "" };
	struct image img;
	char path[64];
	FILE *f;

	image_header_check(data, size, "fuzz", &eb);
	/* a fork per input is slow under ASan: decode one input in 4 (by content) */
	if (size < 2 || fuzz_hash(data, size) % 4)
		return 0;
	snprintf(path, sizeof(path), "/tmp/fuzz_image_%d.%s", (int)getpid(),
		 data[0] == 0x89 ? "png" : data[0] == 'I' || data[0] == 'M' ? "tif" :
		 data[0] == 'P' ? "ppm" : data[0] == 0xff ? "jpg" : exts[size % 4]);
	if (!(f = fopen(path, "wb")))
		return 0;
	fwrite(data, 1, size, f);
	fclose(f);
	if (image_load(path, &img, &eb) == 0) {
		if (img.width <= 0 || img.height <= 0 || !img.pixels ||
		    (unsigned long long)img.width * img.height > IMAGE_MAX_PIXELS)
			__builtin_trap();
		/* touch every byte: the pixels must all be there (ASan checks) */
		unsigned sum = 0;
		for (size_t i = 0; i < (size_t)img.width * img.height * img.channels; i++)
			sum += img.pixels[i];
		if (sum == ~0u)
			__builtin_trap();	/* impossible; keeps the loop */
		image_free(&img);
	} else if (img.pixels || !eb.msg[0] || !strstr(eb.msg, path)) {
		__builtin_trap();	/* failures leave nothing and name the file */
	}
	unlink(path);
	return 0;
}
