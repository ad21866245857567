/* ply_header.c - the PLY header sanity check that runs before assimp (see ply_header.h). */
#include "host/ply_header.h"

#include <errno.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "host/mesh.h"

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

int ply_header_check(const char *head, size_t len, unsigned long long file_size,
		     const char *name, struct errbuf *eb)
{
	char line[256], elem[64] = "";
	unsigned long long count = 0, need = 0, elem_min = 0, total = 0;
	int binary = -1, lineno = 0;
	size_t pos = 0;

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
				binary = 1;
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
	if (need > file_size - pos)
		return errbuf_set(eb, -EINVAL, "%s: the PLY header declares at least %llu bytes of "
				  "elements but only %llu follow it (count lies or a truncated file)",
				  name, need, file_size - pos);
	return 0;
}
