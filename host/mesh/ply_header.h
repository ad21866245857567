/* ply_header.h - checking a PLY file's header against its size before any importer sees it.
 *
 * A PLY header declares element counts; an importer believes them and
 * allocates or loops for that many. ply_header_check refuses, at once, a
 * header that is malformed (no "ply" magic, unknown format or type, no
 * end_header within PLY_HEADER_MAX bytes) or whose counts times the smallest
 * possible element size do not fit in the bytes after the header (so a
 * 1e9-vertex header on a small file is refused in microseconds).
 * ply_check then walks the data itself (see below).
 */
#ifndef HOST_PLY_HEADER_H
#define HOST_PLY_HEADER_H

#include <stddef.h>

#include "common/errbuf.h"

#include <stdint.h>

#define PLY_HEADER_MAX   65536	/* bytes read for the header */
#define PLY_MAX_ELEMENTS 16
#define PLY_MAX_PROPS    32
#define PLY_MAX_LIST     255	/* corners of one face: more is refused */

struct ply_property {
	uint8_t size;		/* bytes of the scalar, or of a list's count */
	uint8_t item;		/* bytes of a list's entry; 0 for a scalar */
};

struct ply_element {
	char name[32];
	unsigned long long count;
	int nprops;
	struct ply_property prop[PLY_MAX_PROPS];
};

struct ply_layout {
	int binary, big_endian;
	size_t header_len;	/* bytes up to and with the end_header line */
	int nelem;
	struct ply_element elem[PLY_MAX_ELEMENTS];
};

/* The header check that also returns the layout. */
int ply_header_parse(const char *head, size_t len, unsigned long long file_size,
		     const char *name, struct ply_layout *L, struct errbuf *eb);

/* head: the file's first min(file_size, PLY_HEADER_MAX) bytes (need not be
 * NUL-terminated). Returns 0, or -EINVAL with eb "name: problem". */
int ply_header_check(const char *head, size_t len, unsigned long long file_size,
		     const char *name, struct errbuf *eb);

/* The whole file: the header check, then every element walked to the exact
 * end of the data: binary lists by their counts (at most PLY_MAX_LIST),
 * ASCII one element per line with exactly the values its properties and
 * list counts say, every value a number. Count lies, truncation, a face
 * with 255 corners, words in the data: refused with the place. O(size). */
int ply_check(const char *data, size_t len, const char *name, struct errbuf *eb);

#endif
