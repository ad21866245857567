/* sandbox.c - a forked, fd-less, rlimited, seccomp-filtered child for third-party decoders (see sandbox.h). */
#include "common/sandbox.h"

#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <sched.h>
#include <seccomp.h>
#include <stdio.h>
#include <signal.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#if defined(__SANITIZE_ADDRESS__)
#define SANDBOX_UNDER_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define SANDBOX_UNDER_ASAN 1
#endif
#endif
#ifndef SANDBOX_UNDER_ASAN
#define SANDBOX_UNDER_ASAN 0
#endif

/* Child exit codes the parent turns into outcomes. */
#define SANDBOX_EXIT_NOMEM    77
#define SANDBOX_EXIT_SYSCALL  78	/* after "SYS!" + the call's number on the pipe */

static int sandbox_out_fd = -1;

/* SIGSYS from the filter (SCMP_ACT_TRAP): say which call, then die. */
static void sandbox_on_sigsys(int sig, siginfo_t *si, void *uc)
{
	char rec[8] = { 'S', 'Y', 'S', '!' };
	int nr = si->si_syscall;

	(void)sig;
	(void)uc;
	memcpy(rec + 4, &nr, sizeof(nr));
	if (write(sandbox_out_fd, rec, sizeof(rec)) < 0)
		_exit(SANDBOX_EXIT_SYSCALL);
	_exit(SANDBOX_EXIT_SYSCALL);
}

int sandbox_write_all(int fd, const void *buf, size_t len)
{
	const uint8_t *p = buf;

	while (len) {
		ssize_t n = write(fd, p, len);

		if (n < 0 && errno == EINTR)
			continue;
		if (n <= 0)
			return n < 0 ? -errno : -EIO;
		p += n;
		len -= (size_t)n;
	}
	return 0;
}

/* Closes every fd except a and b (either may be -1). */
static void close_all_but(int a, int b)
{
	int lo = a < b ? a : b, hi = a < b ? b : a;

	if (lo < 0) {
		lo = hi;
		hi = -1;
	}
	if (lo < 0) {
		close_range(0, ~0u, 0);
		return;
	}
	if (lo > 0)
		close_range(0, (unsigned)lo - 1, 0);
	if (hi < 0) {
		close_range((unsigned)lo + 1, ~0u, 0);
		return;
	}
	if (hi > lo + 1)
		close_range((unsigned)lo + 1, (unsigned)hi - 1, 0);
	close_range((unsigned)hi + 1, ~0u, 0);
}

/* The allow-list: what a decoder needs to read its input, allocate, write its
 * result and die. openat only read-only (glTF's external buffers). */
static int install_seccomp(int allow_threads)
{
	static const int calls[] = {
		SCMP_SYS(read), SCMP_SYS(pread64), SCMP_SYS(readv), SCMP_SYS(write),
		SCMP_SYS(writev), SCMP_SYS(lseek), SCMP_SYS(close), SCMP_SYS(fstat),
		SCMP_SYS(newfstatat), SCMP_SYS(statx), SCMP_SYS(stat), SCMP_SYS(lstat),
		SCMP_SYS(fcntl), SCMP_SYS(mmap), SCMP_SYS(munmap), SCMP_SYS(mremap),
		SCMP_SYS(mprotect), SCMP_SYS(madvise), SCMP_SYS(brk), SCMP_SYS(futex),
		SCMP_SYS(exit), SCMP_SYS(exit_group), SCMP_SYS(rt_sigreturn),
		SCMP_SYS(rt_sigprocmask), SCMP_SYS(rt_sigaction), SCMP_SYS(sigaltstack),
		SCMP_SYS(getpid), SCMP_SYS(gettid), SCMP_SYS(tgkill), SCMP_SYS(getrandom),
		SCMP_SYS(clock_gettime), SCMP_SYS(gettimeofday), SCMP_SYS(sched_yield),
		SCMP_SYS(getcwd), SCMP_SYS(readlink), SCMP_SYS(readlinkat), SCMP_SYS(getdents64),
		SCMP_SYS(sysinfo), SCMP_SYS(sched_getaffinity), SCMP_SYS(prlimit64),
		SCMP_SYS(getrlimit), SCMP_SYS(uname), SCMP_SYS(ioctl), SCMP_SYS(nanosleep),
		SCMP_SYS(clock_nanosleep), SCMP_SYS(set_robust_list), SCMP_SYS(rseq),
		SCMP_SYS(ftruncate),
	};
	static const int san_calls[] = {
		SCMP_SYS(pipe), SCMP_SYS(pipe2), SCMP_SYS(dup), SCMP_SYS(dup2), SCMP_SYS(dup3),
		SCMP_SYS(prctl), SCMP_SYS(getrusage), SCMP_SYS(getppid), SCMP_SYS(personality),
		SCMP_SYS(sched_getaffinity),
	};
	scmp_filter_ctx ctx = seccomp_init(SCMP_ACT_TRAP);
	int rc = 0;

	if (!ctx)
		return -ENOMEM;
	for (size_t i = 0; i < sizeof(calls) / sizeof(calls[0]) && !rc; i++)
		rc = seccomp_rule_add(ctx, SCMP_ACT_ALLOW, calls[i], 0);
	/* the sanitizer runtimes probe memory through a pipe and report through
	 * dup'ed fds: harmless here, and without them their reports would read
	 * as forbidden calls instead of the crash they are */
	for (size_t i = 0; SANDBOX_UNDER_ASAN && i < sizeof(san_calls) / sizeof(san_calls[0]) && !rc; i++)
		rc = seccomp_rule_add(ctx, SCMP_ACT_ALLOW, san_calls[i], 0);
	if (!rc)
		rc = seccomp_rule_add(ctx, SCMP_ACT_ALLOW, SCMP_SYS(openat), 1,
				      SCMP_A2(SCMP_CMP_MASKED_EQ, O_ACCMODE, O_RDONLY));
	if (!rc)
		rc = seccomp_rule_add(ctx, SCMP_ACT_ALLOW, SCMP_SYS(open), 1,
				      SCMP_A1(SCMP_CMP_MASKED_EQ, O_ACCMODE, O_RDONLY));
	/* threads only (CLONE_THREAD), never a new process; clone3's flags are
	 * out of reach of the filter, so it says ENOSYS and libc falls back */
	if (allow_threads && !rc)
		rc = seccomp_rule_add(ctx, SCMP_ACT_ALLOW, SCMP_SYS(clone), 1,
				      SCMP_A0(SCMP_CMP_MASKED_EQ, CLONE_THREAD, CLONE_THREAD));
	if (allow_threads && !rc)
		rc = seccomp_rule_add(ctx, SCMP_ACT_ERRNO(ENOSYS), SCMP_SYS(clone3), 0);
	/* a decoder probing for files (OpenImageIO looks for plugins and
	 * configuration with access(2) when a file is not what its name says)
	 * is told they are not there, instead of being killed: its own
	 * message then names the problem with the file */
	if (!rc)
		rc = seccomp_rule_add(ctx, SCMP_ACT_ERRNO(ENOENT), SCMP_SYS(access), 0);
	if (!rc)
		rc = seccomp_rule_add(ctx, SCMP_ACT_ERRNO(ENOENT), SCMP_SYS(faccessat), 0);
	if (!rc)
		rc = seccomp_rule_add(ctx, SCMP_ACT_ERRNO(ENOENT), SCMP_SYS(faccessat2), 0);
	if (!rc)
		rc = seccomp_load(ctx);
	seccomp_release(ctx);
	return rc;
}

static void child_main(sandbox_fn fn, void *arg, int in_fd, int out_fd,
		       const struct sandbox_opts *opts)
{
	struct rlimit cpu = { SANDBOX_CPU_SECONDS, SANDBOX_CPU_SECONDS + 1 };
	struct rlimit core = { 0, 0 };
	int rc;

	sigset_t none;
	int writer = opts && opts->writer;

	if (!writer)
		close_all_but(in_fd, out_fd);
	/* the caller's handlers (a test framework's, a GUI's, a sanitizer's)
	 * must not turn a crash here into anything but a signal death */
	for (int sig = 1; sig < NSIG; sig++)
		if (sig != SIGKILL && sig != SIGSTOP)
			signal(sig, SIG_DFL);
	sigemptyset(&none);
	sigprocmask(SIG_SETMASK, &none, NULL);
	setrlimit(RLIMIT_CPU, &cpu);
	setrlimit(RLIMIT_CORE, &core);
	if (!SANDBOX_UNDER_ASAN) {
		unsigned long long as = SANDBOX_AS_BYTES + (opts ? opts->extra_as_bytes : 0);
		struct rlimit r = { as, as };

		setrlimit(RLIMIT_AS, &r);
	}
	{
		struct sigaction sa;

		memset(&sa, 0, sizeof(sa));
		sa.sa_sigaction = sandbox_on_sigsys;
		sa.sa_flags = SA_SIGINFO;
		sandbox_out_fd = out_fd;
		sigaction(SIGSYS, &sa, NULL);
	}
	if (!writer && install_seccomp(opts && opts->allow_threads))
		_exit(3);
	rc = fn(arg, in_fd, out_fd);
	/* _exit: no atexit handlers (LeakSanitizer's would need ptrace) */
	_exit(rc == -ENOMEM ? SANDBOX_EXIT_NOMEM : rc ? 1 : 0);
}

static long long now_ms(void)
{
	struct timespec ts;

	clock_gettime(CLOCK_MONOTONIC, &ts);
	return (long long)ts.tv_sec * 1000 + ts.tv_nsec / 1000000;
}

static long long wall_ms(void)
{
	const char *e = getenv(SANDBOX_TIMEOUT_ENV);
	double s = e ? strtod(e, NULL) : 0;

	return s > 0 && s < 86400 ? (long long)(s * 1000) : SANDBOX_WALL_SECONDS * 1000ll;
}

enum sandbox_outcome sandbox_run(sandbox_fn fn, void *arg, int in_fd,
				 const struct sandbox_opts *opts, size_t max_out,
				 uint8_t **out, size_t *outlen, int *status)
{
	enum sandbox_outcome o = SANDBOX_OK;
	size_t cap = 0, len = 0;
	uint8_t *buf = NULL;
	long long deadline = now_ms() + wall_ms();
	int p[2], ws = 0;
	pid_t pid;

	*out = NULL;
	*outlen = 0;
	*status = 0;
	if (pipe2(p, O_CLOEXEC))
		return (*status = errno), SANDBOX_NO_CHILD;
	pid = fork();
	if (pid < 0) {
		*status = errno;
		close(p[0]);
		close(p[1]);
		return SANDBOX_NO_CHILD;
	}
	if (pid == 0) {
		close(p[0]);
		child_main(fn, arg, in_fd, p[1], opts);
	}
	close(p[1]);
	for (;;) {
		struct pollfd pf = { p[0], POLLIN, 0 };
		long long left = deadline - now_ms();
		ssize_t n;

		if (left <= 0) {
			o = SANDBOX_TIMEOUT;
			break;
		}
		n = poll(&pf, 1, left > 1000 ? 1000 : (int)left);
		if (n < 0 && errno != EINTR) {
			o = SANDBOX_CRASHED;
			break;
		}
		if (n <= 0)
			continue;
		if (cap - len < 65536) {
			size_t ncap = cap ? cap * 2 : 1 << 20;
			uint8_t *nb;

			if (ncap > max_out + 1)
				ncap = max_out + 1;
			if (ncap <= len) {
				o = SANDBOX_TOO_BIG;
				break;
			}
			if (!(nb = realloc(buf, ncap + 1))) {
				o = SANDBOX_MEM_LIMIT;
				break;
			}
			buf = nb;
			cap = ncap;
		}
		n = read(p[0], buf + len, cap - len);
		if (n < 0 && errno == EINTR)
			continue;
		if (n <= 0)
			break;
		len += (size_t)n;
		if (len > max_out) {
			o = SANDBOX_TOO_BIG;
			break;
		}
	}
	close(p[0]);
	if (o != SANDBOX_OK)
		kill(pid, SIGKILL);
	while (waitpid(pid, &ws, 0) < 0 && errno == EINTR)
		;
	if (o == SANDBOX_OK) {
		if (WIFSIGNALED(ws)) {
			int sig = WTERMSIG(ws);

			*status = sig;
			o = sig == SIGABRT ? SANDBOX_ABORTED : sig == SIGXCPU ? SANDBOX_CPU_LIMIT :
			    sig == SIGSYS ? SANDBOX_SYSCALL : sig == SIGKILL ? SANDBOX_CPU_LIMIT :
			    SANDBOX_CRASHED;
		} else if (WEXITSTATUS(ws)) {
			*status = WEXITSTATUS(ws);
			o = *status == SANDBOX_EXIT_NOMEM ? SANDBOX_MEM_LIMIT : SANDBOX_CRASHED;
			if (*status == SANDBOX_EXIT_SYSCALL) {
				o = SANDBOX_SYSCALL;
				if (len >= 8 && !memcmp(buf + len - 8, "SYS!", 4))
					memcpy(status, buf + len - 4, sizeof(int));
			}
		}
	}
	if (o != SANDBOX_OK) {
		free(buf);
		return o;
	}
	if (buf)
		buf[len] = 0;
	*out = buf;
	*outlen = len;
	return o;
}

const char *sandbox_outcome_str(enum sandbox_outcome o)
{
	switch (o) {
	case SANDBOX_OK: return "succeeded";
	case SANDBOX_CRASHED: return "crashed";
	case SANDBOX_ABORTED: return "aborted";
	case SANDBOX_CPU_LIMIT: return "exceeded its CPU-time limit";
	case SANDBOX_MEM_LIMIT: return "ran out of its memory limit";
	case SANDBOX_TIMEOUT: return "timed out";
	case SANDBOX_SYSCALL: return "made a forbidden system call";
	case SANDBOX_TOO_BIG: return "produced an oversized result";
	case SANDBOX_NO_CHILD: return "could not be started";
	}
	return "failed";
}

void sandbox_describe(enum sandbox_outcome o, int status, char *buf, size_t n)
{
	if (o == SANDBOX_SYSCALL && status > 0)
		snprintf(buf, n, "%s: number %d", sandbox_outcome_str(o), status);
	else if (o == SANDBOX_TIMEOUT)
		snprintf(buf, n, "%s", sandbox_outcome_str(o));
	else
		snprintf(buf, n, "%s", sandbox_outcome_str(o));
}
