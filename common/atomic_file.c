/* atomic_file.c - temp + fsync + rename + fsync of the directory, in one
 * place for every file the station and the host replace. */
#include "common/atomic_file.h"

#include <errno.h>
#include <fcntl.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#ifdef ATOMIC_FILE_TEST_SKIP
#include <fnmatch.h>
#endif

struct atomic_file {
	int dirfd;		/* the caller's; not ours to close */
	int fd;
	char *name;		/* target, relative to dirfd */
	char *tmp;		/* temporary file, relative to dirfd */
	size_t base;		/* offset of the target's last component in name */
};

static __thread const char *atomic_file_failed = "";

const char *atomic_file_step(void)
{
	return atomic_file_failed;
}

static int atomic_file_fail(const char *step, int rc)
{
	atomic_file_failed = step;
	return rc;
}

#ifdef ATOMIC_FILE_TEST_SKIP
/* Should the test build skip the fsync of kind ("file" or "dir") for this
 * target? */
static int atomic_file_skip(const char *kind, const char *base)
{
	const char *spec = getenv("ATOMIC_FILE_SKIP_FSYNC");
	size_t k = strlen(kind);

	return spec && strncmp(spec, kind, k) == 0 && spec[k] == ':' &&
	       fnmatch(spec + k + 1, base, 0) == 0;
}
#else
#define atomic_file_skip(kind, base) ((void)(base), 0)
#endif

struct atomic_file *atomic_file_begin_at(int dirfd, const char *name, mode_t mode)
{
	static unsigned counter;
	struct atomic_file *af;
	const char *slash;
	size_t len;

	if (!name || !*name || name[strlen(name) - 1] == '/') {
		errno = EINVAL;
		return NULL;
	}
	af = calloc(1, sizeof(*af));
	len = strlen(name);
	if (!af || !(af->name = strdup(name)) || !(af->tmp = malloc(len + 32))) {
		if (af)
			free(af->name);
		free(af);
		errno = ENOMEM;
		return NULL;
	}
	af->dirfd = dirfd;
	slash = strrchr(name, '/');
	af->base = slash ? (size_t)(slash + 1 - name) : 0;
	for (int attempt = 0; attempt < 100; attempt++) {
		struct timespec ts;
		uint64_t r;
		char suffix[7];

		clock_gettime(CLOCK_REALTIME, &ts);
		r = (uint64_t)ts.tv_nsec * 2654435761u ^ (uint64_t)getpid() << 20 ^
		    __atomic_add_fetch(&counter, 1, __ATOMIC_RELAXED) * 40503u;
		for (int i = 0; i < 6; i++, r /= 36)
			suffix[i] = "0123456789abcdefghijklmnopqrstuvwxyz"[r % 36];
		suffix[6] = '\0';
		snprintf(af->tmp, len + 32, "%.*s%s%s.%s", (int)af->base, name,
			 ATOMIC_FILE_TMP_PREFIX, name + af->base, suffix);
		af->fd = openat(dirfd, af->tmp, O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, mode);
		if (af->fd >= 0 || errno != EEXIST)
			break;
	}
	if (af->fd < 0) {
		int e = errno;

		atomic_file_fail("create", -e);
		free(af->tmp);
		free(af->name);
		free(af);
		errno = e;
		return NULL;
	}
	return af;
}

struct atomic_file *atomic_file_begin(const char *path, mode_t mode)
{
	return atomic_file_begin_at(AT_FDCWD, path, mode);
}

int atomic_file_fd(const struct atomic_file *af)
{
	return af->fd;
}

int atomic_file_write(struct atomic_file *af, const void *buf, size_t len)
{
	const uint8_t *p = buf;

	while (len) {
		ssize_t w = write(af->fd, p, len);

		if (w < 0 && errno == EINTR)
			continue;
		if (w <= 0)
			return atomic_file_fail("write", w < 0 ? -errno : -EIO);
		p += w;
		len -= (size_t)w;
	}
	return 0;
}

static void atomic_file_free(struct atomic_file *af)
{
	free(af->tmp);
	free(af->name);
	free(af);
}

void atomic_file_abort(struct atomic_file *af)
{
	if (!af)
		return;
	if (af->fd >= 0)
		close(af->fd);
	unlinkat(af->dirfd, af->tmp, 0);
	atomic_file_free(af);
}

/* fsyncs the directory that holds the target. */
static int atomic_file_sync_dir(const struct atomic_file *af)
{
	int dfd, rc = 0;

	if (af->base) {
		char *dir = strndup(af->name, af->base);

		if (!dir)
			return -ENOMEM;
		dfd = openat(af->dirfd, dir, O_RDONLY | O_DIRECTORY | O_CLOEXEC);
		free(dir);
	} else {
		dfd = openat(af->dirfd, ".", O_RDONLY | O_DIRECTORY | O_CLOEXEC);
	}
	if (dfd < 0)
		return -errno;
	if (fsync(dfd) != 0)
		rc = -errno;
	close(dfd);
	return rc;
}

int atomic_file_commit(struct atomic_file *af)
{
	const char *base = af->name + af->base;
	int rc = 0;

	if (!atomic_file_skip("file", base) && fsync(af->fd) != 0)
		rc = atomic_file_fail("fsync", -errno);
	if (close(af->fd) != 0 && rc == 0)
		rc = atomic_file_fail("close", -errno);
	af->fd = -1;
	if (rc == 0 && renameat(af->dirfd, af->tmp, af->dirfd, af->name) != 0)
		rc = atomic_file_fail("rename", -errno);
	if (rc) {
		atomic_file_abort(af);
		return rc;
	}
	if (!atomic_file_skip("dir", base) && (rc = atomic_file_sync_dir(af)) != 0)
		atomic_file_fail("fsync of the directory", rc);
	atomic_file_free(af);
	return rc;
}

int atomic_file_save_at(int dirfd, const char *name, const void *data, size_t len, mode_t mode)
{
	struct atomic_file *af = atomic_file_begin_at(dirfd, name, mode);
	int rc;

	if (!af)
		return -errno;
	rc = atomic_file_write(af, data, len);
	if (rc) {
		atomic_file_abort(af);
		return rc;
	}
	return atomic_file_commit(af);
}

int atomic_file_save(const char *path, const void *data, size_t len, mode_t mode)
{
	return atomic_file_save_at(AT_FDCWD, path, data, len, mode);
}

int atomic_file_sync_dir_of(const char *path)
{
	struct atomic_file af = { .dirfd = AT_FDCWD };
	size_t len = strlen(path);
	char *slash;
	int rc;

	while (len > 1 && path[len - 1] == '/')
		len--;	/* "dir/sub/" is sub's entry in dir */
	if (!(af.name = strndup(path, len)))
		return -ENOMEM;
	slash = strrchr(af.name, '/');
	af.base = slash ? (size_t)(slash + 1 - af.name) : 0;
	rc = atomic_file_sync_dir(&af);
	free(af.name);
	return rc;
}

int atomic_file_commit_named(const char *tmp, const char *path)
{
	int fd = open(tmp, O_RDONLY | O_CLOEXEC), rc = 0;

	if (fd < 0) {
		rc = atomic_file_fail("open", -errno);
		unlink(tmp);
		return rc;
	}
	if (fsync(fd) != 0)
		rc = atomic_file_fail("fsync", -errno);
	close(fd);
	if (rc == 0 && rename(tmp, path) != 0)
		rc = atomic_file_fail("rename", -errno);
	if (rc) {
		unlink(tmp);
		return rc;
	}
	rc = atomic_file_sync_dir_of(path);
	if (rc)
		atomic_file_fail("fsync of the directory", rc);
	return rc;
}
