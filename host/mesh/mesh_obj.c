/* mesh_obj.c - our own strict Wavefront OBJ reader: keeps the file's vertex order, corner UVs, fan-triangulates. */
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "host/mesh/mesh_io.h"

#define OBJ_MAX_LINE  65536
#define OBJ_MAX_POLY  4096

struct farr {
	float *d;
	size_t n, cap;	/* in floats */
};

struct uarr {
	uint32_t *d;
	size_t n, cap;
};

static int farr_push(struct farr *a, const float *v, size_t k)
{
	if (a->n + k > a->cap) {
		size_t nc = a->cap ? a->cap * 2 : 4096;
		float *p;

		while (nc < a->n + k)
			nc *= 2;
		if (!(p = realloc(a->d, nc * sizeof(float))))
			return -ENOMEM;
		a->d = p;
		a->cap = nc;
	}
	memcpy(a->d + a->n, v, k * sizeof(float));
	a->n += k;
	return 0;
}

static int uarr_push(struct uarr *a, const uint32_t *v, size_t k)
{
	if (a->n + k > a->cap) {
		size_t nc = a->cap ? a->cap * 2 : 4096;
		uint32_t *p;

		while (nc < a->n + k)
			nc *= 2;
		if (!(p = realloc(a->d, nc * sizeof(uint32_t))))
			return -ENOMEM;
		a->d = p;
		a->cap = nc;
	}
	memcpy(a->d + a->n, v, k * sizeof(uint32_t));
	a->n += k;
	return 0;
}

/* Parses up to max floats from p; returns how many, -1 on a non-finite one. */
static int parse_floats(const char *p, double *out, int max, const char **rest)
{
	int n = 0;
	char *end;

	while (n < max) {
		double x = strtod(p, &end);

		if (end == p)
			break;
		if (!isfinite(x) || fabs(x) > 3.0e38)
			return -1;
		out[n++] = x;
		p = end;
	}
	*rest = p;
	return n;
}

/* Resolves an OBJ index (1-based, or negative = relative) against count. */
static int resolve(long long v, size_t count, uint32_t *out)
{
	if (v > 0 && (unsigned long long)v <= count) {
		*out = (uint32_t)(v - 1);
		return 0;
	}
	if (v < 0 && (unsigned long long)(-v) <= count) {
		*out = (uint32_t)(count + v);
		return 0;
	}
	return -1;
}

int mesh_obj_parse(const char *buf, size_t len, const char *name, struct mesh *m,
		   struct errbuf *eb)
{
	struct farr pos = { 0 }, vt = { 0 };
	struct uarr tris = { 0 }, tvt = { 0 };
	uint32_t *pv = malloc(OBJ_MAX_POLY * sizeof(uint32_t));
	uint32_t *pt = malloc(OBJ_MAX_POLY * sizeof(uint32_t));
	char *line = malloc(OBJ_MAX_LINE + 1);
	unsigned long lineno = 0;
	size_t off = 0, nfaces = 0;
	int rc = 0, any_vt = 0;

	name = name ? name : "obj";
	memset(m, 0, sizeof(*m));
	if (!pv || !pt || !line) {
		rc = -ENOMEM;
		goto out;
	}
	while (off < len) {
		size_t s = off, e = s, n;
		const char *p, *rest;
		double x[4];
		int k;

		while (e < len && buf[e] != '\n')
			e++;
		off = e < len ? e + 1 : e;
		lineno++;
		n = e - s;
		if (n > OBJ_MAX_LINE) {
			rc = errbuf_set(eb, -EINVAL, "%s:%lu: line longer than %d characters", name,
					lineno, OBJ_MAX_LINE);
			goto out;
		}
		memcpy(line, buf + s, n);
		line[n] = 0;
		if (memchr(line, 0, n)) {
			rc = errbuf_set(eb, -EINVAL, "%s:%lu: NUL byte (binary data, not OBJ text)", name,
					lineno);
			goto out;
		}
		p = line + strspn(line, " \t");
		if (!*p || *p == '#' || *p == '\r')
			continue;
		if (p[0] == 'v' && (p[1] == ' ' || p[1] == '\t')) {
			k = parse_floats(p + 2, x, 3, &rest);
			if (k < 0 || k < 3) {
				rc = errbuf_set(eb, -EINVAL, "%s:%lu: vertex %zu: %s", name, lineno,
						pos.n / 3 + 1,
						k < 0 ? "coordinate is not a finite number"
						      : "expected 3 coordinates");
				goto out;
			}
			if (pos.n / 3 >= MESH_MAX_VERTS) {
				rc = errbuf_set(eb, -EINVAL, "%s:%lu: more than %u vertices", name,
						lineno, MESH_MAX_VERTS);
				goto out;
			}
			float f[3] = { (float)x[0], (float)x[1], (float)x[2] };
			if ((rc = farr_push(&pos, f, 3)))
				goto out;
		} else if (p[0] == 'v' && p[1] == 't' && (p[2] == ' ' || p[2] == '\t')) {
			k = parse_floats(p + 3, x, 2, &rest);
			if (k < 1) {
				rc = errbuf_set(eb, -EINVAL, "%s:%lu: texture coordinate %zu: %s", name,
						lineno, vt.n / 2 + 1,
						k < 0 ? "not a finite number" : "expected u v");
				goto out;
			}
			float f[2] = { (float)x[0], k > 1 ? (float)x[1] : 0.0f };
			if (vt.n / 2 >= MESH_MAX_VERTS) {
				rc = errbuf_set(eb, -EINVAL, "%s:%lu: too many texture coordinates",
						name, lineno);
				goto out;
			}
			if ((rc = farr_push(&vt, f, 2)))
				goto out;
		} else if (p[0] == 'f' && (p[1] == ' ' || p[1] == '\t')) {
			int cnt = 0, has_vt = -1;
			char *end;

			p += 2;
			for (;;) {
				long long iv, it = 0;

				p += strspn(p, " \t\r");
				if (!*p)
					break;
				if (cnt >= OBJ_MAX_POLY) {
					rc = errbuf_set(eb, -EINVAL, "%s:%lu: face with more than %d corners",
							name, lineno, OBJ_MAX_POLY);
					goto out;
				}
				errno = 0;
				iv = strtoll(p, &end, 10);
				if (end == p || errno) {
					rc = errbuf_set(eb, -EINVAL,
							"%s:%lu: face corner %d: expected a vertex index, found \"%.30s\"",
							name, lineno, cnt + 1, p);
					goto out;
				}
				p = end;
				int this_vt = 0;
				if (*p == '/') {
					p++;
					if (*p != '/') {
						it = strtoll(p, &end, 10);
						if (end == p) {
							rc = errbuf_set(eb, -EINVAL,
									"%s:%lu: face corner %d: bad texture index",
									name, lineno, cnt + 1);
							goto out;
						}
						p = end;
						this_vt = 1;
					}
					if (*p == '/') {
						p++;
						(void)strtoll(p, &end, 10);
						p = end;	/* normals are recomputed, not read */
					}
				}
				if (*p && *p != ' ' && *p != '\t' && *p != '\r') {
					rc = errbuf_set(eb, -EINVAL,
							"%s:%lu: face corner %d: unexpected \"%.30s\"", name,
							lineno, cnt + 1, p);
					goto out;
				}
				if (resolve(iv, pos.n / 3, &pv[cnt])) {
					rc = errbuf_set(eb, -EINVAL,
							"%s:%lu: face corner %d: vertex index %lld out of range (%zu vertices so far)",
							name, lineno, cnt + 1, iv, pos.n / 3);
					goto out;
				}
				if (has_vt >= 0 && has_vt != this_vt) {
					rc = errbuf_set(eb, -EINVAL,
							"%s:%lu: face mixes corners with and without texture indices",
							name, lineno);
					goto out;
				}
				has_vt = this_vt;
				if (this_vt && resolve(it, vt.n / 2, &pt[cnt])) {
					rc = errbuf_set(eb, -EINVAL,
							"%s:%lu: face corner %d: texture index %lld out of range (%zu so far)",
							name, lineno, cnt + 1, it, vt.n / 2);
					goto out;
				}
				cnt++;
			}
			if (cnt < 3) {
				rc = errbuf_set(eb, -EINVAL, "%s:%lu: face with %d corners (need >= 3)",
						name, lineno, cnt);
				goto out;
			}
			if (tris.n / 3 + cnt > MESH_MAX_TRIS) {
				rc = errbuf_set(eb, -EINVAL, "%s:%lu: too many triangles", name, lineno);
				goto out;
			}
			for (int c = 1; c + 1 < cnt; c++) {
				uint32_t t[3] = { pv[0], pv[c], pv[c + 1] };
				uint32_t u[3] = { has_vt ? pt[0] : UINT32_MAX, has_vt ? pt[c] : UINT32_MAX,
						  has_vt ? pt[c + 1] : UINT32_MAX };

				if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2]) {
					rc = errbuf_set(eb, -EINVAL,
							"%s:%lu: face repeats vertex (%u %u %u, 1-based +1)",
							name, lineno, t[0] + 1, t[1] + 1, t[2] + 1);
					goto out;
				}
				if ((rc = uarr_push(&tris, t, 3)) || (rc = uarr_push(&tvt, u, 3)))
					goto out;
			}
			any_vt |= has_vt;
			nfaces++;
		}
		/* vn, vp, g, o, s, usemtl, mtllib, l, p: not geometry we keep. */
	}
	if (!pos.n || !tris.n) {
		rc = errbuf_set(eb, -EINVAL, "%s: no %s (not an OBJ mesh?)", name,
				!pos.n ? "vertices" : "faces");
		goto out;
	}
	if ((rc = mesh_alloc(m, (uint32_t)(pos.n / 3), (uint32_t)(tris.n / 3))))
		goto out;
	memcpy(m->pos, pos.d, pos.n * sizeof(float));
	memcpy(m->tris, tris.d, tris.n * sizeof(uint32_t));
	if (any_vt) {
		m->corner_uv = malloc(tris.n * 2 * sizeof(float));
		m->uv = calloc(pos.n / 3 * 2 + 1, sizeof(float));
		uint8_t *seen = calloc(pos.n / 3 + 1, 1);
		if (!m->corner_uv || !m->uv || !seen) {
			free(seen);
			rc = -ENOMEM;
			goto out;
		}
		for (size_t c = 0; c < tris.n; c++) {
			float u = 0, v = 0;

			if (tvt.d[c] != UINT32_MAX) {
				u = vt.d[2 * tvt.d[c]];
				v = vt.d[2 * tvt.d[c] + 1];
			}
			m->corner_uv[2 * c] = u;
			m->corner_uv[2 * c + 1] = v;
			if (!seen[tris.d[c]]) {
				seen[tris.d[c]] = 1;
				m->uv[2 * tris.d[c]] = u;
				m->uv[2 * tris.d[c] + 1] = v;
			}
		}
		free(seen);
	}
	rc = mesh_validate(m, eb);
out:
	free(pos.d);
	free(vt.d);
	free(tris.d);
	free(tvt.d);
	free(pv);
	free(pt);
	free(line);
	if (rc)
		mesh_free(m);
	return rc;
}

int mesh_obj_load(const char *path, struct mesh *m, struct errbuf *eb)
{
	return mesh_io_load_text(path, mesh_obj_parse, m, eb);
}
