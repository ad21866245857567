/* itest_cutfs.c - power cuts that are power cuts: the station's saves (scan
 * store, calibration, configuration) run in a child process on cutfs, a
 * FUSE file system that loses what was not fsynced at a simulated cut
 * (tests/support/cutfs/cutfs.c). Each round cuts at a random point inside
 * the saves (an armed cut at the Nth operation, or the writer killed with
 * SIGKILL at a random moment and the power cut with it), then checks what a
 * restarted station would find: every save the writer reported survives
 * and verifies, nothing torn or damaged is listed, no leftover. The
 * negative tests run the same rounds with the atomic-file helper's
 * test-only build skipping one fsync (of a file or of its directory) and
 * assert that each such variant is caught. The fault knobs give ENOSPC and
 * EIO at chosen points: the save fails with that error and leaves nothing.
 *
 * Needs /dev/fuse (root or fusermount3); without it every case skips and
 * says why. CUTFS_ROUNDS=N changes the number of rounds per workload
 * (default 30, 15 in the sanitizer build). */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <cjson/cJSON.h>
#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mount.h>
#include <sys/stat.h>
#include <sys/vfs.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>
#include <cmocka.h>

#include "common/log.h"
#include "common/sha256.h"
#include "firmware/calib.h"
#include "firmware/config.h"
#include "firmware/station_priv.h"
#include "firmware/store.h"
#include "tests/support/cutfs_scan.h"

#define FUSE_SUPER_MAGIC 0x65735546
#define SAVES_PER_RUN 3
#define NEG_MAX_ROUNDS 200
#define MAX_REPORTS 4096

static struct {
	bool up;
	char why[512];		/* skip cause when not up */
	char mnt[64], ctl[96], log[96];
	pid_t pid;
	char prog[3][512];	/* cutfs, cutfs_writer, cutfs_writer_skip */
} fx;

/* ---- the file system ---- */

static int ctl(const char *fmt, ...) __attribute__((format(printf, 1, 2)));
static int ctl(const char *fmt, ...)
{
	char cmd[256];
	va_list ap;
	int fd, n, rc = 0;

	va_start(ap, fmt);
	n = vsnprintf(cmd, sizeof(cmd), fmt, ap);
	va_end(ap);
	fd = open(fx.ctl, O_WRONLY);
	if (fd < 0)
		return -errno;
	if (write(fd, cmd, (size_t)n) != n)
		rc = -errno;
	close(fd);
	return rc;
}

static long long counter(const char *name)
{
	char text[2048], *p;
	int fd = open(fx.ctl, O_RDONLY);
	ssize_t n;
	size_t len = strlen(name);

	if (fd < 0)
		return -1;
	n = read(fd, text, sizeof(text) - 1);
	close(fd);
	if (n <= 0)
		return -1;
	text[n] = 0;
	for (p = text; p; p = strchr(p, '\n') ? strchr(p, '\n') + 1 : NULL)
		if (!strncmp(p, name, len) && p[len] == ' ')
			return atoll(p + len + 1);
	return -1;
}

static int group_setup(void **state)
{
	const char *b = getenv("BUILDDIR");
	const char *names[3] = { "tests/cutfs", "tests/cutfs_writer", "tests/cutfs_writer_skip" };
	struct statfs sf;

	(void)state;
	log_set_level(LOG_LVL_WARN);
	for (int i = 0; i < 3; i++) {
		snprintf(fx.prog[i], sizeof(fx.prog[i]), "%s/%s", b && *b ? b : "build", names[i]);
		if (access(fx.prog[i], X_OK) != 0) {
			/* our own tree: not a skip */
			fprintf(stderr, "%s is not built (make %s)\n", fx.prog[i], fx.prog[i]);
			return -1;
		}
	}
	if (access("/dev/fuse", R_OK | W_OK) != 0) {
		snprintf(fx.why, sizeof(fx.why), "/dev/fuse is not usable here (%s): cutfs needs "
			 "FUSE (root or fusermount3)", strerror(errno));
		return 0;
	}
	snprintf(fx.mnt, sizeof(fx.mnt), "/tmp/itest_cutfs_XXXXXX");
	if (!mkdtemp(fx.mnt))
		return -1;
	snprintf(fx.ctl, sizeof(fx.ctl), "%s/.cutfs", fx.mnt);
	snprintf(fx.log, sizeof(fx.log), "%s.log", fx.mnt);
	fx.pid = fork();
	if (fx.pid == 0) {
		int fd = open(fx.log, O_WRONLY | O_CREAT | O_TRUNC, 0644);

		if (fd >= 0) {
			dup2(fd, 1);
			dup2(fd, 2);
		}
		execl(fx.prog[0], fx.prog[0], fx.mnt, (char *)NULL);
		_exit(127);
	}
	for (int i = 0; i < 500; i++) {
		int st;

		if (statfs(fx.mnt, &sf) == 0 && sf.f_type == FUSE_SUPER_MAGIC && counter("ops") >= 0) {
			fx.up = true;
			return 0;
		}
		if (waitpid(fx.pid, &st, WNOHANG) == fx.pid) {
			FILE *f = fopen(fx.log, "r");
			char line[300] = "";

			if (f) {
				if (!fgets(line, sizeof(line), f))
					line[0] = 0;
				fclose(f);
			}
			line[strcspn(line, "\n")] = 0;
			snprintf(fx.why, sizeof(fx.why), "cutfs could not mount on %s: %s", fx.mnt,
				 line[0] ? line : "no message");
			fx.pid = -1;
			rmdir(fx.mnt);
			return 0;
		}
		usleep(10000);
	}
	snprintf(fx.why, sizeof(fx.why), "cutfs did not mount on %s within 5 s", fx.mnt);
	return 0;
}

static int group_teardown(void **state)
{
	(void)state;
	if (fx.pid > 0) {
		kill(fx.pid, SIGTERM);
		for (int i = 0; i < 300 && waitpid(fx.pid, NULL, WNOHANG) == 0; i++)
			usleep(10000);
		kill(fx.pid, SIGKILL);
		waitpid(fx.pid, NULL, 0);
	}
	if (fx.mnt[0]) {
		umount2(fx.mnt, MNT_DETACH);
		rmdir(fx.mnt);
		unlink(fx.log);
	}
	return 0;
}

static void need_fs(void)
{
	if (!fx.up) {
		printf("SKIP: %s\n", fx.why);
		skip();
	}
	assert_int_equal(ctl("power-on"), 0);
	assert_int_equal(ctl("clear"), 0);
}

/* A fresh directory on the file system, durable. */
static void fresh_dir(const char *name, char *out, size_t len)
{
	static int serial;

	snprintf(out, len, "%s/%s-%d", fx.mnt, name, ++serial);
	assert_int_equal(mkdir(out, 0755), 0);
	assert_int_equal(ctl("sync"), 0);
}

/* ---- the file system's own semantics ---- */

static void put(const char *path, const char *text, bool sync_file)
{
	int fd = open(path, O_WRONLY | O_CREAT | O_TRUNC, 0644);

	assert_true(fd >= 0);
	assert_int_equal(write(fd, text, strlen(text)), (ssize_t)strlen(text));
	if (sync_file)
		assert_int_equal(fsync(fd), 0);
	close(fd);
}

static void sync_dir(const char *dir)
{
	int fd = open(dir, O_RDONLY | O_DIRECTORY);

	assert_true(fd >= 0);
	assert_int_equal(fsync(fd), 0);
	close(fd);
}

/* The file's content, "(none)" if absent. */
static const char *get(const char *path)
{
	static char buf[128];
	int fd = open(path, O_RDONLY);
	ssize_t n;

	if (fd < 0)
		return "(none)";
	n = read(fd, buf, sizeof(buf) - 1);
	close(fd);
	buf[n > 0 ? n : 0] = 0;
	return buf;
}

static void power_cycle(void)
{
	assert_int_equal(ctl("cut lose"), 0);
	assert_int_equal(counter("powered"), 0);	/* the control file still answers */
	assert_int_equal(ctl("power-on"), 0);
}

static void test_cutfs_semantics(void **state)
{
	char d[128], a[160], b[160], c[160], e[160], f[160];
	int fd;

	(void)state;
	need_fs();
	fresh_dir("sem", d, sizeof(d));
	snprintf(a, sizeof(a), "%s/a", d);
	snprintf(b, sizeof(b), "%s/b", d);
	snprintf(c, sizeof(c), "%s/c", d);
	snprintf(e, sizeof(e), "%s/e", d);
	snprintf(f, sizeof(f), "%s/f", d);
	put(a, "durable", true);
	put(b, "entry fsynced, data not", false);
	sync_dir(d);
	put(b, "entry fsynced, data not", false);	/* O_TRUNC + rewrite after the dir fsync */
	put(c, "both", true);
	sync_dir(d);
	put(a, "durable", true);			/* again, now that its entry is durable */
	put(e, "neither", false);
	assert_int_equal(rename(c, f), 0);		/* a rename not followed by a dir fsync */
	assert_int_equal(unlink(a), 0);			/* an unlink not followed by a dir fsync */
	/* power off: everything but the control file fails */
	assert_int_equal(ctl("cut lose"), 0);
	fd = open(d, O_RDONLY | O_DIRECTORY);
	int off_errno = fd < 0 ? errno : 0;
	if (fd >= 0)
		close(fd);
	assert_int_equal(ctl("power-on"), 0);
	char ga[128], gb[128], gc[128], ge[128], gf[128];
	snprintf(ga, sizeof(ga), "%s", get(a));
	snprintf(gb, sizeof(gb), "%s", get(b));
	snprintf(gc, sizeof(gc), "%s", get(c));
	snprintf(ge, sizeof(ge), "%s", get(e));
	snprintf(gf, sizeof(gf), "%s", get(f));
	printf("checked: cutfs after a cut (lose): a file fsynced and then unlinked without a dir "
	       "fsync is back (\"%s\"); an entry fsynced with its data not is empty (\"%s\"); a "
	       "rename without a dir fsync is undone (c \"%s\", f \"%s\"); a file never fsynced is "
	       "gone (\"%s\"); while the power is off opening fails with EIO (%s)\n", ga, gb, gc,
	       gf, ge, strerror(off_errno));
	assert_string_equal(ga, "durable");
	assert_string_equal(gb, "");
	assert_string_equal(gc, "both");
	assert_string_equal(gf, "(none)");
	assert_string_equal(ge, "(none)");
	assert_int_equal(off_errno, EIO);
	/* a file fsynced whose new entry was not: gone */
	put(e, "new", true);
	power_cycle();
	assert_string_equal(get(e), "(none)");
	/* faults: ENOSPC after N bytes, EIO at the Nth fsync */
	assert_int_equal(ctl("enospc-after 5"), 0);
	fd = open(c, O_WRONLY | O_APPEND);
	assert_true(fd >= 0);
	ssize_t w1 = write(fd, "12345", 5);
	ssize_t w2 = write(fd, "6", 1);
	int w2_errno = errno;
	assert_int_equal(ctl("clear"), 0);
	assert_int_equal(ctl("eio-fsync 2"), 0);
	int s1 = fsync(fd), s2 = fsync(fd), s2_errno = errno, s3 = fsync(fd);
	close(fd);
	assert_int_equal(ctl("clear"), 0);
	printf("checked: enospc-after 5: a 5-byte write %zd, the next %zd (%s); eio-fsync 2: fsyncs "
	       "%d %d (%s) %d\n", w1, w2, strerror(w2_errno), s1, s2, strerror(s2_errno), s3);
	assert_int_equal(w1, 5);
	assert_int_equal(w2, -1);
	assert_int_equal(w2_errno, ENOSPC);
	assert_int_equal(s1, 0);
	assert_int_equal(s2, -1);
	assert_int_equal(s2_errno, EIO);
	assert_int_equal(s3, 0);
}

/* ---- the writer ---- */

struct run {
	char lines[MAX_REPORTS][64];
	int n;
	int reports;	/* lines that report a save done (not "deleting") */
	int status;
};

/* Runs the writer (skip selects the fsync-skipping build and its spec;
 * NULL: the product's build) and collects its reports. kill_after_us >= 0
 * kills it with SIGKILL that long after it starts (the power is cut by the
 * caller). */
static void run_writer(const char *const *args, const char *skip_spec, long kill_after_us,
		       struct run *r)
{
	const char *argv[8];
	int pfd[2], n = 0;
	char buf[8192];
	size_t have = 0;
	pid_t pid;

	argv[n++] = skip_spec ? fx.prog[2] : fx.prog[1];
	for (int i = 0; args[i] && n < 7; i++)
		argv[n++] = args[i];
	argv[n] = NULL;
	assert_int_equal(pipe(pfd), 0);
	pid = fork();
	assert_true(pid >= 0);
	if (pid == 0) {
		close(pfd[0]);
		dup2(pfd[1], 1);
		int devnull = open("/dev/null", O_WRONLY);
		if (devnull >= 0)
			dup2(devnull, 2);
		if (skip_spec)
			setenv("ATOMIC_FILE_SKIP_FSYNC", skip_spec, 1);
		/* hundreds of short runs: the sanitizer build's leak check at every
		 * exit would double this test's time (test_store checks the store's
		 * leaks) */
		char asan[512];
		const char *a = getenv("ASAN_OPTIONS");
		snprintf(asan, sizeof(asan), "%s%sdetect_leaks=0", a ? a : "", a && *a ? ":" : "");
		setenv("ASAN_OPTIONS", asan, 1);
		execv(argv[0], (char *const *)argv);
		_exit(127);
	}
	close(pfd[1]);
	if (kill_after_us >= 0) {
		usleep((useconds_t)kill_after_us);
		kill(pid, SIGKILL);
	}
	for (;;) {
		struct pollfd p = { .fd = pfd[0], .events = POLLIN };
		ssize_t k;

		if (poll(&p, 1, 20000) <= 0)
			break;	/* a stuck writer: killed below, counted as failing */
		k = read(pfd[0], buf + have, sizeof(buf) - 1 - have);
		if (k <= 0)
			break;
		have += (size_t)k;
		buf[have] = 0;
		char *nl;
		while ((nl = strchr(buf, '\n'))) {
			*nl = 0;
			if (r->n < MAX_REPORTS)
				snprintf(r->lines[r->n++], sizeof(r->lines[0]), "%.63s", buf);
			have -= (size_t)(nl + 1 - buf);
			memmove(buf, nl + 1, have + 1);
		}
	}
	close(pfd[0]);
	kill(pid, SIGKILL);	/* the daemon dies with the power */
	assert_int_equal(waitpid(pid, &r->status, 0), pid);
}

/* ---- workloads: what the writer saves and what must be found after ---- */

enum workload { W_STORE, W_CALIB, W_CONFIG, W_DELETE };
static const char *const workload_names[] = { "scan store", "calibration", "configuration",
					      "scan deletion" };

struct world {
	enum workload w;
	char dir[128];		/* store dir, calibration storage dir, or config dir */
	char conf[160];		/* W_CONFIG: the file */
	uint32_t seed;		/* W_STORE: next scan seed */
	/* what was reported stored, over all rounds */
	char (*ids)[SCANMETA_ID_MAX];
	int nids;
	unsigned calib_max;	/* W_CALIB: highest version reported */
	int conf_reported;	/* W_CONFIG: last value reported */
	int conf_next;		/* first value of the next run */
	/* W_DELETE: what was reported deleted, and what the writer began to
	 * delete (either may be gone), over all rounds */
	char (*gone)[SCANMETA_ID_MAX], (*tried)[SCANMETA_ID_MAX];
	int ngone, ntried;
};

static const char conf_head[] = "; station.conf on cutfs\n[motor]\nmax_speed_dps = ";
static const char conf_tail[] = "\naccel_dps2 = 60\n\n[camera]\nexposure_us = 2000\n";

static void world_init(struct world *wd, enum workload w)
{
	memset(wd, 0, sizeof(*wd));
	wd->w = w;
	wd->seed = 1;
	wd->ids = calloc(MAX_REPORTS, sizeof(*wd->ids));
	wd->gone = calloc(MAX_REPORTS, sizeof(*wd->gone));
	wd->tried = calloc(MAX_REPORTS, sizeof(*wd->tried));
	assert_non_null(wd->ids);
	assert_non_null(wd->gone);
	assert_non_null(wd->tried);
	fresh_dir(w == W_STORE ? "store" : w == W_CALIB ? "calib" : w == W_CONFIG ? "conf" :
		  "delete", wd->dir, sizeof(wd->dir));
	if (w == W_STORE || w == W_DELETE) {
		/* the store creates its own directory: that mkdir must be durable too */
		strcat(wd->dir, "/scans");
	} else if (w == W_CONFIG) {
		char text[256];
		int fd;

		snprintf(wd->conf, sizeof(wd->conf), "%s/station.conf", wd->dir);
		wd->conf_reported = 5;
		wd->conf_next = 10;
		snprintf(text, sizeof(text), "%s%d%s", conf_head, 5, conf_tail);
		fd = open(wd->conf, O_WRONLY | O_CREAT | O_TRUNC, 0644);
		assert_true(fd >= 0);
		assert_int_equal(write(fd, text, strlen(text)), (ssize_t)strlen(text));
		close(fd);
		assert_int_equal(ctl("sync"), 0);
	}
}

static void world_free(struct world *wd)
{
	free(wd->ids);
	free(wd->gone);
	free(wd->tried);
}

/* Runs the workload's writer once; the reports are added to wd. */
static void world_run(struct world *wd, const char *skip, long kill_after_us, struct run *r)
{
	char n[16], a[16];
	const char *args[6] = { NULL };

	snprintf(n, sizeof(n), "%d", SAVES_PER_RUN);
	r->n = 0;
	if (wd->w == W_DELETE) {
		args[0] = "delete", args[1] = wd->dir;
	} else if (wd->w == W_STORE) {
		snprintf(a, sizeof(a), "%u", wd->seed);
		wd->seed += SAVES_PER_RUN;
		args[0] = "store", args[1] = wd->dir, args[2] = n, args[3] = a;
	} else if (wd->w == W_CALIB) {
		args[0] = "calib", args[1] = wd->dir, args[2] = n;
	} else {
		snprintf(a, sizeof(a), "%d", wd->conf_next);
		wd->conf_next += SAVES_PER_RUN;
		args[0] = "config", args[1] = wd->conf, args[2] = n, args[3] = a;
	}
	run_writer(args, skip, kill_after_us, r);
	r->reports = 0;
	for (int i = 0; i < r->n; i++) {
		unsigned v;
		int c;

		r->reports += strncmp(r->lines[i], "deleting ", 9) != 0;

		if (wd->w == W_DELETE && !strncmp(r->lines[i], "deleting ", 9) &&
		    wd->ntried < MAX_REPORTS)
			snprintf(wd->tried[wd->ntried++], SCANMETA_ID_MAX, "%s", r->lines[i] + 9);
		else if (wd->w == W_DELETE && !strncmp(r->lines[i], "deleted ", 8) &&
			 wd->ngone < MAX_REPORTS)
			snprintf(wd->gone[wd->ngone++], SCANMETA_ID_MAX, "%s", r->lines[i] + 8);
		else if (wd->w == W_STORE && !strncmp(r->lines[i], "stored ", 7) &&
			 wd->nids < MAX_REPORTS)
			snprintf(wd->ids[wd->nids++], SCANMETA_ID_MAX, "%s", r->lines[i] + 7);
		else if (wd->w == W_CALIB && sscanf(r->lines[i], "calib %u", &v) == 1 &&
			 v > wd->calib_max)
			wd->calib_max = v;
		else if (wd->w == W_CONFIG && sscanf(r->lines[i], "config %d", &c) == 1)
			wd->conf_reported = c;
	}
}

/* Before a round: the deletion workload gets scans to delete (stored
 * uncut; they must survive until deleted like any other). */
static void world_prepare(struct world *wd)
{
	struct world st = *wd;
	struct run *r;

	if (wd->w != W_DELETE)
		return;
	r = malloc(sizeof(*r));
	assert_non_null(r);
	st.w = W_STORE;
	world_run(&st, NULL, -1, r);
	assert_true(WIFEXITED(r->status) && WEXITSTATUS(r->status) == 0);
	assert_int_equal(r->n, SAVES_PER_RUN);
	wd->seed = st.seed;
	wd->nids = st.nids;
	free(r);
}

/* Checks what a restarted station finds; returns the number of violations
 * and describes the first in what. */
static int check_store(struct world *wd, char *what, size_t len)
{
	struct errbuf eb = { "" };
	struct store *s = store_open(wd->dir, 1ull << 30, &eb);
	struct store_entry *e = NULL;
	size_t n = 0;
	int bad = 0;

	if (!s) {
		if (wd->nids == 0 && errno == ENOENT)
			return 0;	/* nothing reported, the directory itself is gone */
		snprintf(what, len, "the store does not open: %s", eb.msg);
		return 1;
	}
	assert_int_equal(store_list(s, &e, &n, &eb), 0);
	for (size_t i = 0; i < n; i++) {
		char p[300], hex[SHA256_HEX];
		uint8_t d[SHA256_BYTES];
		struct stat sb;

		if (e[i].status != STORE_OK) {
			if (!bad++)
				snprintf(what, len, "scan %s is listed damaged: %s", e[i].id,
					 e[i].problem);
			continue;
		}
		/* independent of the store's own verification */
		snprintf(p, sizeof(p), "%s/%s", wd->dir, e[i].meta.texture_file);
		if (stat(p, &sb) != 0 || (uint64_t)sb.st_size != e[i].meta.texture_bytes ||
		    sha256_file(p, UINT64_MAX, d) != 0) {
			if (!bad++)
				snprintf(what, len, "scan %s: texture missing or of the wrong size",
					 e[i].id);
			continue;
		}
		sha256_to_hex(d, hex);
		if (strcmp(hex, e[i].meta.texture_sha256) && !bad++)
			snprintf(what, len, "scan %s: texture SHA-256 differs", e[i].id);
	}
	for (int k = 0; k < wd->ngone; k++)
		for (size_t i = 0; i < n; i++)
			if (!strcmp(e[i].id, wd->gone[k]) && !bad++)
				snprintf(what, len, "scan %s was reported deleted and is listed "
					 "again", wd->gone[k]);
	for (int k = 0; k < wd->nids; k++) {
		bool found = false;

		for (int g = 0; g < wd->ntried && !found; g++)
			found = !strcmp(wd->tried[g], wd->ids[k]);	/* deleted since */
		for (size_t i = 0; i < n && !found; i++)
			found = !strcmp(e[i].id, wd->ids[k]) && e[i].status == STORE_OK;
		if (!found && !bad++)
			snprintf(what, len, "scan %s was reported stored and is gone", wd->ids[k]);
	}
	/* nothing else is left in the directory after the store's own cleanup */
	DIR *dd = opendir(wd->dir);
	struct dirent *de;
	while (dd && (de = readdir(dd))) {
		char id[SCANMETA_ID_MAX];
		bool known = de->d_name[0] == '.' && (!de->d_name[1] ||
						      (de->d_name[1] == '.' && !de->d_name[2]));

		for (size_t i = 0; i < n && !known; i++) {
			snprintf(id, sizeof(id), "%s", e[i].id);
			known = !strncmp(de->d_name, id, strlen(id)) &&
				(!strcmp(de->d_name + strlen(id), STORE_META_EXT) ||
				 !strcmp(de->d_name + strlen(id), STORE_TEXTURE_EXT));
		}
		if (!known && !bad++)
			snprintf(what, len, "stray file %s after the store opened", de->d_name);
	}
	if (dd)
		closedir(dd);
	free(e);
	store_close(s);
	return bad;
}

static int check_calib(struct world *wd, char *what, size_t len)
{
	struct station *st = calloc(1, sizeof(*st));
	struct errbuf eb = { "" };
	int bad = 0;

	assert_non_null(st);
	config_defaults(&st->cfg);
	snprintf(st->cfg.storage.dir, sizeof(st->cfg.storage.dir), "%s", wd->dir);
	if (calib_load(st, &eb) != 0) {
		snprintf(what, len, "the calibration does not load: %s", eb.msg);
		bad++;
	} else if (st->calib.version < wd->calib_max) {
		snprintf(what, len, "calibration v%u was reported stored, v%u loads", wd->calib_max,
			 st->calib.version);
		bad++;
	} else if (st->calib.version &&
		   st->calib.home_offset_deg != (double)st->calib.version / 1000.0) {
		snprintf(what, len, "calibration v%u has another version's values",
			 st->calib.version);
		bad++;
	}
	/* every reported version's own file, and the loaded one's, is there
	 * and whole */
	unsigned upto = st->calib.version > wd->calib_max ? st->calib.version : wd->calib_max;
	for (unsigned v = 1; v <= upto && !bad; v++) {
		char p[300], text[4096];
		int fd;
		ssize_t k;

		snprintf(p, sizeof(p), "%s/%s/calibration-v%06u.json", wd->dir, CALIB_DIR, v);
		fd = open(p, O_RDONLY);
		k = fd >= 0 ? read(fd, text, sizeof(text) - 1) : -1;
		if (fd >= 0)
			close(fd);
		text[k > 0 ? k : 0] = 0;
		cJSON *j = k > 0 ? cJSON_Parse(text) : NULL;
		cJSON *ver = j ? cJSON_GetObjectItemCaseSensitive(j, "version") : NULL;
		if (!cJSON_IsNumber(ver) || ver->valuedouble != v) {
			snprintf(what, len, "calibration-v%06u.json (%s) is %s", v,
				 v <= wd->calib_max ? "reported" : "the loaded version's",
				 fd < 0 ? "gone" : "torn");
			bad++;
		}
		cJSON_Delete(j);
	}
	if (!bad && st->calib.version > wd->calib_max)
		wd->calib_max = st->calib.version;	/* a save cut after its rename */
	free(st);
	return bad;
}

static int check_config(struct world *wd, char *what, size_t len)
{
	char text[512], want[512];
	int fd = open(wd->conf, O_RDONLY);
	ssize_t k = fd >= 0 ? read(fd, text, sizeof(text) - 1) : -1;
	int v = -1;

	if (fd >= 0)
		close(fd);
	if (k < 0) {
		snprintf(what, len, "station.conf is gone");
		return 1;
	}
	text[k] = 0;
	/* the whole file is one of the versions written, none older than the
	 * last reported */
	for (int c = wd->conf_reported; c < wd->conf_next && v < 0; c++) {
		snprintf(want, sizeof(want), "%s%d%s", conf_head, c, conf_tail);
		if (!strcmp(text, want))
			v = c;
	}
	if (v < 0) {
		snprintf(what, len, "station.conf is neither the reported value %d nor a later "
			 "one written (%zd bytes: \"%.40s...\")", wd->conf_reported, k, text);
		return 1;
	}
	wd->conf_reported = v;
	return 0;
}

static int world_check(struct world *wd, char *what, size_t len)
{
	what[0] = 0;
	return wd->w == W_STORE || wd->w == W_DELETE ? check_store(wd, what, len) :
	       wd->w == W_CALIB ? check_calib(wd, what, len) : check_config(wd, what, len);
}

/* ---- rounds ---- */

struct round_stats {
	int rounds, cut_inside, killed, violations, reported;
	char first[400];
};

static const char *const kinds[] = { "op", "write", "fsync", "fsyncdir", "rename" };
static const char *const kind_counters[] = { "ops", "writes", "fsyncs", "fsyncdirs", "renames" };

/* One round: arm or kill, cut, power on, check. The negative tests always
 * cut in random mode (only it can reorder what was not fsynced). */
static int one_round(struct world *wd, const char *skip, uint32_t *rng, const long long *per_run,
		     struct round_stats *rs)
{
	struct run *r = malloc(sizeof(*r));
	char what[400];
	long long cuts_before = counter("cuts");
	int how, bad;

	assert_non_null(r);
	world_prepare(wd);
	*rng = *rng * 1103515245u + 12345u;
	/* 0-4: armed at a kind, 5-6: SIGKILL (not in the negative tests: they
	 * are deterministic, a kill's moment is not) */
	how = (int)((*rng >> 16) % (skip ? 5 : 7));
	uint32_t seed = *rng >> 8;
	const char *mode = skip || ((*rng >> 3) & 1) ? "random" : "lose";
	if (how < 5 && per_run[how] == 0)
		how = 0;	/* a kind this workload never does: any operation */
	if (how < 5) {
		long long n = 1 + (long long)((*rng >> 9) % per_run[how]);

		assert_int_equal(ctl("cut-at %s %lld %s %u", kinds[how], n, mode, seed), 0);
		world_run(wd, skip, -1, r);
	} else {
		world_run(wd, skip, (long)((*rng >> 5) % 4000), r);
		rs->killed++;
	}
	if (counter("cuts") == cuts_before)
		assert_int_equal(ctl("cut %s %u", mode, seed), 0);	/* ran to its end */
	else if (how < 5)
		rs->cut_inside++;
	assert_int_equal(counter("powered"), 0);
	assert_int_equal(ctl("clear"), 0);
	assert_int_equal(ctl("power-on"), 0);
	bad = world_check(wd, what, sizeof(what));
	rs->rounds++;
	rs->reported += r->reports;
	if (bad && !rs->violations)
		snprintf(rs->first, sizeof(rs->first), "round %d (%s): %.340s", rs->rounds,
			 how < 5 ? kinds[how] : "SIGKILL", what);
	rs->violations += bad;
	free(r);
	return bad;
}

/* Operations of each kind in one uncut run of the writer the rounds use. */
static void measure(struct world *wd, const char *skip, long long *per_run)
{
	struct run *r = malloc(sizeof(*r));
	long long before[5];
	char what[400];

	assert_non_null(r);
	world_prepare(wd);
	for (int k = 0; k < 5; k++)
		before[k] = counter(kind_counters[k]);
	world_run(wd, skip, -1, r);
	assert_true(WIFEXITED(r->status) && WEXITSTATUS(r->status) == 0);
	assert_int_equal(r->reports, SAVES_PER_RUN);
	for (int k = 0; k < 5; k++)
		per_run[k] = counter(kind_counters[k]) - before[k];
	assert_int_equal(world_check(wd, what, sizeof(what)), 0);
	free(r);
}

static int rounds_wanted(void)
{
	const char *e = getenv("CUTFS_ROUNDS");

#ifdef __SANITIZE_ADDRESS__
	const int dflt = 15;	/* each sanitized writer run starts slowly; the normal build runs 30 */
#else
	const int dflt = 30;
#endif
	return e && atoi(e) > 0 ? atoi(e) : dflt;
}

static void positive(enum workload w)
{
	struct world wd;
	struct round_stats rs = { 0 };
	long long per_run[5];
	long long lost0, kept0;
	uint32_t rng = 777u + (uint32_t)w;
	int rounds = rounds_wanted();

	need_fs();
	world_init(&wd, w);
	measure(&wd, NULL, per_run);
	lost0 = counter("lost_file_ops") + counter("lost_dir_ops");
	kept0 = counter("kept_file_ops") + counter("kept_dir_ops");
	for (int i = 0; i < rounds; i++)
		one_round(&wd, NULL, &rng, per_run, &rs);
	long long lost = counter("lost_file_ops") + counter("lost_dir_ops") - lost0;
	long long kept = counter("kept_file_ops") + counter("kept_dir_ops") - kept0;
	printf("checked: %s: %d rounds (%d cut at a random operation inside the saves, %d by "
	       "SIGKILL at a random moment + cut), %lld/%lld/%lld/%lld/%lld ops/writes/fsyncs/"
	       "fsyncdirs/renames per uncut run of %d saves; %d saves reported, %s survive and "
	       "verify, nothing torn or stray; the cuts threw away %lld un-fsynced operations and "
	       "kept %lld at random\n", workload_names[w], rs.rounds, rs.cut_inside, rs.killed,
	       per_run[0], per_run[1], per_run[2], per_run[3], per_run[4], SAVES_PER_RUN,
	       rs.reported, rs.violations ? "NOT all" : "all", lost, kept);
	if (rs.violations)
		printf("violation: %s (%d in all)\n", rs.first, rs.violations);
	assert_int_equal(rs.violations, 0);
	/* the cuts landed inside the saves and threw data away (random mode's
	 * keeping is shown by the negative tests, which need it) */
	assert_true(rs.cut_inside >= rounds / 3);
	assert_true(rs.reported > 0);
	assert_true(lost > 0);
	world_free(&wd);
}

static void test_store_cuts(void **state)
{
	(void)state;
	positive(W_STORE);
}

static void test_calib_cuts(void **state)
{
	(void)state;
	positive(W_CALIB);
}

static void test_config_cuts(void **state)
{
	(void)state;
	positive(W_CONFIG);
}

/* Erasure of biometric data must survive a cut too: a scan reported
 * deleted never comes back. */
static void test_delete_cuts(void **state)
{
	(void)state;
	positive(W_DELETE);
}

/* Each fsync of the helper, skipped alone, must be caught. */
static void negative(enum workload w, const char *const *specs)
{
	need_fs();
	for (int s = 0; specs[s]; s++) {
		struct world wd;
		struct round_stats rs = { 0 };
		long long per_run[5];
		uint32_t rng = 4242u + (uint32_t)s;

		world_init(&wd, w);
		measure(&wd, specs[s], per_run);
		while (rs.rounds < NEG_MAX_ROUNDS && !one_round(&wd, specs[s], &rng, per_run, &rs))
			;
		printf("checked: %s with the fsync \"%s\" skipped: caught in round %d of at most "
		       "%d: %s\n", workload_names[w], specs[s], rs.rounds, NEG_MAX_ROUNDS,
		       rs.violations ? rs.first : "NOT CAUGHT");
		assert_true(rs.violations > 0);
		world_free(&wd);
	}
}

static void test_store_missing_fsync_caught(void **state)
{
	const char *const specs[] = { "file:*.ppm", "dir:*.ppm", "file:*.json", "dir:*.json",
				      NULL };

	(void)state;
	negative(W_STORE, specs);
}

static void test_calib_missing_fsync_caught(void **state)
{
	const char *const specs[] = { "file:calibration.json", "dir:calibration.json",
				      "file:calibration-v*.json", "dir:calibration-v*.json", NULL };

	(void)state;
	negative(W_CALIB, specs);
}

static void test_config_missing_fsync_caught(void **state)
{
	const char *const specs[] = { "file:station.conf", "dir:station.conf", NULL };

	(void)state;
	negative(W_CONFIG, specs);
}

/* ---- fault knobs: ENOSPC and EIO ---- */

static int count_tmp(const char *dir)
{
	DIR *d = opendir(dir);
	struct dirent *e;
	int n = 0;

	while (d && (e = readdir(d)))
		n += !strncmp(e->d_name, ATOMIC_FILE_TMP_PREFIX, strlen(ATOMIC_FILE_TMP_PREFIX));
	if (d)
		closedir(d);
	return n;
}

static size_t list_count(const char *dir, int *damaged)
{
	struct errbuf eb = { "" };
	struct store *s = store_open(dir, 1ull << 30, &eb);
	struct store_entry *e;
	size_t n;

	assert_non_null(s);
	assert_int_equal(store_list(s, &e, &n, &eb), 0);
	*damaged = 0;
	for (size_t i = 0; i < n; i++)
		*damaged += e[i].status != STORE_OK;
	free(e);
	store_close(s);
	return n;
}

static void test_store_faults(void **state)
{
	char dir[128];
	struct errbuf eb = { "" };
	struct scan_meta m;
	struct image img;
	struct store *s;
	int damaged;

	(void)state;
	need_fs();
	fresh_dir("faults", dir, sizeof(dir));
	s = store_open(dir, 1ull << 30, &eb);
	assert_non_null(s);
	assert_int_equal(cutfs_scan_make(1, &m, &img), 0);
	assert_int_equal(store_save(s, &m, &img, NULL, &eb), 0);
	/* ENOSPC after 4000 bytes: inside the texture */
	assert_int_equal(ctl("enospc-after 4000"), 0);
	free(img.pixels);
	assert_int_equal(cutfs_scan_make(2, &m, &img), 0);
	int rc = store_save(s, &m, &img, NULL, &eb);
	printf("checked: ENOSPC inside the texture: store_save %d (%s) \"%s\"\n", rc,
	       strerror(-rc), eb.msg);
	assert_int_equal(rc, -ENOSPC);
	assert_int_equal(ctl("clear"), 0);
	store_close(s);
	assert_int_equal(list_count(dir, &damaged), 1);
	assert_int_equal(damaged, 0);
	assert_int_equal(count_tmp(dir), 0);
	/* EIO at each of the save's four fsyncs (texture, its directory entry,
	 * metadata, its directory entry): an error, and after a restart the
	 * scan is not listed at all, nothing damaged, nothing left */
	for (int k = 1; k <= 4; k++) {
		s = store_open(dir, 1ull << 30, &eb);
		assert_non_null(s);
		assert_int_equal(ctl("eio-fsync %d", k), 0);
		long long faults = counter("faults");
		rc = store_save(s, &m, &img, NULL, &eb);
		bool fired = counter("faults") == faults + 1;
		assert_int_equal(ctl("clear"), 0);
		size_t listed_now;
		struct store_entry *e;
		assert_int_equal(store_list(s, &e, &listed_now, &eb), 0);
		free(e);
		store_close(s);
		size_t n = list_count(dir, &damaged);
		printf("checked: EIO at fsync %d of the save: store_save %d (%s), listed %zu before "
		       "and %zu after a restart (1), damaged %d (0), temporary files %d (0)\n", k, rc,
		       strerror(-rc), listed_now, n, damaged, count_tmp(dir));
		assert_true(fired);
		assert_int_equal(rc, -EIO);
		assert_int_equal(listed_now, 1);
		assert_int_equal(n, 1);
		assert_int_equal(damaged, 0);
		assert_int_equal(count_tmp(dir), 0);
	}
	free(img.pixels);
}

static void test_calib_config_faults(void **state)
{
	char dir[128], conf[160], text[256], got[256];
	struct station *st;
	struct errbuf eb = { "" };
	int fd, rc;
	ssize_t k;

	(void)state;
	need_fs();
	st = calloc(1, sizeof(*st));
	assert_non_null(st);
	fresh_dir("faults-cal", dir, sizeof(dir));
	config_defaults(&st->cfg);
	snprintf(st->cfg.storage.dir, sizeof(st->cfg.storage.dir), "%s", dir);
	assert_int_equal(calib_load(st, &eb), 0);
	st->calib.has_home = true;
	st->calib.home_offset_deg = 0.001;
	assert_int_equal(calib_save(st, &eb), 0);
	assert_int_equal(ctl("enospc-after 10"), 0);
	st->calib.home_offset_deg = 0.002;
	rc = calib_save(st, &eb);
	assert_int_equal(ctl("clear"), 0);
	unsigned v_after = st->calib.version;
	assert_int_equal(calib_load(st, &eb), 0);
	printf("checked: ENOSPC in a calibration save: %d (%s) \"%s\"; version stays %u, v%u "
	       "loads\n", rc, strerror(-rc), eb.msg, v_after, st->calib.version);
	assert_int_equal(rc, -ENOSPC);
	assert_int_equal(v_after, 1);
	assert_int_equal(st->calib.version, 1);

	snprintf(conf, sizeof(conf), "%s/station.conf", dir);
	snprintf(text, sizeof(text), "%s%d%s", conf_head, 7, conf_tail);
	fd = open(conf, O_WRONLY | O_CREAT | O_TRUNC, 0644);
	assert_true(fd >= 0);
	assert_int_equal(write(fd, text, strlen(text)), (ssize_t)strlen(text));
	close(fd);
	for (int f = 1; f <= 2; f++) {
		assert_int_equal(ctl("eio-fsync %d", f), 0);
		rc = config_save_key(conf, "motor.max_speed_dps", "99", &eb);
		assert_int_equal(ctl("clear"), 0);
		fd = open(conf, O_RDONLY);
		assert_true(fd >= 0);
		k = read(fd, got, sizeof(got) - 1);
		close(fd);
		got[k > 0 ? k : 0] = 0;
		printf("checked: EIO at fsync %d of a config save: %d (%s)%s\n", f, rc,
		       strerror(-rc), f == 1 ? ", station.conf unchanged" : "");
		assert_int_equal(rc, -EIO);
		if (f == 1)	/* after the rename the new file is in place, not known durable */
			assert_string_equal(got, text);
		assert_int_equal(count_tmp(dir), 0);
	}
	free(st);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_cutfs_semantics),
		cmocka_unit_test(test_store_cuts),
		cmocka_unit_test(test_calib_cuts),
		cmocka_unit_test(test_config_cuts),
		cmocka_unit_test(test_delete_cuts),
		cmocka_unit_test(test_store_missing_fsync_caught),
		cmocka_unit_test(test_calib_missing_fsync_caught),
		cmocka_unit_test(test_config_missing_fsync_caught),
		cmocka_unit_test(test_store_faults),
		cmocka_unit_test(test_calib_config_faults),
	};

	return cmocka_run_group_tests(tests, group_setup, group_teardown);
}
