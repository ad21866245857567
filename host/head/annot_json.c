/* annot_json.c - reading and writing annotations as JSON (format in host/head/ANNOTATIONS.md). */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cjson/cJSON.h>

#include "host/head/annot.h"
#include "host/render/export.h"
#include "host/mesh/mesh_io.h"

#define ANNOT_FORMAT       "scanfit-annotations"
#define ANNOT_VERSION      1
#define ANNOT_MAX_FILE     (64u * 1024 * 1024)
#define ANNOT_MAX_IDS      (64u * 1024 * 1024)

static int get_id(const cJSON *j, uint32_t *out)
{
	double d;

	if (!cJSON_IsNumber(j))
		return -1;
	d = j->valuedouble;
	if (!(d >= 0) || d >= (double)UINT32_MAX || d != floor(d))
		return -1;
	*out = (uint32_t)d;
	return 0;
}

/* An id list: [1, 2, 3] or {"ranges": [[a, b], ...]} (inclusive). */
static int parse_ids(const cJSON *j, const char *name, const char *what, uint32_t **out,
		     uint32_t *n, struct errbuf *eb)
{
	const cJSON *e;
	uint32_t k = 0;
	size_t total = 0;

	*out = NULL;
	*n = 0;
	if (cJSON_IsObject(j)) {
		const cJSON *rs = cJSON_GetObjectItemCaseSensitive(j, "ranges");

		if (!cJSON_IsArray(rs))
			return errbuf_set(eb, -EINVAL, "%s: %s: expected an array of ids or {\"ranges\": [[a, b], ...]}",
					  name, what);
		cJSON_ArrayForEach(e, rs) {
			uint32_t a = 0, b = 0;

			if (cJSON_GetArraySize(e) != 2 || get_id(cJSON_GetArrayItem(e, 0), &a) ||
			    get_id(cJSON_GetArrayItem(e, 1), &b) || b < a)
				return errbuf_set(eb, -EINVAL, "%s: %s: a range must be [first, last] with 0 <= first <= last",
						  name, what);
			total += (size_t)b - a + 1;
			if (total > ANNOT_MAX_IDS)
				return errbuf_set(eb, -EINVAL, "%s: %s: more than %u ids", name, what,
						  ANNOT_MAX_IDS);
		}
		if (!(*out = malloc((total + 1) * sizeof(uint32_t))))
			return -ENOMEM;
		cJSON_ArrayForEach(e, rs) {
			uint32_t a = 0, b = 0;

			get_id(cJSON_GetArrayItem(e, 0), &a);
			get_id(cJSON_GetArrayItem(e, 1), &b);
			for (uint64_t v = a; v <= b; v++)
				(*out)[k++] = (uint32_t)v;
		}
		*n = k;
		return 0;
	}
	if (!cJSON_IsArray(j))
		return errbuf_set(eb, -EINVAL, "%s: %s: expected an array of vertex ids", name, what);
	total = (size_t)cJSON_GetArraySize(j);
	if (!(*out = malloc((total + 1) * sizeof(uint32_t))))
		return -ENOMEM;
	cJSON_ArrayForEach(e, j) {
		if (get_id(e, &(*out)[k])) {
			free(*out);
			*out = NULL;
			return errbuf_set(eb, -EINVAL, "%s: %s entry %u: not a vertex id (integer >= 0)",
					  name, what, k);
		}
		k++;
	}
	*n = k;
	return 0;
}

int annot_json_parse(const char *buf, size_t len, const char *name, struct annotations *a,
		     struct errbuf *eb)
{
	cJSON *root, *j, *e;
	int rc = 0;

	name = name ? name : "annotations";
	annot_init(a);
	root = cJSON_ParseWithLength(buf, len);
	if (!root) {
		const char *at = cJSON_GetErrorPtr();
		size_t off = at && at >= buf && at <= buf + len ? (size_t)(at - buf) : 0;
		unsigned long line = 1;

		for (size_t i = 0; i < off; i++)
			line += buf[i] == '\n';
		return errbuf_set(eb, -EINVAL, "%s:%lu: not valid JSON (near byte %zu)", name, line,
				  off);
	}
	if (!cJSON_IsObject(root)) {
		rc = errbuf_set(eb, -EINVAL, "%s: the top level must be an object", name);
		goto out;
	}
	j = cJSON_GetObjectItemCaseSensitive(root, "format");
	if (j && (!cJSON_IsString(j) || strcmp(j->valuestring, ANNOT_FORMAT))) {
		rc = errbuf_set(eb, -EINVAL, "%s: \"format\" must be \"%s\"", name, ANNOT_FORMAT);
		goto out;
	}
	j = cJSON_GetObjectItemCaseSensitive(root, "version");
	if (j && (!cJSON_IsNumber(j) || j->valuedouble != ANNOT_VERSION)) {
		rc = errbuf_set(eb, -EINVAL, "%s: unsupported \"version\" (this reader knows %d)", name,
				ANNOT_VERSION);
		goto out;
	}
	j = cJSON_GetObjectItemCaseSensitive(root, "index_base");
	if (j && (!cJSON_IsNumber(j) || j->valuedouble != 0)) {
		rc = errbuf_set(eb, -EINVAL, "%s: \"index_base\" must be 0 (ids are 0-based)", name);
		goto out;
	}
	j = cJSON_GetObjectItemCaseSensitive(root, "unit_mm");
	if (j) {
		if (!cJSON_IsNumber(j) || !(j->valuedouble > 0) || j->valuedouble > 1e6) {
			rc = errbuf_set(eb, -EINVAL, "%s: \"unit_mm\" must be a number > 0 (mm per model unit)",
					name);
			goto out;
		}
		a->unit_mm = j->valuedouble;
	}
	j = cJSON_GetObjectItemCaseSensitive(root, "mouth_closed");
	if (j) {
		if (!cJSON_IsBool(j)) {
			rc = errbuf_set(eb, -EINVAL, "%s: \"mouth_closed\" must be true or false", name);
			goto out;
		}
		a->mouth_closed = cJSON_IsTrue(j);
	}
	j = cJSON_GetObjectItemCaseSensitive(root, "landmarks");
	if (j) {
		int i = 0;

		if (!cJSON_IsArray(j) || cJSON_GetArraySize(j) != ANNOT_LANDMARKS) {
			rc = errbuf_set(eb, -EINVAL, "%s: \"landmarks\" must be an array of %d ids (null = unknown)",
					name, ANNOT_LANDMARKS);
			goto out;
		}
		cJSON_ArrayForEach(e, j) {
			if (cJSON_IsNull(e))
				a->landmarks[i] = ANNOT_NO_VERTEX;
			else if (get_id(e, &a->landmarks[i])) {
				rc = errbuf_set(eb, -EINVAL, "%s: landmark %d: not a vertex id (integer >= 0 or null)",
						name, i);
				goto out;
			}
			i++;
		}
	}
	j = cJSON_GetObjectItemCaseSensitive(root, "curves");
	if (j) {
		if (!cJSON_IsObject(j)) {
			rc = errbuf_set(eb, -EINVAL, "%s: \"curves\" must be an object", name);
			goto out;
		}
		cJSON_ArrayForEach(e, j) {
			int c = annot_curve_parse(e->string);
			char what[64];

			if (c < 0) {
				rc = errbuf_set(eb, -EINVAL, "%s: unknown curve \"%.40s\"", name, e->string);
				goto out;
			}
			if (a->curves[c].verts) {
				rc = errbuf_set(eb, -EINVAL, "%s: curve \"%s\" given twice", name, e->string);
				goto out;
			}
			snprintf(what, sizeof(what), "curve %s", e->string);
			if ((rc = parse_ids(e, name, what, &a->curves[c].verts, &a->curves[c].n, eb)))
				goto out;
		}
	}
	j = cJSON_GetObjectItemCaseSensitive(root, "regions");
	if (j) {
		if (!cJSON_IsObject(j)) {
			rc = errbuf_set(eb, -EINVAL, "%s: \"regions\" must be an object", name);
			goto out;
		}
		cJSON_ArrayForEach(e, j) {
			uint32_t *ids, n;
			char what[80];
			size_t nl = strlen(e->string);

			if (!nl || nl >= sizeof(a->regions[0].name)) {
				rc = errbuf_set(eb, -EINVAL, "%s: region name \"%.40s\" must be 1..31 characters",
						name, e->string);
				goto out;
			}
			if (annot_find_region(a, e->string)) {
				rc = errbuf_set(eb, -EINVAL, "%s: region \"%s\" given twice", name, e->string);
				goto out;
			}
			snprintf(what, sizeof(what), "region %s", e->string);
			if ((rc = parse_ids(e, name, what, &ids, &n, eb)))
				goto out;
			rc = annot_add_region(a, e->string, ids, n);
			free(ids);
			if (rc)
				goto out;
		}
	}
	if ((rc = annot_validate(a, NULL, eb)) && eb) {
		char why[sizeof(eb->msg)];
		const char *w = eb->msg;

		if (!strncmp(w, "annotations: ", 13))
			w += 13;
		snprintf(why, sizeof(why), "%s", w);
		errbuf_set(eb, rc, "%s: %s", name, why);
	}
out:
	cJSON_Delete(root);
	if (rc)
		annot_free(a);
	return rc;
}

int annot_json_load(const char *path, struct annotations *a, struct errbuf *eb)
{
	char *buf;
	size_t len;
	int rc;

	annot_init(a);
	if ((rc = mesh_io_read_file(path, ANNOT_MAX_FILE, &buf, &len, eb)))
		return rc;
	rc = annot_json_parse(buf, len, path, a, eb);
	free(buf);
	return rc;
}

static cJSON *ids_json(const uint32_t *v, uint32_t n)
{
	cJSON *arr = cJSON_CreateArray();

	for (uint32_t k = 0; arr && k < n; k++)
		cJSON_AddItemToArray(arr, cJSON_CreateNumber(v[k]));
	return arr;
}

int annot_json_save(const char *path, const struct annotations *a, struct errbuf *eb)
{
	cJSON *root = cJSON_CreateObject(), *lm, *cv, *rg;
	char *text;
	int rc;

	if ((rc = annot_validate(a, NULL, eb))) {
		cJSON_Delete(root);
		return rc;
	}
	if (!root)
		return -ENOMEM;
	cJSON_AddStringToObject(root, "format", ANNOT_FORMAT);
	cJSON_AddNumberToObject(root, "version", ANNOT_VERSION);
	cJSON_AddNumberToObject(root, "index_base", 0);
	if (a->unit_mm > 0)
		cJSON_AddNumberToObject(root, "unit_mm", a->unit_mm);
	cJSON_AddBoolToObject(root, "mouth_closed", a->mouth_closed);
	lm = cJSON_AddArrayToObject(root, "landmarks");
	for (int i = 0; lm && i < ANNOT_LANDMARKS; i++)
		cJSON_AddItemToArray(lm, a->landmarks[i] == ANNOT_NO_VERTEX
						 ? cJSON_CreateNull()
						 : cJSON_CreateNumber(a->landmarks[i]));
	cv = cJSON_AddObjectToObject(root, "curves");
	for (int c = 0; cv && c < CURVE_COUNT; c++)
		if (a->curves[c].n)
			cJSON_AddItemToObject(cv, annot_curve_name(c),
					      ids_json(a->curves[c].verts, a->curves[c].n));
	rg = cJSON_AddObjectToObject(root, "regions");
	for (uint32_t r = 0; rg && r < a->nregions; r++)
		cJSON_AddItemToObject(rg, a->regions[r].name,
				      ids_json(a->regions[r].verts, a->regions[r].n));
	text = cJSON_PrintUnformatted(root);
	cJSON_Delete(root);
	if (!text)
		return errbuf_set(eb, -ENOMEM, "%s: out of memory formatting annotations", path);
	size_t n = strlen(text);
	text[n] = '\n';	/* replaces the NUL; length passed explicitly */
	rc = export_write_atomic(path, text, n + 1, eb);
	free(text);
	return rc;
}

int annot_path_for_model(const char *model, char *out, size_t outsz)
{
	const char *dot = strrchr(model, '.'), *slash = strrchr(model, '/');
	size_t base = dot && (!slash || dot > slash) ? (size_t)(dot - model) : strlen(model);

	if (base + sizeof(".annot.json") > outsz)
		return -ENAMETOOLONG;
	memcpy(out, model, base);
	memcpy(out + base, ".annot.json", sizeof(".annot.json"));
	return 0;
}
