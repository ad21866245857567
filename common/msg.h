/* msg.h - typed station<->host messages expanded from common/msg_table.h:
 * enum, structs, encoder, decoder, dispatch, names, error codes, table hash.
 *
 * Wire form (PROTOCOL.md section 3): type u8, req_id u32, fields in table
 * order. Strings are sent with their NUL; decoded strings and blobs point
 * into the decoded buffer (zero copy) and live as long as it does.
 *
 * Example:
 *	struct msg m = MSG_INIT(SCAN_START);
 *	m.u.scan_start.range_deg = 360;
 *	m.u.scan_start.columns_per_rev = 4096;
 *	link_request(l, &m, &id);                    (see link.h)
 *
 * Thread context: everything here is pure computation, reentrant.
 */
#ifndef COMMON_MSG_H
#define COMMON_MSG_H

#include <stddef.h>
#include <stdint.h>

#include "common/errbuf.h"
#include "common/msg_table.h"

#define PROTO_MAJOR   1
#define PROTO_MINOR   3	/* 1.2: HELLO static_key (a new table: 1.0/1.1 peers refuse it);
			 * 1.3: the wide window (HELLO caps bit 1; 1.2 peers keep 1024 frames) */

/* Largest encoded message (a 4 MiB SCAN_DATA blob plus its fields). */
#define MSG_MAX_BYTES (4u * 1024 * 1024 + 4096)
/* Largest SCAN_READ length a station serves. */
#define MSG_READ_MAX  (4u * 1024 * 1024)
/* Bytes of type + req_id before the fields. */
#define MSG_HDR_BYTES 5
/* Bound on SCAN_LIST max. */
#define MSG_LIST_MAX  64
/* CONFIG_GET key asking which keys apply only at the station's restart
 * (PROTOCOL.md, CONFIG keys); a station without it answers NOT_FOUND. */
#define MSG_CONFIG_KEY_RESTART "@restart"

enum msg_class { MSG_CLASS_CTL, MSG_CLASS_REQ, MSG_CLASS_REP, MSG_CLASS_EVT };

enum msg_type {
	MSG_NONE = 0,
#define MSG_X_ENUM(code, NAME, name, cls) MSG_##NAME = code,
	MSG_TABLE(MSG_X_ENUM)
#undef MSG_X_ENUM
};

/* ERROR codes (PROTOCOL.md section 4). */
enum msg_err {
	MSG_ERR_NONE = 0,
	MSG_ERR_UNSUPPORTED = 1,
	MSG_ERR_BAD_REQUEST = 2,
	MSG_ERR_BUSY = 3,
	MSG_ERR_NOT_FOUND = 4,
	MSG_ERR_IO = 5,
	MSG_ERR_NO_SPACE = 6,
	MSG_ERR_FAULT = 7,
	MSG_ERR_NOT_HOMED = 8,
	MSG_ERR_DENIED = 9,
	MSG_ERR_ABORTED = 10,
	MSG_ERR_TIMEOUT = 11,
	MSG_ERR_INTERNAL = 12,
	MSG_ERR_INCOMPATIBLE = 13,
	MSG_ERR_TOO_LARGE = 14,
};

/* Wire values of STATUS/EV_STATE state, confirm and fault fields. */
enum msg_state {
	MSG_STATE_BOOT = 0, MSG_STATE_IDLE, MSG_STATE_HOMING, MSG_STATE_READY,
	MSG_STATE_WAIT_CONFIRM, MSG_STATE_SCANNING, MSG_STATE_STITCHING,
	MSG_STATE_SAVING, MSG_STATE_CALIBRATING, MSG_STATE_FAULT, MSG_STATE_ESTOP,
};
enum msg_confirm {
	MSG_CONFIRM_NONE = 0, MSG_CONFIRM_WAITING, MSG_CONFIRM_CONFIRMED,
	MSG_CONFIRM_DECLINED, MSG_CONFIRM_TIMEOUT,
};
enum msg_fault {
	MSG_FAULT_NONE = 0, MSG_FAULT_ESTOP, MSG_FAULT_MOTOR_STALL,
	MSG_FAULT_HOME_NOT_FOUND, MSG_FAULT_CAMERA, MSG_FAULT_STORAGE,
	MSG_FAULT_INTERNAL,
};
#define MSG_STATUS_ESTOP_CLOSED  (1u << 0)
#define MSG_STATUS_MOTOR_ENABLED (1u << 1)
#define MSG_STATUS_NEEDS_CONFIRM (1u << 2)

#define MSG_ROLE_HOST     0
#define MSG_ROLE_STATION  1
#define MSG_FILE_TEXTURE  0
#define MSG_FILE_META     1
#define MSG_ACCEPT_ZSTD   (1u << 0)
#define MSG_ENC_RAW       0
#define MSG_ENC_ZSTD      1

struct msg_blob {
	const uint8_t *data;
	uint32_t len;
};

#define MSG_CT_U8   uint8_t
#define MSG_CT_U16  uint16_t
#define MSG_CT_U32  uint32_t
#define MSG_CT_U64  uint64_t
#define MSG_CT_I32  int32_t
#define MSG_CT_I64  int64_t
#define MSG_CT_STR  const char *	/* NULL encodes as "" */
#define MSG_CT_BLOB struct msg_blob

#define MSG_X_FIELD(kind, field, max) MSG_CT_##kind field;
#define MSG_X_STRUCT(code, NAME, name, cls) \
	struct msg_##name { MSGF_##name(MSG_X_FIELD) };
MSG_TABLE(MSG_X_STRUCT)
#undef MSG_X_STRUCT

/* One message. `u` holds the member named after the type (u.scan_read for
 * MSG_SCAN_READ). `owned` is the buffer decoded strings/blobs point into,
 * freed by msg_free (NULL for a message built on the stack). */
struct msg {
	enum msg_type type;
	uint32_t req_id;
	union {
#define MSG_X_MEMBER(code, NAME, name, cls) struct msg_##name name;
		MSG_TABLE(MSG_X_MEMBER)
#undef MSG_X_MEMBER
	} u;
	void *owned;
};

#define MSG_INIT(NAME) { .type = MSG_##NAME }

/* Name ("SCAN_READ") and class of a type; NULL / -1 if unknown. */
const char *msg_type_name(enum msg_type type);
int msg_type_class(enum msg_type type);
const char *msg_class_name(int cls);	/* "ctl" "req" "rep" "evt" */
/* Name of an error code ("NOT_FOUND"), "UNKNOWN" if not listed. */
const char *msg_err_name(unsigned code);
/* Maps an error code to a negative errno (NOT_FOUND -> -ENOENT, ...) and
 * back (unknown errno -> MSG_ERR_INTERNAL). */
int msg_err_to_errno(unsigned code);
enum msg_err msg_err_from_errno(int neg_errno);

/* The 64-bit hash of the table (PROTOCOL.md 3.1), computed once. */
uint64_t msg_table_hash(void);
/* The canonical text that is hashed (static storage). */
const char *msg_table_text(void);

/* Exact encoded size of m, or -EINVAL (unknown type) / -E2BIG (a field
 * beyond its bound; eb says which). */
long msg_encoded_size(const struct msg *m, struct errbuf *eb);
/* Encodes m into buf[cap]; returns the byte count or a negative errno
 * (-ENOSPC if cap is too small). */
long msg_encode(const struct msg *m, uint8_t *buf, size_t cap, struct errbuf *eb);
/* Encodes into a malloc'd buffer (*out, caller frees). Returns the size. */
long msg_encode_alloc(const struct msg *m, uint8_t **out, struct errbuf *eb);

/* Decodes buf[len] into *m without copying: m's strings/blobs point into
 * buf, m->owned is left NULL. Returns 0, -ENOMSG (unknown type), -EBADMSG
 * (malformed; eb names the field and the problem). m->type and m->req_id
 * are set whenever the first 5 bytes were present, even on failure. Never
 * reads outside buf, never allocates. */
int msg_decode(const uint8_t *buf, size_t len, struct msg *m, struct errbuf *eb);
/* Takes ownership of a malloc'd buffer: decodes it into a new heap msg
 * (*out, free with msg_free). On failure frees buf and returns as above. */
int msg_decode_owned(uint8_t *buf, size_t len, struct msg **out, struct errbuf *eb);
/* Frees a message from msg_decode_owned / link_recv / link_call (NULL ok). */
void msg_free(struct msg *m);

/* Writes "SCAN_READ #7 scan_id=\"x\" offset=0 ..." for logs (truncated). */
int msg_describe(const struct msg *m, char *out, size_t cap);

/* Dispatch: one optional handler per message type, called by msg_dispatch
 * with the typed body. Missing handler: msg_dispatch returns -ENOSYS. */
struct msg_handlers {
#define MSG_X_HANDLER(code, NAME, name, cls) \
	int (*name)(void *ctx, const struct msg *m, const struct msg_##name *body);
	MSG_TABLE(MSG_X_HANDLER)
#undef MSG_X_HANDLER
};
int msg_dispatch(const struct msg_handlers *h, void *ctx, const struct msg *m);

#endif
