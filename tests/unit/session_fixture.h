/* session_fixture.h - small hand-made inputs for the session tests (a grid mesh, a texture) and a state comparison. */
#ifndef TESTS_SESSION_FIXTURE_H
#define TESTS_SESSION_FIXTURE_H

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "host/session/session.h"

#define FIX_N 11		/* grid of FIX_N x FIX_N vertices */
#define FIX_TEX_W 200
#define FIX_TEX_H 100

/* A flat grid in z = 0 over [-5, 5]^2, vertex (i, j) = j * FIX_N + i at
 * x = i - 5, y = j - 5, and a 200x100 texture; loaded into s directly. */
static inline void fix_load(struct session *s)
{
	uint32_t t = 0;

	mesh_free(&s->model);
	if (mesh_alloc(&s->model, FIX_N * FIX_N, (FIX_N - 1) * (FIX_N - 1) * 2))
		abort();
	for (int j = 0; j < FIX_N; j++)
		for (int i = 0; i < FIX_N; i++) {
			float *p = &s->model.pos[3 * (j * FIX_N + i)];
			p[0] = (float)(i - 5);
			p[1] = (float)(j - 5);
			p[2] = 0;
		}
	for (int j = 0; j + 1 < FIX_N; j++)
		for (int i = 0; i + 1 < FIX_N; i++) {
			uint32_t a = j * FIX_N + i, b = a + 1, c = a + FIX_N, d = c + 1;
			uint32_t q[6] = { a, b, d, a, d, c };
			memcpy(&s->model.tris[3 * t], q, sizeof(q));
			t += 2;
		}
	image_free(&s->texture);
	if (image_alloc(&s->texture, FIX_TEX_W, FIX_TEX_H, 3))
		abort();
}

/* Field-by-field equality of two user states; returns 1 when equal. */
static inline int fix_state_equal(const struct session_state *a, const struct session_state *b)
{
	if (a->ncorr != b->ncorr || a->nlines != b->nlines || a->npending != b->npending ||
	    a->ntparams != b->ntparams || a->next_id != b->next_id || a->assoc != b->assoc)
		return 0;
	for (uint32_t i = 0; i < a->ncorr; i++)
		if (a->corr[i].id != b->corr[i].id || a->corr[i].vertex != b->corr[i].vertex ||
		    a->corr[i].x != b->corr[i].x || a->corr[i].y != b->corr[i].y)
			return 0;
	for (uint32_t l = 0; l < a->nlines; l++) {
		if (a->lines[l].n != b->lines[l].n || a->lines[l].finished != b->lines[l].finished)
			return 0;
		for (uint32_t i = 0; i < a->lines[l].n; i++)
			if (a->lines[l].pts[i].x != b->lines[l].pts[i].x ||
			    a->lines[l].pts[i].y != b->lines[l].pts[i].y ||
			    a->lines[l].pts[i].corr != b->lines[l].pts[i].corr)
				return 0;
	}
	for (uint32_t i = 0; i < a->npending; i++)
		if (a->pending[i] != b->pending[i])
			return 0;
	for (uint32_t i = 0; i < a->ntparams; i++)
		if (strcmp(a->tparams[i].curve, b->tparams[i].curve) ||
		    strcmp(a->tparams[i].name, b->tparams[i].name) ||
		    a->tparams[i].value != b->tparams[i].value)
			return 0;
	return 1;
}

#endif
