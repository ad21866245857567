/* library_store.c - the content-addressed file store of the scan library. */
#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "common/atomic_file.h"
#include "host/library/library_store.h"

#define STORE_TMP        "tmp"
#define STORE_TMP_MAX_S  3600	/* a temporary file older than this is a crash's leftover */

static int mkdir_p(const char *dir)
{
	char buf[4096];
	size_t n = strlen(dir);

	if (n >= sizeof(buf))
		return -ENAMETOOLONG;
	memcpy(buf, dir, n + 1);
	for (char *p = buf + 1; *p; p++)
		if (*p == '/') {
			*p = '\0';
			if (mkdir(buf, 0700) == 0)
				atomic_file_sync_dir_of(buf);	/* its entry in the parent */
			else if (errno != EEXIST)
				return -errno;
			*p = '/';
		}
	if (mkdir(buf, 0700) == 0)
		return atomic_file_sync_dir_of(buf);
	return errno == EEXIST ? 0 : -errno;
}

int store_init(const char *dir, struct errbuf *eb)
{
	char tmp[4096];
	int rc;

	snprintf(tmp, sizeof(tmp), "%s/%s", dir, STORE_TMP);
	if ((rc = mkdir_p(tmp)) < 0)
		return errbuf_set(eb, rc, "library file store %s: %s", dir, strerror(-rc));
	return 0;
}

void store_path(const char *dir, const char *hash, char *out, size_t outsz)
{
	snprintf(out, outsz, "%s/%.2s/%s", dir, hash, hash);
}

static int valid_hex(const char *h)
{
	if (strlen(h) != 64)
		return 0;
	for (int i = 0; i < 64; i++)
		if (!((h[i] >= '0' && h[i] <= '9') || (h[i] >= 'a' && h[i] <= 'f')))
			return 0;
	return 1;
}

int store_put(const char *dir, const char *src, const char *expect, char hash[SHA256_HEX],
	      uint64_t *bytes, struct errbuf *eb)
{
	char tmp[4096], dst[4096], sub[4096];
	uint8_t d[SHA256_BYTES], buf[1 << 16];
	struct sha256_ctx *ctx = NULL;
	uint64_t total = 0;
	int in = -1, out = -1, rc = 0;
	ssize_t n;

	in = open(src, O_RDONLY | O_CLOEXEC);
	if (in < 0)
		return errbuf_set(eb, -errno, "%s: %s", src, strerror(errno));
	snprintf(tmp, sizeof(tmp), "%s/%s/put.XXXXXX", dir, STORE_TMP);
	out = mkostemp(tmp, O_CLOEXEC);
	if (out < 0) {
		rc = errbuf_set(eb, -errno, "%s: %s", tmp, strerror(errno));
		goto err_in;
	}
	ctx = sha256_new();
	if (!ctx) {
		rc = errbuf_set(eb, -ENOMEM, "out of memory");
		goto err_out;
	}
	while ((n = read(in, buf, sizeof(buf))) > 0) {
		sha256_update(ctx, buf, (size_t)n);
		for (ssize_t off = 0; off < n;) {
			ssize_t w = write(out, buf + off, (size_t)(n - off));

			if (w < 0) {
				rc = errbuf_set(eb, -errno, "%s: %s", tmp, strerror(errno));
				goto err_ctx;
			}
			off += w;
		}
		total += (uint64_t)n;
	}
	if (n < 0) {
		rc = errbuf_set(eb, -errno, "%s: %s", src, strerror(errno));
		goto err_ctx;
	}
	sha256_final(ctx, d);
	ctx = NULL;
	sha256_to_hex(d, hash);
	if (expect && strcmp(expect, hash) != 0) {
		rc = errbuf_set(eb, -EINVAL, "%s: SHA-256 %s does not match the expected %s "
				"(damaged or wrong file); nothing imported", src, hash, expect);
		goto err_out;
	}
	if (fsync(out) < 0) {
		rc = errbuf_set(eb, -errno, "%s: %s", tmp, strerror(errno));
		goto err_out;
	}
	close(out);
	out = -1;
	snprintf(sub, sizeof(sub), "%s/%.2s", dir, hash);
	if (mkdir(sub, 0700) == 0) {
		/* the new fan-out directory's entry must be durable too */
		if ((rc = atomic_file_sync_dir_of(sub)) < 0) {
			rc = errbuf_set(eb, rc, "%s: fsync of its parent: %s", sub, strerror(-rc));
			goto err_out;
		}
	} else if (errno != EEXIST) {
		rc = errbuf_set(eb, -errno, "%s: %s", sub, strerror(errno));
		goto err_out;
	}
	store_path(dir, hash, dst, sizeof(dst));
	if (rename(tmp, dst) < 0) {
		rc = errbuf_set(eb, -errno, "%s: %s", dst, strerror(errno));
		goto err_out;
	}
	atomic_file_sync_dir_of(dst);	/* the new entry in sub */
	close(in);
	*bytes = total;
	return 0;

err_ctx:
	sha256_free(ctx);
err_out:
	if (out >= 0)
		close(out);
	unlink(tmp);
err_in:
	close(in);
	return rc;
}

int store_remove(const char *dir, const char *hash, uint64_t *bytes)
{
	char p[4096];
	struct stat st;

	if (!valid_hex(hash))
		return -EINVAL;
	store_path(dir, hash, p, sizeof(p));
	if (stat(p, &st) < 0)
		return -errno;
	if (unlink(p) < 0)
		return -errno;
	if (bytes)
		*bytes = (uint64_t)st.st_size;
	return 0;
}

int store_check(const char *dir, const char *hash)
{
	char p[4096], got[SHA256_HEX];
	uint8_t d[SHA256_BYTES];
	int rc;

	if (!valid_hex(hash))
		return -EINVAL;
	store_path(dir, hash, p, sizeof(p));
	rc = sha256_file(p, UINT64_MAX, d);
	if (rc == -ENOENT)
		return -ENOENT;
	if (rc < 0)
		return rc;
	sha256_to_hex(d, got);
	return strcmp(got, hash) ? -EBADMSG : 0;
}

int store_walk(const char *dir, int (*fn)(const char *hash, uint64_t bytes, int64_t age_s,
					  void *ctx), void *ctx, struct errbuf *eb)
{
	DIR *top = opendir(dir), *sd;
	struct dirent *e, *f;
	char p[4096];
	time_t now = time(NULL);
	int rc = 0;

	if (!top)
		return errbuf_set(eb, -errno, "%s: %s", dir, strerror(errno));
	while (!rc && (e = readdir(top))) {
		int tmpdir = !strcmp(e->d_name, STORE_TMP);

		if (e->d_name[0] == '.' || (strlen(e->d_name) != 2 && !tmpdir))
			continue;
		snprintf(p, sizeof(p), "%s/%s", dir, e->d_name);
		if (!(sd = opendir(p)))
			continue;
		while (!rc && (f = readdir(sd))) {
			char fp[4096 + 256];
			struct stat st;

			if (f->d_name[0] == '.')
				continue;
			snprintf(fp, sizeof(fp), "%s/%s", p, f->d_name);
			if (stat(fp, &st) < 0 || !S_ISREG(st.st_mode))
				continue;
			if (tmpdir) {
				if (now - st.st_mtime > STORE_TMP_MAX_S)
					unlink(fp);
				continue;
			}
			if (!valid_hex(f->d_name) || strncmp(f->d_name, e->d_name, 2))
				continue;
			rc = fn(f->d_name, (uint64_t)st.st_size, (int64_t)(now - st.st_mtime), ctx);
		}
		closedir(sd);
	}
	closedir(top);
	return rc < 0 ? rc : 0;
}
