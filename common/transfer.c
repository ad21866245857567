/* transfer.c - resumable, SHA-256-verified chunked download of a scan (host)
 * and the chunk server (station), PROTOCOL.md section 6. */
#include <cjson/cJSON.h>
#include <errno.h>
#include <fcntl.h>
#include <inttypes.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include "common/atomic_file.h"
#include "common/log.h"
#include "common/transfer.h"
#include "common/zchunk.h"

#define SIDECAR_MAX      4096

static double now_s(void)
{
	struct timespec ts;

	clock_gettime(CLOCK_MONOTONIC, &ts);
	return (double)ts.tv_sec + ts.tv_nsec / 1e9;
}

/* ---- station side ---- */

/* Reads straight into the encoded reply: data is SCAN_DATA's last field, so
 * the encoding is the fields with an empty blob, then the bytes. */
static int serve_raw(struct link *l, struct msg *rep, int fd, size_t n)
{
	long h = msg_encoded_size(rep, NULL);
	uint8_t *buf;
	size_t got = 0;

	if (h < 4 || !(buf = malloc((size_t)h + n)))
		return link_reply_error(l, rep->req_id, MSG_ERR_INTERNAL, "out of memory for %zu bytes", n);
	msg_encode(rep, buf, (size_t)h, NULL);
	for (int i = 0; i < 4; i++)
		buf[h - 4 + i] = (uint8_t)((uint64_t)n >> (8 * i));
	while (got < n) {
		ssize_t k = pread(fd, buf + h + got, n - got, (off_t)(rep->u.scan_data.offset + got));
		if (k < 0 && errno == EINTR)
			continue;
		if (k <= 0) {
			int e = k < 0 ? errno : EIO;
			free(buf);
			return link_reply_error(l, rep->req_id, MSG_ERR_IO, "reading at %" PRIu64 ": %s",
						rep->u.scan_data.offset + got, k < 0 ? strerror(e) : "file shrank");
		}
		got += (size_t)k;
	}
	return link_send_encoded(l, buf, (size_t)h + n);
}

int transfer_serve_fd(struct link *l, const struct msg *req, int fd, uint64_t size)
{
	const struct msg_scan_read *rd = &req->u.scan_read;
	struct msg rep = MSG_INIT(SCAN_DATA);
	uint8_t *buf = NULL, *z = NULL;
	size_t n, got = 0;
	int rc;

	if (req->type != MSG_SCAN_READ)
		return link_reply_error(l, req->req_id, MSG_ERR_BAD_REQUEST, "not a SCAN_READ");
	if (rd->length > MSG_READ_MAX)
		return link_reply_error(l, req->req_id, MSG_ERR_TOO_LARGE,
					"read of %" PRIu32 " bytes, at most %u", rd->length, MSG_READ_MAX);
	n = rd->offset >= size ? 0 : (size - rd->offset < rd->length ? (size_t)(size - rd->offset) : rd->length);
	rep.req_id = req->req_id;
	rep.u.scan_data.offset = rd->offset;
	rep.u.scan_data.length = (uint32_t)n;
	rep.u.scan_data.total = size;
	if (!((rd->accept & MSG_ACCEPT_ZSTD) && (link_caps(l) & LINK_CAP_ZSTD) && n >= 512))
		return serve_raw(l, &rep, fd, n);
	if (n && !(buf = malloc(n)))
		return link_reply_error(l, req->req_id, MSG_ERR_INTERNAL, "out of memory for %zu bytes", n);
	while (got < n) {
		ssize_t k = pread(fd, buf + got, n - got, (off_t)(rd->offset + got));
		if (k < 0 && errno == EINTR)
			continue;
		if (k <= 0) {
			int e = k < 0 ? errno : EIO;
			free(buf);
			return link_reply_error(l, req->req_id, MSG_ERR_IO, "reading %s at %" PRIu64 ": %s",
						rd->scan_id, rd->offset + got, k < 0 ? strerror(e) : "file shrank");
		}
		got += (size_t)k;
	}
	rep.u.scan_data.encoding = MSG_ENC_RAW;
	rep.u.scan_data.data.data = buf;
	rep.u.scan_data.data.len = (uint32_t)n;
	if ((z = malloc(n))) {
		long k = zchunk_compress(buf, n, z, n - n / 64);
		if (k > 0) {
			rep.u.scan_data.encoding = MSG_ENC_ZSTD;
			rep.u.scan_data.data.data = z;
			rep.u.scan_data.data.len = (uint32_t)k;
		}
	}
	rc = link_send(l, &rep, NULL);
	free(z);
	free(buf);
	return rc;
}

int transfer_serve_read(struct link *l, const struct msg *req, const char *path)
{
	struct stat st;
	int fd, rc;

	fd = open(path, O_RDONLY | O_CLOEXEC);
	if (fd < 0) {
		int e = errno;
		return link_reply_error(l, req->req_id, e == ENOENT ? MSG_ERR_NOT_FOUND : MSG_ERR_IO,
					"scan %s: %s", req->u.scan_read.scan_id, strerror(e));
	}
	if (fstat(fd, &st) < 0) {
		int e = errno;
		close(fd);
		return link_reply_error(l, req->req_id, MSG_ERR_IO, "scan %s: %s",
					req->u.scan_read.scan_id, strerror(e));
	}
	rc = transfer_serve_fd(l, req, fd, (uint64_t)st.st_size);
	close(fd);
	return rc;
}

/* ---- sidecar ---- */

struct sidecar {
	char scan_id[64];
	char sha256[SHA256_HEX];
	uint64_t total, offset;
};

static int sidecar_load(const char *path, struct sidecar *s)
{
	char buf[SIDECAR_MAX + 1];
	int fd = open(path, O_RDONLY | O_CLOEXEC);
	ssize_t n;
	cJSON *j, *id, *sha, *tot, *off;
	int rc = -EINVAL;

	if (fd < 0)
		return -errno;
	n = read(fd, buf, SIDECAR_MAX);
	close(fd);
	if (n <= 0)
		return -EINVAL;
	buf[n] = 0;
	j = cJSON_Parse(buf);
	if (!j)
		return -EINVAL;
	id = cJSON_GetObjectItemCaseSensitive(j, "scan_id");
	sha = cJSON_GetObjectItemCaseSensitive(j, "sha256");
	tot = cJSON_GetObjectItemCaseSensitive(j, "total");
	off = cJSON_GetObjectItemCaseSensitive(j, "offset");
	if (cJSON_IsString(id) && cJSON_IsString(sha) && cJSON_IsNumber(tot) && cJSON_IsNumber(off) &&
	    strlen(id->valuestring) < sizeof(s->scan_id) && strlen(sha->valuestring) == 64 &&
	    tot->valuedouble >= 0 && off->valuedouble >= 0 && off->valuedouble <= tot->valuedouble &&
	    tot->valuedouble < 9e15) {
		snprintf(s->scan_id, sizeof(s->scan_id), "%s", id->valuestring);
		snprintf(s->sha256, sizeof(s->sha256), "%s", sha->valuestring);
		s->total = (uint64_t)tot->valuedouble;
		s->offset = (uint64_t)off->valuedouble;
		rc = 0;
	}
	cJSON_Delete(j);
	return rc;
}

static int sidecar_save(const char *path, const struct sidecar *s)
{
	char buf[512];
	int n;

	n = snprintf(buf, sizeof(buf),
		     "{\"scan_id\":\"%s\",\"total\":%" PRIu64 ",\"sha256\":\"%s\",\"offset\":%" PRIu64 "}\n",
		     s->scan_id, s->total, s->sha256, s->offset);
	return atomic_file_save(path, buf, (size_t)n, 0644);
}

/* ---- host side ---- */

struct dl {
	struct link *l;
	const char *scan_id;
	struct transfer_opts o;
	struct transfer_result r;
	struct errbuf *eb;
	char part[4096], side[4096];
	int fd;
	uint64_t total, done, last_ckpt;
	double last_ckpt_s;
	char expect[SHA256_HEX];
	uint8_t *zbuf;
	double t0;
	uint32_t chunk;		/* current adaptive chunk size */
	double rate;		/* measured file bytes/s (EWMA), 0 until known */
	double last_done_s;	/* when the last chunk was stored */
	uint64_t rx_seen;	/* link payload_received at the last progress */
	double progress_s;	/* when bytes last arrived */
	double last_report_s;
	const char *why;	/* the last recovery, for the progress note */
};

static bool is_link_loss(int rc)
{
	return rc == -ECONNRESET || rc == -ENOTCONN || rc == -ETIMEDOUT;
}

/* Sets a local-file error (the result's local_error tells the caller). */
static int dl_local_error(struct dl *d, int rc, const char *path)
{
	d->r.local_error = true;
	return errbuf_set(d->eb, rc, "%s: %s", path, strerror(-rc));
}

/* Waits for a (new) session after a loss; counts reconnects. */
static int dl_reconnect(struct dl *d)
{
	int rc;

	if (d->r.reconnects >= d->o.max_reconnects)
		return errbuf_set(d->eb, -ECONNRESET, "download of %s: gave up after %u reconnects at %" PRIu64
				  " of %" PRIu64 " bytes", d->scan_id, d->r.reconnects, d->done, d->total);
	d->r.reconnects++;
	rc = link_wait_connected(d->l, d->o.reconnect_timeout_ms, d->eb);
	if (rc < 0)
		return rc;
	log_info("download %s: resuming at %" PRIu64 " of %" PRIu64 " (reconnect %u)", d->scan_id,
		 d->done, d->total, d->r.reconnects);
	return 0;
}

int transfer_call(struct link *l, const struct msg *req, enum msg_type expect, struct msg **rep,
		  const struct transfer_opts *o, struct errbuf *eb)
{
	int reconnect_ms = o && o->reconnect_timeout_ms ? o->reconnect_timeout_ms : TRANSFER_RECONNECT_MS;
	int call_ms = o && o->stall_timeout_ms ? o->stall_timeout_ms : TRANSFER_STALL_MS;
	unsigned max = o && o->max_reconnects ? o->max_reconnects : TRANSFER_RECONNECTS_MAX;
	int rc;

	for (unsigned tries = 0;; tries++) {
		rc = link_wait_connected(l, reconnect_ms, eb);
		if (rc < 0)
			return rc;
		rc = link_call(l, req, expect, rep, call_ms, eb);
		if (rc == 0 || !is_link_loss(rc) || tries >= max)
			return rc;
		log_info("%s: session lost (%s); asking again", msg_type_name(req->type), strerror(-rc));
	}
}

static int dl_meta(struct dl *d)
{
	struct msg req = MSG_INIT(SCAN_META), *rep = NULL;
	uint8_t tmp[SHA256_BYTES];
	int rc;

	req.u.scan_meta.scan_id = d->scan_id;
	rc = transfer_call(d->l, &req, MSG_SCAN_META_REPLY, &rep, &d->o, d->eb);
	if (rc < 0)
		return rc;
	d->total = rep->u.scan_meta_reply.texture_bytes;
	snprintf(d->expect, sizeof(d->expect), "%s", rep->u.scan_meta_reply.texture_sha256);
	msg_free(rep);
	if (sha256_from_hex(d->expect, tmp) < 0)
		return errbuf_set(d->eb, -EPROTO, "scan %s: station sent a malformed SHA-256 \"%s\"",
				  d->scan_id, d->expect);
	return 0;
}

int transfer_lock_part(const char *dest_path, struct errbuf *eb)
{
	char part[4096];
	struct stat a, b;

	if (strlen(dest_path) + sizeof(TRANSFER_SIDECAR_SUFFIX) >= sizeof(part))
		return errbuf_set(eb, -ENAMETOOLONG, "%s: path too long", dest_path);
	snprintf(part, sizeof(part), "%s%s", dest_path, TRANSFER_PART_SUFFIX);
	for (;;) {
		struct flock fl = { .l_type = F_WRLCK, .l_whence = SEEK_SET };
		int fd = open(part, O_RDWR | O_CREAT | O_CLOEXEC, 0644);

		if (fd < 0)
			return errbuf_set(eb, -errno, "%s: %s", part, strerror(errno));
		if (fcntl(fd, F_SETLK, &fl) < 0) {
			int e = errno;
			struct flock q = { .l_type = F_WRLCK, .l_whence = SEEK_SET };

			if (e == EACCES || e == EAGAIN) {
				long pid = fcntl(fd, F_GETLK, &q) == 0 && q.l_type != F_UNLCK ? (long)q.l_pid : 0;

				close(fd);
				if (pid > 0)
					return errbuf_set(eb, -EBUSY, "%s is being downloaded by PID %ld (it "
							  "holds the lock on %s); wait for it to finish",
							  dest_path, pid, part);
				return errbuf_set(eb, -EBUSY, "%s is being downloaded by another process "
						  "(it holds the lock on %s)", dest_path, part);
			}
			close(fd);
			return errbuf_set(eb, -e, "%s: cannot lock: %s", part, strerror(e));
		}
		/* The holder we waited behind may have renamed the .part into
		 * place: then our fd is the finished file, not the .part. */
		if (fstat(fd, &a) == 0 && stat(part, &b) == 0 && a.st_ino == b.st_ino && a.st_dev == b.st_dev)
			return fd;
		close(fd);
	}
}

/* Opens (locked) the .part file, resuming from the sidecar when it matches. */
static int dl_open_part(struct dl *d, const char *dest)
{
	struct sidecar s;
	struct stat st;

	d->fd = transfer_lock_part(dest, d->eb);
	if (d->fd < 0) {
		d->r.local_error = true;
		return d->fd;
	}
	if (sidecar_load(d->side, &s) == 0 && !strcmp(s.scan_id, d->scan_id) &&
	    !strcmp(s.sha256, d->expect) && s.total == d->total &&
	    fstat(d->fd, &st) == 0 && (uint64_t)st.st_size >= s.offset &&
	    ftruncate(d->fd, (off_t)s.offset) == 0) {
		d->done = d->last_ckpt = d->r.resumed_from = s.offset;
		log_info("download %s: resuming %s at %" PRIu64 " of %" PRIu64, d->scan_id, d->part,
			 s.offset, d->total);
		return 0;
	}
	unlink(d->side);
	if (ftruncate(d->fd, 0) < 0)
		return dl_local_error(d, -errno, d->part);
	return 0;
}

static int dl_checkpoint(struct dl *d)
{
	struct sidecar s;
	int rc;

	if (fdatasync(d->fd) < 0)
		return dl_local_error(d, -errno, d->part);
	snprintf(s.scan_id, sizeof(s.scan_id), "%s", d->scan_id);
	snprintf(s.sha256, sizeof(s.sha256), "%s", d->expect);
	s.total = d->total;
	s.offset = d->done;
	d->last_ckpt = d->done;
	d->last_ckpt_s = now_s();
	if ((rc = sidecar_save(d->side, &s)) < 0)
		return dl_local_error(d, rc, d->side);
	return 0;
}

/* Checks and stores one SCAN_DATA reply for the chunk at `off` of `len`. */
static int dl_store(struct dl *d, const struct msg *rep, uint64_t off, uint32_t len)
{
	const struct msg_scan_data *sd = &rep->u.scan_data;
	const uint8_t *p = sd->data.data;
	size_t got = 0;

	if (sd->offset != off || sd->length != len || sd->total != d->total)
		return errbuf_set(d->eb, -EPROTO, "scan %s: reply for %" PRIu64 "+%" PRIu32 " of %" PRIu64
				  " answered %" PRIu64 "+%" PRIu32 " of %" PRIu64, d->scan_id, off, len,
				  d->total, sd->offset, sd->length, sd->total);
	if (sd->encoding == MSG_ENC_ZSTD) {
		if (zchunk_decompress(sd->data.data, sd->data.len, d->zbuf, len) < 0)
			return errbuf_set(d->eb, -EBADMSG, "scan %s: bad compressed chunk at %" PRIu64,
					  d->scan_id, off);
		p = d->zbuf;
	} else if (sd->encoding != MSG_ENC_RAW || sd->data.len != len) {
		return errbuf_set(d->eb, -EPROTO, "scan %s: chunk at %" PRIu64 " has encoding %u and %u bytes",
				  d->scan_id, off, sd->encoding, sd->data.len);
	}
	while (got < len) {
		ssize_t k = pwrite(d->fd, p + got, len - got, (off_t)(off + got));
		if (k < 0 && errno == EINTR)
			continue;
		if (k < 0)
			return dl_local_error(d, -errno, d->part);
		got += (size_t)k;
	}
	d->done += len;
	d->r.wire_data_bytes += sd->data.len;
	return 0;
}

/* After a stored chunk: measures the rate and sizes the next chunks so one
 * takes about TRANSFER_CHUNK_SECONDS on this line. */
static void dl_adapt(struct dl *d, uint32_t len, unsigned outstanding)
{
	double t = now_s(), dt = t - d->last_done_s;

	d->last_done_s = t;
	/* The interval between two completions measures the line only while
	 * other requests were queued behind this one. */
	if (outstanding > 0 && dt > 0.0005) {
		double inst = len / dt;
		d->rate = d->rate > 0 ? 0.7 * d->rate + 0.3 * inst : inst;
	}
	if (d->rate > 0) {
		double want = d->rate * TRANSFER_CHUNK_SECONDS;
		if (want > d->o.chunk)
			want = d->o.chunk;
		if (want < TRANSFER_CHUNK_MIN)
			want = TRANSFER_CHUNK_MIN;
		/* grow at most 2x per chunk (a burst is not a line rate) */
		if (want > 2.0 * d->chunk)
			want = 2.0 * d->chunk;
		d->chunk = (uint32_t)want;
	}
}

static int dl_progress(struct dl *d, bool force)
{
	struct transfer_progress p;
	struct link_stats ls;
	double t = now_s(), el = t - d->t0;

	if (!d->o.progress || (!force && t - d->last_report_s < 0.1))
		return 0;
	d->last_report_s = t;
	link_get_stats(d->l, &ls);
	p.done = d->done;
	p.total = d->total;
	p.resumed_from = d->r.resumed_from;
	p.elapsed_s = el;
	p.rate_bps = el > 0 ? (double)(d->done - d->r.resumed_from) / el : 0;
	p.reconnects = d->r.reconnects;
	p.chunk = d->chunk;
	p.line_rate_bps = d->rate;
	p.stalled_s = t - d->progress_s;
	p.stall_timeout_s = d->o.stall_timeout_ms / 1000.0;
	p.retransmissions = ls.retransmissions;
	p.bad_crc = ls.bad_crc;
	p.why = d->why;
	if (d->o.progress(&p, d->o.ctx))
		return errbuf_set(d->eb, -ECANCELED, "download of %s cancelled at %" PRIu64 " of %" PRIu64,
				  d->scan_id, d->done, d->total);
	return 0;
}

/* Waits for the reply to id as long as bytes keep arriving on the link:
 * -ETIMEDOUT only after stall_timeout_ms without any. */
static int dl_wait(struct dl *d, uint32_t id, struct msg **rep)
{
	for (;;) {
		struct link_stats ls;
		int rc = link_poll_reply(d->l, id, rep, 200);
		double t = now_s();

		link_get_stats(d->l, &ls);
		if (ls.payload_received != d->rx_seen) {
			d->rx_seen = ls.payload_received;
			d->progress_s = t;
		}
		if (rc != -ETIMEDOUT) {
			if (rc == 0)
				d->progress_s = t;
			return rc;
		}
		if ((rc = dl_progress(d, false)) < 0)
			return rc;
		if ((t - d->progress_s) * 1000.0 >= d->o.stall_timeout_ms) {
			link_forget(d->l, id);
			d->why = "no data";
			return -ETIMEDOUT;
		}
	}
}

/* The chunk loop: keeps up to `inflight` reads outstanding. */
static int dl_loop(struct dl *d)
{
	uint32_t ids[TRANSFER_INFLIGHT_MAX];
	uint64_t offs[TRANSFER_INFLIGHT_MAX];
	uint32_t lens[TRANSFER_INFLIGHT_MAX];
	unsigned head = 0, n = 0;
	uint64_t next = d->done;
	int rc = 0;

	d->progress_s = d->last_done_s = now_s();
	while (d->done < d->total) {
		struct msg *rep = NULL;

		while (n < d->o.inflight && next < d->total) {
			struct msg req = MSG_INIT(SCAN_READ);
			unsigned slot = (head + n) % TRANSFER_INFLIGHT_MAX;
			uint32_t len = d->total - next < d->chunk ? (uint32_t)(d->total - next) : d->chunk;

			req.u.scan_read.scan_id = d->scan_id;
			req.u.scan_read.file = MSG_FILE_TEXTURE;
			req.u.scan_read.offset = next;
			req.u.scan_read.length = len;
			req.u.scan_read.accept = d->o.compress && (link_caps(d->l) & LINK_CAP_ZSTD) ?
				MSG_ACCEPT_ZSTD : 0;
			rc = link_request(d->l, &req, &ids[slot], NULL);
			if (rc < 0)
				break;
			offs[slot] = next;
			lens[slot] = len;
			next += len;
			n++;
			d->r.requests++;
		}
		if (n && rc == 0)
			rc = dl_wait(d, ids[head], &rep);
		if (rc == -ECANCELED)
			return rc;
		if (rc == 0 && rep && rep->type == MSG_SCAN_DATA) {
			rc = dl_store(d, rep, offs[head], lens[head]);
			msg_free(rep);
			if (rc < 0)
				return rc;
			head = (head + 1) % TRANSFER_INFLIGHT_MAX;
			n--;
			dl_adapt(d, lens[head ? head - 1 : TRANSFER_INFLIGHT_MAX - 1], n);
			if ((d->done - d->last_ckpt >= TRANSFER_CKPT_BYTES ||
			     now_s() - d->last_ckpt_s >= TRANSFER_CKPT_SECONDS) && d->done < d->total &&
			    (rc = dl_checkpoint(d)) < 0)
				return rc;
			if ((rc = dl_progress(d, true)) < 0)
				return rc;
			continue;
		}
		if (rc == 0 && rep) {
			if (rep->type == MSG_ERROR)
				rc = errbuf_set(d->eb, msg_err_to_errno(rep->u.error.code), "station: %s: %s",
						msg_err_name(rep->u.error.code), rep->u.error.text);
			else
				rc = errbuf_set(d->eb, -EPROTO, "scan %s: SCAN_READ answered with %s", d->scan_id,
						msg_type_name(rep->type));
			msg_free(rep);
			return rc;
		}
		if (!is_link_loss(rc))
			return errbuf_set(d->eb, rc, "download of %s: %s", d->scan_id, strerror(-rc));
		/* Session lost or no data for stall_timeout: drop what is
		 * outstanding, resume from what is stored, in smaller chunks. */
		if (rc != -ETIMEDOUT)
			d->why = "session lost";
		log_info("download %s: %s at %" PRIu64 " of %" PRIu64 "; asking again", d->scan_id,
			 d->why ? d->why : "timeout", d->done, d->total);
		for (unsigned i = 0; i < n; i++)
			link_forget(d->l, ids[(head + i) % TRANSFER_INFLIGHT_MAX]);
		n = 0;
		next = d->done;
		if (d->chunk > TRANSFER_CHUNK_MIN)
			d->chunk = d->chunk / 2 > TRANSFER_CHUNK_MIN ? d->chunk / 2 : TRANSFER_CHUNK_MIN;
		if (d->done > d->last_ckpt && (rc = dl_checkpoint(d)) < 0)
			return rc;
		rc = dl_reconnect(d);
		if (rc < 0)
			return rc;
		d->progress_s = d->last_done_s = now_s();
	}
	return 0;
}

/* Hashes what is on disk in the .part (after the last write and fsync). */
static int dl_hash_file(struct dl *d, char hex[SHA256_HEX])
{
	struct sha256_ctx *sha = sha256_new();
	uint8_t *buf = malloc(1 << 20), dig[SHA256_BYTES];
	uint64_t off = 0;
	int rc = 0;

	if (!sha || !buf) {
		rc = -ENOMEM;
		goto out;
	}
	while (off < d->total) {
		size_t want = d->total - off < (1 << 20) ? (size_t)(d->total - off) : (1 << 20);
		ssize_t k = pread(d->fd, buf, want, (off_t)off);

		if (k < 0 && errno == EINTR)
			continue;
		if (k <= 0) {
			rc = k < 0 ? -errno : -EIO;
			goto out;
		}
		sha256_update(sha, buf, (size_t)k);
		off += (uint64_t)k;
	}
	sha256_final(sha, dig);
	sha = NULL;
	sha256_to_hex(dig, hex);
out:
	sha256_free(sha);
	free(buf);
	return rc;
}

int transfer_download(struct link *l, const char *scan_id, const char *dest_path,
		      const struct transfer_opts *o, struct transfer_result *res,
		      struct errbuf *eb)
{
	struct dl d = { .l = l, .scan_id = scan_id, .eb = eb, .fd = -1 };
	char got[SHA256_HEX];
	struct stat st;
	int rc;

	d.o = o ? *o : TRANSFER_OPTS_INIT;
	if (!d.o.chunk)
		d.o.chunk = TRANSFER_CHUNK_DEFAULT;
	if (d.o.chunk > MSG_READ_MAX)
		d.o.chunk = MSG_READ_MAX;
	if (!d.o.inflight)
		d.o.inflight = 4;
	if (d.o.inflight > TRANSFER_INFLIGHT_MAX)
		d.o.inflight = TRANSFER_INFLIGHT_MAX;
	if (!d.o.stall_timeout_ms)
		d.o.stall_timeout_ms = TRANSFER_STALL_MS;
	if (!d.o.reconnect_timeout_ms)
		d.o.reconnect_timeout_ms = TRANSFER_RECONNECT_MS;
	if (!d.o.max_reconnects)
		d.o.max_reconnects = TRANSFER_RECONNECTS_MAX;
	d.chunk = d.o.chunk < TRANSFER_CHUNK_START ? d.o.chunk : TRANSFER_CHUNK_START;
	if (d.o.line_bps > 0 && d.o.line_bps * TRANSFER_CHUNK_SECONDS < d.chunk)
		d.chunk = d.o.line_bps * TRANSFER_CHUNK_SECONDS < TRANSFER_CHUNK_MIN ? TRANSFER_CHUNK_MIN :
			(uint32_t)(d.o.line_bps * TRANSFER_CHUNK_SECONDS);
	d.t0 = d.last_ckpt_s = now_s();
	if (strlen(dest_path) + sizeof(TRANSFER_SIDECAR_SUFFIX) >= sizeof(d.part))
		return errbuf_set(eb, -ENAMETOOLONG, "%s: path too long", dest_path);
	snprintf(d.part, sizeof(d.part), "%s%s", dest_path, TRANSFER_PART_SUFFIX);
	snprintf(d.side, sizeof(d.side), "%s%s", dest_path, TRANSFER_SIDECAR_SUFFIX);
	d.zbuf = malloc(d.o.chunk);
	if (!d.zbuf) {
		rc = errbuf_set(eb, -ENOMEM, "out of memory");
		goto out;
	}
	if ((rc = dl_meta(&d)) < 0 || (rc = dl_open_part(&d, dest_path)) < 0)
		goto out;
	rc = dl_loop(&d);
	if (rc < 0) {
		if (d.done > d.last_ckpt && !d.r.local_error)
			dl_checkpoint(&d);
		goto out;
	}
	/* Verify what is kept: the bytes on disk after the last write and
	 * fsync, not the bytes received. */
	if (fsync(d.fd) < 0) {
		rc = dl_local_error(&d, -errno, d.part);
		goto out;
	}
	if (fstat(d.fd, &st) < 0 || (uint64_t)st.st_size != d.total) {
		rc = errbuf_set(eb, -EBADMSG, "%s: %lld bytes on disk, the scan has %" PRIu64,
				d.part, (long long)st.st_size, d.total);
		d.r.local_error = true;
		unlink(d.part);
		unlink(d.side);
		goto out;
	}
	if ((rc = dl_hash_file(&d, got)) < 0) {
		rc = dl_local_error(&d, rc, d.part);
		goto out;
	}
	snprintf(d.r.sha256, sizeof(d.r.sha256), "%s", got);
	if (strcmp(got, d.expect)) {
		unlink(d.part);
		unlink(d.side);
		rc = errbuf_set(eb, -EBADMSG, "scan %s: SHA-256 of the %" PRIu64 " bytes written is %s, "
				"the station announced %s; partial file removed", scan_id, d.total, got, d.expect);
		goto out;
	}
	/* Still holding the lock on the .part: rename, then drop it. */
	if (rename(d.part, dest_path) < 0 || (rc = atomic_file_sync_dir_of(dest_path)) < 0) {
		rc = dl_local_error(&d, rc < 0 ? rc : -errno, dest_path);
		goto out;
	}
	unlink(d.side);
	d.r.bytes = d.total;
	d.done = d.total;
	dl_progress(&d, true);
out:
	d.r.seconds = now_s() - d.t0;
	if (res)
		*res = d.r;
	if (d.fd >= 0)
		close(d.fd);
	free(d.zbuf);
	return rc;
}
