/* keylist.c - trusted public keys with names in a private file (keylist.h). */
#include "common/keylist.h"

#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <sodium.h>

#define KEYLIST_FILE_MAX (64 * 1024)

static int name_ok(const char *name)
{
	size_t n = strlen(name);

	if (n == 0 || n > KEYLIST_NAME_MAX)
		return 0;
	for (size_t i = 0; i < n; i++)
		if ((unsigned char)name[i] <= ' ' || (unsigned char)name[i] >= 0x7F)
			return 0;
	return 1;
}

int keylist_find_key(const struct keylist *kl, const uint8_t key[NOISE_KEY_LEN])
{
	int found = -1;

	/* every entry is compared, so the time does not say which one matched */
	for (size_t i = 0; i < kl->n; i++)
		if (noise_key_equal(kl->e[i].key, key) && found < 0)
			found = (int)i;
	return found;
}

int keylist_find_name(const struct keylist *kl, const char *name)
{
	for (size_t i = 0; i < kl->n; i++)
		if (strcmp(kl->e[i].name, name) == 0)
			return (int)i;
	return -1;
}

int keylist_add(struct keylist *kl, const uint8_t key[NOISE_KEY_LEN], const char *name)
{
	int ik, in;

	if (!name_ok(name))
		return -EINVAL;
	ik = keylist_find_key(kl, key);
	in = keylist_find_name(kl, name);
	if (in >= 0 && in != ik)
		return -EEXIST;
	if (ik >= 0) {
		snprintf(kl->e[ik].name, sizeof(kl->e[ik].name), "%s", name);
		return 0;
	}
	if (kl->n == KEYLIST_MAX)
		return -ENOSPC;
	memcpy(kl->e[kl->n].key, key, NOISE_KEY_LEN);
	snprintf(kl->e[kl->n].name, sizeof(kl->e[kl->n].name), "%s", name);
	kl->n++;
	return 0;
}

int keylist_remove(struct keylist *kl, int i)
{
	if (i < 0 || (size_t)i >= kl->n)
		return -ENOENT;
	memmove(&kl->e[i], &kl->e[i + 1], (kl->n - (size_t)i - 1) * sizeof(kl->e[0]));
	kl->n--;
	memset(&kl->e[kl->n], 0, sizeof(kl->e[0]));
	return 0;
}

static int parse_line(const char *line, size_t len, struct keylist_entry *e)
{
	char name[KEYLIST_NAME_MAX + 2];
	size_t nl;

	if (len < 2 * NOISE_KEY_LEN + 2 || line[2 * NOISE_KEY_LEN] != ' ')
		return -1;
	for (int i = 0; i < NOISE_KEY_LEN; i++) {
		unsigned v;
		char h[3] = { line[2 * i], line[2 * i + 1], 0 };

		if (!strchr("0123456789abcdefABCDEF", h[0]) || !strchr("0123456789abcdefABCDEF", h[1]) ||
		    !h[0] || !h[1] || sscanf(h, "%2x", &v) != 1)
			return -1;
		e->key[i] = (uint8_t)v;
	}
	nl = len - 2 * NOISE_KEY_LEN - 1;
	if (nl > KEYLIST_NAME_MAX)
		return -1;
	memcpy(name, line + 2 * NOISE_KEY_LEN + 1, nl);
	name[nl] = 0;
	if (!name_ok(name))
		return -1;
	memcpy(e->name, name, nl + 1);
	return 0;
}

int keylist_load(const char *path, struct keylist *kl, struct errbuf *eb)
{
	struct stat sb;
	char *text, *p;
	ssize_t n;
	int fd, rc = 0, line = 0;

	memset(kl, 0, sizeof(*kl));
	fd = open(path, O_RDONLY | O_NOFOLLOW | O_CLOEXEC | O_NOCTTY | O_NONBLOCK);
	if (fd < 0) {
		if (errno == ENOENT)
			return 0;
		return errbuf_set(eb, -errno, "%s: %s", path, strerror(errno));
	}
	if (fstat(fd, &sb) < 0 || !S_ISREG(sb.st_mode)) {
		close(fd);
		return errbuf_set(eb, -EINVAL, "%s: not a regular file", path);
	}
	if (sb.st_mode & 022 || sb.st_uid != geteuid()) {
		close(fd);
		return errbuf_set(eb, -EPERM, "%s: others could change who is trusted (mode %04o, "
				  "owner uid %u): fix or remove it", path,
				  (unsigned)(sb.st_mode & 07777), (unsigned)sb.st_uid);
	}
	text = malloc(KEYLIST_FILE_MAX + 1);
	if (!text) {
		close(fd);
		return errbuf_set(eb, -ENOMEM, "out of memory");
	}
	n = read(fd, text, KEYLIST_FILE_MAX + 1);
	close(fd);
	if (n < 0 || n > KEYLIST_FILE_MAX) {
		rc = n < 0 ? -EIO : -E2BIG;
		errbuf_set(eb, rc, "%s: %s", path, n < 0 ? "read error" : "over 64 KiB");
		goto out;
	}
	text[n] = 0;
	for (p = text; *p && rc == 0;) {
		char *end = strchr(p, '\n');
		size_t len = end ? (size_t)(end - p) : strlen(p);
		struct keylist_entry e;

		memset(&e, 0, sizeof(e));
		line++;
		if (len == 0 || p[0] == '#') {
			/* comment or empty */
		} else if (memchr(p, 0, len) || parse_line(p, len, &e) < 0) {
			rc = errbuf_set(eb, -EINVAL, "%s:%d: expected 64 hex digits, a space and a "
					"name of 1-%d printable characters", path, line, KEYLIST_NAME_MAX);
		} else if (kl->n == KEYLIST_MAX) {
			rc = errbuf_set(eb, -E2BIG, "%s:%d: more than %d keys", path, line, KEYLIST_MAX);
		} else if (keylist_find_key(kl, e.key) >= 0 || keylist_find_name(kl, e.name) >= 0) {
			rc = errbuf_set(eb, -EINVAL, "%s:%d: key or name '%s' listed twice", path, line,
					e.name);
		} else {
			kl->e[kl->n++] = e;
		}
		p += len + (end ? 1 : 0);
	}
out:
	free(text);
	if (rc)
		memset(kl, 0, sizeof(*kl));
	return rc;
}

int keylist_save(const char *path, const struct keylist *kl, struct errbuf *eb)
{
	char tmp[PATH_MAX], dir[PATH_MAX], hex[2 * NOISE_KEY_LEN + 1], *slash;
	FILE *f;
	int fd, rc = 0;

	if (snprintf(tmp, sizeof(tmp), "%s.tmp-XXXXXX", path) >= (int)sizeof(tmp))
		return errbuf_set(eb, -ENAMETOOLONG, "%s: name too long", path);
	fd = mkostemp(tmp, O_CLOEXEC);	/* mode 0600 */
	if (fd < 0)
		return errbuf_set(eb, -errno, "%s: cannot create: %s", tmp, strerror(errno));
	f = fdopen(fd, "w");
	if (!f) {
		close(fd);
		unlink(tmp);
		return errbuf_set(eb, -ENOMEM, "out of memory");
	}
	fprintf(f, "# scanstation trusted keys: X25519 public key, name\n");
	for (size_t i = 0; i < kl->n; i++) {
		sodium_bin2hex(hex, sizeof(hex), kl->e[i].key, NOISE_KEY_LEN);
		fprintf(f, "%s %s\n", hex, kl->e[i].name);
	}
	if (fflush(f) != 0 || fsync(fd) != 0)
		rc = -errno;
	if (fclose(f) != 0 && rc == 0)
		rc = -errno;
	if (rc == 0 && rename(tmp, path) != 0)
		rc = -errno;
	if (rc) {
		unlink(tmp);
		return errbuf_set(eb, rc, "%s: cannot write: %s", path, strerror(-rc));
	}
	snprintf(dir, sizeof(dir), "%s", path);
	slash = strrchr(dir, '/');
	if (slash)
		*(slash == dir ? slash + 1 : slash) = 0;
	else
		snprintf(dir, sizeof(dir), ".");
	fd = open(dir, O_RDONLY | O_DIRECTORY | O_CLOEXEC);
	if (fd < 0 || fsync(fd) != 0)
		rc = errbuf_set(eb, -errno, "%s: fsync: %s", dir, strerror(errno));
	if (fd >= 0)
		close(fd);
	return rc;
}
