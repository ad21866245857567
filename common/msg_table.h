/* msg_table.h - the one definition of every station<->host message (X-macro).
 *
 * MSG_TABLE(M) calls M(code, NAME, name, class) once per message, in wire
 * order; MSGF_name(F) calls F(kind, field, max) once per field. msg.h expands
 * these into the enum, typed structs, encoders, decoders, dispatch, names and
 * the table hash. Kinds: U8 U16 U32 U64 I32 I64 (fixed little-endian), STR
 * (text of at most `max` characters), BLOB (at most `max` bytes). Classes:
 * CTL (handshake), REQ (request), REP (reply), EVT (event).
 *
 * Field meanings and the byte layout are in common/PROTOCOL.md. Changing
 * anything here changes the table hash: old peers will be refused. Add new
 * messages at the end of their group with a new code.
 */
#ifndef COMMON_MSG_TABLE_H
#define COMMON_MSG_TABLE_H

#define MSG_TABLE(M) \
	M(0x01, HELLO,           hello,           CTL) \
	M(0x02, ERROR,           error,           REP) \
	M(0x03, OK,              ok,              REP) \
	M(0x04, PING,            ping,            REQ) \
	M(0x05, PONG,            pong,            REP) \
	M(0x06, NOISE,           noise,           CTL) \
	M(0x07, UNPAIR,          unpair,          REQ) \
	M(0x10, INFO_GET,        info_get,        REQ) \
	M(0x11, INFO,            info,            REP) \
	M(0x12, STATUS_GET,      status_get,      REQ) \
	M(0x13, STATUS,          status,          REP) \
	M(0x20, EV_STATE,        ev_state,        EVT) \
	M(0x21, EV_PROGRESS,     ev_progress,     EVT) \
	M(0x22, EV_FAULT,        ev_fault,        EVT) \
	M(0x23, EV_LOG,          ev_log,          EVT) \
	M(0x24, EV_CONFIRM,      ev_confirm,      EVT) \
	M(0x25, EV_SCAN_DONE,    ev_scan_done,    EVT) \
	M(0x30, HOME,            home,            REQ) \
	M(0x31, SCAN_START,      scan_start,      REQ) \
	M(0x32, SCAN_ACCEPTED,   scan_accepted,   REP) \
	M(0x33, SCAN_ABORT,      scan_abort,      REQ) \
	M(0x34, SCAN_LIST,       scan_list,       REQ) \
	M(0x35, SCAN_LIST_REPLY, scan_list_reply, REP) \
	M(0x36, SCAN_META,       scan_meta,       REQ) \
	M(0x37, SCAN_META_REPLY, scan_meta_reply, REP) \
	M(0x38, SCAN_DELETE,     scan_delete,     REQ) \
	M(0x39, SCAN_READ,       scan_read,       REQ) \
	M(0x3A, SCAN_DATA,       scan_data,       REP) \
	M(0x40, CALIB_STEP,      calib_step,      REQ) \
	M(0x41, CALIB_RESULT,    calib_result,    REP) \
	M(0x50, CONFIG_GET,      config_get,      REQ) \
	M(0x51, CONFIG_VALUE,    config_value,    REP) \
	M(0x52, CONFIG_SET,      config_set,      REQ) \
	M(0x60, FAULT_RESET,     fault_reset,     REQ)

#define MSGF_hello(F) \
	F(U16, proto_major, 0) F(U16, proto_minor, 0) F(U64, table_hash, 0) \
	F(U8, role, 0) F(U32, caps, 0) F(U32, max_payload, 0) F(U32, session, 0) \
	F(STR, product, 31) F(STR, firmware, 63) F(STR, board_id, 63) \
	F(STR, static_key, 64)
#define MSGF_error(F) \
	F(U16, code, 0) F(STR, text, 255)
#define MSGF_ok(F)
#define MSGF_ping(F) \
	F(U64, nonce, 0) F(BLOB, pad, 65536)
#define MSGF_pong(F) \
	F(U64, nonce, 0) F(BLOB, pad, 65536)
#define MSGF_noise(F) \
	F(U8, kind, 0) F(BLOB, data, 1024)
#define MSGF_unpair(F)
#define MSGF_info_get(F)
#define MSGF_info(F) \
	F(STR, product, 31) F(STR, firmware, 63) F(STR, board_id, 63) \
	F(STR, serial, 63) F(U64, uptime_ms, 0) F(U64, storage_free, 0) \
	F(U64, storage_total, 0) F(U32, scan_count, 0) F(U32, caps, 0)
#define MSGF_status_get(F)
#define MSGF_status(F) \
	F(U8, state, 0) F(STR, state_name, 31) F(U8, homed, 0) F(U32, flags, 0) \
	F(U16, fault, 0) F(STR, fault_text, 255) F(I32, angle_mdeg, 0) \
	F(U16, progress_permille, 0) F(U8, confirm, 0) F(STR, scan_id, 47)
#define MSGF_ev_state(F) \
	F(U8, state, 0) F(U8, prev, 0) F(STR, state_name, 31) F(STR, reason, 255)
#define MSGF_ev_progress(F) \
	F(STR, op, 15) F(STR, scan_id, 47) F(U32, done, 0) F(U32, total, 0)
#define MSGF_ev_fault(F) \
	F(U16, fault, 0) F(U8, latched, 0) F(STR, text, 255)
#define MSGF_ev_log(F) \
	F(U8, level, 0) F(STR, text, 511)
#define MSGF_ev_confirm(F) \
	F(U8, confirm, 0) F(STR, scan_id, 47) F(U32, timeout_ms, 0) F(STR, text, 255)
#define MSGF_ev_scan_done(F) \
	F(STR, scan_id, 47) F(U8, ok, 0) F(U64, texture_bytes, 0) F(STR, text, 255)
#define MSGF_home(F)
#define MSGF_scan_start(F) \
	F(U16, range_deg, 0) F(U32, columns_per_rev, 0) F(U32, flags, 0)
#define MSGF_scan_accepted(F) \
	F(STR, scan_id, 47) F(U8, confirm, 0)
#define MSGF_scan_abort(F)
#define MSGF_scan_list(F) \
	F(U32, start, 0) F(U32, max, 0)
#define MSGF_scan_list_reply(F) \
	F(U32, total, 0) F(U32, start, 0) F(U32, count, 0) F(STR, ids, 4095)
#define MSGF_scan_meta(F) \
	F(STR, scan_id, 47)
#define MSGF_scan_meta_reply(F) \
	F(STR, scan_id, 47) F(U64, texture_bytes, 0) F(STR, texture_sha256, 64) \
	F(STR, json, 65535)
#define MSGF_scan_delete(F) \
	F(STR, scan_id, 47)
#define MSGF_scan_read(F) \
	F(STR, scan_id, 47) F(U8, file, 0) F(U64, offset, 0) F(U32, length, 0) \
	F(U8, accept, 0)
#define MSGF_scan_data(F) \
	F(U64, offset, 0) F(U32, length, 0) F(U64, total, 0) F(U8, encoding, 0) \
	F(BLOB, data, 4194304)
#define MSGF_calib_step(F) \
	F(STR, kind, 31) F(STR, params, 4095)
#define MSGF_calib_result(F) \
	F(STR, kind, 31) F(U8, done, 0) F(STR, json, 65535)
#define MSGF_config_get(F) \
	F(STR, key, 63)
#define MSGF_config_value(F) \
	F(STR, key, 63) F(STR, value, 4095) F(STR, station_only, 1023)
#define MSGF_config_set(F) \
	F(STR, key, 63) F(STR, value, 4095)
#define MSGF_fault_reset(F)

#endif
