/* ply_header.c - the PLY header sanity check that runs before assimp (see ply_header.h). */
#include "host/mesh/ply_header.h"

#include <errno.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "host/mesh/mesh.h"

/* Bytes of one binary scalar of a PLY type, 0 if unknown. */
static int ply_type_size(const char *t)
{
	static const struct { const char *name; int size; } types[] = {
		{ "char", 1 }, { "uchar", 1 }, { "int8", 1 }, { "uint8", 1 },
		{ "short", 2 }, { "ushort", 2 }, { "int16", 2 }, { "uint16", 2 },
		{ "int", 4 }, { "uint", 4 }, { "int32", 4 }, { "uint32", 4 },
		{ "float", 4 }, { "float32", 4 }, { "double", 8 }, { "float64", 8 },
	};

	for (size_t i = 0; i < sizeof(types) / sizeof(types[0]); i++)
		if (!strcmp(t, types[i].name))
			return types[i].size;
	return 0;
}

/* Splits line (modified) into at most max white-space separated words. */
static int split(char *line, char **w, int max)
{
	int n = 0;

	for (char *tok = strtok(line, " \t\r"); tok && n < max; tok = strtok(NULL, " \t\r"))
		w[n++] = tok;
	return n;
}

int ply_header_parse(const char *head, size_t len, unsigned long long file_size,
		     const char *name, struct ply_layout *L, struct errbuf *eb)
{
	char line[256], elem[64] = "";
	unsigned long long count = 0, need = 0, elem_min = 0, total = 0;
	int binary = -1, lineno = 0;
	size_t pos = 0;

	memset(L, 0, sizeof(*L));

	if (len < 4 || memcmp(head, "ply", 3) || (head[3] != '\n' && head[3] != '\r'))
		return errbuf_set(eb, -EINVAL, "%s: not a PLY file (no 'ply' magic line)", name);
	for (;;) {
		const char *nl = memchr(head + pos, '\n', len - pos);
		size_t n = nl ? (size_t)(nl - (head + pos)) : 0;
		char *w[8];
		int nw;

		if (!nl)
			return errbuf_set(eb, -EINVAL, "%s: the PLY header has no end_header in its "
					  "first %zu bytes", name, len);
		lineno++;
		if (n >= sizeof(line))
			return errbuf_set(eb, -EINVAL, "%s:%d: PLY header line too long", name, lineno);
		memcpy(line, head + pos, n);
		line[n] = 0;
		if (memchr(line, 0, n))
			return errbuf_set(eb, -EINVAL, "%s:%d: NUL byte in the PLY header", name,
					  lineno);
		pos += n + 1;
		nw = split(line, w, 8);
		if (lineno == 1 || !nw || !strcmp(w[0], "comment") || !strcmp(w[0], "obj_info"))
			continue;
		if (!strcmp(w[0], "format")) {
			if (nw != 3 || binary >= 0)
				return errbuf_set(eb, -EINVAL, "%s:%d: bad PLY format line", name, lineno);
			if (!strcmp(w[1], "ascii"))
				binary = 0;
			else if (!strcmp(w[1], "binary_little_endian") ||
				 !strcmp(w[1], "binary_big_endian"))
				binary = 1, L->big_endian = !strcmp(w[1], "binary_big_endian");
			else
				return errbuf_set(eb, -EINVAL, "%s:%d: unknown PLY format '%s'", name,
						  lineno, w[1]);
		} else if (!strcmp(w[0], "element") || !strcmp(w[0], "end_header")) {
			if (count && !elem_min)
				return errbuf_set(eb, -EINVAL, "%s: PLY element '%s' has no properties",
						  name, elem);
			if (elem_min && count > (UINT64_MAX / 2) / elem_min)
				return errbuf_set(eb, -EINVAL, "%s: PLY element count overflows", name);
			need += count * elem_min;
			if (need > (UINT64_MAX / 4))
				return errbuf_set(eb, -EINVAL, "%s: PLY element count overflows", name);
			if (!strcmp(w[0], "end_header"))
				break;
			if (nw != 3)
				return errbuf_set(eb, -EINVAL, "%s:%d: bad PLY element line", name, lineno);
			{
				char *end;

				errno = 0;
				if (w[2][0] < '0' || w[2][0] > '9' ||
				    ((count = strtoull(w[2], &end, 10)), errno || *end))
					return errbuf_set(eb, -EINVAL, "%s:%d: bad PLY element count '%s'",
							  name, lineno, w[2]);
			}
			if (count > MESH_MAX_TRIS || (total += count) > 2ull * MESH_MAX_TRIS)
				return errbuf_set(eb, -EINVAL, "%s:%d: PLY element '%s' count %llu is "
						  "over the limit of %u", name, lineno, w[1], count,
						  MESH_MAX_TRIS);
			snprintf(elem, sizeof(elem), "%s", w[1]);
			elem_min = 0;
			if (L->nelem == PLY_MAX_ELEMENTS)
				return errbuf_set(eb, -EINVAL, "%s:%d: more than %d PLY elements", name,
						  lineno, PLY_MAX_ELEMENTS);
			snprintf(L->elem[L->nelem].name, sizeof(L->elem[0].name), "%s", w[1]);
			L->elem[L->nelem++].count = count;
		} else if (!strcmp(w[0], "property")) {
			int list = nw >= 2 && !strcmp(w[1], "list");
			int sz = list ? (nw == 5 ? ply_type_size(w[2]) : 0)
				      : (nw == 3 ? ply_type_size(w[1]) : 0);

			if (!*elem)
				return errbuf_set(eb, -EINVAL, "%s:%d: PLY property before any element",
						  name, lineno);
			if (!sz || (list && !ply_type_size(w[3])))
				return errbuf_set(eb, -EINVAL, "%s:%d: bad PLY property line", name,
						  lineno);
			elem_min += binary ? (unsigned)sz : 2;	/* ascii: a digit and a separator */
			{
				struct ply_element *e = &L->elem[L->nelem - 1];

				if (e->nprops == PLY_MAX_PROPS)
					return errbuf_set(eb, -EINVAL, "%s:%d: more than %d properties in "
							  "PLY element '%s'", name, lineno, PLY_MAX_PROPS,
							  elem);
				e->prop[e->nprops].size = (uint8_t)sz;
				e->prop[e->nprops++].item = list ? (uint8_t)ply_type_size(w[3]) : 0;
			}
		} else {
			return errbuf_set(eb, -EINVAL, "%s:%d: unknown PLY header keyword '%s'", name,
					  lineno, w[0]);
		}
		if (binary < 0)
			return errbuf_set(eb, -EINVAL, "%s:%d: PLY header without a format line",
					  name, lineno);
	}
	if (binary < 0)
		return errbuf_set(eb, -EINVAL, "%s: PLY header without a format line", name);
	L->binary = binary;
	L->header_len = pos;
	if (need > file_size - pos)
		return errbuf_set(eb, -EINVAL, "%s: the PLY header declares at least %llu bytes of "
				  "elements but only %llu follow it (count lies or a truncated file)",
				  name, need, file_size - pos);
	return 0;
}

int ply_header_check(const char *head, size_t len, unsigned long long file_size,
		     const char *name, struct errbuf *eb)
{
	struct ply_layout L;

	return ply_header_parse(head, len, file_size, name, &L, eb);
}

static uint32_t ply_get_count(const uint8_t *p, int size, int big)
{
	uint32_t v = 0;

	for (int i = 0; i < size; i++)
		v |= (uint32_t)p[big ? i : size - 1 - i] << (8 * (size - 1 - i));
	return v;
}

/* Binary body: walk every element, list by list, to the exact end. */
static int ply_walk_binary(const struct ply_layout *L, const uint8_t *d, size_t len,
			   const char *name, struct errbuf *eb)
{
	size_t at = L->header_len;

	for (int e = 0; e < L->nelem; e++) {
		const struct ply_element *el = &L->elem[e];
		unsigned long long i;

		for (i = 0; i < el->count; i++)
			for (int k = 0; k < el->nprops; k++) {
				const struct ply_property *pr = &el->prop[k];
				uint64_t n;

				if (len - at < pr->size)
					goto short_data;
				if (!pr->item) {
					at += pr->size;
					continue;
				}
				n = ply_get_count(d + at, pr->size, L->big_endian);
				at += pr->size;
				if (k == 0 && n < 3 && !strcmp(el->name, "face"))
					return errbuf_set(eb, -EINVAL, "%s: PLY face %llu has %llu corners "
							  "(need at least 3)", name, i,
							  (unsigned long long)n);
				if (n > PLY_MAX_LIST)
					return errbuf_set(eb, -EINVAL, "%s: PLY %s %llu has a list of %llu "
							  "entries (at most %d)", name, el->name, i,
							  (unsigned long long)n, PLY_MAX_LIST);
				if ((len - at) / pr->item < n)
					goto short_data;
				at += n * pr->item;
			}
		continue;
short_data:
		return errbuf_set(eb, -EINVAL, "%s: the PLY data ends inside %s %llu of the %llu the "
				  "header declares (count lies or a truncated file)", name,
				  el->name, i, el->count);
	}
	if (at != len)
		return errbuf_set(eb, -EINVAL, "%s: %zu bytes after the last PLY element the header "
				  "declares (count lies)", name, len - at);
	return 0;
}

/* One number token: an integer or a float as PLY's ascii writers print them. */
static int ply_number(const char *s, const char *end, double *v)
{
	char tmp[64], *e;
	size_t n = (size_t)(end - s);

	if (n == 0 || n >= sizeof(tmp))
		return -1;
	memcpy(tmp, s, n);
	tmp[n] = 0;
	*v = strtod(tmp, &e);
	return *e ? -1 : 0;
}

/* ASCII body: one element per line (what every writer does), each line with
 * exactly the tokens its properties and list counts say. */
static int ply_walk_ascii(const struct ply_layout *L, const char *d, size_t len,
			  const char *name, struct errbuf *eb)
{
	size_t at = L->header_len;
	unsigned long long line = 0;

	for (int e = 0; e < L->nelem; e++) {
		const struct ply_element *el = &L->elem[e];

		for (unsigned long long i = 0; i < el->count; i++) {
			const char *p = d + at, *end = memchr(p, '\n', len - at);
			int k = 0;
			uint64_t left = 0;

			line++;
			if (!end)
				end = d + len;
			if (p == end && at >= len)
				return errbuf_set(eb, -EINVAL, "%s: the PLY data ends at %s %llu of the "
						  "%llu the header declares (count lies or a truncated "
						  "file)", name, el->name, i, el->count);
			for (;;) {
				const char *t;
				double v;

				while (p < end && (*p == ' ' || *p == '\t' || *p == '\r'))
					p++;
				if (p == end)
					break;
				t = p;
				while (p < end && *p != ' ' && *p != '\t' && *p != '\r')
					p++;
				if (ply_number(t, p, &v))
					return errbuf_set(eb, -EINVAL, "%s: PLY data line %llu (%s %llu): "
							  "'%.*s' is not a number", name, line, el->name,
							  i, (int)(p - t > 20 ? 20 : p - t), t);
				if (left) {
					left--;
				} else if (k < el->nprops) {
					if (el->prop[k].item) {
						if (v < 0 || v > PLY_MAX_LIST || v != (double)(int)v)
							return errbuf_set(eb, -EINVAL, "%s: PLY data line "
									  "%llu (%s %llu): bad list count "
									  "%g", name, line, el->name, i, v);
						left = (uint64_t)v;
						if (k == 0 && left < 3 && !strcmp(el->name, "face"))
							return errbuf_set(eb, -EINVAL, "%s: PLY face "
									  "%llu has %llu corners (need at "
									  "least 3)", name, i,
									  (unsigned long long)left);
					}
					k++;
				} else {
					return errbuf_set(eb, -EINVAL, "%s: PLY data line %llu (%s %llu) has "
							  "more values than its properties", name, line,
							  el->name, i);
				}
			}
			if (k < el->nprops || left)
				return errbuf_set(eb, -EINVAL, "%s: PLY data line %llu (%s %llu) has "
						  "fewer values than its properties (count lies or a "
						  "truncated file)", name, line, el->name, i);
			at = (size_t)(end - d) + (end < d + len);
		}
	}
	for (; at < len; at++)
		if (d[at] != ' ' && d[at] != '\n' && d[at] != '\r' && d[at] != '\t')
			return errbuf_set(eb, -EINVAL, "%s: data after the last PLY element the "
					  "header declares (count lies)", name);
	return 0;
}

int ply_check(const char *data, size_t len, const char *name, struct errbuf *eb)
{
	struct ply_layout L;
	int rc = ply_header_parse(data, len < PLY_HEADER_MAX ? len : PLY_HEADER_MAX, len, name, &L,
				  eb);

	if (rc)
		return rc;
	return L.binary ? ply_walk_binary(&L, (const uint8_t *)data, len, name, eb)
			: ply_walk_ascii(&L, data, len, name, eb);
}
