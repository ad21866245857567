/* ict.c - test helper: loads the ICT-FaceKit head and builds its annotation from the published landmark ids. */
#include "tests/support/ict.h"

#include <ctype.h>
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include <cjson/cJSON.h>

#include "host/head/annot_derive.h"
#include "host/mesh/mesh_io.h"

int ict_path(const char *file, char *out, size_t outsz)
{
	const char *shared = getenv("SHARED_DIR");

	if (!shared || !*shared)
		shared = "../shared";
	if (snprintf(out, outsz, "%s/data/ict-facekit/%s", shared, file) >= (int)outsz)
		return -ENAMETOOLONG;
	return access(out, R_OK) ? -ENOENT : 0;
}

static cJSON *load_json(const char *file, struct errbuf *eb)
{
	char path[4096], *buf;
	size_t len;
	cJSON *j;

	if (ict_path(file, path, sizeof(path)))
		return NULL;
	if (mesh_io_read_file(path, 1 << 24, &buf, &len, eb))
		return NULL;
	j = cJSON_ParseWithLength(buf, len);
	free(buf);
	if (!j)
		errbuf_set(eb, -EINVAL, "%s: not JSON", path);
	return j;
}

int ict_annotations(const struct mesh *m, struct annotations *a, struct errbuf *eb)
{
	cJSON *lm = load_json("landmarks68.json", eb), *rg = load_json("regions.json", eb), *e;
	const cJSON *ind, *parts;
	int rc = -EINVAL, i = 0;

	annot_init(a);
	if (!lm || !rg)
		goto out;
	ind = cJSON_GetObjectItemCaseSensitive(lm, "indices");
	if (cJSON_GetArraySize(ind) != ANNOT_LANDMARKS) {
		errbuf_set(eb, -EINVAL, "landmarks68.json: no 68 indices");
		goto out;
	}
	cJSON_ArrayForEach(e, ind)
		a->landmarks[i++] = (uint32_t)e->valuedouble;
	parts = cJSON_GetObjectItemCaseSensitive(rg, "parts");
	cJSON_ArrayForEach(e, parts) {
		const cJSON *nm = cJSON_GetObjectItemCaseSensitive(e, "name");
		const cJSON *vr = cJSON_GetObjectItemCaseSensitive(e, "vertices");
		char name[32];
		uint32_t lo, hi, *ids;
		size_t k;

		if (!cJSON_IsString(nm) || cJSON_GetArraySize(vr) != 2)
			continue;
		for (k = 0; nm->valuestring[k] && k < sizeof(name) - 1; k++)
			name[k] = nm->valuestring[k] == ' ' ? '_' : (char)tolower((unsigned char)nm->valuestring[k]);
		name[k] = 0;
		lo = (uint32_t)cJSON_GetArrayItem(vr, 0)->valuedouble;
		hi = (uint32_t)cJSON_GetArrayItem(vr, 1)->valuedouble;
		if (hi < lo || !(ids = malloc(((size_t)hi - lo + 1) * sizeof(uint32_t))))
			continue;
		for (uint32_t v = lo; v <= hi; v++)
			ids[v - lo] = v;
		rc = annot_add_region(a, name, ids, hi - lo + 1);
		free(ids);
		if (rc)
			goto out;
	}
	a->unit_mm = 10;
	rc = annot_derive_contours(m, a, eb);
	if (!rc)
		rc = annot_validate(a, m, eb);
out:
	cJSON_Delete(lm);
	cJSON_Delete(rg);
	if (rc)
		annot_free(a);
	return rc;
}

int ict_load(struct mesh *m, struct annotations *a, struct errbuf *eb)
{
	char path[4096];
	struct mesh tmp;
	int rc;

	if ((rc = ict_path("generic_neutral_mesh.obj", path, sizeof(path))))
		return errbuf_set(eb, rc, "ICT-FaceKit head not found (%s)", path);
	if ((rc = mesh_load(path, &tmp, eb)))
		return rc;
	tmp.unit_mm = 10;
	if (a && (rc = ict_annotations(&tmp, a, eb))) {
		mesh_free(&tmp);
		return rc;
	}
	if (m)
		*m = tmp;
	else
		mesh_free(&tmp);
	return 0;
}
