/* undo.c - bounded undo/redo stacks of state snapshots. */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "host/session/undo.h"

struct undo_step {
	char label[UNDO_LABEL_MAX];
	void *blob;
	size_t len;
};

/* Each stack is an array with the newest step last. */
struct undo_stack {
	struct undo_step *v;
	uint32_t n, cap;
};

struct undo {
	struct undo_stack back, fwd;
	uint32_t max_steps;
	size_t max_bytes, bytes;
	char last_label[UNDO_LABEL_MAX];
};

struct undo *undo_new(uint32_t max_steps, size_t max_bytes)
{
	struct undo *u = calloc(1, sizeof(*u));

	if (!u) {
		errno = ENOMEM;
		return NULL;
	}
	u->max_steps = max_steps ? max_steps : UNDO_DEFAULT_STEPS;
	u->max_bytes = max_bytes ? max_bytes : UNDO_DEFAULT_BYTES;
	return u;
}

static void undo_stack_clear(struct undo *u, struct undo_stack *s)
{
	for (uint32_t i = 0; i < s->n; i++) {
		u->bytes -= s->v[i].len;
		free(s->v[i].blob);
	}
	s->n = 0;
}

void undo_clear(struct undo *u)
{
	undo_stack_clear(u, &u->back);
	undo_stack_clear(u, &u->fwd);
}

void undo_free(struct undo *u)
{
	if (!u)
		return;
	undo_clear(u);
	free(u->back.v);
	free(u->fwd.v);
	free(u);
}

/* Drops the oldest undo steps until the limits hold. */
static void undo_trim(struct undo *u)
{
	while (u->back.n && (u->back.n > u->max_steps || u->bytes > u->max_bytes)) {
		u->bytes -= u->back.v[0].len;
		free(u->back.v[0].blob);
		memmove(&u->back.v[0], &u->back.v[1], (u->back.n - 1) * sizeof(u->back.v[0]));
		u->back.n--;
	}
}

/* Appends a copy of blob to s. */
static int undo_stack_push(struct undo *u, struct undo_stack *s, const char *label,
			   const void *blob, size_t len)
{
	struct undo_step *st;

	if (len > u->max_bytes)
		return -E2BIG;
	if (s->n == s->cap) {
		uint32_t cap = s->cap ? 2 * s->cap : 16;
		void *v = realloc(s->v, cap * sizeof(*s->v));
		if (!v)
			return -ENOMEM;
		s->v = v;
		s->cap = cap;
	}
	st = &s->v[s->n];
	st->blob = malloc(len ? len : 1);
	if (!st->blob)
		return -ENOMEM;
	if (len)
		memcpy(st->blob, blob, len);
	st->len = len;
	snprintf(st->label, sizeof(st->label), "%s", label ? label : "");
	s->n++;
	u->bytes += len;
	return 0;
}

int undo_push(struct undo *u, const char *label, const void *blob, size_t len)
{
	int rc;

	undo_stack_clear(u, &u->fwd);
	rc = undo_stack_push(u, &u->back, label, blob, len);
	if (!rc)
		undo_trim(u);
	return rc;
}

/* Pops from `from`, pushes cur (with the popped label) onto `to`. */
static int undo_move(struct undo *u, struct undo_stack *from, struct undo_stack *to,
		     const void *cur, size_t curlen, void **blob, size_t *len,
		     const char **label)
{
	struct undo_step st;
	int rc;

	if (!from->n)
		return -ENOENT;
	st = from->v[from->n - 1];
	rc = undo_stack_push(u, to, st.label, cur, curlen);
	if (rc)
		return rc;
	from->n--;
	u->bytes -= st.len;
	*blob = st.blob;
	*len = st.len;
	snprintf(u->last_label, sizeof(u->last_label), "%s", st.label);
	if (label)
		*label = u->last_label;
	return 0;
}

int undo_undo(struct undo *u, const void *cur, size_t curlen, void **blob,
	      size_t *len, const char **label)
{
	return undo_move(u, &u->back, &u->fwd, cur, curlen, blob, len, label);
}

int undo_redo(struct undo *u, const void *cur, size_t curlen, void **blob,
	      size_t *len, const char **label)
{
	int rc = undo_move(u, &u->fwd, &u->back, cur, curlen, blob, len, label);

	if (!rc)
		undo_trim(u);
	return rc;
}

uint32_t undo_count(const struct undo *u)
{
	return u->back.n;
}

uint32_t undo_redo_count(const struct undo *u)
{
	return u->fwd.n;
}

const char *undo_peek(const struct undo *u)
{
	return u->back.n ? u->back.v[u->back.n - 1].label : NULL;
}

const char *undo_peek_redo(const struct undo *u)
{
	return u->fwd.n ? u->fwd.v[u->fwd.n - 1].label : NULL;
}
