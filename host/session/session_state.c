/* session_state.c - the small user state of a session: copy, free, pack into undo snapshots, undo/redo. */
#include <errno.h>
#include <stdlib.h>
#include <string.h>

#include "host/session/session.h"
#include "host/session/undo.h"

#define SESSION_PACK_MAGIC 0x32545353u	/* "SST2": with the fit stages */

void session_state_free(struct session_state *st)
{
	if (!st)
		return;
	for (uint32_t i = 0; i < st->nlines; i++)
		free(st->lines[i].pts);
	free(st->lines);
	free(st->corr);
	free(st->pending);
	free(st->tparams);
	memset(st, 0, sizeof(*st));
}

static void *session_dup(const void *p, size_t n)
{
	void *d;

	if (!n)
		return NULL;
	d = malloc(n);
	if (d)
		memcpy(d, p, n);
	return d;
}

int session_state_copy(struct session_state *dst, const struct session_state *src)
{
	struct session_state t = *src;

	t.corr = session_dup(src->corr, src->ncorr * sizeof(*src->corr));
	t.pending = session_dup(src->pending, src->npending * sizeof(*src->pending));
	t.tparams = session_dup(src->tparams, src->ntparams * sizeof(*src->tparams));
	t.lines = src->nlines ? calloc(src->nlines, sizeof(*t.lines)) : NULL;
	if ((src->ncorr && !t.corr) || (src->npending && !t.pending) ||
	    (src->ntparams && !t.tparams) || (src->nlines && !t.lines))
		goto err;
	for (uint32_t i = 0; i < src->nlines; i++) {
		t.lines[i] = src->lines[i];
		t.lines[i].pts = session_dup(src->lines[i].pts,
					     src->lines[i].n * sizeof(struct session_point));
		if (src->lines[i].n && !t.lines[i].pts) {
			t.nlines = i;
			goto err;
		}
	}
	*dst = t;
	return 0;
err:
	if (!t.lines)
		t.nlines = 0;
	session_state_free(&t);
	return -ENOMEM;
}

struct pack_buf {
	uint8_t *p;
	size_t len, cap;
	int err;
};

static void pack_put(struct pack_buf *b, const void *d, size_t n)
{
	if (b->err || !n)
		return;
	if (b->len + n > b->cap) {
		size_t cap = b->cap ? b->cap : 256;
		while (cap < b->len + n)
			cap *= 2;
		void *p = realloc(b->p, cap);
		if (!p) {
			b->err = 1;
			return;
		}
		b->p = p;
		b->cap = cap;
	}
	memcpy(b->p + b->len, d, n);
	b->len += n;
}

static void pack_u32(struct pack_buf *b, uint32_t v)
{
	pack_put(b, &v, sizeof(v));
}

int session_state_pack(const struct session_state *st, void **blob, size_t *len)
{
	struct pack_buf b = { 0 };

	pack_u32(&b, SESSION_PACK_MAGIC);
	pack_u32(&b, st->next_id);
	pack_u32(&b, (uint32_t)st->assoc);
	pack_put(&b, &st->stages, sizeof(st->stages));
	pack_u32(&b, st->ncorr);
	pack_put(&b, st->corr, st->ncorr * sizeof(*st->corr));
	pack_u32(&b, st->npending);
	pack_put(&b, st->pending, st->npending * sizeof(*st->pending));
	pack_u32(&b, st->ntparams);
	pack_put(&b, st->tparams, st->ntparams * sizeof(*st->tparams));
	pack_u32(&b, st->nlines);
	for (uint32_t i = 0; i < st->nlines; i++) {
		pack_u32(&b, st->lines[i].n);
		pack_u32(&b, (uint32_t)st->lines[i].finished);
		pack_put(&b, st->lines[i].pts, st->lines[i].n * sizeof(struct session_point));
	}
	if (b.err) {
		free(b.p);
		return -ENOMEM;
	}
	*blob = b.p;
	*len = b.len;
	return 0;
}

struct unpack_buf {
	const uint8_t *p;
	size_t len, off;
};

static int unpack_get(struct unpack_buf *b, void *d, size_t n)
{
	if (n > b->len - b->off)
		return -EINVAL;
	if (n)
		memcpy(d, b->p + b->off, n);
	b->off += n;
	return 0;
}

/* Reads a count and allocates count * size bytes of array (bounded). */
static int unpack_array(struct unpack_buf *b, uint32_t *n, void **arr, size_t size,
			uint32_t max)
{
	if (unpack_get(b, n, sizeof(*n)) || *n > max)
		return -EINVAL;
	*arr = NULL;
	if (!*n)
		return 0;
	*arr = malloc(*n * size);
	if (!*arr)
		return -ENOMEM;
	return unpack_get(b, *arr, *n * size);
}

int session_state_unpack(struct session_state *out, const void *blob, size_t len)
{
	struct unpack_buf b = { blob, len, 0 };
	struct session_state st = { 0 };
	uint32_t magic = 0, assoc = 0;
	int rc;

	if (unpack_get(&b, &magic, 4) || magic != SESSION_PACK_MAGIC ||
	    unpack_get(&b, &st.next_id, 4) || unpack_get(&b, &assoc, 4) ||
	    unpack_get(&b, &st.stages, sizeof(st.stages)))
		return -EINVAL;
	st.assoc = assoc ? SESSION_ASSOC_SIDES : SESSION_ASSOC_PAIRWISE;
	rc = unpack_array(&b, &st.ncorr, (void **)&st.corr, sizeof(*st.corr), SESSION_MAX_CORR);
	if (!rc)
		rc = unpack_array(&b, &st.npending, (void **)&st.pending, sizeof(*st.pending),
				  SESSION_MAX_CORR);
	if (!rc)
		rc = unpack_array(&b, &st.ntparams, (void **)&st.tparams, sizeof(*st.tparams),
				  SESSION_MAX_TPARAMS);
	if (!rc && (unpack_get(&b, &st.nlines, 4) || st.nlines > SESSION_MAX_LINES))
		rc = -EINVAL;
	if (!rc && st.nlines) {
		st.lines = calloc(st.nlines, sizeof(*st.lines));
		if (!st.lines)
			rc = -ENOMEM;
	}
	for (uint32_t i = 0; !rc && i < st.nlines; i++) {
		uint32_t fin = 0;
		struct session_line *l = &st.lines[i];
		if (unpack_get(&b, &l->n, 4) || l->n > SESSION_MAX_LINE_PTS ||
		    unpack_get(&b, &fin, 4)) {
			rc = -EINVAL;
			break;
		}
		l->finished = fin != 0;
		if (!l->n)
			continue;
		l->pts = malloc(l->n * sizeof(*l->pts));
		rc = l->pts ? unpack_get(&b, l->pts, l->n * sizeof(*l->pts)) : -ENOMEM;
	}
	if (rc) {
		if (!st.lines)
			st.nlines = 0;
		session_state_free(&st);
		return rc;
	}
	session_state_free(out);
	*out = st;
	return 0;
}

static int session_step(struct session *s, int redo, const char **label)
{
	void *cur = NULL, *prev = NULL;
	size_t curlen = 0, prevlen = 0;
	int rc;

	if (!(redo ? undo_redo_count(s->undo) : undo_count(s->undo)))
		return -ENOENT;
	rc = session_state_pack(&s->st, &cur, &curlen);
	if (rc)
		return rc;
	rc = redo ? undo_redo(s->undo, cur, curlen, &prev, &prevlen, label)
		  : undo_undo(s->undo, cur, curlen, &prev, &prevlen, label);
	free(cur);
	if (rc)
		return rc;
	rc = session_state_unpack(&s->st, prev, prevlen);
	free(prev);
	s->result.valid = 0;
	return rc;
}

int session_undo(struct session *s, const char **label)
{
	return session_step(s, 0, label);
}

int session_redo(struct session *s, const char **label)
{
	return session_step(s, 1, label);
}
