/* keylist.h - a bounded list of trusted static public keys with names, in a
 * private file: the station's allow-list of paired host users and a host
 * user's pinned station keys (issue 11; common/link_trust.h).
 *
 * File: text, mode 0600, one entry a line, "# ..." comments:
 *     <64 hex digits of the X25519 public key> <name>
 * name: 1 to KEYLIST_NAME_MAX printable characters without spaces (the
 * station's board id or serial, a host user's user@host). Saved atomically
 * (temporary file, fsync, rename, directory fsync). */
#ifndef COMMON_KEYLIST_H
#define COMMON_KEYLIST_H

#include <stddef.h>
#include <stdint.h>

#include "common/errbuf.h"
#include "common/noise.h"

#define KEYLIST_MAX      32	/* paired hosts per station, pinned stations per user */
#define KEYLIST_NAME_MAX 63

struct keylist_entry {
	uint8_t key[NOISE_KEY_LEN];
	char name[KEYLIST_NAME_MAX + 1];
};

struct keylist {
	struct keylist_entry e[KEYLIST_MAX];
	size_t n;
};

/* Loads path into kl; a missing file is an empty list (0). A malformed line,
 * a duplicate key or name, more than KEYLIST_MAX entries, or a file that is
 * not a regular file of ours or that group or others may write is refused (-EINVAL, -EPERM, -E2BIG) with "PATH:LINE: problem". */
int keylist_load(const char *path, struct keylist *kl, struct errbuf *eb);
/* Writes kl to path atomically with mode 0600. */
int keylist_save(const char *path, const struct keylist *kl, struct errbuf *eb);

/* Index of key (constant-time over the whole list), or -1. */
int keylist_find_key(const struct keylist *kl, const uint8_t key[NOISE_KEY_LEN]);
/* Index of the entry named name, or -1. */
int keylist_find_name(const struct keylist *kl, const char *name);
/* Adds or renames an entry: 0, -EEXIST if the name is taken by another key,
 * -ENOSPC when full, -EINVAL bad name. */
int keylist_add(struct keylist *kl, const uint8_t key[NOISE_KEY_LEN], const char *name);
/* Removes the entry at index i (0 or -ENOENT). */
int keylist_remove(struct keylist *kl, int i);

#endif
