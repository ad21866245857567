/* library_store.h - the scan library's content-addressed file store: each
 * file is DIR/aa/HASH (HASH its lowercase SHA-256 hex, aa its first two
 * digits), written to DIR/tmp/ first, fsync'd, then renamed into place, so
 * a name always holds the complete file it names. */
#ifndef HOST_LIBRARY_STORE_H
#define HOST_LIBRARY_STORE_H

#include <stdint.h>

#include "common/errbuf.h"
#include "common/sha256.h"

/* Creates DIR (and DIR/tmp) if needed. */
int store_init(const char *dir, struct errbuf *eb);
/* DIR/aa/HASH into out. */
void store_path(const char *dir, const char *hash, char *out, size_t outsz);
/* Copies src into the store while hashing it; hash receives the hex digest
 * and *bytes the size. expect (or NULL): the digest the file must have;
 * -EINVAL (nothing stored) if it differs. A file already stored is kept. */
int store_put(const char *dir, const char *src, const char *expect, char hash[SHA256_HEX],
	      uint64_t *bytes, struct errbuf *eb);
/* Removes HASH; *bytes (or NULL) receives its size. -ENOENT if absent. */
int store_remove(const char *dir, const char *hash, uint64_t *bytes);
/* 0 if the stored file hashes to its name, -ENOENT missing, -EBADMSG altered. */
int store_check(const char *dir, const char *hash);
/* Calls fn for every stored file (hash, size, age in seconds); stops at a
 * non-zero return. Temporary files older than an hour are removed. */
int store_walk(const char *dir, int (*fn)(const char *hash, uint64_t bytes, int64_t age_s,
					  void *ctx), void *ctx, struct errbuf *eb);

#endif
