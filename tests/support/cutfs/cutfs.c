/* cutfs.c - a test file system (libfuse3) on which a power cut is a power
 * cut: what was not fsynced is lost.
 *
 * Everything lives in memory. Each file has its current bytes, its durable
 * bytes (as of its last fsync) and the log of writes and truncations since;
 * each directory has its current entries, its durable entries (as of its
 * last fsync of the directory) and the log of creates, renames and unlinks
 * since. A cut (LazyFS's idea) throws the logs away ("lose": only what was
 * fsynced survives) or keeps a random subset of them, applied in order
 * ("random SEED": what was not fsynced may or may not have reached the
 * disk, each operation independently, so a later rename can survive an
 * earlier one). After a cut the power is off: every operation fails with
 * EIO until "power-on". Files are served with direct_io and no attribute
 * or entry caching, so the kernel's page cache cannot hide a cut.
 * Limits: a rename between two directories is two independent changes (the
 * station renames within one directory); no hard links, xattrs or mmap.
 *
 * Control: the file .cutfs at the root (absent from listings). Write one
 * command per write():
 *   cut lose | cut random SEED      cut now
 *   cut-at KIND N lose|random SEED  cut when the Nth operation of KIND from
 *                                   now arrives, before it is applied (a
 *                                   write is torn: a random prefix of it is
 *                                   kept as un-fsynced in random mode);
 *                                   KIND: op (any change), write, fsync
 *                                   (file), fsyncdir, rename, create
 *   power-on                        end the cut
 *   sync                            make everything durable (test setup)
 *   enospc-after BYTES | eio-after BYTES
 *                                   writes past BYTES more bytes fail
 *   eio-fsync N                     the Nth fsync or fsyncdir from now fails
 *                                   (and syncs nothing)
 *   clear                           remove the cut-at and fault knobs
 * Read it for counters ("name value" lines: powered, cuts, ops, writes,
 * bytes, fsyncs, fsyncdirs, renames, lost_file_ops, lost_dir_ops,
 * kept_file_ops, kept_dir_ops, faults).
 *
 * Usage: cutfs MOUNTPOINT (runs in the foreground, single-threaded, until
 * SIGTERM/SIGINT or an unmount). Needs /dev/fuse (root, or fusermount3).
 */
#define FUSE_USE_VERSION 31

#include <errno.h>
#include <fcntl.h>
#include <fuse.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#define CUTFS_CONTROL "/.cutfs"

struct buf {
	uint8_t *p;
	size_t len, cap;
};

struct node;

/* A change to a file not yet fsynced: bytes at off, or a truncation. */
struct fop {
	bool trunc;
	off_t off;
	size_t len;		/* bytes, or the new size for a truncation */
	uint8_t *data;
};

struct dent {
	char *name;
	struct node *n;
};

/* A change to a directory not yet fsynced: name -> n (n NULL: removed). */
struct dop {
	char *name;
	struct node *n;
	char *also_remove;	/* a rename within the directory: both or neither */
};

struct dir {
	struct dent *e;
	size_t n, cap;
};

struct node {
	uint64_t ino;
	mode_t mode;
	struct timespec mtime, ctime, atime;
	struct buf data, durable;
	struct fop *flog;
	size_t nflog, capflog;
	struct dir cur, dur;
	struct dop *dlog;
	size_t ndlog, capdlog;
};

enum cut_mode { CUT_LOSE, CUT_RANDOM };
enum op_kind { K_OP, K_WRITE, K_FSYNC, K_FSYNCDIR, K_RENAME, K_CREATE, K_NKINDS };
static const char *const kind_names[K_NKINDS] = { "op", "write", "fsync", "fsyncdir", "rename",
						  "create" };

static struct {
	struct node **all;
	size_t nall, capall;
	struct node *root;
	uint64_t next_ino;
	bool off;			/* power cut, not yet back on */
	/* armed cut */
	bool armed;
	enum op_kind arm_kind;
	uint64_t arm_left;
	enum cut_mode arm_mode;
	uint64_t arm_seed;
	/* faults */
	int byte_fault;			/* 0, ENOSPC or EIO */
	uint64_t byte_budget;
	uint64_t fsync_fault_left;	/* 0: none */
	uint64_t rng;
	/* counters */
	uint64_t cuts, ops, writes, bytes, fsyncs, fsyncdirs, renames;
	uint64_t lost_file_ops, lost_dir_ops, kept_file_ops, kept_dir_ops, faults;
} fs;

static void *xrealloc(void *p, size_t n)
{
	p = realloc(p, n ? n : 1);
	if (!p) {
		fprintf(stderr, "cutfs: out of memory\n");
		abort();
	}
	return p;
}

static char *xstrdup(const char *s)
{
	char *d = strdup(s);

	if (!d)
		abort();
	return d;
}

static uint64_t rng_next(void)
{
	fs.rng ^= fs.rng << 13;
	fs.rng ^= fs.rng >> 7;
	fs.rng ^= fs.rng << 17;
	return fs.rng;
}

static void now(struct timespec *ts)
{
	clock_gettime(CLOCK_REALTIME, ts);
}

static struct node *node_new(mode_t mode)
{
	struct node *n = xrealloc(NULL, sizeof(*n));

	memset(n, 0, sizeof(*n));
	n->ino = fs.next_ino++;
	n->mode = mode;
	now(&n->mtime);
	n->ctime = n->atime = n->mtime;
	if (fs.nall == fs.capall) {
		fs.capall = fs.capall ? fs.capall * 2 : 64;
		fs.all = xrealloc(fs.all, fs.capall * sizeof(*fs.all));
	}
	fs.all[fs.nall++] = n;
	return n;
}

/* ---- buffers and directories ---- */

static void buf_resize(struct buf *b, size_t len)
{
	if (len > b->cap) {
		size_t cap = b->cap ? b->cap : 4096;

		while (cap < len)
			cap *= 2;
		b->p = xrealloc(b->p, cap);
		b->cap = cap;
	}
	if (len > b->len)
		memset(b->p + b->len, 0, len - b->len);
	b->len = len;
}

static void buf_write(struct buf *b, off_t off, const uint8_t *data, size_t len)
{
	if ((size_t)off + len > b->len)
		buf_resize(b, (size_t)off + len);
	memcpy(b->p + off, data, len);
}

static void buf_copy(struct buf *dst, const struct buf *src)
{
	dst->len = 0;
	buf_resize(dst, src->len);
	if (src->len)
		memcpy(dst->p, src->p, src->len);
}

static void fop_apply(struct buf *b, const struct fop *o)
{
	if (o->trunc) {
		if (o->len < b->len)
			b->len = o->len;
		else
			buf_resize(b, o->len);
	} else {
		buf_write(b, o->off, o->data, o->len);
	}
}

static ssize_t dir_find(const struct dir *d, const char *name)
{
	for (size_t i = 0; i < d->n; i++)
		if (!strcmp(d->e[i].name, name))
			return (ssize_t)i;
	return -1;
}

static void dir_set(struct dir *d, const char *name, struct node *n)
{
	ssize_t i = dir_find(d, name);

	if (i >= 0) {
		if (n) {
			d->e[i].n = n;
		} else {
			free(d->e[i].name);
			d->e[i] = d->e[--d->n];
		}
		return;
	}
	if (!n)
		return;
	if (d->n == d->cap) {
		d->cap = d->cap ? d->cap * 2 : 16;
		d->e = xrealloc(d->e, d->cap * sizeof(*d->e));
	}
	d->e[d->n].name = xstrdup(name);
	d->e[d->n++].n = n;
}

static void dir_copy(struct dir *dst, const struct dir *src)
{
	for (size_t i = 0; i < dst->n; i++)
		free(dst->e[i].name);
	dst->n = 0;
	for (size_t i = 0; i < src->n; i++)
		dir_set(dst, src->e[i].name, src->e[i].n);
}

static void dop_apply(struct dir *d, const struct dop *o)
{
	if (o->also_remove)
		dir_set(d, o->also_remove, NULL);
	dir_set(d, o->name, o->n);
}

/* ---- the logs ---- */

static void log_file(struct node *n, bool trunc, off_t off, const void *data, size_t len)
{
	struct fop *o;

	if (n->nflog == n->capflog) {
		n->capflog = n->capflog ? n->capflog * 2 : 8;
		n->flog = xrealloc(n->flog, n->capflog * sizeof(*n->flog));
	}
	o = &n->flog[n->nflog++];
	o->trunc = trunc;
	o->off = off;
	o->len = len;
	o->data = NULL;
	if (!trunc) {
		o->data = xrealloc(NULL, len);
		memcpy(o->data, data, len);
	}
}

static void log_dir(struct node *d, const char *name, struct node *n, const char *also_remove)
{
	struct dop *o;

	if (d->ndlog == d->capdlog) {
		d->capdlog = d->capdlog ? d->capdlog * 2 : 8;
		d->dlog = xrealloc(d->dlog, d->capdlog * sizeof(*d->dlog));
	}
	o = &d->dlog[d->ndlog++];
	o->name = xstrdup(name);
	o->n = n;
	o->also_remove = also_remove ? xstrdup(also_remove) : NULL;
}

static void clear_file_log(struct node *n)
{
	for (size_t i = 0; i < n->nflog; i++)
		free(n->flog[i].data);
	n->nflog = 0;
}

static void clear_dir_log(struct node *d)
{
	for (size_t i = 0; i < d->ndlog; i++) {
		free(d->dlog[i].name);
		free(d->dlog[i].also_remove);
	}
	d->ndlog = 0;
}

/* The power goes: each node keeps its durable state, plus (random mode) a
 * random subset of what happened since, in order. */
static void do_cut(enum cut_mode mode, uint64_t seed)
{
	fs.rng = seed * 0x9E3779B97F4A7C15ull + 1;
	for (size_t i = 0; i < fs.nall; i++) {
		struct node *n = fs.all[i];

		for (size_t k = 0; k < n->nflog; k++) {
			if (mode == CUT_RANDOM && (rng_next() & 1)) {
				fop_apply(&n->durable, &n->flog[k]);
				fs.kept_file_ops++;
			} else {
				fs.lost_file_ops++;
			}
		}
		for (size_t k = 0; k < n->ndlog; k++) {
			if (mode == CUT_RANDOM && (rng_next() & 1)) {
				dop_apply(&n->dur, &n->dlog[k]);
				fs.kept_dir_ops++;
			} else {
				fs.lost_dir_ops++;
			}
		}
		clear_file_log(n);
		clear_dir_log(n);
		buf_copy(&n->data, &n->durable);
		dir_copy(&n->cur, &n->dur);
	}
	fs.cuts++;
	fs.off = true;
	fs.armed = false;
}

static void sync_all(void)
{
	for (size_t i = 0; i < fs.nall; i++) {
		struct node *n = fs.all[i];

		clear_file_log(n);
		clear_dir_log(n);
		buf_copy(&n->durable, &n->data);
		dir_copy(&n->dur, &n->cur);
	}
}

/* Counts an operation of kind k; returns -EIO if the power is (now) off. A
 * torn write's prefix is logged by the caller through *tear. */
static int op_begin(enum op_kind k, bool *cut_now)
{
	*cut_now = false;
	if (fs.off)
		return -EIO;
	fs.ops++;
	if (fs.armed && (fs.arm_kind == K_OP || fs.arm_kind == k) && --fs.arm_left == 0)
		*cut_now = true;
	return 0;
}

/* ---- paths ---- */

static struct node *lookup(const char *path)
{
	struct node *n = fs.root;
	char part[256];

	while (*path) {
		const char *e;
		size_t len;
		ssize_t i;

		while (*path == '/')
			path++;
		if (!*path)
			break;
		e = strchr(path, '/');
		len = e ? (size_t)(e - path) : strlen(path);
		if (len >= sizeof(part) || !S_ISDIR(n->mode))
			return NULL;
		memcpy(part, path, len);
		part[len] = 0;
		i = dir_find(&n->cur, part);
		if (i < 0)
			return NULL;
		n = n->cur.e[i].n;
		path += len;
	}
	return n;
}

/* The parent directory of path and its last component (in name). */
static struct node *lookup_parent(const char *path, char *name, size_t cap)
{
	const char *slash = strrchr(path, '/');
	char dir[4096];
	struct node *d;

	if (!slash || strlen(slash + 1) >= cap || (size_t)(slash - path) >= sizeof(dir))
		return NULL;
	memcpy(dir, path, (size_t)(slash - path));
	dir[slash - path] = 0;
	snprintf(name, cap, "%s", slash + 1);
	d = lookup(dir);
	return d && S_ISDIR(d->mode) ? d : NULL;
}

static struct node *fh_node(const char *path, struct fuse_file_info *fi)
{
	if (fi && fi->fh)
		return (struct node *)(uintptr_t)fi->fh;
	return path ? lookup(path) : NULL;	/* NULL: an unlinked file */
}

static bool is_control(const char *path)
{
	return path && !strcmp(path, CUTFS_CONTROL);
}

/* ---- control ---- */

static int parse_mode(const char *m, enum cut_mode *mode)
{
	if (!strcmp(m, "lose"))
		*mode = CUT_LOSE;
	else if (!strcmp(m, "random"))
		*mode = CUT_RANDOM;
	else
		return -EINVAL;
	return 0;
}

static int control(const char *cmd, size_t len)
{
	char line[256], a[32] = "", b[32] = "";
	unsigned long long x = 0, y = 0;
	enum cut_mode mode;
	int n;

	if (len >= sizeof(line))
		return -EINVAL;
	memcpy(line, cmd, len);
	line[len] = 0;
	if (sscanf(line, "cut-at %31s %llu %31s %llu", a, &x, b, &y) >= 3) {
		int k;

		for (k = 0; k < K_NKINDS && strcmp(a, kind_names[k]); k++)
			;
		if (k == K_NKINDS || x == 0 || parse_mode(b, &mode))
			return -EINVAL;
		fs.armed = true;
		fs.arm_kind = (enum op_kind)k;
		fs.arm_left = x;
		fs.arm_mode = mode;
		fs.arm_seed = y;
	} else if ((n = sscanf(line, "cut %31s %llu", a, &x)) >= 1) {
		if (parse_mode(a, &mode))
			return -EINVAL;
		do_cut(mode, x);
	} else if (!strncmp(line, "power-on", 8)) {
		fs.off = false;
	} else if (!strncmp(line, "sync", 4)) {
		sync_all();
	} else if (sscanf(line, "enospc-after %llu", &x) == 1) {
		fs.byte_fault = ENOSPC;
		fs.byte_budget = x;
	} else if (sscanf(line, "eio-after %llu", &x) == 1) {
		fs.byte_fault = EIO;
		fs.byte_budget = x;
	} else if (sscanf(line, "eio-fsync %llu", &x) == 1 && x > 0) {
		fs.fsync_fault_left = x;
	} else if (!strncmp(line, "clear", 5)) {
		fs.armed = false;
		fs.byte_fault = 0;
		fs.fsync_fault_left = 0;
	} else {
		return -EINVAL;
	}
	return 0;
}

static int control_text(char *buf, size_t cap)
{
	return snprintf(buf, cap,
			"powered %d\ncuts %llu\nops %llu\nwrites %llu\nbytes %llu\nfsyncs %llu\n"
			"fsyncdirs %llu\nrenames %llu\nlost_file_ops %llu\nlost_dir_ops %llu\n"
			"kept_file_ops %llu\nkept_dir_ops %llu\nfaults %llu\n", !fs.off,
			(unsigned long long)fs.cuts, (unsigned long long)fs.ops,
			(unsigned long long)fs.writes, (unsigned long long)fs.bytes,
			(unsigned long long)fs.fsyncs, (unsigned long long)fs.fsyncdirs,
			(unsigned long long)fs.renames, (unsigned long long)fs.lost_file_ops,
			(unsigned long long)fs.lost_dir_ops, (unsigned long long)fs.kept_file_ops,
			(unsigned long long)fs.kept_dir_ops, (unsigned long long)fs.faults);
}

/* ---- operations ---- */

static void fill_stat(const struct node *n, struct stat *st)
{
	memset(st, 0, sizeof(*st));
	st->st_ino = n->ino;
	st->st_mode = n->mode;
	st->st_nlink = S_ISDIR(n->mode) ? 2 : 1;
	st->st_uid = getuid();
	st->st_gid = getgid();
	st->st_size = S_ISDIR(n->mode) ? 4096 : (off_t)n->data.len;
	st->st_blksize = 4096;
	st->st_blocks = (st->st_size + 511) / 512;
	st->st_mtim = n->mtime;
	st->st_ctim = n->ctime;
	st->st_atim = n->atime;
}

static int cutfs_getattr(const char *path, struct stat *st, struct fuse_file_info *fi)
{
	struct node *n;

	if (is_control(path)) {
		memset(st, 0, sizeof(*st));
		st->st_mode = S_IFREG | 0600;
		st->st_nlink = 1;
		st->st_size = 4096;
		st->st_ino = 1u << 30;
		return 0;
	}
	if (fs.off)
		return -EIO;
	n = fh_node(path, fi);
	if (!n)
		return -ENOENT;
	fill_stat(n, st);
	return 0;
}

static int cutfs_opendir(const char *path, struct fuse_file_info *fi)
{
	struct node *n;

	if (fs.off)
		return -EIO;
	n = lookup(path);
	if (!n)
		return -ENOENT;
	if (!S_ISDIR(n->mode))
		return -ENOTDIR;
	fi->fh = (uintptr_t)n;
	return 0;
}

static int cutfs_readdir(const char *path, void *buf, fuse_fill_dir_t fill, off_t off,
			 struct fuse_file_info *fi, enum fuse_readdir_flags flags)
{
	struct node *d = fh_node(path, fi);

	(void)off;
	(void)flags;
	if (fs.off)
		return -EIO;
	if (!d)
		return -ENOENT;
	fill(buf, ".", NULL, 0, 0);
	fill(buf, "..", NULL, 0, 0);
	for (size_t i = 0; i < d->cur.n; i++) {
		struct stat st;

		fill_stat(d->cur.e[i].n, &st);
		if (fill(buf, d->cur.e[i].name, &st, 0, 0))
			break;
	}
	return 0;
}

static int cutfs_fsyncdir(const char *path, int datasync, struct fuse_file_info *fi)
{
	struct node *d = fh_node(path, fi);
	bool cut;
	int rc = op_begin(K_FSYNCDIR, &cut);

	(void)datasync;
	if (rc)
		return rc;
	if (cut) {
		do_cut(fs.arm_mode, fs.arm_seed);
		return -EIO;
	}
	if (!d)
		return -ENOENT;
	fs.fsyncdirs++;
	if (fs.fsync_fault_left && --fs.fsync_fault_left == 0) {
		fs.faults++;
		return -EIO;
	}
	dir_copy(&d->dur, &d->cur);
	clear_dir_log(d);
	return 0;
}

/* Adds name -> n in directory d (current state and log). */
static void link_in(struct node *d, const char *name, struct node *n, const char *also_remove)
{
	if (also_remove)
		dir_set(&d->cur, also_remove, NULL);
	dir_set(&d->cur, name, n);
	log_dir(d, name, n, also_remove);
	now(&d->mtime);
	d->ctime = d->mtime;
}

static int make_node(const char *path, mode_t mode, struct node **out)
{
	char name[256];
	struct node *d;
	bool cut;
	int rc = op_begin(K_CREATE, &cut);

	if (rc)
		return rc;
	if (cut) {
		do_cut(fs.arm_mode, fs.arm_seed);
		return -EIO;
	}
	if (is_control(path))
		return -EEXIST;
	d = lookup_parent(path, name, sizeof(name));
	if (!d)
		return -ENOENT;
	if (dir_find(&d->cur, name) >= 0)
		return -EEXIST;
	*out = node_new(mode);
	link_in(d, name, *out, NULL);
	return 0;
}

static int cutfs_mkdir(const char *path, mode_t mode)
{
	struct node *n;

	return make_node(path, S_IFDIR | (mode & 07777), &n);
}

static int cutfs_create(const char *path, mode_t mode, struct fuse_file_info *fi)
{
	struct node *n;
	int rc = make_node(path, S_IFREG | (mode & 07777), &n);

	if (rc)
		return rc;
	fi->fh = (uintptr_t)n;
	fi->direct_io = 1;
	return 0;
}

static int cutfs_open(const char *path, struct fuse_file_info *fi)
{
	struct node *n;

	fi->direct_io = 1;
	if (is_control(path)) {
		fi->fh = 0;
		return 0;
	}
	if (fs.off)
		return -EIO;
	n = lookup(path);
	if (!n)
		return -ENOENT;
	if (S_ISDIR(n->mode))
		return -EISDIR;
	fi->fh = (uintptr_t)n;
	return 0;
}

static int cutfs_read(const char *path, char *buf, size_t size, off_t off,
		      struct fuse_file_info *fi)
{
	struct node *n;

	if (is_control(path)) {
		char text[1024];
		int len = control_text(text, sizeof(text));

		if (off >= len)
			return 0;
		if ((size_t)(len - off) < size)
			size = (size_t)(len - off);
		memcpy(buf, text + off, size);
		return (int)size;
	}
	if (fs.off)
		return -EIO;
	n = fh_node(path, fi);
	if (!n)
		return -ENOENT;
	if ((size_t)off >= n->data.len)
		return 0;
	if (n->data.len - (size_t)off < size)
		size = n->data.len - (size_t)off;
	memcpy(buf, n->data.p + off, size);
	return (int)size;
}

static int cutfs_write(const char *path, const char *buf, size_t size, off_t off,
		       struct fuse_file_info *fi)
{
	struct node *n;
	bool cut;
	int rc;

	if (is_control(path)) {
		rc = control(buf, size);
		return rc ? rc : (int)size;
	}
	rc = op_begin(K_WRITE, &cut);
	if (rc)
		return rc;
	n = fh_node(path, fi);
	if (!n)
		return -ENOENT;
	if (cut) {
		/* torn: a random prefix reached the volatile state */
		size_t keep = fs.arm_mode == CUT_RANDOM ? (size_t)(rng_next() % (size + 1)) : 0;

		if (keep) {
			buf_write(&n->data, off, (const uint8_t *)buf, keep);
			log_file(n, false, off, buf, keep);
		}
		do_cut(fs.arm_mode, fs.arm_seed);
		return -EIO;
	}
	if (fs.byte_fault) {
		if (size > fs.byte_budget) {
			fs.faults++;
			return -fs.byte_fault;
		}
		fs.byte_budget -= size;
	}
	buf_write(&n->data, off, (const uint8_t *)buf, size);
	log_file(n, false, off, buf, size);
	fs.writes++;
	fs.bytes += size;
	now(&n->mtime);
	n->ctime = n->mtime;
	return (int)size;
}

static int cutfs_truncate(const char *path, off_t size, struct fuse_file_info *fi)
{
	struct node *n;
	bool cut;
	int rc;

	if (is_control(path))
		return 0;
	rc = op_begin(K_WRITE, &cut);
	if (rc)
		return rc;
	if (cut) {
		do_cut(fs.arm_mode, fs.arm_seed);
		return -EIO;
	}
	n = fh_node(path, fi);
	if (!n)
		return -ENOENT;
	if (S_ISDIR(n->mode))
		return -EISDIR;
	if ((size_t)size < n->data.len)
		n->data.len = (size_t)size;
	else
		buf_resize(&n->data, (size_t)size);
	log_file(n, true, 0, NULL, (size_t)size);
	now(&n->mtime);
	n->ctime = n->mtime;
	return 0;
}

static int cutfs_fsync(const char *path, int datasync, struct fuse_file_info *fi)
{
	struct node *n;
	bool cut;
	int rc;

	(void)datasync;
	if (is_control(path))
		return 0;
	rc = op_begin(K_FSYNC, &cut);
	if (rc)
		return rc;
	if (cut) {
		do_cut(fs.arm_mode, fs.arm_seed);
		return -EIO;
	}
	n = fh_node(path, fi);
	if (!n)
		return -ENOENT;
	fs.fsyncs++;
	if (fs.fsync_fault_left && --fs.fsync_fault_left == 0) {
		fs.faults++;
		return -EIO;
	}
	buf_copy(&n->durable, &n->data);
	clear_file_log(n);
	return 0;
}

static int remove_entry(const char *path, bool want_dir)
{
	char name[256];
	struct node *d, *n;
	bool cut;
	int rc = op_begin(K_OP, &cut);

	if (rc)
		return rc;
	if (cut) {
		do_cut(fs.arm_mode, fs.arm_seed);
		return -EIO;
	}
	d = lookup_parent(path, name, sizeof(name));
	n = lookup(path);
	if (!d || !n)
		return -ENOENT;
	if (want_dir && !S_ISDIR(n->mode))
		return -ENOTDIR;
	if (!want_dir && S_ISDIR(n->mode))
		return -EISDIR;
	if (want_dir && n->cur.n)
		return -ENOTEMPTY;
	link_in(d, name, NULL, NULL);
	return 0;
}

static int cutfs_unlink(const char *path)
{
	return is_control(path) ? -EPERM : remove_entry(path, false);
}

static int cutfs_rmdir(const char *path)
{
	return remove_entry(path, true);
}

static int cutfs_rename(const char *from, const char *to, unsigned int flags)
{
	char fname[256], tname[256];
	struct node *fd, *td, *n, *old;
	bool cut;
	int rc;

	if (is_control(from) || is_control(to))
		return -EPERM;
	rc = op_begin(K_RENAME, &cut);
	if (rc)
		return rc;
	if (cut) {
		do_cut(fs.arm_mode, fs.arm_seed);
		return -EIO;
	}
	if (flags & ~(unsigned)RENAME_NOREPLACE)
		return -EINVAL;
	fd = lookup_parent(from, fname, sizeof(fname));
	td = lookup_parent(to, tname, sizeof(tname));
	n = lookup(from);
	if (!fd || !td || !n)
		return -ENOENT;
	old = lookup(to);
	if (old == n)
		return 0;
	if (old && (flags & RENAME_NOREPLACE))
		return -EEXIST;
	if (old && S_ISDIR(old->mode) != S_ISDIR(n->mode))
		return S_ISDIR(old->mode) ? -EISDIR : -ENOTDIR;
	if (old && S_ISDIR(old->mode) && old->cur.n)
		return -ENOTEMPTY;
	fs.renames++;
	if (fd == td) {
		link_in(td, tname, n, fname);
	} else {
		link_in(td, tname, n, NULL);
		link_in(fd, fname, NULL, NULL);
	}
	n->ctime = td->mtime;
	return 0;
}

static int cutfs_chmod(const char *path, mode_t mode, struct fuse_file_info *fi)
{
	struct node *n;

	if (fs.off)
		return -EIO;
	if (is_control(path))
		return 0;
	n = fh_node(path, fi);
	if (!n)
		return -ENOENT;
	n->mode = (n->mode & S_IFMT) | (mode & 07777);
	now(&n->ctime);
	return 0;
}

static int cutfs_chown(const char *path, uid_t uid, gid_t gid, struct fuse_file_info *fi)
{
	(void)path;
	(void)uid;
	(void)gid;
	(void)fi;
	return fs.off ? -EIO : 0;
}

static int cutfs_utimens(const char *path, const struct timespec tv[2],
			 struct fuse_file_info *fi)
{
	struct node *n;

	if (fs.off)
		return -EIO;
	if (is_control(path))
		return 0;
	n = fh_node(path, fi);
	if (!n)
		return -ENOENT;
	if (tv && tv[0].tv_nsec != UTIME_OMIT)
		n->atime = tv[0].tv_nsec == UTIME_NOW ? n->atime : tv[0];
	if (tv && tv[1].tv_nsec != UTIME_OMIT)
		n->mtime = tv[1].tv_nsec == UTIME_NOW ? n->mtime : tv[1];
	return 0;
}

static int cutfs_statfs(const char *path, struct statvfs *sv)
{
	(void)path;
	memset(sv, 0, sizeof(*sv));
	sv->f_bsize = sv->f_frsize = 4096;
	sv->f_blocks = 1u << 20;	/* 4 GiB */
	sv->f_bfree = sv->f_bavail = 1u << 19;
	sv->f_files = 1u << 20;
	sv->f_ffree = 1u << 19;
	sv->f_namemax = 255;
	return 0;
}

static int cutfs_flush(const char *path, struct fuse_file_info *fi)
{
	(void)path;
	(void)fi;
	return 0;
}

static void *cutfs_init(struct fuse_conn_info *conn, struct fuse_config *cfg)
{
	(void)conn;
	cfg->use_ino = 1;
	cfg->hard_remove = 1;
	cfg->direct_io = 1;
	cfg->kernel_cache = 0;
	cfg->entry_timeout = 0;
	cfg->attr_timeout = 0;
	cfg->negative_timeout = 0;
	return NULL;
}

static const struct fuse_operations cutfs_ops = {
	.init = cutfs_init,
	.getattr = cutfs_getattr,
	.opendir = cutfs_opendir,
	.readdir = cutfs_readdir,
	.fsyncdir = cutfs_fsyncdir,
	.mkdir = cutfs_mkdir,
	.rmdir = cutfs_rmdir,
	.create = cutfs_create,
	.open = cutfs_open,
	.read = cutfs_read,
	.write = cutfs_write,
	.truncate = cutfs_truncate,
	.fsync = cutfs_fsync,
	.flush = cutfs_flush,
	.unlink = cutfs_unlink,
	.rename = cutfs_rename,
	.chmod = cutfs_chmod,
	.chown = cutfs_chown,
	.utimens = cutfs_utimens,
	.statfs = cutfs_statfs,
};

int main(int argc, char **argv)
{
	char *fargv[] = { argv[0], "-f", "-s", "-o", "fsname=cutfs,subtype=cutfs", NULL, NULL };

	if (argc != 2 || argv[1][0] == '-') {
		fprintf(stderr, "usage: cutfs MOUNTPOINT\n"
			"A FUSE file system that loses what was not fsynced at a simulated power "
			"cut;\ncontrolled through MOUNTPOINT%s (see tests/support/cutfs/cutfs.c).\n",
			CUTFS_CONTROL);
		return 2;
	}
	fs.next_ino = 2;
	fs.root = node_new(S_IFDIR | 0755);
	fs.root->ino = 1;
	fargv[5] = argv[1];
	return fuse_main(6, fargv, &cutfs_ops, NULL);
}
