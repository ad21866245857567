/* fuzz_obj.c - libFuzzer target: our own Wavefront OBJ reader on arbitrary bytes. */
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "host/mesh/mesh_io.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
	struct mesh m;
	struct errbuf eb = { "" };

	if (mesh_obj_parse((const char *)data, size, "fuzz.obj", &m, &eb) == 0) {
		if (mesh_validate(&m, NULL))
			__builtin_trap();	/* what parses is a valid mesh */
		mesh_free(&m);
	} else if (m.pos || m.tris || !memchr(eb.msg, 0, sizeof(eb.msg)) || !eb.msg[0] ||
		   strncmp(eb.msg, "fuzz.obj", 8)) {
		__builtin_trap();	/* failures leave nothing behind and name the file */
	}
	return 0;
}
