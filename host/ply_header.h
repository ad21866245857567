/* ply_header.h - checking a PLY file's header against its size before any importer sees it.
 *
 * A PLY header declares element counts; an importer believes them and
 * allocates or loops for that many. ply_header_check refuses, at once, a
 * header that is malformed (no "ply" magic, unknown format or type, no
 * end_header within PLY_HEADER_MAX bytes) or whose counts times the smallest
 * possible element size do not fit in the bytes after the header (so a
 * 1e9-vertex header on a small file is refused in microseconds).
 */
#ifndef HOST_PLY_HEADER_H
#define HOST_PLY_HEADER_H

#include <stddef.h>

#include "common/errbuf.h"

#define PLY_HEADER_MAX 65536	/* bytes read for the header */

/* head: the file's first min(file_size, PLY_HEADER_MAX) bytes (need not be
 * NUL-terminated). Returns 0, or -EINVAL with eb "name: problem". */
int ply_header_check(const char *head, size_t len, unsigned long long file_size,
		     const char *name, struct errbuf *eb);

#endif
