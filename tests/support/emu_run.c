/* emu_run.c - runs the station emulator for end-to-end tests. */
#include <dirent.h>
#include <errno.h>
#include <signal.h>
#include <spawn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "tests/support/emu_run.h"

extern char **environ;

bool emu_run_program(const char *name, char *out, size_t len)
{
	const char *b = getenv("BUILDDIR");

	snprintf(out, len, "%s/%s", b && *b ? b : "build", name);
	return access(out, X_OK) == 0;
}

int emu_run_start(struct emu_run *r, const char *store_dir, const char *const *args)
{
	char emu[512], daemon[512];
	const char *argv[96];
	int n = 0;

	memset(r, 0, sizeof(*r));
	r->pid = -1;
	r->status = -1;
	if (!emu_run_program("scanstation-emu", emu, sizeof(emu)) ||
	    !emu_run_program("scanstationd", daemon, sizeof(daemon)))
		return -ENOENT;
	snprintf(r->dir, sizeof(r->dir), "/tmp/itest-emu-XXXXXX");
	if (!mkdtemp(r->dir))
		return -errno;
	if (store_dir)
		snprintf(r->store, sizeof(r->store), "%s", store_dir);
	else
		snprintf(r->store, sizeof(r->store), "%s/store", r->dir);
	snprintf(r->record, sizeof(r->record), "%s/record.txt", r->dir);
	snprintf(r->log, sizeof(r->log), "%s/daemon.log", r->dir);
	snprintf(r->xdg, sizeof(r->xdg), "%s/xdg", r->dir);
	setenv("XDG_CONFIG_HOME", r->xdg, 1);
	char abs[4096];
	if (realpath("board/boards/emu.conf", abs))
		snprintf(r->pinmap, sizeof(r->pinmap), "%s", abs);
	argv[n++] = emu;
	argv[n++] = "--daemon";
	argv[n++] = daemon;
	argv[n++] = "--storage";
	argv[n++] = r->store;
	argv[n++] = "--record";
	argv[n++] = r->record;
	argv[n++] = "--daemon-log";
	argv[n++] = r->log;
	argv[n++] = "--workdir";
	argv[n++] = r->dir;
	argv[n++] = "--pair-host";
	argv[n++] = r->xdg;
	if (r->pinmap[0]) {
		argv[n++] = "--pinmap";
		argv[n++] = r->pinmap;
	}
	for (int i = 0; args && args[i] && n < 94; i++)
		argv[n++] = args[i];
	argv[n] = NULL;
	int rc = posix_spawn(&r->pid, emu, NULL, NULL, (char *const *)argv, environ);
	if (rc) {
		r->pid = -1;
		return -rc;
	}
	return 0;
}

static double now_s(void)
{
	struct timespec ts;

	clock_gettime(CLOCK_MONOTONIC, &ts);
	return ts.tv_sec + ts.tv_nsec * 1e-9;
}

bool emu_run_alive(struct emu_run *r)
{
	int st;

	if (r->pid < 0 || r->status >= 0)
		return false;
	if (waitpid(r->pid, &st, WNOHANG) == r->pid) {
		r->status = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
		return false;
	}
	return true;
}

char *emu_read_text(const char *path)
{
	FILE *f = fopen(path, "rb");
	char *buf;
	long n;

	if (!f)
		return NULL;
	fseek(f, 0, SEEK_END);
	n = ftell(f);
	fseek(f, 0, SEEK_SET);
	buf = malloc((size_t)(n > 0 ? n : 0) + 1);
	if (buf) {
		size_t got = fread(buf, 1, (size_t)(n > 0 ? n : 0), f);
		buf[got] = 0;
	}
	fclose(f);
	return buf;
}

bool emu_run_wait_log(struct emu_run *r, const char *needle, double timeout_s)
{
	double end = now_s() + timeout_s;

	for (;;) {
		char *t = emu_read_text(r->log);
		bool found = t && strstr(t, needle);

		free(t);
		if (found)
			return true;
		if (!emu_run_alive(r) || now_s() > end)
			return false;
		usleep(20000);
	}
}

int emu_run_wait_exit(struct emu_run *r, double timeout_s)
{
	double end = now_s() + timeout_s;

	while (emu_run_alive(r)) {
		if (now_s() > end)
			return -ETIMEDOUT;
		usleep(10000);
	}
	return r->status;
}

int emu_run_stop(struct emu_run *r)
{
	if (!emu_run_alive(r))
		return r->status;
	kill(r->pid, SIGTERM);
	if (emu_run_wait_exit(r, 10) == -ETIMEDOUT) {
		kill(r->pid, SIGKILL);
		emu_run_wait_exit(r, 5);
	}
	return r->status;
}

static void rm_rf(const char *path)
{
	DIR *d = opendir(path);
	struct dirent *e;

	if (d) {
		while ((e = readdir(d))) {
			char p[1024];

			if (!strcmp(e->d_name, ".") || !strcmp(e->d_name, ".."))
				continue;
			snprintf(p, sizeof(p), "%s/%s", path, e->d_name);
			rm_rf(p);
		}
		closedir(d);
		rmdir(path);
	} else {
		unlink(path);
	}
}

void emu_run_free(struct emu_run *r)
{
	if (r->pid > 0 && emu_run_alive(r))
		emu_run_stop(r);
	if (r->dir[0])
		rm_rf(r->dir);
	r->dir[0] = 0;
}

bool emu_record_find(const char *text, size_t *pos, const char *needle, double *t)
{
	const char *p = text + *pos, *hit = strstr(p, needle);

	if (!hit)
		return false;
	const char *line = hit;
	while (line > text && line[-1] != '\n')
		line--;
	if (t)
		*t = strtod(line, NULL);
	const char *eol = strchr(hit, '\n');
	*pos = eol ? (size_t)(eol + 1 - text) : strlen(text);
	return true;
}

static int cmp_names(const void *a, const void *b)
{
	return strcmp(a, b);
}

int emu_list_scans(const char *store, char names[][64], int max)
{
	DIR *d = opendir(store);
	struct dirent *e;
	int n = 0;

	if (!d)
		return 0;
	while ((e = readdir(d)) && n < max) {
		size_t l = strlen(e->d_name);

		if (l > 5 && l < 64 && !strcmp(e->d_name + l - 5, ".json") && e->d_name[0] != '.') {
			snprintf(names[n], 64, "%.*s", (int)(l - 5), e->d_name);
			n++;
		}
	}
	closedir(d);
	qsort(names, (size_t)n, 64, cmp_names);
	return n;
}

int emu_load_scan(const char *store, const char *name, struct scan_meta *m, struct image *tex)
{
	char p[512];
	int rc;

	snprintf(p, sizeof(p), "%s/%s.json", store, name);
	rc = scanmeta_load(p, m, NULL);
	if (rc)
		return rc;
	snprintf(p, sizeof(p), "%s/%s", store, m->texture_file);
	return tex ? image_read_pnm(p, tex, NULL) : 0;
}
