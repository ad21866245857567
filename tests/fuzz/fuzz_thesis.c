/* fuzz_thesis.c - libFuzzer target: the thesis text mesh parser on arbitrary bytes. */
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "host/mesh/mesh_io.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
	struct mesh m;
	struct errbuf eb;

	if (mesh_thesis_parse((const char *)data, size, "fuzz", &m, &eb) == 0) {
		/* what parses must be a valid mesh */
		if (mesh_validate(&m, NULL))
			__builtin_trap();
		mesh_free(&m);
	} else if (m.pos || m.tris || !memchr(eb.msg, 0, sizeof(eb.msg)) || !eb.msg[0]) {
		__builtin_trap();	/* failures leave nothing behind and say why */
	}
	return 0;
}
