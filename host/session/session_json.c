/* session_json.c - saving and loading sessions as versioned, validated JSON (cJSON). */
#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cjson/cJSON.h>

#include "common/atomic_file.h"
#include "host/session/session.h"
#include "host/fit/template.h"
#include "host/session/undo.h"

/* ---- writing ---------------------------------------------------------- */

static cJSON *num_array_f(const float *v, size_t n)
{
	cJSON *a = cJSON_CreateArray();

	for (size_t i = 0; a && i < n; i++) {
		/* %.9g keeps a float exact and the file small */
		char buf[32];
		snprintf(buf, sizeof(buf), "%.9g", v[i]);
		cJSON *x = cJSON_CreateRaw(buf);
		if (!x || !cJSON_AddItemToArray(a, x)) {
			cJSON_Delete(x);
			cJSON_Delete(a);
			return NULL;
		}
	}
	return a;
}

/* An absolute form of a relative path (inputs are found again from anywhere). */
static void abs_path(const char *p, char *out, size_t outsz)
{
	char *r;

	if (!*p || p[0] == '/' || !(r = realpath(p, NULL))) {
		snprintf(out, outsz, "%s", p);
		return;
	}
	snprintf(out, outsz, "%s", r);
	free(r);
}

static int add_path(cJSON *root, const char *key, const char *p)
{
	char buf[PATH_MAX + SESSION_PATH_MAX];

	abs_path(p, buf, sizeof(buf));
	return cJSON_AddStringToObject(root, key, buf) ? 0 : -ENOMEM;
}

static cJSON *state_to_json(const struct session_state *st)
{
	cJSON *o = cJSON_CreateObject(), *a, *x;

	if (!o)
		return NULL;
	cJSON_AddStringToObject(o, "assoc", st->assoc == SESSION_ASSOC_SIDES ? "sides" : "pairwise");
	cJSON_AddNumberToObject(o, "next_id", st->next_id);
	{
		uint32_t mask = st->stages.mask ? st->stages.mask : SESSION_STAGES_DEFAULT;
		cJSON *so = cJSON_AddObjectToObject(o, "stages"), *run;
		run = so ? cJSON_AddArrayToObject(so, "run") : NULL;
		for (int k = 0; run && k < SESSION_STAGES; k++)
			if (mask & (1u << k))
				cJSON_AddItemToArray(run, cJSON_CreateString(
					session_stage_name((enum session_stage)k)));
		if (so)
			cJSON_AddNumberToObject(so, "huber_mm", st->stages.huber_mm);
	}
	a = cJSON_AddArrayToObject(o, "correspondences");
	for (uint32_t i = 0; a && i < st->ncorr; i++) {
		x = cJSON_CreateObject();
		cJSON_AddItemToArray(a, x);
		cJSON_AddNumberToObject(x, "id", st->corr[i].id);
		cJSON_AddNumberToObject(x, "vertex", st->corr[i].vertex);
		cJSON_AddNumberToObject(x, "x", st->corr[i].x);
		cJSON_AddNumberToObject(x, "y", st->corr[i].y);
	}
	a = cJSON_AddArrayToObject(o, "lines");
	for (uint32_t l = 0; a && l < st->nlines; l++) {
		cJSON *pts;
		x = cJSON_CreateObject();
		cJSON_AddItemToArray(a, x);
		cJSON_AddBoolToObject(x, "finished", st->lines[l].finished);
		pts = cJSON_AddArrayToObject(x, "points");
		for (uint32_t i = 0; pts && i < st->lines[l].n; i++) {
			cJSON *p = cJSON_CreateObject();
			cJSON_AddItemToArray(pts, p);
			cJSON_AddNumberToObject(p, "x", st->lines[l].pts[i].x);
			cJSON_AddNumberToObject(p, "y", st->lines[l].pts[i].y);
			cJSON_AddNumberToObject(p, "corr", st->lines[l].pts[i].corr);
		}
	}
	a = cJSON_AddArrayToObject(o, "pending");
	for (uint32_t i = 0; a && i < st->npending; i++)
		cJSON_AddItemToArray(a, cJSON_CreateNumber(st->pending[i]));
	a = cJSON_AddArrayToObject(o, "templates");
	for (uint32_t i = 0; a && i < st->ntparams; i++) {
		x = cJSON_CreateObject();
		cJSON_AddItemToArray(a, x);
		cJSON_AddStringToObject(x, "curve", st->tparams[i].curve);
		cJSON_AddStringToObject(x, "param", st->tparams[i].name);
		cJSON_AddNumberToObject(x, "value", st->tparams[i].value);
	}
	return o;
}

void session_stage_to_json(cJSON *o, const struct session_stage_report *r)
{
	cJSON *g;

	cJSON_AddNumberToObject(o, "ray_median_mm", r->ray_median_mm);
	cJSON_AddNumberToObject(o, "ray_max_mm", r->ray_max_mm);
	cJSON_AddNumberToObject(o, "rms_px", r->rms_px);
	cJSON_AddNumberToObject(o, "suspect_marks", r->nsuspect);
	g = cJSON_AddObjectToObject(o, "organs_px");
	for (int k = 0; g && k < RESIDUAL_GROUPS; k++)
		if (r->organ_n[k])
			cJSON_AddNumberToObject(g, residual_group_name((enum residual_group)k),
						r->organ_rms_px[k]);
	cJSON_AddStringToObject(o, "change", r->change);
}

static cJSON *result_to_json(const struct session_result *r)
{
	cJSON *o = cJSON_CreateObject(), *a;

	if (!o)
		return NULL;
	cJSON_AddStringToObject(o, "method", r->method);
	cJSON_AddBoolToObject(o, "metric", r->metric);
	cJSON_AddNumberToObject(o, "nmapped", r->nmapped);
	if (r->proj.kind == PROJECT_CYLINDER && r->proj.width) {
		/* the fitted placement of the model in the station */
		cJSON *p = cJSON_AddObjectToObject(o, "placement");
		cJSON_AddNumberToObject(p, "yaw_deg", r->proj.yaw_deg);
		cJSON_AddNumberToObject(p, "axis_x", r->proj.axis_x);
		cJSON_AddNumberToObject(p, "axis_z", r->proj.axis_z);
		cJSON_AddNumberToObject(p, "height0_mm", r->proj.height0_mm);
	}
	{
		cJSON *pc = cJSON_AddObjectToObject(o, "patch_correction_px");
		cJSON_AddNumberToObject(pc, "mean", r->patch_mean_px);
		cJSON_AddNumberToObject(pc, "max", r->patch_max_px);
	}
	a = cJSON_AddArrayToObject(o, "stages");
	for (int k = 0; a && k < SESSION_STAGES; k++) {
		cJSON *x;
		if (!r->stage[k].ran)
			continue;
		x = cJSON_CreateObject();
		cJSON_AddItemToArray(a, x);
		cJSON_AddStringToObject(x, "name", session_stage_name((enum session_stage)k));
		session_stage_to_json(x, &r->stage[k]);
	}
	a = cJSON_AddArrayToObject(o, "residuals");
	for (uint32_t i = 0; a && i < r->nres; i++) {
		cJSON *x = cJSON_CreateObject();
		cJSON_AddItemToArray(a, x);
		cJSON_AddStringToObject(x, "name", r->res[i].name);
		cJSON_AddNumberToObject(x, "n", r->res[i].n);
		cJSON_AddNumberToObject(x, "rms_px_before", r->res[i].rms_before);
		cJSON_AddNumberToObject(x, "rms_px_after", r->res[i].rms_after);
		cJSON_AddNumberToObject(x, "max_px_after", r->res[i].max_after);
	}
	cJSON_AddNumberToObject(o, "nverts", r->mesh.nverts);
	cJSON_AddNumberToObject(o, "ntris", r->mesh.ntris);
	cJSON_AddItemToObject(o, "pos", num_array_f(r->mesh.pos, (size_t)r->mesh.nverts * 3));
	if (r->mesh.uv)
		cJSON_AddItemToObject(o, "uv", num_array_f(r->mesh.uv, (size_t)r->mesh.nverts * 2));
	if (r->mesh.corner_uv)
		cJSON_AddItemToObject(o, "corner_uv",
				      num_array_f(r->mesh.corner_uv, (size_t)r->mesh.ntris * 6));
	return o;
}

int session_to_json(const struct session *s, char **out, struct errbuf *eb)
{
	cJSON *root = cJSON_CreateObject();
	int rc = root ? 0 : -ENOMEM;

	if (!rc) {
		cJSON_AddStringToObject(root, "format", SESSION_FORMAT_NAME);
		cJSON_AddNumberToObject(root, "version", SESSION_FORMAT_VERSION);
		rc = add_path(root, "model", s->model_path);
		rc = rc ? rc : add_path(root, "annotations", s->annot_path);
		rc = rc ? rc : add_path(root, "texture", s->texture_path);
		rc = rc ? rc : add_path(root, "meta", s->meta_path);
	}
	if (!rc && !cJSON_AddItemToObject(root, "state", state_to_json(&s->st)))
		rc = -ENOMEM;
	if (!rc && s->result.valid &&
	    !cJSON_AddItemToObject(root, "result", result_to_json(&s->result)))
		rc = -ENOMEM;
	if (!rc) {
		*out = cJSON_Print(root);
		if (!*out)
			rc = -ENOMEM;
	}
	cJSON_Delete(root);
	return rc ? errbuf_set(eb, rc, "out of memory while writing the session") : 0;
}

int session_save(const struct session *s, const char *path, struct errbuf *eb)
{
	struct atomic_file *af;
	char *json = NULL;
	int rc;

	rc = session_to_json(s, &json, eb);
	if (rc)
		return rc;
	af = atomic_file_begin(path, 0644);
	if (!af) {
		rc = -errno;
		free(json);
		return errbuf_set(eb, rc, "%s: cannot create a temporary file: %s", path,
				  strerror(-rc));
	}
	/* 0644 whatever the umask, as before */
	rc = fchmod(atomic_file_fd(af), 0644) ? -errno : atomic_file_write(af, json, strlen(json));
	free(json);
	if (rc)
		atomic_file_abort(af);
	else
		rc = atomic_file_commit(af);
	if (rc)
		return errbuf_set(eb, rc, "%s: cannot write: %s", path, strerror(-rc));
	return 0;
}

/* ---- reading ---------------------------------------------------------- */

struct jctx {
	const char *name;
	struct errbuf *eb;
};

static int jerr(struct jctx *c, const char *field, const char *what)
{
	return errbuf_set(c->eb, -EINVAL, "%s: %s: %s", c->name, field, what);
}

/* A required (or optional when opt) member of a given type. */
static const cJSON *jget(struct jctx *c, const cJSON *o, const char *key, int type, int opt,
			 const char *field, int *rc)
{
	const cJSON *x = cJSON_GetObjectItemCaseSensitive(o, key);
	char f[160];

	snprintf(f, sizeof(f), "%s%s%s", field, *field ? "." : "", key);
	if (!x) {
		if (!opt)
			*rc = jerr(c, f, "missing field");
		return NULL;
	}
	if (type == cJSON_True ? !cJSON_IsBool(x) : !(x->type & type)) {
		*rc = jerr(c, f, type == cJSON_Number ? "not a number" :
			   type == cJSON_String ? "not a string" :
			   type == cJSON_Array ? "not a list" :
			   type == cJSON_Object ? "not an object" : "not true/false");
		return NULL;
	}
	return x;
}

static int jnum(struct jctx *c, const cJSON *o, const char *key, const char *field,
		double *v)
{
	int rc = 0;
	const cJSON *x = jget(c, o, key, cJSON_Number, 0, field, &rc);
	char f[160];

	if (!x)
		return rc;
	snprintf(f, sizeof(f), "%s.%s", field, key);
	if (!isfinite(x->valuedouble))
		return jerr(c, f, "not a finite number");
	*v = x->valuedouble;
	return 0;
}

static int juint(struct jctx *c, const cJSON *o, const char *key, const char *field,
		 uint32_t max, uint32_t *v)
{
	double d = 0;
	int rc = jnum(c, o, key, field, &d);
	char f[160];

	if (rc)
		return rc;
	snprintf(f, sizeof(f), "%s.%s", field, key);
	if (d < 0 || d != floor(d) || d > max)
		return errbuf_set(c->eb, -EINVAL, "%s: %s: %g is not an integer in 0..%u", c->name,
				  f, d, max);
	*v = (uint32_t)d;
	return 0;
}

static int parse_corr(struct jctx *c, const struct session *s, const cJSON *arr,
		      struct session_state *st)
{
	int n = cJSON_GetArraySize(arr), rc, i = 0;
	const cJSON *it;
	char f[64];

	if (n > SESSION_MAX_CORR)
		return jerr(c, "state.correspondences", "too many entries");
	st->corr = n ? calloc((size_t)n, sizeof(*st->corr)) : NULL;
	if (n && !st->corr)
		return -ENOMEM;
	cJSON_ArrayForEach(it, arr) {
		struct session_corr *k = &st->corr[i];
		snprintf(f, sizeof(f), "state.correspondences[%d]", i);
		if (!cJSON_IsObject(it))
			return jerr(c, f, "not an object");
		if ((rc = juint(c, it, "id", f, UINT32_MAX - 1, &k->id)) ||
		    (rc = juint(c, it, "vertex", f, UINT32_MAX - 1, &k->vertex)) ||
		    (rc = jnum(c, it, "x", f, &k->x)) || (rc = jnum(c, it, "y", f, &k->y)))
			return rc;
		if (!k->id || k->id > st->next_id)
			return errbuf_set(c->eb, -EINVAL, "%s: %s.id: %u not in 1..next_id (%u)",
					  c->name, f, k->id, st->next_id);
		if (k->vertex >= s->model.nverts)
			return errbuf_set(c->eb, -EINVAL, "%s: %s.vertex: %u out of range (model "
					  "has %u vertices)", c->name, f, k->vertex, s->model.nverts);
		for (int j = 0; j < i; j++)
			if (st->corr[j].id == k->id)
				return errbuf_set(c->eb, -EINVAL, "%s: %s.id: %u used twice", c->name,
						  f, k->id);
		st->ncorr = (uint32_t)++i;
	}
	return 0;
}

static int parse_lines(struct jctx *c, const cJSON *arr, struct session_state *st)
{
	int n = cJSON_GetArraySize(arr), rc, l = 0;
	const cJSON *it;
	char f[80];

	if (n > SESSION_MAX_LINES)
		return jerr(c, "state.lines", "too many lines");
	st->lines = n ? calloc((size_t)n, sizeof(*st->lines)) : NULL;
	if (n && !st->lines)
		return -ENOMEM;
	cJSON_ArrayForEach(it, arr) {
		struct session_line *ln = &st->lines[l];
		const cJSON *pts, *fin, *p;
		int np, i = 0;

		snprintf(f, sizeof(f), "state.lines[%d]", l);
		st->nlines = (uint32_t)++l;
		rc = 0;
		if (!cJSON_IsObject(it))
			return jerr(c, f, "not an object");
		fin = jget(c, it, "finished", cJSON_True, 0, f, &rc);
		pts = jget(c, it, "points", cJSON_Array, 0, f, &rc);
		if (rc)
			return rc;
		ln->finished = cJSON_IsTrue(fin);
		np = cJSON_GetArraySize(pts);
		if (np < 1 || np > SESSION_MAX_LINE_PTS)
			return jerr(c, f, "a line has 1 to 1024 points");
		ln->pts = calloc((size_t)np, sizeof(*ln->pts));
		if (!ln->pts)
			return -ENOMEM;
		cJSON_ArrayForEach(p, pts) {
			struct session_point *q = &ln->pts[i];
			char g[112];
			snprintf(g, sizeof(g), "%s.points[%d]", f, i);
			if (!cJSON_IsObject(p))
				return jerr(c, g, "not an object");
			if ((rc = jnum(c, p, "x", g, &q->x)) || (rc = jnum(c, p, "y", g, &q->y)) ||
			    (rc = juint(c, p, "corr", g, UINT32_MAX - 1, &q->corr)))
				return rc;
			if (q->corr) {
				uint32_t k;
				for (k = 0; k < st->ncorr && st->corr[k].id != q->corr; k++)
					;
				if (k == st->ncorr)
					return errbuf_set(c->eb, -EINVAL, "%s: %s.corr: no "
							  "correspondence %u", c->name, g, q->corr);
			}
			ln->n = (uint32_t)++i;
		}
	}
	return 0;
}

static int parse_state(struct jctx *c, const struct session *s, const cJSON *o,
		       struct session_state *st)
{
	const cJSON *assoc, *corr, *lines, *pend, *tp, *it;
	int rc = 0, i = 0;

	assoc = jget(c, o, "assoc", cJSON_String, 0, "state", &rc);
	corr = jget(c, o, "correspondences", cJSON_Array, 0, "state", &rc);
	lines = jget(c, o, "lines", cJSON_Array, 1, "state", &rc);
	pend = jget(c, o, "pending", cJSON_Array, 1, "state", &rc);
	tp = jget(c, o, "templates", cJSON_Array, 1, "state", &rc);
	if (rc || (rc = juint(c, o, "next_id", "state", UINT32_MAX - 1, &st->next_id)))
		return rc;
	if (!strcmp(assoc->valuestring, "sides"))
		st->assoc = SESSION_ASSOC_SIDES;
	else if (!strcmp(assoc->valuestring, "pairwise"))
		st->assoc = SESSION_ASSOC_PAIRWISE;
	else
		return jerr(c, "state.assoc", "must be \"pairwise\" or \"sides\"");
	{
		const cJSON *so = cJSON_GetObjectItemCaseSensitive(o, "stages"), *run, *hb;
		if (so && !cJSON_IsObject(so))
			return jerr(c, "state.stages", "must be an object");
		run = so ? cJSON_GetObjectItemCaseSensitive(so, "run") : NULL;
		hb = so ? cJSON_GetObjectItemCaseSensitive(so, "huber_mm") : NULL;
		if (run) {
			if (!cJSON_IsArray(run))
				return jerr(c, "state.stages.run", "must be a list of stage names");
			cJSON_ArrayForEach(it, run) {
				int k;
				for (k = 0; k < SESSION_STAGES; k++)
					if (cJSON_IsString(it) &&
					    !strcmp(it->valuestring, session_stage_name((enum session_stage)k)))
						break;
				if (k == SESSION_STAGES)
					return jerr(c, "state.stages.run", "unknown stage (place, shape, "
						    "deform, templates)");
				st->stages.mask |= 1u << k;
			}
			if (!st->stages.mask)
				return jerr(c, "state.stages.run", "names no stage");
		}
		if (hb) {
			if (!cJSON_IsNumber(hb) || !isfinite(hb->valuedouble) ||
			    (hb->valuedouble != 0 && (hb->valuedouble < 0.1 || hb->valuedouble > 50)))
				return jerr(c, "state.stages.huber_mm", "must be 0 or 0.1..50 mm");
			st->stages.huber_mm = hb->valuedouble;
		}
	}
	if ((rc = parse_corr(c, s, corr, st)))
		return rc;
	if (lines && (rc = parse_lines(c, lines, st)))
		return rc;
	if (pend) {
		int n = cJSON_GetArraySize(pend);
		if (n > SESSION_MAX_CORR)
			return jerr(c, "state.pending", "too many entries");
		st->pending = n ? calloc((size_t)n, sizeof(uint32_t)) : NULL;
		if (n && !st->pending)
			return -ENOMEM;
		cJSON_ArrayForEach(it, pend) {
			double d = cJSON_IsNumber(it) ? it->valuedouble : -1;
			if (d < 0 || d != floor(d) || d >= s->model.nverts)
				return jerr(c, "state.pending", "not a vertex id of the model");
			st->pending[st->npending++] = (uint32_t)d;
		}
	}
	if (tp) {
		int n = cJSON_GetArraySize(tp);
		if (n > SESSION_MAX_TPARAMS)
			return jerr(c, "state.templates", "too many entries");
		st->tparams = n ? calloc((size_t)n, sizeof(*st->tparams)) : NULL;
		if (n && !st->tparams)
			return -ENOMEM;
		cJSON_ArrayForEach(it, tp) {
			struct errbuf e2;
			char f[64];
			const cJSON *cv, *nm;
			struct session_tparam *t = &st->tparams[i];
			snprintf(f, sizeof(f), "state.templates[%d]", i++);
			if (!cJSON_IsObject(it))
				return jerr(c, f, "not an object");
			cv = jget(c, it, "curve", cJSON_String, 0, f, &rc);
			nm = jget(c, it, "param", cJSON_String, 0, f, &rc);
			if (rc || (rc = jnum(c, it, "value", f, &t->value)))
				return rc;
			if (strlen(cv->valuestring) >= SESSION_NAME_MAX ||
			    strlen(nm->valuestring) >= SESSION_NAME_MAX || !*cv->valuestring ||
			    !*nm->valuestring)
				return jerr(c, f, "curve and param names have 1 to 31 characters");
			if ((rc = session_param_check(s, cv->valuestring, nm->valuestring, t->value,
						      &e2)))
				return errbuf_set(c->eb, -EINVAL, "%s: %s: %s", c->name, f, e2.msg);
			snprintf(t->curve, sizeof(t->curve), "%s", cv->valuestring);
			snprintf(t->name, sizeof(t->name), "%s", nm->valuestring);
			st->ntparams++;
		}
	}
	return 0;
}

/* Reads a list of exactly n finite numbers into v (floats). */
static int parse_floats(struct jctx *c, const cJSON *a, const char *field, size_t n, float *v)
{
	const cJSON *it;
	size_t i = 0;

	if (!cJSON_IsArray(a))
		return jerr(c, field, "not a list");
	if ((size_t)cJSON_GetArraySize(a) != n) {
		return errbuf_set(c->eb, -EINVAL, "%s: %s: %d numbers, expected %zu", c->name,
				  field, cJSON_GetArraySize(a), n);
	}
	cJSON_ArrayForEach(it, a) {
		if (!cJSON_IsNumber(it) || !isfinite(it->valuedouble) ||
		    fabs(it->valuedouble) > 1e30)
			return errbuf_set(c->eb, -EINVAL, "%s: %s[%zu]: not a finite number", c->name,
					  field, i);
		v[i++] = (float)it->valuedouble;
	}
	return 0;
}

static int parse_result(struct jctx *c, const struct session *s, const cJSON *o,
			struct session_result *r)
{
	const cJSON *meth, *res, *it, *x;
	uint32_t nv = 0, nt = 0;
	int rc = 0;

	meth = jget(c, o, "method", cJSON_String, 0, "result", &rc);
	res = jget(c, o, "residuals", cJSON_Array, 0, "result", &rc);
	if (rc || (rc = juint(c, o, "nverts", "result", MESH_MAX_VERTS, &nv)) ||
	    (rc = juint(c, o, "ntris", "result", MESH_MAX_TRIS, &nt)))
		return rc;
	if (nv != s->model.nverts || nt != s->model.ntris)
		return errbuf_set(c->eb, -EINVAL, "%s: result: made for a mesh of %u vertices and "
				  "%u triangles, the model has %u and %u", c->name, nv, nt,
				  s->model.nverts, s->model.ntris);
	snprintf(r->method, sizeof(r->method), "%s", meth->valuestring);
	x = cJSON_GetObjectItemCaseSensitive(o, "metric");
	r->metric = cJSON_IsTrue(x);
	x = cJSON_GetObjectItemCaseSensitive(o, "nmapped");
	r->nmapped = cJSON_IsNumber(x) && x->valuedouble >= 0 && x->valuedouble <= nv
		? (uint32_t)x->valuedouble : 0;
	if (cJSON_GetArraySize(res) > SESSION_MAX_RESIDUALS)
		return jerr(c, "result.residuals", "too many entries");
	cJSON_ArrayForEach(it, res) {
		struct session_residual *q = &r->res[r->nres];
		char f[64];
		const cJSON *nm;
		snprintf(f, sizeof(f), "result.residuals[%u]", r->nres);
		if (!cJSON_IsObject(it))
			return jerr(c, f, "not an object");
		nm = jget(c, it, "name", cJSON_String, 0, f, &rc);
		if (rc || (rc = juint(c, it, "n", f, SESSION_MAX_CORR, &q->n)) ||
		    (rc = jnum(c, it, "rms_px_before", f, &q->rms_before)) ||
		    (rc = jnum(c, it, "rms_px_after", f, &q->rms_after)) ||
		    (rc = jnum(c, it, "max_px_after", f, &q->max_after)))
			return rc;
		snprintf(q->name, sizeof(q->name), "%s", nm->valuestring);
		r->nres++;
	}
	if ((rc = mesh_alloc(&r->mesh, nv, nt)))
		return errbuf_set(c->eb, rc, "%s: out of memory for the result mesh", c->name);
	memcpy(r->mesh.tris, s->model.tris, (size_t)nt * 3 * sizeof(uint32_t));
	r->mesh.unit_mm = s->model.unit_mm;
	if ((rc = parse_floats(c, cJSON_GetObjectItemCaseSensitive(o, "pos"), "result.pos",
			       (size_t)nv * 3, r->mesh.pos)))
		return rc;
	x = cJSON_GetObjectItemCaseSensitive(o, "uv");
	if (x) {
		r->mesh.uv = malloc((size_t)nv * 2 * sizeof(float));
		if (!r->mesh.uv)
			return -ENOMEM;
		if ((rc = parse_floats(c, x, "result.uv", (size_t)nv * 2, r->mesh.uv)))
			return rc;
	}
	x = cJSON_GetObjectItemCaseSensitive(o, "corner_uv");
	if (x) {
		r->mesh.corner_uv = malloc((size_t)nt * 6 * sizeof(float));
		if (!r->mesh.corner_uv)
			return -ENOMEM;
		if ((rc = parse_floats(c, x, "result.corner_uv", (size_t)nt * 6,
				       r->mesh.corner_uv)))
			return rc;
	}
	r->valid = 1;
	return 0;
}

static int check_header(struct jctx *c, const cJSON *root)
{
	const cJSON *fmt, *ver;
	int rc = 0;

	if (!cJSON_IsObject(root))
		return jerr(c, "top level", "not a JSON object");
	fmt = jget(c, root, "format", cJSON_String, 0, "", &rc);
	ver = jget(c, root, "version", cJSON_Number, 0, "", &rc);
	if (rc)
		return rc;
	if (strcmp(fmt->valuestring, SESSION_FORMAT_NAME))
		return errbuf_set(c->eb, -EINVAL, "%s: format \"%.40s\" is not a scanfit session "
				  "(\"%s\")", c->name, fmt->valuestring, SESSION_FORMAT_NAME);
	if (ver->valuedouble != SESSION_FORMAT_VERSION)
		return errbuf_set(c->eb, -EINVAL, "%s: session version %g is not supported (this "
				  "build reads version %d)", c->name, ver->valuedouble,
				  SESSION_FORMAT_VERSION);
	return 0;
}

static int parse_root(struct session *s, const cJSON *root, struct jctx *c)
{
	struct session_state st = { 0 };
	struct session_result r = { 0 };
	const cJSON *so, *ro;
	int rc = check_header(c, root);

	if (rc)
		return rc;
	so = jget(c, root, "state", cJSON_Object, 0, "", &rc);
	ro = jget(c, root, "result", cJSON_Object, 1, "", &rc);
	if (!rc)
		rc = parse_state(c, s, so, &st);
	if (!rc && ro)
		rc = parse_result(c, s, ro, &r);
	if (rc) {
		session_state_free(&st);
		session_result_clear(&r);
		return rc == -ENOMEM ? errbuf_set(c->eb, rc, "%s: out of memory", c->name) : rc;
	}
	session_state_free(&s->st);
	session_result_clear(&s->result);
	s->st = st;
	s->result = r;
	undo_clear(s->undo);
	return 0;
}

static int parse_text(const char *json, size_t len, const char *name, cJSON **root,
		      struct errbuf *eb)
{
	const char *end = NULL;

	*root = cJSON_ParseWithLengthOpts(json, len, &end, 0);
	if (!*root) {
		size_t off = end && end >= json ? (size_t)(end - json) : 0;
		size_t line = 1;
		for (size_t i = 0; i < off && i < len; i++)
			line += json[i] == '\n';
		return errbuf_set(eb, -EINVAL, "%s:%zu: not valid JSON (truncated or garbage near "
				  "byte %zu)", name, line, off);
	}
	return 0;
}

int session_state_from_json(struct session *s, const char *json, size_t len,
			    const char *name, struct errbuf *eb)
{
	struct jctx c = { name, eb };
	cJSON *root;
	int rc = parse_text(json, len, name, &root, eb);

	if (rc)
		return rc;
	rc = parse_root(s, root, &c);
	cJSON_Delete(root);
	return rc;
}

static int read_all(const char *path, char **buf, size_t *len, struct errbuf *eb)
{
	FILE *f = fopen(path, "rb");
	size_t cap = 0, n = 0;
	char *b = NULL;

	if (!f)
		return errbuf_set(eb, -errno, "%s: cannot open: %s", path, strerror(errno));
	for (;;) {
		if (n + 65536 + 1 > cap) {
			cap = cap ? cap * 2 : 65536 * 2;
			if (cap > SESSION_MAX_FILE + 65536 + 1) {
				free(b);
				fclose(f);
				return errbuf_set(eb, -EFBIG, "%s: bigger than %u MiB: not a session",
						  path, SESSION_MAX_FILE >> 20);
			}
			char *nb = realloc(b, cap);
			if (!nb) {
				free(b);
				fclose(f);
				return errbuf_set(eb, -ENOMEM, "%s: out of memory", path);
			}
			b = nb;
		}
		size_t r = fread(b + n, 1, 65536, f);
		n += r;
		if (r < 65536)
			break;
	}
	if (ferror(f)) {
		free(b);
		fclose(f);
		return errbuf_set(eb, -EIO, "%s: read error", path);
	}
	fclose(f);
	b[n] = '\0';
	*buf = b;
	*len = n;
	return 0;
}

/* path relative to the session file's directory unless absolute. */
static void resolve(const char *session_path, const char *p, char *out, size_t outsz)
{
	const char *slash = strrchr(session_path, '/');

	if (!*p || p[0] == '/' || !slash)
		snprintf(out, outsz, "%s", p);
	else
		snprintf(out, outsz, "%.*s/%s", (int)(slash - session_path), session_path, p);
}

int session_load(struct session *s, const char *path, struct errbuf *eb)
{
	struct jctx c = { path, eb };
	char *buf = NULL, model[SESSION_PATH_MAX], annot[SESSION_PATH_MAX];
	char tex[SESSION_PATH_MAX], meta[SESSION_PATH_MAX];
	const cJSON *pm, *pa, *pt, *px;
	cJSON *root = NULL;
	size_t len = 0;
	int rc = read_all(path, &buf, &len, eb);

	if (rc)
		return rc;
	rc = parse_text(buf, len, path, &root, eb);
	free(buf);
	if (rc)
		return rc;
	rc = check_header(&c, root);
	pm = rc ? NULL : jget(&c, root, "model", cJSON_String, 0, "", &rc);
	pa = rc ? NULL : jget(&c, root, "annotations", cJSON_String, 1, "", &rc);
	pt = rc ? NULL : jget(&c, root, "texture", cJSON_String, 0, "", &rc);
	px = rc ? NULL : jget(&c, root, "meta", cJSON_String, 1, "", &rc);
	if (!rc) {
		resolve(path, pm->valuestring, model, sizeof(model));
		resolve(path, pa ? pa->valuestring : "", annot, sizeof(annot));
		resolve(path, pt->valuestring, tex, sizeof(tex));
		resolve(path, px ? px->valuestring : "", meta, sizeof(meta));
		rc = session_load_model(s, model, *annot ? annot : NULL, eb);
	}
	if (!rc && *tex)
		rc = session_load_texture(s, tex, meta, eb);
	if (!rc)
		rc = parse_root(s, root, &c);
	cJSON_Delete(root);
	return rc;
}
