/* session.c - a session's lifetime and inputs: model + annotations, texture + scan metadata; correspondence checks. */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "host/head/annot_derive.h"
#include "host/head/headgen.h"
#include "host/mesh/mesh_io.h"
#include "host/session/session.h"
#include "host/session/undo.h"

struct session *session_new(void)
{
	struct session *s = calloc(1, sizeof(*s));

	if (!s) {
		errno = ENOMEM;
		return NULL;
	}
	annot_init(&s->annot);
	s->undo = undo_new(UNDO_DEFAULT_STEPS, UNDO_DEFAULT_BYTES);
	if (!s->undo) {
		free(s);
		errno = ENOMEM;
		return NULL;
	}
	return s;
}

void session_result_clear(struct session_result *r)
{
	mesh_free(&r->mesh);
	memset(r, 0, sizeof(*r));
}

void session_free(struct session *s)
{
	if (!s)
		return;
	mesh_free(&s->model);
	annot_free(&s->annot);
	image_free(&s->texture);
	session_state_free(&s->st);
	session_result_clear(&s->result);
	session_fitcache_free(s->cache);
	undo_free(s->undo);
	free(s);
}

static int set_path(char *dst, const char *src, const char *what, struct errbuf *eb)
{
	if (!src) {
		dst[0] = '\0';
		return 0;
	}
	if (strlen(src) >= SESSION_PATH_MAX)
		return errbuf_set(eb, -ENAMETOOLONG, "%s path too long (%zu characters)", what,
				  strlen(src));
	memcpy(dst, src, strlen(src) + 1);
	return 0;
}

/* Resets the user state, results and history (new inputs). */
static void session_reset_state(struct session *s)
{
	session_state_free(&s->st);
	session_result_clear(&s->result);
	session_fitcache_free(s->cache);
	s->cache = NULL;
	undo_clear(s->undo);
}

int session_load_model(struct session *s, const char *model_path, const char *annot_path,
		       struct errbuf *eb)
{
	struct mesh m = { 0 };
	struct annotations a;
	int has = 0, rc;

	annot_init(&a);
	if (model_path && strlen(model_path) >= SESSION_PATH_MAX)
		return errbuf_set(eb, -ENAMETOOLONG, "model path too long");
	if (annot_path && strlen(annot_path) >= SESSION_PATH_MAX)
		return errbuf_set(eb, -ENAMETOOLONG, "annotation path too long");
	if (!model_path || !*model_path) {
		struct headgen_params hp;
		headgen_params_default(&hp);
		rc = headgen_build(&hp, &m, &a, eb);
		has = 1;
	} else if (annot_path && *annot_path) {
		rc = mesh_load(model_path, &m, eb);
		if (!rc) {
			annot_free(&a);
			rc = annot_json_load(annot_path, &a, eb);
		}
		if (!rc)
			rc = annot_validate(&a, &m, eb);
		if (!rc && a.unit_mm > 0)
			m.unit_mm = a.unit_mm;
		has = 1;
	} else {
		rc = mesh_load_annotated(model_path, &m, &a, &has, eb);
	}
	if (rc)
		goto err;
	/* a model that knows its landmarks but not its contours gets them derived */
	if (has && annot_landmark_count(&a) == ANNOT_LANDMARKS && !a.curves[0].n) {
		rc = annot_derive_contours(&m, &a, eb);
		if (rc)
			goto err;
	}
	session_reset_state(s);
	mesh_free(&s->model);
	annot_free(&s->annot);
	s->model = m;
	s->annot = a;
	s->has_annot = has;
	set_path(s->model_path, model_path, "model", NULL);
	set_path(s->annot_path, annot_path, "annotation", NULL);
	return 0;
err:
	mesh_free(&m);
	annot_free(&a);
	return rc;
}

static int file_exists(const char *p)
{
	return access(p, R_OK) == 0;
}

/* The scan metadata beside a texture: T.ext -> T.json, T.ext.json, dir/scan.json. */
static int find_meta(const char *tex, char *out, size_t outsz)
{
	const char *slash = strrchr(tex, '/'), *dot = strrchr(tex, '.');
	int n;

	if (dot && (!slash || dot > slash)) {
		n = snprintf(out, outsz, "%.*s.json", (int)(dot - tex), tex);
		if (n > 0 && (size_t)n < outsz && strcmp(out, tex) && file_exists(out))
			return 0;
	}
	n = snprintf(out, outsz, "%s.json", tex);
	if (n > 0 && (size_t)n < outsz && file_exists(out))
		return 0;
	n = snprintf(out, outsz, "%.*sscan.json", slash ? (int)(slash - tex + 1) : 0, tex);
	if (n > 0 && (size_t)n < outsz && file_exists(out))
		return 0;
	out[0] = '\0';
	return -ENOENT;
}

int session_load_texture(struct session *s, const char *texture_path, const char *meta_path,
			 struct errbuf *eb)
{
	struct image img = { 0 };
	struct scan_meta meta;
	char found[SESSION_PATH_MAX] = "";
	int has_meta = 0, rc;

	if (!texture_path || !*texture_path)
		return errbuf_set(eb, -EINVAL, "no texture given");
	if (strlen(texture_path) >= SESSION_PATH_MAX ||
	    (meta_path && strlen(meta_path) >= SESSION_PATH_MAX))
		return errbuf_set(eb, -ENAMETOOLONG, "texture or metadata path too long");
	rc = image_load(texture_path, &img, eb);
	if (rc)
		return rc;
	if (meta_path && *meta_path)
		snprintf(found, sizeof(found), "%s", meta_path);
	else if (!meta_path)
		find_meta(texture_path, found, sizeof(found));
	if (*found) {
		memset(&meta, 0, sizeof(meta));
		rc = scanmeta_load(found, &meta, eb);
		if (!rc && (meta.columns != (uint32_t)img.width || meta.rows != (uint32_t)img.height))
			rc = errbuf_set(eb, -EINVAL, "%s: metadata is for a %ux%u texture but %s is "
					"%dx%d", found, meta.columns, meta.rows, texture_path,
					img.width, img.height);
		if (rc) {
			image_free(&img);
			return rc;
		}
		has_meta = 1;
	}
	image_free(&s->texture);
	s->texture = img;
	s->has_meta = has_meta;
	if (has_meta)
		s->meta = meta;
	snprintf(s->texture_path, sizeof(s->texture_path), "%s", texture_path);
	snprintf(s->meta_path, sizeof(s->meta_path), "%s", has_meta ? found : "");
	s->result.valid = 0;
	return 0;
}

int session_check_corr(const struct session *s, struct errbuf *eb)
{
	const struct session_state *st = &s->st;
	double cx = 0, cy = 0, sxx = 0, syy = 0, sxy = 0, span = 0;

	if (st->ncorr < SESSION_MIN_CORR)
		return errbuf_set(eb, -EINVAL, "%u correspondence(s): at least %d are needed",
				  st->ncorr, SESSION_MIN_CORR);
	for (uint32_t i = 0; i < st->ncorr; i++) {
		const struct session_corr *c = &st->corr[i];
		if (!isfinite(c->x) || !isfinite(c->y))
			return errbuf_set(eb, -EINVAL, "correspondence %u: texture point is not a "
					  "finite number", i);
		if (c->vertex >= s->model.nverts)
			return errbuf_set(eb, -EINVAL, "correspondence %u: vertex %u out of range "
					  "(model has %u vertices)", i, c->vertex, s->model.nverts);
		if (s->texture.pixels && (c->x < 0 || c->y < 0 || c->x > s->texture.width ||
					  c->y > s->texture.height))
			return errbuf_set(eb, -EINVAL, "correspondence %u: (%.1f, %.1f) outside the "
					  "%dx%d texture", i, c->x, c->y, s->texture.width,
					  s->texture.height);
		for (uint32_t j = 0; j < i; j++)
			if (st->corr[j].vertex == c->vertex)
				return errbuf_set(eb, -EINVAL, "correspondences %u and %u use the "
						  "same vertex %u", j, i, c->vertex);
		cx += c->x / st->ncorr;
		cy += c->y / st->ncorr;
	}
	/* collinear: the smaller principal axis of the point cloud is tiny */
	for (uint32_t i = 0; i < st->ncorr; i++) {
		double dx = st->corr[i].x - cx, dy = st->corr[i].y - cy;
		sxx += dx * dx;
		syy += dy * dy;
		sxy += dx * dy;
		span = fmax(span, sqrt(dx * dx + dy * dy));
	}
	{
		double tr = sxx + syy, det = sxx * syy - sxy * sxy;
		double disc = sqrt(fmax(tr * tr / 4 - det, 0));
		double lmin = tr / 2 - disc;
		double spread = sqrt(fmax(lmin, 0) / st->ncorr);
		if (span <= 0 || spread < 0.5 || spread < 1e-3 * span)
			return errbuf_set(eb, -EDOM, "the %u texture points are collinear (spread "
					  "across their line %.2f px): mark points that span an area",
					  st->ncorr, spread);
	}
	return 0;
}
