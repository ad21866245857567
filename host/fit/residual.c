/* residual.c - per-correspondence texture residuals and their RMS per organ. */
#include "host/fit/residual.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

static const char *const residual_names[RESIDUAL_GROUPS] = {
	"jaw", "brows", "nose", "eye_right", "eye_left", "mouth", "other",
};

const char *residual_group_name(enum residual_group g)
{
	return g < RESIDUAL_GROUPS ? residual_names[g] : "?";
}

enum residual_group residual_group_of(uint32_t lm)
{
	if (lm <= 16)
		return RESIDUAL_JAW;
	if (lm <= 26)
		return RESIDUAL_BROWS;
	if (lm <= 35)
		return RESIDUAL_NOSE;
	if (lm <= 41)
		return RESIDUAL_EYE_RIGHT;
	if (lm <= 47)
		return RESIDUAL_EYE_LEFT;
	if (lm <= 67)
		return RESIDUAL_MOUTH;
	return RESIDUAL_OTHER;
}

int residual_compute(const struct project *p, const struct mesh *m,
		     const struct texmap_feature *f, uint32_t n,
		     struct residual_report *r, struct errbuf *eb)
{
	double sum[RESIDUAL_GROUPS] = {0}, all = 0;

	memset(r, 0, sizeof(*r));
	if (n == 0)
		return errbuf_set(eb, -EINVAL, "residual: no correspondences");
	for (uint32_t i = 0; i < n; i++) {
		if (f[i].vertex >= m->nverts)
			return errbuf_set(eb, -EINVAL,
					  "residual: correspondence %u: vertex %u out of range",
					  i, f[i].vertex);
		if (!isfinite(f[i].px[0]) || !isfinite(f[i].px[1]))
			return errbuf_set(eb, -EINVAL,
					  "residual: correspondence %u: texture point not finite", i);
	}
	r->px = malloc(n * sizeof(double));
	if (!r->px)
		return errbuf_set(eb, -ENOMEM, "residual: out of memory");
	r->n = n;
	for (uint32_t i = 0; i < n; i++) {
		double q[2], dx, dy, e2;
		enum residual_group g = residual_group_of(f[i].landmark);

		project_point(p, m->pos + 3 * (size_t)f[i].vertex, q);
		dx = project_unwrap_near(p, f[i].px[0], q[0]) - q[0];
		dy = f[i].px[1] - q[1];
		e2 = dx * dx + dy * dy;
		r->px[i] = sqrt(e2);
		if (r->px[i] > r->max_all)
			r->max_all = r->px[i];
		sum[g] += e2;
		r->count[g]++;
		all += e2;
	}
	for (int g = 0; g < RESIDUAL_GROUPS; g++)
		r->rms[g] = r->count[g] ? sqrt(sum[g] / r->count[g]) : 0;
	r->rms_all = sqrt(all / n);
	return 0;
}

void residual_free(struct residual_report *r)
{
	if (!r)
		return;
	free(r->px);
	memset(r, 0, sizeof(*r));
}
