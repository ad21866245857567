/* fuzz_template.c - template parameter files: any bytes give 0 or a clear
 * -EINVAL, and an accepted file round-trips through template_to_json. */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "host/fit/template.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
	struct template_organ_params tp, back;
	struct errbuf eb = {""};
	enum template_organ o = size && (data[0] & 1) ? TEMPLATE_EYE_LEFT : TEMPLATE_MOUTH;
	char *js;

	if (template_parse_json((const char *)data, size, o, &tp, "fuzz", &eb) == 0) {
		if (template_to_json(&tp, &js) == 0) {
			if (template_parse_json(js, strlen(js), o, &back, "rt", &eb) != 0 ||
			    back.ncurves != tp.ncurves)
				abort();
			free(js);
		}
	} else if (eb.msg[0] == 0) {
		abort();	/* an error must say what */
	}
	o = o == TEMPLATE_MOUTH ? TEMPLATE_EYE_RIGHT : TEMPLATE_MOUTH;
	(void)template_parse_json((const char *)data, size, o, &tp, "fuzz", &eb);
	return 0;
}
