/* mesh_thesis.c - the thesis's text mesh format: counts, "x y z" lines, "n a b c..." lines (0-based). */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "host/render/export.h"
#include "host/mesh/mesh_io.h"

#define THESIS_MAX_LINE  4096
#define THESIS_MAX_POLY  1024	/* corners of one polygon line */

struct reader {
	const char *buf, *name;
	size_t len, off;
	unsigned long line;
	char text[THESIS_MAX_LINE + 1];
};

/* Next non-blank line into r->text; 1 if got one, 0 at end, <0 on error. */
static int next_line(struct reader *r, struct errbuf *eb)
{
	while (r->off < r->len) {
		size_t s = r->off, e = s, n;

		while (e < r->len && r->buf[e] != '\n')
			e++;
		r->off = e < r->len ? e + 1 : e;
		r->line++;
		n = e - s;
		if (n > THESIS_MAX_LINE)
			return errbuf_set(eb, -EINVAL, "%s:%lu: line longer than %d characters",
					  r->name, r->line, THESIS_MAX_LINE);
		memcpy(r->text, r->buf + s, n);
		r->text[n] = 0;
		if (memchr(r->text, 0, n))
			return errbuf_set(eb, -EINVAL, "%s:%lu: NUL byte (binary data, not a text mesh)",
					  r->name, r->line);
		if (strspn(r->text, " \t\r") != n)
			return 1;
	}
	return 0;
}

static int parse_count(struct reader *r, const char *what, unsigned long max, unsigned long *out,
		       struct errbuf *eb)
{
	char *end;
	unsigned long v;
	int rc = next_line(r, eb);

	if (rc < 0)
		return rc;
	if (!rc)
		return errbuf_set(eb, -EINVAL, "%s:%lu: truncated: file ends before the %s",
				  r->name, r->line + 1, what);
	errno = 0;
	const char *p = r->text + strspn(r->text, " \t");
	if (*p < '0' || *p > '9')
		return errbuf_set(eb, -EINVAL, "%s:%lu: expected the %s, found \"%.40s\"", r->name,
				  r->line, what, r->text);
	v = strtoul(p, &end, 10);
	if (errno || strspn(end, " \t\r") != strlen(end))
		return errbuf_set(eb, -EINVAL, "%s:%lu: expected the %s, found \"%.40s\"", r->name,
				  r->line, what, r->text);
	if (v > max)
		return errbuf_set(eb, -EINVAL, "%s:%lu: %s %lu is absurd (limit %lu for this file)",
				  r->name, r->line, what, v, max);
	*out = v;
	return 0;
}

/* Grows *tris to hold at least need triangles. */
static int reserve(uint32_t **tris, size_t *cap, size_t need)
{
	if (need <= *cap)
		return 0;
	size_t nc = *cap ? *cap : 1024;
	while (nc < need)
		nc *= 2;
	uint32_t *p = realloc(*tris, nc * 3 * sizeof(uint32_t));
	if (!p)
		return -ENOMEM;
	*tris = p;
	*cap = nc;
	return 0;
}

int mesh_thesis_parse(const char *buf, size_t len, const char *name, struct mesh *m,
		      struct errbuf *eb)
{
	struct reader *r = calloc(1, sizeof(*r));
	unsigned long nv, np, vmax, pmax;
	uint32_t *tris = NULL, *poly = NULL;
	size_t cap = 0, nt = 0;
	int rc;

	memset(m, 0, sizeof(*m));
	if (!r)
		return -ENOMEM;
	r->buf = buf;
	r->len = len;
	r->name = name ? name : "mesh";
	/* Every vertex line takes at least 6 bytes ("0 0 0\n"), every polygon
	 * line 8 ("3 0 1 2\n"): larger counts cannot be in this file. */
	vmax = len / 6 < MESH_MAX_VERTS ? len / 6 : MESH_MAX_VERTS;
	pmax = len / 8 < MESH_MAX_TRIS ? len / 8 : MESH_MAX_TRIS;
	if ((rc = parse_count(r, "vertex count", vmax, &nv, eb)) ||
	    (rc = parse_count(r, "triangle count", pmax, &np, eb)))
		goto out;
	if (nv < 3 || np < 1) {
		rc = errbuf_set(eb, -EINVAL, "%s:%lu: %lu vertices and %lu triangles: not a mesh",
				r->name, r->line, nv, np);
		goto out;
	}
	if ((rc = mesh_alloc(m, (uint32_t)nv, 0)))
		goto out;
	for (unsigned long i = 0; i < nv; i++) {
		char *p, *end;
		double x[3];

		if ((rc = next_line(r, eb)) < 0)
			goto out;
		if (!rc) {
			rc = errbuf_set(eb, -EINVAL,
					"%s:%lu: truncated: file ends after %lu of %lu vertices",
					r->name, r->line + 1, i, nv);
			goto out;
		}
		p = r->text;
		for (int k = 0; k < 3; k++) {
			x[k] = strtod(p, &end);
			if (end == p) {
				rc = errbuf_set(eb, -EINVAL,
						"%s:%lu: vertex %lu: expected 3 numbers \"x y z\", found \"%.40s\"",
						r->name, r->line, i, r->text);
				goto out;
			}
			if (!isfinite(x[k]) || fabs(x[k]) > 3.0e38) {
				rc = errbuf_set(eb, -EINVAL,
						"%s:%lu: vertex %lu: coordinate %c is not a finite number (\"%.*s\")",
						r->name, r->line, i, "xyz"[k], (int)(end - p), p);
				goto out;
			}
			m->pos[3 * i + k] = (float)x[k];
			p = end;
		}
		if (strspn(p, " \t\r") != strlen(p)) {
			rc = errbuf_set(eb, -EINVAL,
					"%s:%lu: vertex %lu: unexpected \"%.40s\" after \"x y z\"",
					r->name, r->line, i, p);
			goto out;
		}
	}
	if (!(poly = malloc(THESIS_MAX_POLY * sizeof(*poly)))) {
		rc = -ENOMEM;
		goto out;
	}
	for (unsigned long i = 0; i < np; i++) {
		char *p, *end;
		long cnt;

		if ((rc = next_line(r, eb)) < 0)
			goto out;
		if (!rc) {
			rc = errbuf_set(eb, -EINVAL,
					"%s:%lu: truncated: file ends after %lu of %lu triangles",
					r->name, r->line + 1, i, np);
			goto out;
		}
		p = r->text;
		cnt = strtol(p, &end, 10);
		if (end == p || (*end && *end != ' ' && *end != '\t')) {
			rc = errbuf_set(eb, -EINVAL,
					"%s:%lu: polygon %lu: expected \"3 a b c\", found \"%.40s\"",
					r->name, r->line, i, r->text);
			goto out;
		}
		if (cnt < 3 || cnt > THESIS_MAX_POLY) {
			rc = errbuf_set(eb, -EINVAL,
					"%s:%lu: polygon %lu: %ld corners (need 3..%d; polygons over 3 are fan-triangulated)",
					r->name, r->line, i, cnt, THESIS_MAX_POLY);
			goto out;
		}
		p = end;
		for (long k = 0; k < cnt; k++) {
			long long v;

			while (*p == ' ' || *p == '\t')
				p++;
			errno = 0;
			v = strtoll(p, &end, 10);
			if (end == p || errno || (*end && *end != ' ' && *end != '\t' && *end != '\r')) {
				rc = errbuf_set(eb, -EINVAL,
						"%s:%lu: polygon %lu: corner %ld is not an integer index (\"%.40s\")",
						r->name, r->line, i, k, *p ? p : "end of line");
				goto out;
			}
			if (v < 0 || (unsigned long long)v >= nv) {
				rc = errbuf_set(eb, -EINVAL,
						"%s:%lu: polygon %lu: index %lld out of range (0..%lu, 0-based)",
						r->name, r->line, i, v, nv ? nv - 1 : 0);
				goto out;
			}
			poly[k] = (uint32_t)v;
			p = end;
		}
		if (strspn(p, " \t\r") != strlen(p)) {
			rc = errbuf_set(eb, -EINVAL,
					"%s:%lu: polygon %lu: %ld corners declared but more data follows (\"%.40s\")",
					r->name, r->line, i, cnt, p);
			goto out;
		}
		if (nt + (size_t)cnt - 2 > MESH_MAX_TRIS) {
			rc = errbuf_set(eb, -EINVAL, "%s:%lu: too many triangles", r->name, r->line);
			goto out;
		}
		if ((rc = reserve(&tris, &cap, nt + (size_t)cnt - 2)))
			goto out;
		for (long k = 1; k + 1 < cnt; k++) {
			uint32_t *t = tris + 3 * nt;

			t[0] = poly[0];
			t[1] = poly[k];
			t[2] = poly[k + 1];
			if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) {
				rc = errbuf_set(eb, -EINVAL,
						"%s:%lu: polygon %lu repeats a vertex (%u %u %u)",
						r->name, r->line, i, t[0], t[1], t[2]);
				goto out;
			}
			nt++;
		}
	}
	if ((rc = next_line(r, eb)) != 0) {
		if (rc > 0)
			rc = errbuf_set(eb, -EINVAL,
					"%s:%lu: unexpected data after the %lu declared triangles: \"%.40s\"",
					r->name, r->line, np, r->text);
		goto out;
	}
	free(m->tris);
	m->tris = tris ? tris : calloc(1, 3 * sizeof(uint32_t));
	tris = NULL;
	m->ntris = (uint32_t)nt;
	if (!m->tris)
		rc = -ENOMEM;
	else
		rc = mesh_validate(m, eb);
out:
	free(tris);
	free(poly);
	free(r);
	if (rc)
		mesh_free(m);
	return rc;
}

int mesh_thesis_load(const char *path, struct mesh *m, struct errbuf *eb)
{
	return mesh_io_load_text(path, mesh_thesis_parse, m, eb);
}

int mesh_thesis_save(const char *path, const struct mesh *m, struct errbuf *eb)
{
	char *text = NULL;
	size_t len = 0;
	FILE *f;
	int rc;

	if ((rc = mesh_validate(m, eb)))
		return rc;
	if (!(f = open_memstream(&text, &len)))
		return -ENOMEM;
	fprintf(f, "%u\n%u\n", m->nverts, m->ntris);
	for (uint32_t i = 0; i < m->nverts; i++)
		fprintf(f, "%.9g %.9g %.9g\n", m->pos[3 * i], m->pos[3 * i + 1], m->pos[3 * i + 2]);
	for (uint32_t t = 0; t < m->ntris; t++)
		fprintf(f, "3 %u %u %u\n", m->tris[3 * t], m->tris[3 * t + 1], m->tris[3 * t + 2]);
	if (fclose(f)) {
		free(text);
		return errbuf_set(eb, -ENOMEM, "%s: out of memory formatting the mesh", path);
	}
	rc = export_write_atomic(path, text, len, eb);
	free(text);
	return rc;
}
