/* session_ops.c - the user operations on a session's correspondences, lines, picks and template parameters. */
#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "common/log.h"
#include "host/session/session.h"
#include "host/fit/template.h"
#include "host/session/undo.h"

/* An operation: the state before it is packed first; on success that
 * snapshot becomes an undo step, on failure it is restored. */
struct session_op {
	void *blob;
	size_t len;
};

static int op_begin(struct session *s, struct session_op *op, struct errbuf *eb)
{
	int rc = session_state_pack(&s->st, &op->blob, &op->len);

	return rc ? errbuf_set(eb, rc, "out of memory for the undo snapshot") : 0;
}

static int op_commit(struct session *s, struct session_op *op, const char *label)
{
	if (undo_push(s->undo, label, op->blob, op->len))
		log_warn("session: %s cannot be undone (undo history full)", label);
	free(op->blob);
	op->blob = NULL;
	s->result.valid = 0;
	return 0;
}

static int op_fail(struct session *s, struct session_op *op, int rc)
{
	if (session_state_unpack(&s->st, op->blob, op->len))
		log_error("session: cannot restore the state after a failed operation");
	free(op->blob);
	op->blob = NULL;
	return rc;
}

static int check_vertex(const struct session *s, uint32_t v, struct errbuf *eb)
{
	if (!s->model.nverts)
		return errbuf_set(eb, -EINVAL, "no model loaded");
	if (v >= s->model.nverts)
		return errbuf_set(eb, -EINVAL, "vertex %u out of range (model has %u vertices)",
				  v, s->model.nverts);
	return 0;
}

static int check_point(const struct session *s, double x, double y, struct errbuf *eb)
{
	if (!isfinite(x) || !isfinite(y))
		return errbuf_set(eb, -EINVAL, "texture point (%g, %g) is not a finite number", x, y);
	if (s->texture.pixels &&
	    (x < 0 || y < 0 || x > s->texture.width || y > s->texture.height))
		return errbuf_set(eb, -EINVAL, "texture point (%.1f, %.1f) outside the %dx%d texture",
				  x, y, s->texture.width, s->texture.height);
	return 0;
}

int session_corr_find(const struct session *s, uint32_t id)
{
	for (uint32_t i = 0; i < s->st.ncorr; i++)
		if (s->st.corr[i].id == id)
			return (int)i;
	return -1;
}

/* Appends a correspondence (no checks beyond capacity). */
static int corr_append(struct session *s, uint32_t vertex, double x, double y, uint32_t *id,
		       struct errbuf *eb)
{
	struct session_state *st = &s->st;
	struct session_corr *c;

	if (st->ncorr >= SESSION_MAX_CORR)
		return errbuf_set(eb, -ENOSPC, "too many correspondences (at most %d)",
				  SESSION_MAX_CORR);
	c = realloc(st->corr, (st->ncorr + 1) * sizeof(*c));
	if (!c)
		return errbuf_set(eb, -ENOMEM, "out of memory");
	st->corr = c;
	c = &st->corr[st->ncorr++];
	c->id = ++st->next_id;
	c->vertex = vertex;
	c->x = x;
	c->y = y;
	if (id)
		*id = c->id;
	return 0;
}

static void line_remove_point(struct session_state *st, uint32_t l, uint32_t i)
{
	struct session_line *ln = &st->lines[l];

	memmove(&ln->pts[i], &ln->pts[i + 1], (ln->n - i - 1) * sizeof(*ln->pts));
	if (--ln->n == 0) {
		free(ln->pts);
		memmove(&st->lines[l], &st->lines[l + 1], (st->nlines - l - 1) * sizeof(*ln));
		st->nlines--;
	}
}

static void corr_remove(struct session_state *st, uint32_t id)
{
	for (uint32_t i = 0; i < st->ncorr; i++)
		if (st->corr[i].id == id) {
			memmove(&st->corr[i], &st->corr[i + 1],
				(st->ncorr - i - 1) * sizeof(*st->corr));
			st->ncorr--;
			break;
		}
	for (uint32_t l = 0; l < st->nlines; l++)
		for (uint32_t i = 0; i < st->lines[l].n; i++)
			if (st->lines[l].pts[i].corr == id) {
				line_remove_point(st, l, i);
				return;
			}
}

/* The first line point without a correspondence, in line order. */
static struct session_point *first_unpaired(struct session_state *st, uint32_t *count)
{
	struct session_point *first = NULL;

	*count = 0;
	for (uint32_t l = 0; l < st->nlines; l++)
		for (uint32_t i = 0; i < st->lines[l].n; i++)
			if (!st->lines[l].pts[i].corr) {
				if (!first)
					first = &st->lines[l].pts[i];
				(*count)++;
			}
	return first;
}

/* Pairs pending picks with unpaired line points, oldest first. */
static int pair_pending(struct session *s, struct errbuf *eb)
{
	struct session_state *st = &s->st;
	uint32_t nfree;
	struct session_point *p;

	while (st->npending && (p = first_unpaired(st, &nfree))) {
		uint32_t id;
		/* corr_append reallocs st->corr, not the lines: p stays valid */
		int rc = corr_append(s, st->pending[0], p->x, p->y, &id, eb);
		if (rc)
			return rc;
		p->corr = id;
		memmove(&st->pending[0], &st->pending[1], (st->npending - 1) * sizeof(uint32_t));
		st->npending--;
	}
	return 0;
}

int session_corr_add(struct session *s, uint32_t vertex, double x, double y, uint32_t *id,
		     struct errbuf *eb)
{
	struct session_op op;
	int rc = check_vertex(s, vertex, eb);

	if (!rc)
		rc = check_point(s, x, y, eb);
	if (rc || (rc = op_begin(s, &op, eb)))
		return rc;
	rc = corr_append(s, vertex, x, y, id, eb);
	return rc ? op_fail(s, &op, rc) : op_commit(s, &op, "add correspondence");
}

int session_corr_add_many(struct session *s, const struct session_corr *c, uint32_t n,
			  uint32_t *ids, struct errbuf *eb)
{
	struct session_op op;
	int rc = 0;

	if (!n)
		return errbuf_set(eb, -EINVAL, "no correspondence to add");
	for (uint32_t i = 0; i < n && !rc; i++)
		if ((rc = check_vertex(s, c[i].vertex, eb)) == 0)
			rc = check_point(s, c[i].x, c[i].y, eb);
	if (rc || (rc = op_begin(s, &op, eb)))
		return rc;
	for (uint32_t i = 0; i < n && !rc; i++)
		rc = corr_append(s, c[i].vertex, c[i].x, c[i].y, ids ? &ids[i] : NULL, eb);
	return rc ? op_fail(s, &op, rc) : op_commit(s, &op, n == 1 ? "add correspondence"
						     : "add correspondences");
}

int session_corr_move(struct session *s, uint32_t id, double x, double y, struct errbuf *eb)
{
	struct session_op op;
	int i = session_corr_find(s, id), rc;

	if (i < 0)
		return errbuf_set(eb, -ENOENT, "no correspondence %u", id);
	rc = check_point(s, x, y, eb);
	if (rc || (rc = op_begin(s, &op, eb)))
		return rc;
	s->st.corr[i].x = x;
	s->st.corr[i].y = y;
	for (uint32_t l = 0; l < s->st.nlines; l++)
		for (uint32_t k = 0; k < s->st.lines[l].n; k++)
			if (s->st.lines[l].pts[k].corr == id) {
				s->st.lines[l].pts[k].x = x;
				s->st.lines[l].pts[k].y = y;
			}
	return op_commit(s, &op, "move correspondence");
}

int session_corr_set_vertex(struct session *s, uint32_t id, uint32_t vertex,
			    struct errbuf *eb)
{
	struct session_op op;
	int i = session_corr_find(s, id), rc;

	if (i < 0)
		return errbuf_set(eb, -ENOENT, "no correspondence %u", id);
	rc = check_vertex(s, vertex, eb);
	if (rc || (rc = op_begin(s, &op, eb)))
		return rc;
	s->st.corr[i].vertex = vertex;
	return op_commit(s, &op, "change correspondence vertex");
}

int session_corr_delete(struct session *s, uint32_t id, struct errbuf *eb)
{
	struct session_op op;
	int rc;

	if (session_corr_find(s, id) < 0)
		return errbuf_set(eb, -ENOENT, "no correspondence %u", id);
	if ((rc = op_begin(s, &op, eb)))
		return rc;
	corr_remove(&s->st, id);
	return op_commit(s, &op, "delete correspondence");
}

int session_corr_set_all(struct session *s, const struct session_corr *c, uint32_t n,
			 struct errbuf *eb)
{
	struct session_op op;
	int rc;

	if (n > SESSION_MAX_CORR)
		return errbuf_set(eb, -EINVAL, "too many correspondences (%u > %d)", n,
				  SESSION_MAX_CORR);
	for (uint32_t i = 0; i < n; i++) {
		rc = check_vertex(s, c[i].vertex, eb);
		if (!rc)
			rc = check_point(s, c[i].x, c[i].y, eb);
		if (rc)
			return rc;
	}
	if ((rc = op_begin(s, &op, eb)))
		return rc;
	for (uint32_t l = 0; l < s->st.nlines; l++)
		free(s->st.lines[l].pts);
	free(s->st.lines);
	s->st.lines = NULL;
	s->st.nlines = 0;
	s->st.ncorr = 0;
	s->st.npending = 0;
	for (uint32_t i = 0; i < n; i++)
		if ((rc = corr_append(s, c[i].vertex, c[i].x, c[i].y, NULL, eb)))
			return op_fail(s, &op, rc);
	return op_commit(s, &op, "set correspondences");
}

/* Adds a point to the open line; finish: and ends it. */
static int line_add(struct session *s, double x, double y, int finish, uint32_t *line,
		    uint32_t *index, struct errbuf *eb)
{
	struct session_state *st = &s->st;
	struct session_op op;
	struct session_line *ln;
	struct session_point *p;
	int rc = check_point(s, x, y, eb);

	if (rc)
		return rc;
	if (!st->nlines || st->lines[st->nlines - 1].finished) {
		if (st->nlines >= SESSION_MAX_LINES)
			return errbuf_set(eb, -ENOSPC, "too many lines (at most %d)",
					  SESSION_MAX_LINES);
	} else if (st->lines[st->nlines - 1].n >= SESSION_MAX_LINE_PTS) {
		return errbuf_set(eb, -ENOSPC, "line too long (at most %d points)",
				  SESSION_MAX_LINE_PTS);
	}
	if ((rc = op_begin(s, &op, eb)))
		return rc;
	if (!st->nlines || st->lines[st->nlines - 1].finished) {
		ln = realloc(st->lines, (st->nlines + 1) * sizeof(*ln));
		if (!ln)
			return op_fail(s, &op, errbuf_set(eb, -ENOMEM, "out of memory"));
		st->lines = ln;
		memset(&st->lines[st->nlines++], 0, sizeof(*ln));
	}
	ln = &st->lines[st->nlines - 1];
	p = realloc(ln->pts, (ln->n + 1) * sizeof(*p));
	if (!p)
		return op_fail(s, &op, errbuf_set(eb, -ENOMEM, "out of memory"));
	ln->pts = p;
	ln->pts[ln->n] = (struct session_point){ x, y, SESSION_NO_CORR };
	if (line)
		*line = st->nlines - 1;
	if (index)
		*index = ln->n;
	ln->n++;
	ln->finished = finish;
	if (st->assoc == SESSION_ASSOC_PAIRWISE && (rc = pair_pending(s, eb)))
		return op_fail(s, &op, rc);
	return op_commit(s, &op, finish ? "finish line" : "add line point");
}

int session_line_add_point(struct session *s, double x, double y, uint32_t *line,
			   uint32_t *index, struct errbuf *eb)
{
	return line_add(s, x, y, 0, line, index, eb);
}

int session_line_finish(struct session *s, double x, double y, struct errbuf *eb)
{
	return line_add(s, x, y, 1, NULL, NULL, eb);
}



static int check_line_point(const struct session *s, uint32_t line, uint32_t index,
			    struct errbuf *eb)
{
	if (line >= s->st.nlines)
		return errbuf_set(eb, -ENOENT, "no line %u (there are %u)", line, s->st.nlines);
	if (index >= s->st.lines[line].n)
		return errbuf_set(eb, -ENOENT, "line %u has no point %u (it has %u)", line, index,
				  s->st.lines[line].n);
	return 0;
}

int session_line_move_point(struct session *s, uint32_t line, uint32_t index, double x,
			    double y, struct errbuf *eb)
{
	struct session_op op;
	struct session_point *p;
	int rc = check_line_point(s, line, index, eb);

	if (!rc)
		rc = check_point(s, x, y, eb);
	if (rc || (rc = op_begin(s, &op, eb)))
		return rc;
	p = &s->st.lines[line].pts[index];
	p->x = x;
	p->y = y;
	if (p->corr) {
		int i = session_corr_find(s, p->corr);
		if (i >= 0) {
			s->st.corr[i].x = x;
			s->st.corr[i].y = y;
		}
	}
	return op_commit(s, &op, "move line point");
}

int session_line_delete_point(struct session *s, uint32_t line, uint32_t index,
			      struct errbuf *eb)
{
	struct session_op op;
	uint32_t id;
	int rc = check_line_point(s, line, index, eb);

	if (rc || (rc = op_begin(s, &op, eb)))
		return rc;
	id = s->st.lines[line].pts[index].corr;
	if (id)
		corr_remove(&s->st, id);	/* removes the point too */
	else
		line_remove_point(&s->st, line, index);
	return op_commit(s, &op, "delete line point");
}

int session_pick_vertex(struct session *s, uint32_t vertex, struct errbuf *eb)
{
	struct session_state *st = &s->st;
	struct session_op op;
	uint32_t *p;
	int rc = check_vertex(s, vertex, eb);

	if (rc)
		return rc;
	if (st->npending >= SESSION_MAX_CORR)
		return errbuf_set(eb, -ENOSPC, "too many pending picks");
	if ((rc = op_begin(s, &op, eb)))
		return rc;
	p = realloc(st->pending, (st->npending + 1) * sizeof(*p));
	if (!p)
		return op_fail(s, &op, errbuf_set(eb, -ENOMEM, "out of memory"));
	st->pending = p;
	st->pending[st->npending++] = vertex;
	if (st->assoc == SESSION_ASSOC_PAIRWISE && (rc = pair_pending(s, eb)))
		return op_fail(s, &op, rc);
	return op_commit(s, &op, "pick vertex");
}

int session_pick_undo_last(struct session *s, struct errbuf *eb)
{
	struct session_op op;
	int rc;

	if (!s->st.npending)
		return errbuf_set(eb, -ENOENT, "no pending pick");
	if ((rc = op_begin(s, &op, eb)))
		return rc;
	s->st.npending--;
	return op_commit(s, &op, "drop pick");
}

int session_set_assoc_mode(struct session *s, enum session_assoc mode, struct errbuf *eb)
{
	struct session_op op;
	int rc;

	if (mode != SESSION_ASSOC_PAIRWISE && mode != SESSION_ASSOC_SIDES)
		return errbuf_set(eb, -EINVAL, "unknown association mode %d", (int)mode);
	if ((rc = op_begin(s, &op, eb)))
		return rc;
	s->st.assoc = mode;
	if (mode == SESSION_ASSOC_PAIRWISE && (rc = pair_pending(s, eb)))
		return op_fail(s, &op, rc);
	return op_commit(s, &op, "association mode");
}

int session_associate(struct session *s, struct errbuf *eb)
{
	struct session_op op;
	uint32_t nfree;
	int rc;

	first_unpaired(&s->st, &nfree);
	if (!s->st.npending && !nfree)
		return errbuf_set(eb, -EINVAL, "nothing to associate: no model picks and no "
				  "unpaired texture points");
	if (s->st.npending != nfree)
		return errbuf_set(eb, -EINVAL, "cannot associate %u model point(s) with %u "
				  "texture point(s): the counts must match", s->st.npending, nfree);
	if ((rc = op_begin(s, &op, eb)))
		return rc;
	rc = pair_pending(s, eb);
	return rc ? op_fail(s, &op, rc) : op_commit(s, &op, "associate");
}

static int check_name(const char *what, const char *v, struct errbuf *eb)
{
	size_t n = v ? strlen(v) : 0;

	if (!n || n >= SESSION_NAME_MAX)
		return errbuf_set(eb, -EINVAL, "template %s must have 1 to %d characters", what,
				  SESSION_NAME_MAX - 1);
	for (size_t i = 0; i < n; i++)
		if (!(islower((unsigned char)v[i]) || isdigit((unsigned char)v[i]) || v[i] == '_'))
			return errbuf_set(eb, -EINVAL, "template %s \"%s\": only a-z, 0-9 and _",
					  what, v);
	return 0;
}

static const char *const scale_names[SESSION_SCALE_AXES] = { "width", "height", "depth" };

const char *session_scale_name(int axis)
{
	return axis >= 0 && axis < SESSION_SCALE_AXES ? scale_names[axis] : NULL;
}

double session_scale(const struct session *s, int axis)
{
	const char *n = session_scale_name(axis);

	for (uint32_t i = 0; n && i < s->st.ntparams; i++)
		if (!strcmp(s->st.tparams[i].curve, SESSION_SCALE_TARGET) &&
		    !strcmp(s->st.tparams[i].name, n))
			return s->st.tparams[i].value;
	return 1;
}

int session_param_check(const struct session *s, const char *target, const char *name,
			double value, struct errbuf *eb)
{
	int axis;

	if (strcmp(target, SESSION_SCALE_TARGET))
		return template_param_check(target, name, value, s->has_annot ? &s->annot : NULL,
					    eb);
	for (axis = 0; axis < SESSION_SCALE_AXES && strcmp(name, scale_names[axis]); axis++)
		;
	if (axis == SESSION_SCALE_AXES)
		return errbuf_set(eb, -EINVAL, "the model's scale has no parameter '%s' (its "
				  "parameters: width, height, depth in [%g, %g])", name,
				  SESSION_SCALE_MIN, SESSION_SCALE_MAX);
	if (!isfinite(value) || value < SESSION_SCALE_MIN || value > SESSION_SCALE_MAX)
		return errbuf_set(eb, -EINVAL, "model scale %s: %.9g is outside the allowed range "
				  "[%g, %g]", name, value, SESSION_SCALE_MIN, SESSION_SCALE_MAX);
	return 0;
}

int session_set_tparam(struct session *s, const char *curve, const char *name,
		       double value, struct errbuf *eb)
{
	int scale;
	struct session_state *st = &s->st;
	struct session_op op;
	int rc = check_name("curve", curve, eb), at = -1;

	if (!rc)
		rc = check_name("parameter", name, eb);
	if (rc)
		return rc;
	scale = !strcmp(curve, SESSION_SCALE_TARGET);
	/* NaN removes an override; any other value is checked against the
	 * templates (the model's, once loaded) and their documented ranges. */
	if (!isnan(value) && (rc = session_param_check(s, curve, name, value, eb)))
		return rc;
	for (uint32_t i = 0; i < st->ntparams; i++)
		if (!strcmp(st->tparams[i].curve, curve) && !strcmp(st->tparams[i].name, name))
			at = (int)i;
	if (isnan(value) && at < 0)
		return errbuf_set(eb, -ENOENT, "template %s.%s is not set", curve, name);
	if (at < 0 && st->ntparams >= SESSION_MAX_TPARAMS)
		return errbuf_set(eb, -ENOSPC, "too many template parameters");
	if ((rc = op_begin(s, &op, eb)))
		return rc;
	if (isnan(value)) {
		memmove(&st->tparams[at], &st->tparams[at + 1],
			(st->ntparams - at - 1) * sizeof(*st->tparams));
		st->ntparams--;
		return op_commit(s, &op, scale ? "reset model scale" : "reset template parameter");
	}
	if (at < 0) {
		struct session_tparam *t = realloc(st->tparams, (st->ntparams + 1) * sizeof(*t));
		if (!t)
			return op_fail(s, &op, errbuf_set(eb, -ENOMEM, "out of memory"));
		st->tparams = t;
		at = (int)st->ntparams++;
		snprintf(t[at].curve, sizeof(t[at].curve), "%s", curve);
		snprintf(t[at].name, sizeof(t[at].name), "%s", name);
	}
	st->tparams[at].value = value;
	return op_commit(s, &op, scale ? "set model scale" : "set template parameter");
}

int session_reset_tparams(struct session *s, struct errbuf *eb)
{
	struct session_op op;
	int rc;

	if (!s->st.ntparams)
		return errbuf_set(eb, -ENOENT, "no parameter is overridden");
	if ((rc = op_begin(s, &op, eb)))
		return rc;
	free(s->st.tparams);
	s->st.tparams = NULL;
	s->st.ntparams = 0;
	return op_commit(s, &op, "reset parameters");
}

/* Fit stages ------------------------------------------------------------- */

static const char *const stage_names[SESSION_STAGES] = { "place", "shape", "deform", "templates" };

const char *session_stage_name(enum session_stage st)
{
	return (unsigned)st < SESSION_STAGES ? stage_names[st] : NULL;
}

int session_stages_parse(const char *list, uint32_t *mask, struct errbuf *eb)
{
	const char *p = list;

	*mask = 0;
	while (p && *p) {
		size_t n = strcspn(p, ",");
		int found = 0;
		if (n == 3 && !strncmp(p, "all", 3)) {
			*mask = SESSION_STAGES_ALL;
			found = 1;
		}
		for (int i = 0; !found && i < SESSION_STAGES; i++)
			if (strlen(stage_names[i]) == n && !strncmp(p, stage_names[i], n)) {
				*mask |= 1u << i;
				found = 1;
			}
		if (!found)
			return errbuf_set(eb, -EINVAL, "unknown fit stage \"%.*s\" (stages: place, "
					  "shape, deform, templates, all)", (int)n, p);
		p += n;
		if (*p == ',')
			p++;
	}
	if (!*mask)
		return errbuf_set(eb, -EINVAL, "no fit stage named (stages: place, shape, deform, "
				  "templates, all)");
	return 0;
}

int session_set_stages(struct session *s, uint32_t mask, double huber_mm, struct errbuf *eb)
{
	struct session_op op;
	int rc;

	if (!mask || (mask & ~SESSION_STAGES_ALL))
		return errbuf_set(eb, -EINVAL, "fit stages: mask 0x%x names no stage or an unknown one",
				  mask);
	if (!isfinite(huber_mm) || (huber_mm != 0 && (huber_mm < 0.1 || huber_mm > 50)))
		return errbuf_set(eb, -EINVAL, "fit stages: Huber threshold %g mm outside 0.1..50",
				  huber_mm);
	if ((rc = op_begin(s, &op, eb)))
		return rc;
	s->st.stages.mask = mask;
	s->st.stages.huber_mm = huber_mm;
	return op_commit(s, &op, "fit stages");
}
