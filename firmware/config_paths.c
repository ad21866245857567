/* config_paths.c - checks the configuration's device and path values
 * against this machine (exists, right kind, not a system directory) before
 * the daemon opens or writes them. */
#include "firmware/config.h"

#include <errno.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <unistd.h>

#define V4L2_MAJOR 81	/* Linux's VIDEO_MAJOR: every /dev/videoN */
#define MEM_MAJOR 1	/* /dev/null, /dev/zero, /dev/full, /dev/random, /dev/mem... */

/* Directories the scan store must never be, nor be inside (deep = 1). */
static const struct {
	const char *dir;
	int deep;
} system_dirs[] = {
	{ "/", 0 }, { "/etc", 1 }, { "/usr", 1 }, { "/bin", 1 }, { "/sbin", 1 },
	{ "/lib", 1 }, { "/lib32", 1 }, { "/lib64", 1 }, { "/libx32", 1 }, { "/boot", 1 },
	{ "/dev", 1 }, { "/proc", 1 }, { "/sys", 1 }, { "/run", 0 }, { "/var", 0 },
	{ "/var/lib", 0 }, { "/tmp", 0 }, { "/home", 0 }, { "/root", 0 }, { "/opt", 0 },
	{ "/srv", 0 }, { "/mnt", 0 }, { "/media", 0 },
};

static int system_dir(const char *real, const char **which)
{
	for (size_t i = 0; i < sizeof(system_dirs) / sizeof(system_dirs[0]); i++) {
		const char *d = system_dirs[i].dir;
		size_t n = strlen(d);

		if (strcmp(real, d) == 0 ||
		    (system_dirs[i].deep && strncmp(real, d, n) == 0 && real[n] == '/')) {
			*which = d;
			return 1;
		}
	}
	return 0;
}

static int stat_or_fail(const char *key, const char *path, struct stat *sb, struct errbuf *eb)
{
	if (stat(path, sb) == 0)
		return 0;
	return errbuf_set(eb, -errno, "%s: %s: cannot open: %s", key, path, strerror(errno));
}

static int check_pinmap(const char *key, const char *path, struct errbuf *eb)
{
	struct stat sb;
	int rc = stat_or_fail(key, path, &sb, eb);

	if (rc < 0)
		return rc;
	if (!S_ISREG(sb.st_mode))
		return errbuf_set(eb, S_ISDIR(sb.st_mode) ? -EISDIR : -EINVAL,
				  "%s: %s: not a regular file (a pin map, board/boards/*.conf)",
				  key, path);
	if (access(path, R_OK) < 0)
		return errbuf_set(eb, -errno, "%s: %s: %s", key, path, strerror(errno));
	return 0;
}

static int check_chardev(const char *key, const char *path, int want_major, struct errbuf *eb)
{
	struct stat sb;
	int rc = stat_or_fail(key, path, &sb, eb);

	if (rc < 0)
		return rc;
	if (!S_ISCHR(sb.st_mode))
		return errbuf_set(eb, -ENODEV, "%s: %s: not a character device", key, path);
	if (want_major >= 0 && (int)major(sb.st_rdev) != want_major)
		return errbuf_set(eb, -ENODEV, "%s: %s: device %u:%u is not a V4L2 video device "
				  "(major %d)", key, path, major(sb.st_rdev), minor(sb.st_rdev),
				  want_major);
	if (want_major < 0 && major(sb.st_rdev) == MEM_MAJOR)
		return errbuf_set(eb, -ENODEV, "%s: %s: device %u:%u is a memory device "
				  "(null, zero, full, random...), not a serial line", key, path,
				  major(sb.st_rdev), minor(sb.st_rdev));
	return 0;
}

static int check_link(const char *key, const char *dev, struct errbuf *eb)
{
	struct stat sb;
	int rc;

	if (strncmp(dev, "ffs:", 4) == 0) {
		if (!dev[4])
			return 0;	/* the transport's default mount point */
		if ((rc = stat_or_fail(key, dev + 4, &sb, eb)) < 0)
			return rc;
		if (!S_ISDIR(sb.st_mode))
			return errbuf_set(eb, -ENOTDIR, "%s: %s: not a directory (a FunctionFS "
					  "mount point)", key, dev + 4);
		return 0;
	}
	return check_chardev(key, dev, -1, eb);
}

static int check_storage(const char *key, const char *dir, struct errbuf *eb)
{
	char real[PATH_MAX], parent[PATH_MAX];
	const char *which;
	struct stat sb;

	if (dir[0] != '/')
		return errbuf_set(eb, -EINVAL, "%s: %s: not an absolute path", key, dir);
	if (stat(dir, &sb) == 0) {
		if (!S_ISDIR(sb.st_mode))
			return errbuf_set(eb, -ENOTDIR, "%s: %s: not a directory", key, dir);
		if (!realpath(dir, real))
			return errbuf_set(eb, -errno, "%s: %s: %s", key, dir, strerror(errno));
	} else if (errno == ENOENT) {
		/* The store creates its directory: the parent must exist. */
		char *slash;

		snprintf(parent, sizeof(parent), "%s", dir);
		while ((slash = strrchr(parent, '/')) && slash != parent && !slash[1])
			*slash = 0;	/* trailing slashes */
		slash = strrchr(parent, '/');
		if (slash == parent)
			slash[1] = 0;
		else if (slash)
			*slash = 0;
		if (stat(parent, &sb) < 0 || !S_ISDIR(sb.st_mode))
			return errbuf_set(eb, -ENOENT, "%s: %s: neither it nor its parent %s "
					  "is a directory", key, dir, parent);
		if (!realpath(parent, real))
			return errbuf_set(eb, -errno, "%s: %s: %s", key, parent, strerror(errno));
		/* the new directory sits in real: check real/NAME */
		snprintf(real + strlen(real), sizeof(real) - strlen(real), "%s%s",
			 strcmp(real, "/") ? "/" : "", dir + strlen(parent) +
			 (strcmp(parent, "/") ? 1 : 0));
	} else {
		return errbuf_set(eb, -errno, "%s: %s: %s", key, dir, strerror(errno));
	}
	if (system_dir(real, &which))
		return errbuf_set(eb, -EPERM, "%s: %s%s%s is %s system directory %s: the scan "
				  "store needs a directory of its own (e.g. "
				  "/var/lib/scanstation/scans)", key, dir,
				  strcmp(dir, real) ? " = " : "", strcmp(dir, real) ? real : "",
				  strcmp(real, which) ? "inside the" : "the", which);
	return 0;
}

int config_check_path(const struct station_config *cfg, const char *key, struct errbuf *eb)
{
	if (strcmp(key, "board.pinmap") == 0)
		return check_pinmap(key, cfg->board.pinmap, eb);
	if (strcmp(key, "camera.device") == 0)
		return check_chardev(key, cfg->camera.device, V4L2_MAJOR, eb);
	if (strcmp(key, "link.device") == 0)
		return check_link(key, cfg->link.device, eb);
	if (strcmp(key, "storage.dir") == 0)
		return check_storage(key, cfg->storage.dir, eb);
	return 0;
}
