/* sandbox.h - running a third-party file decoder (assimp, OpenImageIO) in a
 * child process that cannot take the caller down with it.
 *
 * sandbox_run() forks; the child keeps only one input fd and the write end of
 * a result pipe (every other fd is closed), gets an address-space limit
 * (RLIMIT_AS; not in sanitizer builds, whose shadow memory already exceeds
 * any sane limit) and a CPU-time limit (RLIMIT_CPU), then a libseccomp
 * syscall allow-list (read/write/memory/exit, openat read-only; anything else
 * stops it with SIGSYS, reported with the call's number), then runs the caller's function, which writes its result to the
 * pipe. The parent reads the result (bounded), enforces a wall-clock timeout
 * and tells how the child ended. A crash, abort, limit or timeout in the child
 * becomes an outcome, never a signal in the caller.
 *
 * Not thread-safe against another thread of the caller that forks without
 * exec at the same moment (it would hold the pipe open until the timeout).
 */
#ifndef COMMON_SANDBOX_H
#define COMMON_SANDBOX_H

#include <stddef.h>
#include <stdint.h>

/* Defaults (README "Limits"); SCANFIT_IMPORT_TIMEOUT (seconds) overrides the
 * wall-clock timeout, for slow machines or tests. */
#define SANDBOX_CPU_SECONDS   60
#define SANDBOX_WALL_SECONDS  90
#define SANDBOX_AS_BYTES      (6ull << 30)	/* 6 GiB of address space */
#define SANDBOX_TIMEOUT_ENV   "SCANFIT_IMPORT_TIMEOUT"

enum sandbox_outcome {
	SANDBOX_OK = 0,		/* exited 0; the result is in *out */
	SANDBOX_CRASHED,	/* killed by SIGSEGV/SIGBUS/SIGILL/SIGFPE, or a sanitizer exit */
	SANDBOX_ABORTED,	/* SIGABRT (an assertion, an uncaught exception) */
	SANDBOX_CPU_LIMIT,	/* SIGXCPU: past its CPU-time limit */
	SANDBOX_MEM_LIMIT,	/* ran out of its address-space limit */
	SANDBOX_TIMEOUT,	/* still running at the wall-clock timeout: killed */
	SANDBOX_SYSCALL,	/* SIGSYS: a system call outside the allow-list */
	SANDBOX_TOO_BIG,	/* its result was over max_out */
	SANDBOX_NO_CHILD,	/* fork or pipe failed (errno in the return value) */
};

/* The child's work: decode from in_fd (or by name, read-only), write the
 * result to out_fd, return 0 (the child then _exits 0) or nonzero. */
typedef int (*sandbox_fn)(void *arg, int in_fd, int out_fd);

/* Extra memory the child may map beyond SANDBOX_AS_BYTES (e.g. a shared
 * pixel buffer it will create). */
struct sandbox_opts {
	unsigned long long extra_as_bytes;
	int allow_threads;	/* allow clone() of threads (decoders with thread pools) */
	int writer;		/* the child writes files the caller named (image_save):
				 * keeps its fds, no allow-list; limits still apply */
};

/* Runs fn in a limited child with in_fd as its one input fd (-1: none).
 * On SANDBOX_OK, *out (malloc'ed, caller frees, NUL-terminated beyond *outlen)
 * holds what the child wrote. Returns the outcome; *status gets the child's
 * exit status or signal number for messages (for SANDBOX_SYSCALL: the
 * system call's number). */
enum sandbox_outcome sandbox_run(sandbox_fn fn, void *arg, int in_fd,
				 const struct sandbox_opts *opts, size_t max_out,
				 uint8_t **out, size_t *outlen, int *status);

/* Words for an outcome: "crashed", "aborted", "exceeded its CPU-time limit",
 * ... (static string). */
const char *sandbox_outcome_str(enum sandbox_outcome o);

/* The outcome in words with its detail (the forbidden call's number) into buf. */
void sandbox_describe(enum sandbox_outcome o, int status, char *buf, size_t n);

/* Writes all of buf to fd (retrying short writes); 0 or -errno. */
int sandbox_write_all(int fd, const void *buf, size_t len);

#endif
