/* identity.c - static key files and fingerprints (see identity.h). */
#include "common/identity.h"

#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <sodium.h>

int (*identity_link)(const char *from, const char *to) = link;

#define KEY_FILE_MAX 1024	/* a key file is ~110 bytes; more is not ours */
#define KEY_WORD     "x25519-private "
#define KEY_HEADER   "# scanstation identity: X25519 private key (secret; mode 0600)\n"

void identity_fingerprint(const uint8_t pub[NOISE_KEY_LEN], char out[IDENTITY_FPR_LEN])
{
	static const char b32[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZ234567";
	uint8_t d[crypto_hash_sha256_BYTES];
	int o = 0;

	crypto_hash_sha256(d, pub, NOISE_KEY_LEN);
	for (int i = 0; i < 16; i++) {	/* 16 digits of 5 bits = the first 80 bits */
		int bit = 5 * i, v = (d[bit / 8] << 8 | d[bit / 8 + 1]) >> (11 - bit % 8) & 31;

		if (i && i % 4 == 0)
			out[o++] = '-';
		out[o++] = b32[v];
	}
	out[o] = 0;
}

int identity_host_dir(char *buf, size_t len)
{
	const char *xdg = getenv("XDG_CONFIG_HOME"), *home = getenv("HOME");
	int n;

	if (xdg && xdg[0] == '/')
		n = snprintf(buf, len, "%s/scanfit", xdg);
	else if (home && home[0] == '/')
		n = snprintf(buf, len, "%s/.config/scanfit", home);
	else
		return -ENOENT;
	return n < 0 || (size_t)n >= len ? -ENAMETOOLONG : 0;
}

static int hexval(int c)
{
	if (c >= '0' && c <= '9')
		return c - '0';
	if (c >= 'a' && c <= 'f')
		return c - 'a' + 10;
	if (c >= 'A' && c <= 'F')
		return c - 'A' + 10;
	return -1;
}

/* Parses the text of a key file; the line number of a problem in *line. */
static int parse_key(const char *text, uint8_t priv[NOISE_KEY_LEN], int *line)
{
	const char *p = text;
	int found = 0;

	*line = 0;
	while (*p) {
		const char *end = strchr(p, '\n');
		size_t n = end ? (size_t)(end - p) : strlen(p);

		++*line;
		if (n == 0 || p[0] == '#') {
			/* comment or empty line */
		} else if (!found && n == strlen(KEY_WORD) + 2 * NOISE_KEY_LEN &&
			   strncmp(p, KEY_WORD, strlen(KEY_WORD)) == 0) {
			const char *h = p + strlen(KEY_WORD);

			for (int i = 0; i < NOISE_KEY_LEN; i++) {
				int hi = hexval(h[2 * i]), lo = hexval(h[2 * i + 1]);

				if (hi < 0 || lo < 0)
					return -EINVAL;
				priv[i] = (uint8_t)(hi << 4 | lo);
			}
			found = 1;
		} else {
			return -EINVAL;
		}
		p += n + (end ? 1 : 0);
	}
	if (!found) {
		*line = 0;
		return -ENODATA;
	}
	return 0;
}

int identity_load(const char *path, struct noise_keypair *kp, struct errbuf *eb)
{
	char text[KEY_FILE_MAX + 1];
	uint8_t priv[NOISE_KEY_LEN];
	struct stat sb;
	ssize_t n;
	int fd, rc, line;

	fd = open(path, O_RDONLY | O_NOFOLLOW | O_CLOEXEC | O_NOCTTY | O_NONBLOCK);
	if (fd < 0) {
		rc = -errno;
		if (rc == -ELOOP)
			return errbuf_set(eb, rc, "%s: is a symbolic link; a key file must be a "
					  "regular file", path);
		return errbuf_set(eb, rc, "%s: %s", path, strerror(-rc));
	}
	if (fstat(fd, &sb) < 0) {
		rc = errbuf_set(eb, -errno, "%s: %s", path, strerror(errno));
		goto out;
	}
	if (!S_ISREG(sb.st_mode)) {
		rc = errbuf_set(eb, -EINVAL, "%s: not a regular file", path);
		goto out;
	}
	if (sb.st_uid != geteuid()) {
		rc = errbuf_set(eb, -EPERM, "%s: owned by uid %u, not by this user (uid %u)", path,
				(unsigned)sb.st_uid, (unsigned)geteuid());
		goto out;
	}
	if (sb.st_mode & 077) {
		rc = errbuf_set(eb, -EPERM, "%s: mode %04o lets others read or change the secret "
				"key; chmod 600 it if nobody else could have, else remove it and "
				"re-pair", path, (unsigned)(sb.st_mode & 07777));
		goto out;
	}
	n = read(fd, text, sizeof(text));
	if (n < 0) {
		rc = errbuf_set(eb, -errno, "%s: %s", path, strerror(errno));
		goto out;
	}
	if (n > KEY_FILE_MAX) {
		rc = errbuf_set(eb, -EFBIG, "%s: over %d bytes: not a key file", path, KEY_FILE_MAX);
		goto out;
	}
	text[n] = 0;
	if (memchr(text, 0, (size_t)n)) {
		rc = errbuf_set(eb, -EINVAL, "%s: binary data: not a key file", path);
		goto out;
	}
	rc = parse_key(text, priv, &line);
	if (rc == -ENODATA)
		rc = errbuf_set(eb, -EINVAL, "%s: no '" KEY_WORD "' line (empty or truncated "
				"key file)", path);
	else if (rc < 0)
		rc = errbuf_set(eb, rc, "%s:%d: expected '" KEY_WORD "' and 64 hex digits (or a "
				"# comment)", path, line);
	else if ((rc = noise_keypair_from_private(kp, priv)) < 0)
		rc = errbuf_set(eb, rc, "%s: unusable private key", path);
out:
	sodium_memzero(text, sizeof(text));
	sodium_memzero(priv, sizeof(priv));
	close(fd);
	return rc;
}

/* mkdir -p with mode 0700 for what it creates. */
static int mkdirs(const char *dir, struct errbuf *eb)
{
	char p[PATH_MAX];
	size_t n = strlen(dir);

	if (n == 0 || n >= sizeof(p))
		return errbuf_set(eb, -ENAMETOOLONG, "%s: bad directory name", dir);
	memcpy(p, dir, n + 1);
	for (size_t i = 1; i <= n; i++) {
		if (p[i] != '/' && p[i] != 0)
			continue;
		p[i] = 0;
		if (mkdir(p, 0700) < 0 && errno != EEXIST)
			return errbuf_set(eb, -errno, "%s: cannot create: %s", p, strerror(errno));
		p[i] = i < n ? '/' : 0;
	}
	return 0;
}

static int fsync_dir(const char *dir)
{
	int fd = open(dir, O_RDONLY | O_DIRECTORY | O_CLOEXEC), rc = 0;

	if (fd < 0)
		return -errno;
	if (fsync(fd) < 0)
		rc = -errno;
	close(fd);
	return rc;
}

/* Writes a fresh key to a temporary file, fsyncs it and links it into place
 * (link fails with EEXIST rather than replace a file another process made;
 * where there are no hard links, renameat2 RENAME_NOREPLACE does the same).
 * 1 if our key went into place, 0 if another was there first, or -errno. */
static int create_key(const char *dir, const char *path, struct errbuf *eb)
{
	char tmp[PATH_MAX], text[256], hex[2 * NOISE_KEY_LEN + 1];
	struct noise_keypair kp;
	int fd, rc = 0, len, made = 0;

	if (snprintf(tmp, sizeof(tmp), "%s/.tmp-identity-XXXXXX", dir) >= (int)sizeof(tmp))
		return errbuf_set(eb, -ENAMETOOLONG, "%s: name too long", dir);
	if ((rc = noise_keypair_generate(&kp)) < 0)
		return errbuf_set(eb, rc, "no random numbers for a key");
	sodium_bin2hex(hex, sizeof(hex), kp.priv, NOISE_KEY_LEN);
	len = snprintf(text, sizeof(text), KEY_HEADER KEY_WORD "%s\n", hex);
	noise_keypair_wipe(&kp);
	sodium_memzero(hex, sizeof(hex));
	fd = mkostemp(tmp, O_CLOEXEC);	/* mode 0600 */
	if (fd < 0) {
		rc = errbuf_set(eb, -errno, "%s: cannot create a key file: %s", dir, strerror(errno));
		goto out;
	}
	errno = 0;
	if (fchmod(fd, 0600) < 0 || write(fd, text, (size_t)len) != len || fsync(fd) < 0) {
		rc = errbuf_set(eb, errno ? -errno : -EIO, "%s: cannot write: %s", tmp,
				strerror(errno ? errno : EIO));
		close(fd);
		unlink(tmp);
		goto out;
	}
	close(fd);
	if (identity_link(tmp, path) == 0) {
		made = 1;
	} else if (errno == EPERM || errno == ENOSYS || errno == EOPNOTSUPP || errno == EMLINK) {
		/* no hard links here (FAT, some FUSE file systems): a rename that
		 * refuses to replace is as atomic and as race-free */
		if (renameat2(AT_FDCWD, tmp, AT_FDCWD, path, RENAME_NOREPLACE) == 0)
			made = 1;
		else if (errno != EEXIST)
			rc = errbuf_set(eb, -errno, "%s: cannot create (the file system has neither "
					"hard links nor no-replace renames): %s", path, strerror(errno));
	} else if (errno != EEXIST) {
		rc = errbuf_set(eb, -errno, "%s: cannot create: %s", path, strerror(errno));
	}
	unlink(tmp);	/* after a rename: gone already, ENOENT */
	if (rc == 0 && (rc = fsync_dir(dir)) < 0)
		rc = errbuf_set(eb, rc, "%s: fsync: %s", dir, strerror(-rc));
out:
	sodium_memzero(text, sizeof(text));
	return rc < 0 ? rc : made;
}

int identity_load_or_create(const char *dir, const char *name, struct noise_keypair *kp,
			    int *created, struct errbuf *eb)
{
	char path[PATH_MAX];
	int rc, made = 0;

	if (created)
		*created = 0;
	if (noise_init())
		return errbuf_set(eb, -EIO, "libsodium did not initialise");
	if (snprintf(path, sizeof(path), "%s/%s", dir, name) >= (int)sizeof(path))
		return errbuf_set(eb, -ENAMETOOLONG, "%s/%s: name too long", dir, name);
	rc = identity_load(path, kp, eb);
	if (rc != -ENOENT)
		return rc;
	if ((rc = mkdirs(dir, eb)) < 0 || (made = create_key(dir, path, eb)) < 0)
		return rc < 0 ? rc : made;
	rc = identity_load(path, kp, eb);
	if (rc == 0 && created)
		*created = made;	/* 0 if a racing process linked its key first */
	return rc;
}
