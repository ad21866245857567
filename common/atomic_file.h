/* atomic_file.h - replace a file so that a crash or power cut leaves either
 * the old file or the complete new one: write a temporary file in the same
 * directory, fsync it, rename it over the target, fsync the directory.
 *
 * The temporary file is "DIR/.tmp-NAME.XXXXXX" (ATOMIC_FILE_TMP_PREFIX), so
 * a program that owns a directory can remove leftovers of an interrupted
 * write by that prefix. Only once atomic_file_commit returns 0 is the new
 * file durable (its data and its directory entry); before that, on any
 * failure, the target is untouched.
 *
 * Errors are 0 or a negative errno; messages for people are left to the
 * caller, which knows what the file is. atomic_file_step says which step
 * failed ("create", "write", "fsync", "rename", "fsync of the directory").
 *
 * Test-only build: compiled with -DATOMIC_FILE_TEST_SKIP, the environment
 * variable ATOMIC_FILE_SKIP_FSYNC = "file:PATTERN" or "dir:PATTERN" makes
 * commits whose target name matches the fnmatch PATTERN skip that one fsync
 * (the file's or the directory's), so a power-cut test can show that it
 * detects each missing fsync. The product is never built that way.
 */
#ifndef COMMON_ATOMIC_FILE_H
#define COMMON_ATOMIC_FILE_H

#include <stddef.h>
#include <sys/types.h>

#define ATOMIC_FILE_TMP_PREFIX ".tmp-"

struct atomic_file;

/* Starts replacing name (relative to dirfd, which may be AT_FDCWD; name may
 * contain a directory part) with a new file of the given mode. Returns NULL
 * with errno set. The caller owns the result: commit or abort it. */
struct atomic_file *atomic_file_begin_at(int dirfd, const char *name, mode_t mode);
/* Same, for a path. */
struct atomic_file *atomic_file_begin(const char *path, mode_t mode);

/* The temporary file's descriptor (for fchmod, or writes of one's own). */
int atomic_file_fd(const struct atomic_file *af);

/* Writes all of buf (retrying short writes and EINTR). 0 or -errno. */
int atomic_file_write(struct atomic_file *af, const void *buf, size_t len);

/* fsync, close, rename over the target, fsync of the directory; frees af
 * (and on failure removes the temporary file). 0 or -errno; a failure of the
 * final directory fsync leaves the new file in place but not known durable. */
int atomic_file_commit(struct atomic_file *af);

/* Closes and removes the temporary file and frees af; accepts NULL. */
void atomic_file_abort(struct atomic_file *af);

/* The step of the last failure of a commit or write on this thread. */
const char *atomic_file_step(void);

/* One-shot: replaces path with len bytes of data. 0 or -errno. */
int atomic_file_save(const char *path, const void *data, size_t len, mode_t mode);
/* Same, relative to dirfd. */
int atomic_file_save_at(int dirfd, const char *name, const void *data, size_t len, mode_t mode);

/* For a temporary file that something else wrote by name (a library that
 * takes a path, not a descriptor), in the same directory as path: fsync it,
 * rename it over path, fsync the directory; on failure the temporary file is
 * removed. 0 or -errno (atomic_file_step says which step). */
int atomic_file_commit_named(const char *tmp, const char *path);

/* fsyncs the directory holding path (after a rename or mkdir of one's own
 * there, so that the new name is durable). 0 or -errno. */
int atomic_file_sync_dir_of(const char *path);

#endif
