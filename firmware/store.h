/* store.h - the station's scan store: one directory of scans, each a texture
 * (binary PPM, "<id>.ppm") plus its metadata JSON ("<id>.json").
 *
 * Atomicity: every file is written through common/atomic_file (a temporary
 * name ".tmp-*" in the same directory, fsync'ed, renamed into place, the
 * directory fsync'ed).
 * The texture goes first, the metadata JSON last: the JSON is what makes a
 * scan listed, so a crash or power cut never leaves a torn or half-listed
 * scan. store_open removes leftover temporary files and any texture without
 * metadata. Files whose names the store does not use are left alone.
 *
 * Integrity: the metadata records the texture's size and SHA-256. A scan
 * whose JSON does not parse, or whose texture is missing or differs in size
 * or hash, is listed as damaged and never served (store_texture_path and
 * store_get_meta refuse it). Hashes are verified on first list/get after
 * open and again whenever the texture file changes (size, mtime, inode).
 *
 * Limit: usage is the sum of the sizes of the store's scan files. A save
 * that would take usage past the limit fails with -ENOSPC and a message
 * saying how much is needed and free; the store never evicts scans by
 * itself (deleting a scan is the operator's decision).
 *
 * Ids: "YYYYMMDDTHHMMSSZ-NNNN" from the scan's start time (UTC), unique and
 * strictly increasing in string order within a store (if the clock steps
 * back or two scans share a second, the counter grows from the last id).
 * Every id argument is checked: 1..47 characters of [A-Za-z0-9_-] (so an id
 * can never be a path: no '/', no '..'); others give -EINVAL.
 *
 * Threads: every function is safe to call from several threads (one mutex
 * per store; hashing for verification runs outside it, so a list that
 * verifies large textures does not hold up a save). Files a reader opened
 * stay readable after store_delete.
 */
#ifndef FIRMWARE_STORE_H
#define FIRMWARE_STORE_H

#include <stddef.h>
#include <stdint.h>

#include "common/atomic_file.h"
#include "common/errbuf.h"
#include "common/image.h"
#include "common/scanmeta.h"

#define STORE_TMP_PREFIX   ATOMIC_FILE_TMP_PREFIX
#define STORE_TEXTURE_EXT  ".ppm"
#define STORE_META_EXT     ".json"

enum store_status {
	STORE_OK = 0,
	STORE_DAMAGED,		/* listed so the operator sees it, never served */
};

struct store_entry {
	char id[SCANMETA_ID_MAX];
	enum store_status status;
	char problem[160];	/* why damaged; "" when STORE_OK */
	struct scan_meta meta;	/* valid when STORE_OK (zeroed if the JSON is bad) */
};

struct store;

/* Opens (creating it, mode 0750, if missing; the parent must exist) the
 * store in dir with a limit of limit_bytes (> 0), cleans leftovers and
 * indexes the scans. Returns NULL with errno set and eb saying why. */
struct store *store_open(const char *dir, uint64_t limit_bytes, struct errbuf *eb);
/* Closes; accepts NULL. */
void store_close(struct store *s);
/* Leftover files (temporary files, textures without metadata) store_open
 * removed; each removal is also logged at info level. */
size_t store_cleaned(struct store *s);

/* Saves a scan. meta is read for everything the scanner knows and updated
 * with what the store assigns: format, id, time_unix (set to now if 0),
 * texture_file, texture_bytes, texture_sha256, firmware_version (if empty).
 * img must be RGB (3 channels) with img->width == meta->columns and
 * img->height == meta->rows. The metadata is validated (scanmeta_validate)
 * before anything is written. The new id is copied to id_out (may be NULL).
 * Returns 0; -EINVAL (bad meta/image, eb names the field), -ENOSPC (limit,
 * or the file system is full; nothing is left behind), -EIO or another
 * -errno from the file system. Takes as long as writing and fsync'ing the
 * texture: call it from the scan thread, not a real-time one. */
int store_save(struct store *s, struct scan_meta *meta, const struct image *img,
	       char id_out[SCANMETA_ID_MAX], struct errbuf *eb);

/* Lists every scan in id order (ok and damaged). *entries is malloc'd (the
 * caller frees it with free()), *n the count; an empty store gives
 * *entries == NULL, *n == 0. May hash textures not yet verified. */
int store_list(struct store *s, struct store_entry **entries, size_t *n,
	       struct errbuf *eb);

/* Metadata of one scan. -EINVAL bad id, -ENOENT unknown, -EBADMSG damaged
 * (meta filled if its JSON parsed). */
int store_get_meta(struct store *s, const char *id, struct scan_meta *meta,
		   struct errbuf *eb);

/* Absolute-or-relative path (dir + "/" + file) of the scan's texture or of
 * its metadata JSON, for chunked reads, into buf (len bytes). Same errors as
 * store_get_meta, plus -ENAMETOOLONG. The file is verified before its path
 * is given. */
int store_texture_path(struct store *s, const char *id, char *buf, size_t len,
		       struct errbuf *eb);
int store_meta_path(struct store *s, const char *id, char *buf, size_t len,
		    struct errbuf *eb);

/* Deletes a scan (ok or damaged): the JSON first (unlists it), fsync of the
 * directory, then the texture. -EINVAL bad id, -ENOENT unknown, -EIO (or
 * another -errno) if that fsync failed: the scan is unlisted but its
 * deletion may not survive a power cut. */
int store_delete(struct store *s, const char *id, struct errbuf *eb);

/* Bytes used by the store's scans and the configured limit. */
void store_usage(struct store *s, uint64_t *used, uint64_t *limit);

/* 0 if id is acceptable as a scan id (see above), -EINVAL otherwise. */
int store_check_id(const char *id);

#endif
