/* fuzz_corr.c - libFuzzer target: correspondence files (JSON) against a small grid model. */
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>

#include "../unit/session_fixture.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
	static struct session *s;
	struct session_corr *c = NULL;
	struct errbuf eb = { "" };
	uint32_t n = 0;

	if (!s) {
		if (!(s = session_new()))
			return 0;
		fix_load(s);
	}
	if (session_corr_parse(s, (const char *)data, size, "fuzz.json", &c, &n, &eb) == 0) {
		/* what parses refers to real vertices at finite pixels */
		for (uint32_t i = 0; i < n; i++)
			if (c[i].vertex >= s->model.nverts || !isfinite(c[i].x) || !isfinite(c[i].y))
				__builtin_trap();
	} else if (!eb.msg[0]) {
		__builtin_trap();	/* a refusal says why */
	}
	free(c);
	return 0;
}
