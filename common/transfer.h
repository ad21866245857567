/* transfer.h - resumable, verified download of a stored scan by chunks
 * (host side) and the station-side server of those chunks (PROTOCOL.md
 * section 6).
 *
 * Thread context: transfer_download blocks the calling thread (any thread
 * but the link's own); the progress callback runs in that thread.
 * transfer_serve_read runs in the station thread that handles the request.
 */
#ifndef COMMON_TRANSFER_H
#define COMMON_TRANSFER_H

#include <stdbool.h>
#include <stdint.h>

#include "common/errbuf.h"
#include "common/link.h"
#include "common/sha256.h"

#define TRANSFER_CHUNK_DEFAULT  (1u * 1024 * 1024)	/* largest chunk (o.chunk 0) */
#define TRANSFER_CHUNK_START    (64u * 1024)	/* first chunks, before the rate is known */
#define TRANSFER_CHUNK_MIN      (4u * 1024)
#define TRANSFER_CHUNK_SECONDS  1.0		/* chunks sized to take this long on the line */
#define TRANSFER_CKPT_SECONDS   0.5		/* resume point at least this often (each chunk on a slow line) */
#define TRANSFER_CKPT_BYTES     (8u * 1024 * 1024)	/* ... and at least every this many bytes */
#define TRANSFER_STALL_MS       10000		/* default: no byte for this long = stalled */
#define TRANSFER_RECONNECT_MS   30000
#define TRANSFER_RECONNECTS_MAX 100
#define TRANSFER_INFLIGHT_MAX   8
#define TRANSFER_SIDECAR_SUFFIX ".part.json"
#define TRANSFER_PART_SUFFIX    ".part"

struct transfer_progress {
	uint64_t done;		/* bytes verified into the .part so far */
	uint64_t total;		/* file size */
	uint64_t resumed_from;	/* offset this download started at */
	double elapsed_s;	/* since transfer_download was called */
	double rate_bps;	/* bytes/s of this run (for rate and ETA) */
	uint32_t reconnects;
	uint32_t chunk;			/* current chunk size (adapted to the line) */
	double line_rate_bps;		/* measured file bytes/s of the line, 0 if not yet */
	double stalled_s;		/* seconds since the last byte arrived */
	double stall_timeout_s;		/* ... after which the chunks are asked again */
	uint64_t retransmissions;	/* link frames sent again (lossy line) */
	uint64_t bad_crc;		/* link frames received corrupt */
	const char *why;		/* last recovery ("no data", "session lost") or NULL */
};
/* Called after each chunk and at least every 200 ms while waiting.
 * Return non-zero to cancel (transfer_download then returns -ECANCELED and
 * keeps the .part and sidecar for a later resume). */
typedef int (*transfer_progress_fn)(const struct transfer_progress *p, void *ctx);

struct transfer_opts {
	uint32_t chunk;			/* largest bytes per SCAN_READ; 0: 1 MiB, max MSG_READ_MAX;
					 * the chunk adapts below it to ~1 s of the line */
	unsigned inflight;		/* outstanding requests; 0: 4 */
	bool compress;			/* ask for zstd if negotiated */
	uint32_t line_bps;		/* the line's raw bytes/s if known (first chunk size), 0 */
	int stall_timeout_ms;		/* no byte for this long: ask again; 0: TRANSFER_STALL_MS */
	int reconnect_timeout_ms;	/* wait for a new session; 0: 30000 */
	unsigned max_reconnects;	/* 0: 100 */
	transfer_progress_fn progress;	/* optional, called after each chunk */
	void *ctx;
};
#define TRANSFER_OPTS_INIT ((struct transfer_opts){ .compress = true })

struct transfer_result {
	uint64_t bytes;			/* file size */
	uint64_t resumed_from;		/* offset from the sidecar (0 if fresh) */
	uint64_t wire_data_bytes;	/* data blob bytes received (compressed) */
	uint32_t reconnects;		/* sessions lost and resumed */
	uint32_t requests;
	double seconds;
	char sha256[SHA256_HEX];	/* of the file on disk, after the last write + fsync */
	bool local_error;		/* the failure was writing the local file (not the link) */
};

/* Downloads file 0 (texture) of scan_id into dest_path: asks SCAN_META for
 * size and SHA-256 (retried across a cut), locks dest_path.part
 * (transfer_lock_part) for the whole download, resumes from it + sidecar
 * when they match, reads the rest in chunks sized to the line, saves a resume
 * point every TRANSFER_CKPT_SECONDS, survives session loss and stalls (asks
 * again after stall_timeout_ms without a byte), and renames the .part to
 * dest_path only when the SHA-256 of the file on disk, read back after the
 * last write and fsync, matches. res may be NULL. Returns 0, -EBADMSG (hash
 * mismatch: partial files removed), -EBUSY (another download holds the
 * .part: eb names its PID), -ECANCELED, -ETIMEDOUT / -ECONNRESET (no session
 * came back), a msg_err_to_errno code from the station (e.g. -ENOENT: no
 * such scan), or a local -errno (res->local_error); eb says what happened. */
int transfer_download(struct link *l, const char *scan_id, const char *dest_path,
		      const struct transfer_opts *o, struct transfer_result *res,
		      struct errbuf *eb);

/* Opens dest_path.part (created if missing, never truncated) and takes a
 * POSIX write lock on it, held until the fd is closed. Returns the fd, or
 * -EBUSY with eb naming the holder's PID, or another -errno. */
int transfer_lock_part(const char *dest_path, struct errbuf *eb);

/* link_call that survives a cut: waits for a session (reconnect_timeout_ms)
 * and asks again after a session loss or a stall, up to max_reconnects
 * times. o may be NULL (defaults). Returns as link_call. */
int transfer_call(struct link *l, const struct msg *req, enum msg_type expect, struct msg **rep,
		  const struct transfer_opts *o, struct errbuf *eb);

/* Station side: answers one SCAN_READ request `req` from the file at path
 * (the caller maps req->u.scan_read.scan_id/file to path) with SCAN_DATA
 * (zstd-compressed when requested, negotiated and smaller) or an ERROR
 * reply (NOT_FOUND, TOO_LARGE, IO). Returns 0 when a reply was queued,
 * else the link_send error. */
int transfer_serve_read(struct link *l, const struct msg *req, const char *path);
/* Same from an open fd of a file of size `size` (not closed). */
int transfer_serve_fd(struct link *l, const struct msg *req, int fd, uint64_t size);

#endif
