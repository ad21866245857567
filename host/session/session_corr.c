/* session_corr.c - correspondence files: JSON lists of {vertex|landmark, x, y}. */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cjson/cJSON.h>

#include "host/session/session.h"

#define SESSION_CORR_MAX_FILE (16u * 1024 * 1024)

static int item_uint(const cJSON *it, const char *key, double max, uint32_t *v)
{
	const cJSON *x = cJSON_GetObjectItemCaseSensitive(it, key);

	if (!x)
		return 1;	/* absent */
	if (!cJSON_IsNumber(x) || x->valuedouble < 0 || x->valuedouble > max ||
	    x->valuedouble != floor(x->valuedouble))
		return -1;
	*v = (uint32_t)x->valuedouble;
	return 0;
}

int session_corr_parse(const struct session *s, const char *json, size_t len, const char *name,
		       struct session_corr **out, uint32_t *nout, struct errbuf *eb)
{
	const char *end = NULL;
	cJSON *root = cJSON_ParseWithLengthOpts(json, len, &end, 0);
	const cJSON *list, *it;
	struct session_corr *c = NULL;
	uint32_t n = 0;
	int rc = 0, i = 0;

	if (!root)
		return errbuf_set(eb, -EINVAL, "%s: not valid JSON (near byte %ld)", name,
				  end ? (long)(end - json) : 0L);
	list = cJSON_IsArray(root) ? root : cJSON_GetObjectItemCaseSensitive(root, "correspondences");
	if (!cJSON_IsArray(list)) {
		rc = errbuf_set(eb, -EINVAL, "%s: expected a list of {\"vertex\"|\"landmark\", \"x\", "
				"\"y\"} or an object with a \"correspondences\" list", name);
		goto out;
	}
	if (cJSON_GetArraySize(list) > SESSION_MAX_CORR) {
		rc = errbuf_set(eb, -EINVAL, "%s: %d correspondences (at most %d)", name,
				cJSON_GetArraySize(list), SESSION_MAX_CORR);
		goto out;
	}
	c = calloc((size_t)cJSON_GetArraySize(list) + 1, sizeof(*c));
	if (!c) {
		rc = errbuf_set(eb, -ENOMEM, "%s: out of memory", name);
		goto out;
	}
	cJSON_ArrayForEach(it, list) {
		const cJSON *x = cJSON_GetObjectItemCaseSensitive(it, "x");
		const cJSON *y = cJSON_GetObjectItemCaseSensitive(it, "y");
		uint32_t v = 0, lm = 0;
		int hv, hl;

		if (!cJSON_IsObject(it)) {
			rc = errbuf_set(eb, -EINVAL, "%s: entry %d: not an object", name, i);
			goto out;
		}
		hv = item_uint(it, "vertex", UINT32_MAX - 1, &v);
		hl = item_uint(it, "landmark", ANNOT_LANDMARKS - 1, &lm);
		if (hv < 0 || hl < 0 || (hv == 0) == (hl == 0)) {
			rc = errbuf_set(eb, -EINVAL, "%s: entry %d: needs exactly one of \"vertex\" "
					"(a vertex id) or \"landmark\" (0..67)", name, i);
			goto out;
		}
		if (!cJSON_IsNumber(x) || !cJSON_IsNumber(y) || !isfinite(x->valuedouble) ||
		    !isfinite(y->valuedouble)) {
			rc = errbuf_set(eb, -EINVAL, "%s: entry %d: \"x\" and \"y\" must be finite "
					"numbers (texture pixels)", name, i);
			goto out;
		}
		if (hl == 0) {
			v = s->annot.landmarks[lm];
			if (v == ANNOT_NO_VERTEX) {
				rc = errbuf_set(eb, -EINVAL, "%s: entry %d: the model has no vertex "
						"for landmark %u", name, i, lm);
				goto out;
			}
		}
		if (v >= s->model.nverts) {
			rc = errbuf_set(eb, -EINVAL, "%s: entry %d: vertex %u out of range (model has "
					"%u vertices)", name, i, v, s->model.nverts);
			goto out;
		}
		c[n].vertex = v;
		c[n].x = x->valuedouble;
		c[n].y = y->valuedouble;
		n++;
		i++;
	}
	*out = c;
	*nout = n;
	c = NULL;
out:
	free(c);
	cJSON_Delete(root);
	return rc;
}

int session_corr_load(struct session *s, const char *path, struct errbuf *eb)
{
	struct session_corr *c = NULL;
	uint32_t n = 0;
	FILE *f = fopen(path, "rb");
	char *buf;
	size_t len;
	int rc;

	if (!f)
		return errbuf_set(eb, -errno, "%s: cannot open: %s", path, strerror(errno));
	buf = malloc(SESSION_CORR_MAX_FILE + 1);
	if (!buf) {
		fclose(f);
		return errbuf_set(eb, -ENOMEM, "%s: out of memory", path);
	}
	len = fread(buf, 1, SESSION_CORR_MAX_FILE + 1, f);
	rc = ferror(f) ? errbuf_set(eb, -EIO, "%s: read error", path) : 0;
	fclose(f);
	if (!rc && len > SESSION_CORR_MAX_FILE)
		rc = errbuf_set(eb, -EFBIG, "%s: bigger than %u MiB", path,
				SESSION_CORR_MAX_FILE >> 20);
	if (!rc)
		rc = session_corr_parse(s, buf, len, path, &c, &n, eb);
	free(buf);
	if (!rc) {
		rc = session_corr_set_all(s, c, n, eb);
		if (rc) {
			char m[sizeof(eb->msg)];
			snprintf(m, sizeof(m), "%s", eb ? eb->msg : "");
			errbuf_set(eb, rc, "%s: %s", path, m);
		}
	}
	free(c);
	return rc;
}
