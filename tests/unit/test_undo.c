/* test_undo.c - the undo history itself, and undo/redo of every session operation. */
#include <errno.h>
#include <math.h>
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cmocka.h>

#include "host/session/undo.h"
#include "session_fixture.h"

static void test_history(void **state)
{
	struct undo *u = undo_new(3, 1000);
	void *b;
	size_t len;
	const char *label;
	char cur[8] = "now";

	(void)state;
	assert_non_null(u);
	assert_int_equal(undo_undo(u, cur, 4, &b, &len, &label), -ENOENT);
	for (int i = 0; i < 5; i++) {
		char blob[8], name[8];
		snprintf(blob, sizeof(blob), "s%d", i);
		snprintf(name, sizeof(name), "op%d", i);
		assert_int_equal(undo_push(u, name, blob, strlen(blob) + 1), 0);
	}
	printf("checked: 5 pushes with a limit of 3 keep %u steps, newest \"%s\"\n",
	       undo_count(u), undo_peek(u));
	assert_int_equal(undo_count(u), 3);
	assert_string_equal(undo_peek(u), "op4");
	assert_int_equal(undo_undo(u, cur, 4, &b, &len, &label), 0);
	assert_string_equal(b, "s4");
	assert_string_equal(label, "op4");
	free(b);
	assert_int_equal(undo_redo_count(u), 1);
	assert_int_equal(undo_redo(u, "s4", 3, &b, &len, &label), 0);
	assert_string_equal(b, "now");
	free(b);
	assert_int_equal(undo_undo(u, cur, 4, &b, &len, &label), 0);
	free(b);
	assert_int_equal(undo_push(u, "new", "x", 2), 0);
	printf("checked: a new operation after undo clears redo (%u left)\n", undo_redo_count(u));
	assert_int_equal(undo_redo_count(u), 0);
	assert_int_equal(undo_push(u, "big", cur, 5000), -E2BIG);
	printf("checked: a snapshot over the byte limit is refused (-E2BIG)\n");
	undo_free(u);
}

/* One operation of the session, applied to s. */
typedef int (*op_fn)(struct session *s, struct errbuf *eb);

static int op_corr_add(struct session *s, struct errbuf *eb)
{
	return session_corr_add(s, 9, 33, 44, NULL, eb);
}
static int op_corr_move(struct session *s, struct errbuf *eb)
{
	return session_corr_move(s, s->st.corr[0].id, 77, 66, eb);
}
static int op_corr_vertex(struct session *s, struct errbuf *eb)
{
	return session_corr_set_vertex(s, s->st.corr[0].id, 100, eb);
}
static int op_corr_delete(struct session *s, struct errbuf *eb)
{
	return session_corr_delete(s, s->st.corr[0].id, eb);
}
static int op_corr_set_all(struct session *s, struct errbuf *eb)
{
	struct session_corr c[3] = { { 0, 1, 1, 1 }, { 0, 2, 50, 1 }, { 0, 3, 1, 50 } };
	return session_corr_set_all(s, c, 3, eb);
}
static int op_line_add(struct session *s, struct errbuf *eb)
{
	return session_line_add_point(s, 12, 13, NULL, NULL, eb);
}
static int op_line_finish(struct session *s, struct errbuf *eb)
{
	return session_line_finish(s, 14, 15, eb);
}
static int op_line_move(struct session *s, struct errbuf *eb)
{
	return session_line_move_point(s, 0, 0, 90, 91, eb);
}
static int op_line_delete(struct session *s, struct errbuf *eb)
{
	return session_line_delete_point(s, 0, 0, eb);
}
static int op_pick(struct session *s, struct errbuf *eb)
{
	return session_pick_vertex(s, 17, eb);
}
static int op_pick2(struct session *s, struct errbuf *eb)
{
	return session_pick_vertex(s, 18, eb);
}
static int op_pick_drop(struct session *s, struct errbuf *eb)
{
	return session_pick_undo_last(s, eb);
}
static int op_mode_sides(struct session *s, struct errbuf *eb)
{
	return session_set_assoc_mode(s, SESSION_ASSOC_SIDES, eb);
}
static int op_associate(struct session *s, struct errbuf *eb)
{
	return session_associate(s, eb);
}
static int op_tparam(struct session *s, struct errbuf *eb)
{
	return session_set_tparam(s, "mouth_lower", "h_rel", 0.2, eb);
}
static int op_tparam_reset(struct session *s, struct errbuf *eb)
{
	return session_set_tparam(s, "mouth_lower", "h_rel", NAN, eb);
}

static void test_every_operation(void **state)
{
	static const struct {
		const char *name;
		op_fn fn;
	} ops[] = {
		{ "corr_add", op_corr_add }, { "corr_move", op_corr_move },
		{ "corr_set_vertex", op_corr_vertex }, { "corr_add", op_corr_add },
		{ "corr_delete", op_corr_delete }, { "corr_set_all", op_corr_set_all },
		{ "line_add_point", op_line_add }, { "line_finish", op_line_finish },
		{ "line_move_point", op_line_move }, { "pick_vertex (pairs)", op_pick },
		{ "line_delete_point", op_line_delete }, { "set_assoc_mode", op_mode_sides },
		{ "pick_vertex", op_pick }, { "pick_undo_last", op_pick_drop },
		{ "pick_vertex", op_pick }, { "line_add_point", op_line_add },
		{ "pick_vertex", op_pick2 }, { "associate", op_associate }, { "set_tparam", op_tparam },
		{ "set_tparam reset", op_tparam_reset },
	};
	struct session *s = session_new();
	struct errbuf eb = { "" };
	int n = (int)(sizeof(ops) / sizeof(ops[0]));

	(void)state;
	assert_non_null(s);
	fix_load(s);
	for (int i = 0; i < n; i++) {
		struct session_state before = { 0 }, after = { 0 };
		const char *label = NULL;
		int rc;

		assert_int_equal(session_state_copy(&before, &s->st), 0);
		rc = ops[i].fn(s, &eb);
		if (rc)
			printf("%s: %s\n", ops[i].name, eb.msg);
		assert_int_equal(rc, 0);
		assert_false(fix_state_equal(&before, &s->st));
		assert_int_equal(session_state_copy(&after, &s->st), 0);
		assert_int_equal(session_undo(s, &label), 0);
		assert_true(fix_state_equal(&before, &s->st));
		assert_int_equal(session_redo(s, NULL), 0);
		assert_true(fix_state_equal(&after, &s->st));
		printf("checked: %-20s undo \"%s\" restores, redo repeats (corrs %u, lines %u, "
		       "pending %u)\n", ops[i].name, label, s->st.ncorr, s->st.nlines,
		       s->st.npending);
		session_state_free(&before);
		session_state_free(&after);
	}
	/* all the way back to the empty start, and forward again */
	{
		int k = 0;
		while (session_undo(s, NULL) == 0)
			k++;
		printf("checked: %d undos back to empty (corrs %u, lines %u)\n", k, s->st.ncorr,
		       s->st.nlines);
		assert_int_equal(k, n);
		assert_int_equal(s->st.ncorr + s->st.nlines + s->st.npending + s->st.ntparams, 0);
		while (session_redo(s, NULL) == 0)
			k--;
		assert_int_equal(k, 0);
	}
	/* a failed operation leaves no undo step */
	{
		uint32_t before = undo_count(s->undo);
		assert_int_not_equal(session_corr_add(s, 99999, 1, 1, NULL, &eb), 0);
		assert_int_equal(undo_count(s->undo), before);
		printf("checked: a refused operation adds no undo step (%u)\n", before);
	}
	session_free(s);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_history),
		cmocka_unit_test(test_every_operation),
	};
	return cmocka_run_group_tests(tests, NULL, NULL);
}
