/* store.c - the scan store: atomic texture + metadata files in one
 * directory, an in-memory index, lazy SHA-256 verification, a size limit. */
#include "firmware/store.h"

#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "common/atomic_file.h"
#include "common/log.h"
#include "common/sha256.h"
#include "common/version.h"

/* Pixels written (and hashed) per write() call. */
#define STORE_WRITE_CHUNK  (4u << 20)
/* Largest per-second counter of an id ("-NNNN"). */
#define STORE_ID_COUNTER_MAX  9999

struct store_scan {
	char id[SCANMETA_ID_MAX];
	struct scan_meta meta;
	int json_ok;		/* the JSON parsed and matches its name */
	char problem[160];	/* set when the scan is damaged */
	uint64_t json_bytes, texture_bytes;	/* on disk, for usage */
	/* Verification cache: the texture's identity when last hashed. */
	int verified;		/* 0 not yet, 1 ok, -1 damaged */
	dev_t dev;
	ino_t ino;
	off_t size;
	struct timespec mtime, ctime;
};

struct store {
	pthread_mutex_t mu;
	char *dir;
	int dirfd;
	uint64_t limit, used, reserved;
	struct store_scan *scans;	/* sorted by id */
	size_t n, cap;
	int64_t last_t;			/* time and counter of the greatest id */
	int last_counter;
	size_t cleaned;
};

int store_check_id(const char *id)
{
	return scanmeta_check_id(id, NULL);
}

static int store_bad_id(const char *id, struct errbuf *eb)
{
	return errbuf_set(eb, -EINVAL, "scan id \"%.60s\" is not valid (1..%d of A-Z a-z 0-9 - _)",
			  id ? id : "(null)", SCANMETA_ID_MAX - 1);
}

/* Parses "YYYYMMDDTHHMMSSZ-NNNN"; -EINVAL if the id has another form. */
static int store_parse_id(const char *id, int64_t *t, int *counter)
{
	struct tm tm = { 0 };
	int y, mo, d, h, mi, s, c, len = 0;

	if (sscanf(id, "%4d%2d%2dT%2d%2d%2dZ-%4d%n", &y, &mo, &d, &h, &mi, &s, &c, &len) != 7 ||
	    len != 21 || id[21] != '\0')
		return -EINVAL;
	tm.tm_year = y - 1900;
	tm.tm_mon = mo - 1;
	tm.tm_mday = d;
	tm.tm_hour = h;
	tm.tm_min = mi;
	tm.tm_sec = s;
	*t = (int64_t)timegm(&tm);
	*counter = c;
	return 0;
}

/* Next id after the greatest one, for a scan started at time t. */
static void store_next_id(struct store *s, int64_t t, char id[SCANMETA_ID_MAX])
{
	struct tm tm;
	time_t tt;

	if (t > s->last_t) {
		s->last_t = t;
		s->last_counter = 1;
	} else if (s->last_counter < STORE_ID_COUNTER_MAX) {
		s->last_counter++;
	} else {
		s->last_t++;
		s->last_counter = 1;
	}
	tt = (time_t)s->last_t;
	gmtime_r(&tt, &tm);
	snprintf(id, SCANMETA_ID_MAX, "%04d%02d%02dT%02d%02d%02dZ-%04d", tm.tm_year + 1900,
		 tm.tm_mon + 1, tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec, s->last_counter);
}

static void store_note_id(struct store *s, const char *id)
{
	int64_t t;
	int c;

	if (store_parse_id(id, &t, &c) == 0 &&
	    (t > s->last_t || (t == s->last_t && c > s->last_counter))) {
		s->last_t = t;
		s->last_counter = c;
	}
}

static size_t store_find(const struct store *s, const char *id)
{
	size_t lo = 0, hi = s->n;

	while (lo < hi) {
		size_t mid = lo + (hi - lo) / 2;
		int c = strcmp(s->scans[mid].id, id);

		if (c == 0)
			return mid;
		if (c < 0)
			lo = mid + 1;
		else
			hi = mid;
	}
	return SIZE_MAX;
}

/* Inserts a zeroed scan for id in order; returns it or NULL (ENOMEM). */
static struct store_scan *store_insert(struct store *s, const char *id)
{
	size_t pos = 0;

	if (s->n == s->cap) {
		size_t cap = s->cap ? s->cap * 2 : 16;
		struct store_scan *p = realloc(s->scans, cap * sizeof(*p));

		if (!p)
			return NULL;
		s->scans = p;
		s->cap = cap;
	}
	while (pos < s->n && strcmp(s->scans[pos].id, id) < 0)
		pos++;
	memmove(&s->scans[pos + 1], &s->scans[pos], (s->n - pos) * sizeof(*s->scans));
	memset(&s->scans[pos], 0, sizeof(*s->scans));
	snprintf(s->scans[pos].id, sizeof(s->scans[pos].id), "%s", id);
	s->n++;
	return &s->scans[pos];
}

/* "<id><ext>" if name has that form with a valid id; else 0. */
static int store_split(const char *name, const char *ext, char id[SCANMETA_ID_MAX])
{
	size_t n = strlen(name), e = strlen(ext);

	if (n <= e || n - e >= SCANMETA_ID_MAX || strcmp(name + n - e, ext) != 0)
		return 0;
	memcpy(id, name, n - e);
	id[n - e] = '\0';
	return store_check_id(id) == 0;
}

static uint64_t store_file_size(int dirfd, const char *name)
{
	struct stat sb;

	return fstatat(dirfd, name, &sb, AT_SYMLINK_NOFOLLOW) == 0 ? (uint64_t)sb.st_size : 0;
}

/* Loads the JSON of a listed scan into sc (damaged if it is bad). */
static void store_load_meta(struct store *s, struct store_scan *sc)
{
	char path[4096 + 64], want[SCANMETA_STR_MAX];
	struct errbuf eb = { "" };

	snprintf(path, sizeof(path), "%s/%s%s", s->dir, sc->id, STORE_META_EXT);
	snprintf(want, sizeof(want), "%s%s", sc->id, STORE_TEXTURE_EXT);
	if (scanmeta_load(path, &sc->meta, &eb) != 0) {
		snprintf(sc->problem, sizeof(sc->problem), "metadata: %s", eb.msg);
		memset(&sc->meta, 0, sizeof(sc->meta));
		sc->verified = -1;
	} else if (strcmp(sc->meta.id, sc->id) != 0 || strcmp(sc->meta.texture_file, want) != 0) {
		snprintf(sc->problem, sizeof(sc->problem),
			 "metadata names scan \"%s\" / texture \"%s\", not its own", sc->meta.id,
			 sc->meta.texture_file);
		memset(&sc->meta, 0, sizeof(sc->meta));
		sc->verified = -1;
	} else {
		sc->json_ok = 1;
	}
}

/* Removes a leftover file at open. */
static void store_remove_leftover(struct store *s, const char *name, const char *why)
{
	if (unlinkat(s->dirfd, name, 0) == 0) {
		log_info("store %s: removed %s (%s)", s->dir, name, why);
		s->cleaned++;
	} else {
		log_warn("store %s: cannot remove %s (%s): %s", s->dir, name, why, strerror(errno));
	}
}

/* Cleans leftovers and builds the index. */
static int store_scan_dir(struct store *s, struct errbuf *eb)
{
	int fd = dup(s->dirfd);
	DIR *d = fd >= 0 ? fdopendir(fd) : NULL;
	char **textures = NULL;
	size_t ntex = 0, captex = 0;
	struct dirent *de;
	char id[SCANMETA_ID_MAX];
	int rc = 0;

	if (!d) {
		rc = -errno;
		if (fd >= 0)
			close(fd);
		return errbuf_set(eb, rc, "store %s: %s", s->dir, strerror(-rc));
	}
	while ((de = readdir(d))) {
		if (strncmp(de->d_name, STORE_TMP_PREFIX, strlen(STORE_TMP_PREFIX)) == 0) {
			store_remove_leftover(s, de->d_name, "temporary file of an interrupted write");
		} else if (store_split(de->d_name, STORE_META_EXT, id)) {
			if (!store_insert(s, id)) {
				rc = -ENOMEM;
				break;
			}
		} else if (store_split(de->d_name, STORE_TEXTURE_EXT, id)) {
			if (ntex == captex) {
				size_t cap = captex ? captex * 2 : 16;
				char **p = realloc(textures, cap * sizeof(*p));

				if (!p) {
					rc = -ENOMEM;
					break;
				}
				textures = p;
				captex = cap;
			}
			if (!(textures[ntex] = strdup(id))) {
				rc = -ENOMEM;
				break;
			}
			ntex++;
		}
	}
	closedir(d);
	for (size_t i = 0; i < ntex; i++) {
		if (rc == 0 && store_find(s, textures[i]) == SIZE_MAX) {
			char name[SCANMETA_ID_MAX + 8];

			snprintf(name, sizeof(name), "%s%s", textures[i], STORE_TEXTURE_EXT);
			store_remove_leftover(s, name, "texture without metadata");
		}
		free(textures[i]);
	}
	free(textures);
	if (rc)
		return errbuf_set(eb, rc, "store %s: out of memory indexing", s->dir);
	if (s->cleaned)
		fsync(s->dirfd);
	for (size_t i = 0; i < s->n; i++) {
		struct store_scan *sc = &s->scans[i];
		char name[SCANMETA_ID_MAX + 8];

		store_load_meta(s, sc);
		snprintf(name, sizeof(name), "%s%s", sc->id, STORE_META_EXT);
		sc->json_bytes = store_file_size(s->dirfd, name);
		snprintf(name, sizeof(name), "%s%s", sc->id, STORE_TEXTURE_EXT);
		sc->texture_bytes = store_file_size(s->dirfd, name);
		s->used += sc->json_bytes + sc->texture_bytes;
		store_note_id(s, sc->id);
	}
	return 0;
}

struct store *store_open(const char *dir, uint64_t limit_bytes, struct errbuf *eb)
{
	struct store *s;
	int rc;

	if (!dir || !*dir || strlen(dir) > 4000 || limit_bytes == 0) {
		errbuf_set(eb, -EINVAL, "store: %s", !dir || !*dir ? "no directory given" :
			   limit_bytes == 0 ? "limit of 0 bytes" : "directory path too long");
		errno = EINVAL;
		return NULL;
	}
	if (mkdir(dir, 0750) == 0) {
		/* the new directory's own entry must survive a power cut too */
		rc = atomic_file_sync_dir_of(dir);
		if (rc) {
			errbuf_set(eb, rc, "store %s: created, but fsync of its parent failed: %s", dir,
				   strerror(-rc));
			errno = -rc;
			return NULL;
		}
	} else if (errno != EEXIST) {
		rc = errno;
		errbuf_set(eb, -rc, "store %s: cannot create: %s", dir, strerror(rc));
		errno = rc;
		return NULL;
	}
	s = calloc(1, sizeof(*s));
	if (!s || !(s->dir = strdup(dir))) {
		free(s);
		errbuf_set(eb, -ENOMEM, "store %s: out of memory", dir);
		errno = ENOMEM;
		return NULL;
	}
	pthread_mutex_init(&s->mu, NULL);
	s->limit = limit_bytes;
	s->last_t = INT64_MIN;
	s->dirfd = open(dir, O_RDONLY | O_DIRECTORY | O_CLOEXEC);
	if (s->dirfd < 0) {
		rc = -errno;
		errbuf_set(eb, rc, "store %s: %s", dir, strerror(-rc));
		goto err;
	}
	rc = store_scan_dir(s, eb);
	if (rc)
		goto err;
	return s;
err:
	store_close(s);
	errno = -rc;
	return NULL;
}

void store_close(struct store *s)
{
	if (!s)
		return;
	if (s->dirfd >= 0)
		close(s->dirfd);
	pthread_mutex_destroy(&s->mu);
	free(s->scans);
	free(s->dir);
	free(s);
}

size_t store_cleaned(struct store *s)
{
	size_t n;

	pthread_mutex_lock(&s->mu);
	n = s->cleaned;
	pthread_mutex_unlock(&s->mu);
	return n;
}

void store_usage(struct store *s, uint64_t *used, uint64_t *limit)
{
	pthread_mutex_lock(&s->mu);
	if (used)
		*used = s->used;
	if (limit)
		*limit = s->limit;
	pthread_mutex_unlock(&s->mu);
}

static int store_same_stat(const struct store_scan *sc, const struct stat *sb)
{
	return sc->dev == sb->st_dev && sc->ino == sb->st_ino && sc->size == sb->st_size &&
	       sc->mtime.tv_sec == sb->st_mtim.tv_sec && sc->mtime.tv_nsec == sb->st_mtim.tv_nsec &&
	       sc->ctime.tv_sec == sb->st_ctim.tv_sec && sc->ctime.tv_nsec == sb->st_ctim.tv_nsec;
}

static void store_remember_stat(struct store_scan *sc, const struct stat *sb)
{
	sc->dev = sb->st_dev;
	sc->ino = sb->st_ino;
	sc->size = sb->st_size;
	sc->mtime = sb->st_mtim;
	sc->ctime = sb->st_ctim;
}

static int store_stat_equal(const struct stat *a, const struct stat *b)
{
	return a->st_dev == b->st_dev && a->st_ino == b->st_ino && a->st_size == b->st_size &&
	       a->st_mtim.tv_sec == b->st_mtim.tv_sec && a->st_mtim.tv_nsec == b->st_mtim.tv_nsec &&
	       a->st_ctim.tv_sec == b->st_ctim.tv_sec && a->st_ctim.tv_nsec == b->st_ctim.tv_nsec;
}

/* Marks a scan damaged; returns -EBADMSG. */
static int store_damaged(struct store_scan *sc, const char *fmt, ...)
	__attribute__((format(printf, 2, 3)));
static int store_damaged(struct store_scan *sc, const char *fmt, ...)
{
	va_list ap;

	va_start(ap, fmt);
	vsnprintf(sc->problem, sizeof(sc->problem), fmt, ap);
	va_end(ap);
	sc->verified = -1;
	return -EBADMSG;
}

/* Checks scan id's texture against its metadata, cached by file identity.
 * Called and returns with the lock held, but hashes without it (a texture
 * is large: other callers, a save in particular, must not wait for it), so
 * the caller must look the scan up again afterwards. Returns 0 if the scan
 * is ok, -EBADMSG if damaged (its problem says why), -ENOENT if it was
 * deleted meanwhile. */
static int store_verify(struct store *s, const char *id)
{
	for (int attempt = 0;; attempt++) {
		char name[SCANMETA_ID_MAX + 8], path[4096 + 64], want[SHA256_HEX], hex[SHA256_HEX];
		uint8_t digest[SHA256_BYTES];
		struct stat sb, after;
		struct store_scan *sc;
		size_t i = store_find(s, id);
		int rc, changed;

		if (i == SIZE_MAX)
			return -ENOENT;
		sc = &s->scans[i];
		if (!sc->json_ok)
			return -EBADMSG;
		snprintf(name, sizeof(name), "%s%s", sc->id, STORE_TEXTURE_EXT);
		if (fstatat(s->dirfd, name, &sb, AT_SYMLINK_NOFOLLOW) != 0 || !S_ISREG(sb.st_mode)) {
			sc->dev = 0;
			return store_damaged(sc, "texture %s is missing", name);
		}
		if (sc->verified != 0 && store_same_stat(sc, &sb))
			return sc->verified > 0 ? 0 : -EBADMSG;
		if ((uint64_t)sb.st_size != sc->meta.texture_bytes) {
			store_remember_stat(sc, &sb);
			return store_damaged(sc, "texture %s is %lld bytes, the metadata says %llu",
					     name, (long long)sb.st_size,
					     (unsigned long long)sc->meta.texture_bytes);
		}
		if (attempt == 3) {
			store_remember_stat(sc, &sb);
			return store_damaged(sc, "texture %s keeps changing while being verified", name);
		}
		memcpy(want, sc->meta.texture_sha256, SHA256_HEX);
		snprintf(path, sizeof(path), "%s/%s", s->dir, name);

		pthread_mutex_unlock(&s->mu);
		rc = sha256_file(path, UINT64_MAX, digest);
		changed = fstatat(s->dirfd, name, &after, AT_SYMLINK_NOFOLLOW) != 0 ||
			  !store_stat_equal(&sb, &after);
		pthread_mutex_lock(&s->mu);

		i = store_find(s, id);
		if (i == SIZE_MAX)
			return -ENOENT;
		sc = &s->scans[i];
		if (changed)
			continue;	/* look again at what is there now */
		store_remember_stat(sc, &sb);
		if (rc)
			return store_damaged(sc, "texture %s: cannot read: %s", name, strerror(-rc));
		sha256_to_hex(digest, hex);
		if (strcmp(hex, want) != 0)
			return store_damaged(sc, "texture %s: SHA-256 %.16s... differs from the "
					     "metadata's %.16s...", name, hex, want);
		sc->problem[0] = '\0';
		sc->verified = 1;
		return 0;
	}
}

int store_list(struct store *s, struct store_entry **entries, size_t *n, struct errbuf *eb)
{
	struct store_entry *e = NULL;
	size_t count = 0, k = 0;

	*entries = NULL;
	*n = 0;
	pthread_mutex_lock(&s->mu);
	count = s->n;
	if (count) {
		e = calloc(count, sizeof(*e));
		if (!e) {
			pthread_mutex_unlock(&s->mu);
			return errbuf_set(eb, -ENOMEM, "store %s: out of memory listing", s->dir);
		}
	}
	/* The ids as they are now; verification may drop the lock, so each
	 * scan is looked up again (scans deleted meanwhile are left out). */
	for (size_t i = 0; i < count; i++)
		snprintf(e[i].id, sizeof(e[i].id), "%s", s->scans[i].id);
	for (size_t i = 0; i < count; i++) {
		int rc = store_verify(s, e[i].id);
		size_t j = store_find(s, e[i].id);

		if (rc == -ENOENT || j == SIZE_MAX)
			continue;
		if (k != i)
			memcpy(e[k].id, e[i].id, sizeof(e[k].id));
		e[k].status = rc == 0 ? STORE_OK : STORE_DAMAGED;
		snprintf(e[k].problem, sizeof(e[k].problem), "%s", rc == 0 ? "" : s->scans[j].problem);
		e[k].meta = s->scans[j].meta;
		k++;
	}
	pthread_mutex_unlock(&s->mu);
	if (k == 0) {
		free(e);
		e = NULL;
	}
	*entries = e;
	*n = k;
	return 0;
}

/* Verifies scan id (locked): its index, or SIZE_MAX with *rc and eb set;
 * *rc is -EBADMSG (index still valid) for a damaged scan. */
static size_t store_lookup(struct store *s, const char *id, const char *damaged_text, int *rc,
			   struct errbuf *eb)
{
	size_t i;
	int v;

	*rc = 0;
	if (store_check_id(id)) {
		*rc = store_bad_id(id, eb);
		return SIZE_MAX;
	}
	v = store_verify(s, id);
	i = store_find(s, id);
	if (v == -ENOENT || i == SIZE_MAX) {
		*rc = errbuf_set(eb, -ENOENT, "no scan %s in the store", id);
		return SIZE_MAX;
	}
	if (v)
		*rc = errbuf_set(eb, -EBADMSG, "scan %s is %s: %s", id, damaged_text,
				 s->scans[i].problem);
	return i;
}

int store_get_meta(struct store *s, const char *id, struct scan_meta *meta, struct errbuf *eb)
{
	size_t i;
	int rc;

	memset(meta, 0, sizeof(*meta));
	pthread_mutex_lock(&s->mu);
	i = store_lookup(s, id, "damaged", &rc, eb);
	if (i != SIZE_MAX)
		*meta = s->scans[i].meta;
	pthread_mutex_unlock(&s->mu);
	return rc;
}

static int store_path(struct store *s, const char *id, const char *ext, char *buf, size_t len,
		      struct errbuf *eb)
{
	size_t i;
	int rc;

	pthread_mutex_lock(&s->mu);
	i = store_lookup(s, id, "damaged and not served", &rc, eb);
	if (i != SIZE_MAX && rc == 0 && (size_t)snprintf(buf, len, "%s/%s%s", s->dir, id, ext) >= len)
		rc = errbuf_set(eb, -ENAMETOOLONG, "path of scan %s does not fit %zu bytes", id, len);
	pthread_mutex_unlock(&s->mu);
	return rc;
}

int store_texture_path(struct store *s, const char *id, char *buf, size_t len, struct errbuf *eb)
{
	return store_path(s, id, STORE_TEXTURE_EXT, buf, len, eb);
}

int store_meta_path(struct store *s, const char *id, char *buf, size_t len, struct errbuf *eb)
{
	return store_path(s, id, STORE_META_EXT, buf, len, eb);
}

int store_delete(struct store *s, const char *id, struct errbuf *eb)
{
	char name[SCANMETA_ID_MAX + 8];
	struct store_scan *sc;
	size_t i;
	int rc = 0;

	if (store_check_id(id))
		return store_bad_id(id, eb);
	pthread_mutex_lock(&s->mu);
	i = store_find(s, id);
	if (i == SIZE_MAX) {
		rc = errbuf_set(eb, -ENOENT, "no scan %s in the store", id);
		goto out;
	}
	sc = &s->scans[i];
	/* The JSON first: once it is gone the scan is unlisted; a texture left
	 * by a crash here is removed by the next open. */
	snprintf(name, sizeof(name), "%s%s", id, STORE_META_EXT);
	if (unlinkat(s->dirfd, name, 0) != 0 && errno != ENOENT) {
		rc = errbuf_set(eb, -errno, "store %s: cannot delete %s: %s", s->dir, name,
				strerror(errno));
		goto out;
	}
	/* Only a durable unlink is a deletion: report a failed fsync (the scan
	 * is unlisted now but might be back after a power cut). */
	if (fsync(s->dirfd) != 0)
		rc = errbuf_set(eb, -errno, "store %s: scan %s unlisted, but the deletion is not "
				"known to be durable: fsync: %s", s->dir, id, strerror(errno));
	snprintf(name, sizeof(name), "%s%s", id, STORE_TEXTURE_EXT);
	if (unlinkat(s->dirfd, name, 0) != 0 && errno != ENOENT)
		log_warn("store %s: cannot delete %s: %s (removed at next open)", s->dir, name,
			 strerror(errno));
	fsync(s->dirfd);	/* an orphan texture is removed at the next open anyway */
	s->used -= sc->json_bytes + sc->texture_bytes;
	memmove(sc, sc + 1, (size_t)(&s->scans[s->n] - (sc + 1)) * sizeof(*sc));
	s->n--;
out:
	pthread_mutex_unlock(&s->mu);
	return rc;
}

/* Writes a file atomically (common/atomic_file: temporary name, fsync,
 * rename to name, fsync of the directory). The data is header + body; if
 * hex is not NULL the SHA-256 of what was written is put there. */
static int store_write_file(struct store *s, const char *name, const void *header, size_t hlen,
			    const uint8_t *body, size_t blen, char *hex, struct errbuf *eb)
{
	struct sha256_ctx *ctx = NULL;
	uint8_t digest[SHA256_BYTES];
	struct atomic_file *af;
	int rc;

	if (hex && !(ctx = sha256_new()))
		return errbuf_set(eb, -ENOMEM, "store: out of memory");
	af = atomic_file_begin_at(s->dirfd, name, 0640);
	if (!af) {
		rc = errbuf_set(eb, -errno, "store %s: cannot create a temporary file for %s: %s",
				s->dir, name, strerror(errno));
		sha256_free(ctx);
		return rc;
	}
	rc = atomic_file_write(af, header, hlen);
	if (ctx)
		sha256_update(ctx, header, hlen);
	for (size_t off = 0; rc == 0 && off < blen; off += STORE_WRITE_CHUNK) {
		size_t n = blen - off < STORE_WRITE_CHUNK ? blen - off : STORE_WRITE_CHUNK;

		rc = atomic_file_write(af, body + off, n);
		if (ctx)
			sha256_update(ctx, body + off, n);
	}
	if (rc)
		atomic_file_abort(af);
	else
		rc = atomic_file_commit(af);
	if (rc) {
		sha256_free(ctx);
		return errbuf_set(eb, rc, "store %s: writing %s failed (%s): %s", s->dir, name,
				  atomic_file_step(), strerror(-rc));
	}
	if (ctx) {
		sha256_final(ctx, digest);
		sha256_to_hex(digest, hex);
	}
	return 0;
}

int store_save(struct store *s, struct scan_meta *meta, const struct image *img,
	       char id_out[SCANMETA_ID_MAX], struct errbuf *eb)
{
	char id[SCANMETA_ID_MAX], header[64], tex[SCANMETA_STR_MAX], js[SCANMETA_STR_MAX];
	char hex[SHA256_HEX];
	struct scan_meta m = *meta;
	struct store_scan *sc;
	struct stat sb;
	uint64_t need;
	size_t hlen, blen;
	char *json = NULL;
	int rc;

	if (!img || !img->pixels || img->channels != 3)
		return errbuf_set(eb, -EINVAL, "store: the texture must be an RGB image");
	if ((uint32_t)img->width != meta->columns || (uint32_t)img->height != meta->rows)
		return errbuf_set(eb, -EINVAL, "store: texture %dx%d differs from the metadata's %ux%u",
				  img->width, img->height, meta->columns, meta->rows);
	hlen = (size_t)snprintf(header, sizeof(header), "P6\n%d %d\n255\n", img->width, img->height);
	blen = (size_t)img->width * img->height * 3;
	if (m.time_unix == 0)
		m.time_unix = (int64_t)time(NULL);
	m.format = SCANMETA_FORMAT;
	if (!m.firmware_version[0])
		snprintf(m.firmware_version, sizeof(m.firmware_version), "%s", FIRMWARE_VERSION);
	m.texture_bytes = hlen + blen;
	memset(m.texture_sha256, '0', 64);
	m.texture_sha256[64] = '\0';

	pthread_mutex_lock(&s->mu);
	store_next_id(s, m.time_unix, id);
	pthread_mutex_unlock(&s->mu);
	snprintf(m.id, sizeof(m.id), "%s", id);
	snprintf(m.texture_file, sizeof(m.texture_file), "%s%s", id, STORE_TEXTURE_EXT);
	rc = scanmeta_validate(&m, eb);
	if (rc)
		return rc;
	rc = scanmeta_to_json(&m, &json);
	if (rc)
		return errbuf_set(eb, rc, "store: out of memory");
	need = m.texture_bytes + strlen(json);	/* the real hash has the same length */
	free(json);
	json = NULL;

	pthread_mutex_lock(&s->mu);
	if (s->used + s->reserved + need > s->limit) {
		uint64_t busy = s->used + s->reserved;

		pthread_mutex_unlock(&s->mu);
		return errbuf_set(eb, -ENOSPC, "store %s is full: the scan needs %llu bytes, %llu of "
				  "the limit %llu are used (%llu free); delete scans to make room "
				  "(the store never evicts scans by itself)", s->dir,
				  (unsigned long long)need, (unsigned long long)busy,
				  (unsigned long long)s->limit,
				  (unsigned long long)(busy < s->limit ? s->limit - busy : 0));
	}
	s->reserved += need;
	pthread_mutex_unlock(&s->mu);

	/* Texture first, metadata last: the JSON's rename is what lists it. */
	snprintf(tex, sizeof(tex), "%s%s", id, STORE_TEXTURE_EXT);
	snprintf(js, sizeof(js), "%s%s", id, STORE_META_EXT);
	rc = store_write_file(s, tex, header, hlen, img->pixels, blen, hex, eb);
	if (rc)
		goto unwind;
	memcpy(m.texture_sha256, hex, SHA256_HEX);
	rc = scanmeta_to_json(&m, &json);
	if (rc) {
		errbuf_set(eb, rc, "store: out of memory");
		goto unwind;
	}
	rc = store_write_file(s, js, json, strlen(json), NULL, 0, NULL, eb);
	if (rc)
		goto unwind;

	pthread_mutex_lock(&s->mu);
	sc = store_insert(s, id);
	if (sc) {
		sc->meta = m;
		sc->json_ok = 1;
		sc->json_bytes = strlen(json);
		sc->texture_bytes = m.texture_bytes;
		if (fstatat(s->dirfd, tex, &sb, AT_SYMLINK_NOFOLLOW) == 0) {
			store_remember_stat(sc, &sb);
			sc->verified = 1;
		}
		s->used += sc->json_bytes + sc->texture_bytes;
	}
	s->reserved -= need;
	pthread_mutex_unlock(&s->mu);
	if (!sc)	/* listed on disk; the next open indexes it */
		rc = errbuf_set(eb, -ENOMEM, "store: out of memory indexing scan %s", id);
	*meta = m;
	if (id_out)
		snprintf(id_out, SCANMETA_ID_MAX, "%s", id);
	free(json);
	return rc;
unwind:
	/* A failed fsync of the directory leaves a file renamed into place: the
	 * JSON goes first (unlists the scan), then the texture. */
	unlinkat(s->dirfd, js, 0);
	unlinkat(s->dirfd, tex, 0);
	fsync(s->dirfd);
	pthread_mutex_lock(&s->mu);
	s->reserved -= need;
	pthread_mutex_unlock(&s->mu);
	free(json);
	return rc;
}
