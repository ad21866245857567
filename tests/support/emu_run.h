/* emu_run.h - test helpers that run build/scanstation-emu with the real
 * daemon and read what it leaves: daemon log, emulator records, stored
 * scans. All paths live in a per-run temp dir removed by emu_run_free. */
#ifndef TESTS_SUPPORT_EMU_RUN_H
#define TESTS_SUPPORT_EMU_RUN_H

#include <stdbool.h>
#include <stdint.h>
#include <sys/types.h>

#include "common/image.h"
#include "common/scanmeta.h"

struct emu_run {
	char dir[256];			/* temp dir of this run */
	char store[300], record[300], log[300], pinmap[4096];
	char xdg[300];			/* the paired test host user's XDG_CONFIG_HOME */
	pid_t pid;			/* the emulator */
	int status;			/* its exit status once reaped (-1 before) */
};

/* Path of a program in $BUILDDIR (default "build"); false if absent. */
bool emu_run_program(const char *name, char *out, size_t len);
/* Creates the run dir (store inside unless store_dir is given) and starts
 * the emulator with the default station flags plus args (NULL-terminated).
 * The station is paired with a test host user (scanstation-emu --pair-host)
 * whose configuration directory r->xdg this process exports as
 * XDG_CONFIG_HOME, so links opened with that user's trust (and scanfit
 * children) talk to it encrypted.
 * Returns 0 or negative errno. */
int emu_run_start(struct emu_run *r, const char *store_dir, const char *const *args);
/* Waits until the daemon log contains needle (true) or timeout_s passes or
 * the emulator exits (false). */
bool emu_run_wait_log(struct emu_run *r, const char *needle, double timeout_s);
/* True if the emulator is still running. */
bool emu_run_alive(struct emu_run *r);
/* SIGTERM (then SIGKILL after 10 s), reaps; returns the exit status. */
int emu_run_stop(struct emu_run *r);
/* Waits for the emulator to exit by itself; status, or -ETIMEDOUT. */
int emu_run_wait_exit(struct emu_run *r, double timeout_s);
/* Removes the run dir (not an external store). */
void emu_run_free(struct emu_run *r);

/* Whole file as a NUL-terminated malloc'd string (NULL if unreadable). */
char *emu_read_text(const char *path);
/* The first record line containing needle after offset *pos; its time (s)
 * in *t; advances *pos. false if none. */
bool emu_record_find(const char *text, size_t *pos, const char *needle, double *t);
/* Names (without .json) of the scans in a store, sorted; count returned. */
int emu_list_scans(const char *store, char names[][64], int max);
/* Loads scan NAME of store: metadata and texture. */
int emu_load_scan(const char *store, const char *name, struct scan_meta *m, struct image *tex);

#endif
