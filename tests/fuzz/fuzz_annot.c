/* fuzz_annot.c - libFuzzer target: the annotation JSON parser on arbitrary bytes. */
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "host/head/annot.h"
#include "host/mesh/mesh.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
	struct annotations a;
	struct errbuf eb;
	struct mesh m = { .nverts = 1000 };

	if (annot_json_parse((const char *)data, size, "fuzz.json", &a, &eb) == 0) {
		if (annot_validate(&a, NULL, NULL))
			__builtin_trap();	/* what parses is structurally valid */
		(void)annot_validate(&a, &m, &eb);	/* ids against a mesh: any answer */
		annot_free(&a);
	} else if (a.regions || !eb.msg[0]) {
		__builtin_trap();
	}
	return 0;
}
