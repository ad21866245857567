/* station_serve.c - answers every request of the message table
 * (PROTOCOL.md section 3) from the main loop; SCAN_READ's file reading is
 * handed to the worker of station_reader.c. */
#include "firmware/station_priv.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/statvfs.h>

#include "common/log.h"
#include "common/transfer.h"
#include "common/version.h"

#define SERVE_CONFIG_MAX 4096

static void reply_errno(struct station *st, const struct msg *m, int rc, const char *text)
{
	enum msg_err code;

	switch (rc) {
	case -EBUSY: code = MSG_ERR_BUSY; break;
	case -EPERM: code = MSG_ERR_FAULT; break;
	case -ENOTCONN: code = MSG_ERR_NOT_HOMED; break;
	case -EACCES: code = MSG_ERR_DENIED; break;
	case -ENOTSUP: code = MSG_ERR_UNSUPPORTED; break;
	default: code = msg_err_from_errno(rc); break;
	}
	link_reply_error(st->link, m->req_id, code, "%s", text && text[0] ? text : strerror(-rc));
}

static void serve_info(struct station *st, const struct msg *m)
{
	struct msg r = MSG_INIT(INFO);
	struct store_entry *e = NULL;
	size_t n = 0;
	uint64_t used, limit;

	store_usage(st->store, &used, &limit);
	if (store_list(st->store, &e, &n, NULL) < 0)
		n = 0;
	free(e);
	r.req_id = m->req_id;
	r.u.info.product = PRODUCT_NAME;
	r.u.info.firmware = FIRMWARE_VERSION;
	r.u.info.board_id = st->cfg.board.id;
	r.u.info.serial = st->cfg.board.id;
	r.u.info.uptime_ms = (uint64_t)((stationd_now_ns() - st->t_open_ns) / 1000000);
	r.u.info.storage_total = limit;
	r.u.info.storage_free = limit > used ? limit - used : 0;
	r.u.info.scan_count = (uint32_t)n;
	r.u.info.caps = link_caps(st->link);
	stationd_send(st, &r);
}

static void serve_status(struct station *st, const struct msg *m)
{
	struct msg r = MSG_INIT(STATUS);
	double spd, deg;
	uint32_t flags = 0;
	uint16_t permille = 0;

	calib_lock(st);		/* a calibration may be storing new figures */
	spd = config_steps_per_deg(&st->cfg);
	deg = motor_position(st->motor) / spd + home_deg_at_step0(st);
	calib_unlock(st);

	if (st->sm.estop_closed)
		flags |= MSG_STATUS_ESTOP_CLOSED;
	if (motor_enabled(st->motor))
		flags |= MSG_STATUS_MOTOR_ENABLED;
	if (!st->cfg.safety.allow_remote_start)
		flags |= MSG_STATUS_NEEDS_CONFIRM;
	if (st->sm.state == ST_SCANNING && st->scan_steps > 0) {
		int64_t done = motor_position(st->motor) - st->scan_start_pos;

		permille = (uint16_t)(done <= 0 ? 0 : done >= st->scan_steps ? 1000 :
				      done * 1000 / st->scan_steps);
	}
	r.req_id = m->req_id;
	r.u.status.state = (uint8_t)st_proto_state(&st->sm);
	r.u.status.state_name = st_state_name(st->sm.state);
	r.u.status.homed = st->sm.homed;
	r.u.status.flags = flags;
	r.u.status.fault = (uint16_t)st->sm.fault;
	r.u.status.fault_text = st->sm.fault_text;
	r.u.status.angle_mdeg = (int32_t)(deg * 1000.0);
	r.u.status.progress_permille = permille;
	r.u.status.confirm = (uint8_t)st->sm.confirm;
	r.u.status.scan_id = st->last_scan_id;
	stationd_send(st, &r);
}

static void serve_home(struct station *st, const struct msg *m)
{
	const char *why = NULL;
	int rc;

	if (st->home_req_id) {
		link_reply_error(st->link, m->req_id, MSG_ERR_BUSY, "a homing request is pending");
		return;
	}
	rc = stationd_event(st, ST_EV_HOME_REQUEST, 0, NULL, &why);
	if (rc < 0) {
		reply_errno(st, m, rc, why);
		return;
	}
	if (st->sm.state == ST_HOMING || st->sm.state == ST_ARMED)
		st->home_req_id = m->req_id;	/* answered when homing ends */
	else if (st->sm.state == ST_FAULT)
		link_reply_error(st->link, m->req_id, MSG_ERR_FAULT, "%s", st->sm.fault_text);
	else
		link_reply_ok(st->link, m->req_id);
}

static void serve_scan_start(struct station *st, const struct msg *m)
{
	const struct msg_scan_start *q = &m->u.scan_start;
	struct msg r = MSG_INIT(SCAN_ACCEPTED);
	const char *why = NULL;
	int range = q->range_deg ? q->range_deg : st->cfg.scan.default_range_deg;
	int cpr = q->columns_per_rev ? (int)q->columns_per_rev : st->cfg.scan.columns_per_rev;
	int rc;

	if (range != 180 && range != 360) {
		link_reply_error(st->link, m->req_id, MSG_ERR_BAD_REQUEST,
				 "range_deg %u: must be 180 or 360", q->range_deg);
		return;
	}
	if (cpr < 16 || cpr > 65536 || cpr % 2) {
		link_reply_error(st->link, m->req_id, MSG_ERR_BAD_REQUEST,
				 "columns_per_rev %u: must be even, 16..65536", q->columns_per_rev);
		return;
	}
	if (st->sm.state == ST_IDLE || st->sm.state == ST_DONE) {
		st->scan_range_deg = range;
		st->scan_columns_per_rev = cpr;
	}
	rc = stationd_event(st, ST_EV_SCAN_REQUEST, 0, NULL, &why);
	if (rc < 0) {
		reply_errno(st, m, rc, why);
		return;
	}
	if (st->sm.state == ST_FAULT) {
		link_reply_error(st->link, m->req_id, MSG_ERR_FAULT, "%s", st->sm.fault_text);
		return;
	}
	r.req_id = m->req_id;
	r.u.scan_accepted.scan_id = "";	/* assigned when stored: EV_SCAN_DONE */
	r.u.scan_accepted.confirm = st->sm.state == ST_ARMED;
	stationd_send(st, &r);
}

static void serve_scan_list(struct station *st, const struct msg *m)
{
	struct msg r = MSG_INIT(SCAN_LIST_REPLY);
	struct store_entry *e = NULL;
	struct errbuf eb = { { 0 } };
	char ids[4096] = "";
	size_t n = 0, used = 0;
	uint32_t start = m->u.scan_list.start, max = m->u.scan_list.max, count = 0;
	int rc;

	if (max > MSG_LIST_MAX) {
		link_reply_error(st->link, m->req_id, MSG_ERR_BAD_REQUEST, "max %u above %d", max,
				 MSG_LIST_MAX);
		return;
	}
	rc = store_list(st->store, &e, &n, &eb);
	if (rc < 0) {
		reply_errno(st, m, rc, eb.msg);
		return;
	}
	/* Newest first: the store lists in increasing id order. */
	for (size_t i = start; i < n && count < max; i++) {
		const char *id = e[n - 1 - i].id;
		size_t len = strlen(id) + (count ? 1 : 0);

		if (used + len >= sizeof(ids))
			break;
		used += snprintf(ids + used, sizeof(ids) - used, "%s%s", count ? "\n" : "", id);
		count++;
	}
	free(e);
	r.req_id = m->req_id;
	r.u.scan_list_reply.total = (uint32_t)n;
	r.u.scan_list_reply.start = start;
	r.u.scan_list_reply.count = count;
	r.u.scan_list_reply.ids = ids;
	stationd_send(st, &r);
}

static void serve_scan_meta(struct station *st, const struct msg *m)
{
	struct msg r = MSG_INIT(SCAN_META_REPLY);
	struct scan_meta meta;
	struct errbuf eb = { { 0 } };
	char *json = NULL;
	int rc;

	rc = store_get_meta(st->store, m->u.scan_meta.scan_id, &meta, &eb);
	if (rc == 0)
		rc = scanmeta_to_json(&meta, &json);
	if (rc < 0) {
		reply_errno(st, m, rc, eb.msg);
		return;
	}
	r.req_id = m->req_id;
	r.u.scan_meta_reply.scan_id = meta.id;
	r.u.scan_meta_reply.texture_bytes = meta.texture_bytes;
	r.u.scan_meta_reply.texture_sha256 = meta.texture_sha256;
	r.u.scan_meta_reply.json = json;
	stationd_send(st, &r);
	free(json);
}

static void serve_scan_delete(struct station *st, const struct msg *m)
{
	struct errbuf eb = { { 0 } };
	int rc = store_delete(st->store, m->u.scan_delete.scan_id, &eb);

	if (rc < 0)
		reply_errno(st, m, rc, eb.msg);
	else
		link_reply_ok(st->link, m->req_id);
}

static void serve_scan_read(struct station *st, const struct msg *m)
{
	struct errbuf eb = { { 0 } };
	char path[READER_PATH_MAX];
	int rc;

	if (m->u.scan_read.file == MSG_FILE_TEXTURE)
		rc = store_texture_path(st->store, m->u.scan_read.scan_id, path, sizeof(path), &eb);
	else if (m->u.scan_read.file == MSG_FILE_META)
		rc = store_meta_path(st->store, m->u.scan_read.scan_id, path, sizeof(path), &eb);
	else
		rc = errbuf_set(&eb, -EINVAL, "file %u: 0 (texture) or 1 (metadata)",
				m->u.scan_read.file);
	if (rc < 0) {
		reply_errno(st, m, rc, eb.msg);
		return;
	}
	/* The file is read by the worker: a large read must not hold up the
	 * main loop (stall check, e-stop, LEDs) during a scan. */
	if (reader_queue(st, m, path) == -ENOTCONN)
		transfer_serve_read(st->link, m, path);	/* no worker */
}

void serve_calib_reply(struct station *st, uint32_t req_id, const char *kind, int rc,
		       const char *text)
{
	struct msg r = MSG_INIT(CALIB_RESULT);
	struct msg q = { .req_id = req_id };

	if (rc < 0) {
		reply_errno(st, &q, rc, text);
		return;
	}
	r.req_id = req_id;
	r.u.calib_result.kind = kind;
	r.u.calib_result.done = 1;
	r.u.calib_result.json = text;
	stationd_send(st, &r);
}

/* Answered when the calibration ends (calib_finish), or now if refused. */
static void serve_calib(struct station *st, const struct msg *m)
{
	struct errbuf eb = { { 0 } };
	int rc = calibrate_request(st, m->req_id, m->u.calib_step.kind, m->u.calib_step.params,
				   &eb);

	if (rc < 0)
		reply_errno(st, m, rc, eb.msg);
}

int station_config_live(struct station *st, const char *key, struct errbuf *eb)
{
	int rc;

	if (strcmp(key, "log.level") == 0 && log_level_parse(st->cfg.log.level) >= 0) {
		log_set_level((enum log_level)log_level_parse(st->cfg.log.level));
	} else if (strcmp(key, "motor.debounce_ms") == 0) {
		/* as stationd_open sets them; the next edge uses the new hold */
		st->home_db.hold_ns = (int64_t)st->cfg.motor.debounce_ms * 1000000;
		st->button_db.hold_ns = (int64_t)st->cfg.motor.debounce_ms * 1000000 + 10000000;
	} else if (strcmp(key, "camera.exposure_us") == 0) {
		rc = capture_set_exposure_us(st->cam, (uint32_t)st->cfg.camera.exposure_us, eb);
		if (rc < 0)
			return rc;
		capture_get_info(st->cam, &st->cam_info);
		log_info("camera: exposure %s %u us", st->cam_info.exposure_set ? "now" :
			 "not adjustable; configured", st->cam_info.exposure_set ?
			 st->cam_info.exposure_us : (unsigned)st->cfg.camera.exposure_us);
	}
	/* The other live keys are read where they are used (scan start,
	 * scan metadata, arm angle). */
	return 0;
}

/* CONFIG_GET of MSG_CONFIG_KEY_RESTART: the keys a host's change of which
 * applies at restart, with their running values. */
static void serve_config_restart(struct station *st, const struct msg *m, char *value)
{
	struct msg r = MSG_INIT(CONFIG_VALUE);

	if (config_restart_dump(&st->cfg, value, SERVE_CONFIG_MAX) < 0) {
		link_reply_error(st->link, m->req_id, MSG_ERR_INTERNAL, "restart keys: too long");
		return;
	}
	r.req_id = m->req_id;
	r.u.config_value.key = MSG_CONFIG_KEY_RESTART;
	r.u.config_value.value = value;
	r.u.config_value.station_only = "";
	stationd_send(st, &r);
}

static void serve_config(struct station *st, const struct msg *m, bool set)
{
	struct msg r = MSG_INIT(CONFIG_VALUE);
	struct errbuf eb = { { 0 } };
	char *value = malloc(SERVE_CONFIG_MAX);
	const char *key = set ? m->u.config_set.key : m->u.config_get.key;
	char only[1024] = "";
	struct station_config view;
	int rc;

	if (!value) {
		link_reply_error(st->link, m->req_id, MSG_ERR_INTERNAL, "out of memory");
		return;
	}
	if (!set && strcmp(key, MSG_CONFIG_KEY_RESTART) == 0) {
		serve_config_restart(st, m, value);
		goto out;
	}
	if (set) {
		if ((st->sm.state != ST_IDLE && st->sm.state != ST_FAULT) || st->cal.running) {
			link_reply_error(st->link, m->req_id, MSG_ERR_BUSY,
					 "configuration changes only while idle (now %s%s)",
					 st_state_name(st->sm.state), st->cal.running ?
					 ", a calibration stopping" : "");
			goto out;
		}
		struct station_config next = st->cfg_next, run = st->cfg;
		bool live = config_live(key);

		rc = config_set_remote(&next, key, m->u.config_set.value, &eb);
		if (rc == -EACCES) {
			/* Refused outright, not on the operator's button: the
			 * button says someone is there, not that they saw the
			 * value; these keys are edited in station.conf. */
			log_warn("config: the host's %s = '%s' refused (station-only)", key,
				 m->u.config_set.value);
			link_reply_error(st->link, m->req_id, MSG_ERR_DENIED, "%s; edit %s at "
					 "the station and restart scanstationd", eb.msg,
					 st->config_path);
			goto out;
		}
		/* A live value must also fit the configuration in force. */
		if (rc == 0 && live)
			rc = config_set(&run, key, m->u.config_set.value, &eb);
		if (rc < 0) {
			link_reply_error(st->link, m->req_id,
					 rc == -ENOENT ? MSG_ERR_NOT_FOUND : MSG_ERR_BAD_REQUEST,
					 "%s", eb.msg);
			goto out;
		}
		/* Persist first: a value that cannot be saved is not applied. */
		config_get(&next, key, value, SERVE_CONFIG_MAX);
		rc = config_save_key(st->config_path, key, value, &eb);
		if (rc < 0) {
			link_reply_error(st->link, m->req_id, rc == -EINVAL ? MSG_ERR_BAD_REQUEST :
					 MSG_ERR_IO, "%s", eb.msg);
			goto out;
		}
		st->cfg_next = next;
		if (live) {
			calib_lock(st);
			st->cfg = run;
			calib_unlock(st);
			rc = station_config_live(st, key, &eb);
			if (rc < 0) {
				log_error("config: %s = '%s' saved, not in force: %s", key,
					  m->u.config_set.value, eb.msg);
				link_reply_error(st->link, m->req_id, MSG_ERR_IO, "%s = '%s' is saved "
						 "but not in force: %s", key, m->u.config_set.value,
						 eb.msg);
				goto out;
			}
		}
		/* Station-only keys never come this way: the others are live
		 * or in force from the next start. */
		log_info("config: %s set to '%s' by the host%s", key, m->u.config_set.value,
			 live ? "" : " (applies at restart)");
	}
	calib_lock(st);		/* a calibration may be storing new figures */
	config_view(&view, &st->cfg, &st->cfg_next);
	calib_unlock(st);
	if (!key[0])
		rc = config_dump(&view, value, SERVE_CONFIG_MAX) < 0 ? -ENOSPC : 0;
	else
		rc = config_get(&view, key, value, SERVE_CONFIG_MAX);
	if (rc < 0) {
		link_reply_error(st->link, m->req_id, rc == -ENOENT ? MSG_ERR_NOT_FOUND :
				 MSG_ERR_INTERNAL, "unknown configuration key '%s'", key);
		goto out;
	}
	if (!key[0])
		config_station_only_list(only, sizeof(only));
	else if (config_station_only(key))
		snprintf(only, sizeof(only), "%s", key);
	r.req_id = m->req_id;
	r.u.config_value.key = key;
	r.u.config_value.value = value;
	r.u.config_value.station_only = only;
	stationd_send(st, &r);
out:
	free(value);
}

static void serve_fault_reset(struct station *st, const struct msg *m)
{
	const char *why = NULL;
	int rc = stationd_event(st, ST_EV_RESET, 0, NULL, &why);

	if (rc < 0)
		reply_errno(st, m, rc, why);
	else
		link_reply_ok(st->link, m->req_id);
}

/* The host asks to be forgotten: its key, as its session's Noise KK proved
 * it, leaves the allow-list (saved before the reply). */
static void serve_unpair(struct station *st, const struct msg *m)
{
	struct errbuf eb = { "" };
	struct link_peer p;
	char name[KEYLIST_NAME_MAX + 1];
	int i, rc;

	if (link_get_peer(st->link, &p) < 0 || !p.paired ||
	    (i = keylist_find_key(&st->allow, p.static_key)) < 0) {
		link_reply_error(st->link, m->req_id, MSG_ERR_NOT_FOUND, "this host is not paired");
		return;
	}
	snprintf(name, sizeof(name), "%s", st->allow.e[i].name);
	keylist_remove(&st->allow, i);
	if ((rc = keylist_save(st->allow_path, &st->allow, &eb)) < 0) {
		keylist_add(&st->allow, p.static_key, name);
		reply_errno(st, m, rc, eb.msg);
		return;
	}
	link_set_trusted(st->link, &st->allow);
	log_info("pairing: host %s unpaired itself (%zu paired host%s left)", name, st->allow.n,
		 st->allow.n == 1 ? "" : "s");
	link_reply_ok(st->link, m->req_id);
}

static void serve_ping(struct station *st, const struct msg *m)
{
	struct msg r = MSG_INIT(PONG);

	r.req_id = m->req_id;
	r.u.pong.nonce = m->u.ping.nonce;
	r.u.pong.pad = m->u.ping.pad;
	stationd_send(st, &r);
}

void serve_request(struct station *st, const struct msg *m)
{
	char desc[160];

	msg_describe(m, desc, sizeof(desc));
	log_debug("host: %s", desc);
	switch (m->type) {
	case MSG_PING: serve_ping(st, m); break;
	case MSG_INFO_GET: serve_info(st, m); break;
	case MSG_STATUS_GET: serve_status(st, m); break;
	case MSG_HOME: serve_home(st, m); break;
	case MSG_SCAN_START: serve_scan_start(st, m); break;
	case MSG_SCAN_ABORT: {
		const char *why = NULL;
		int rc = stationd_event(st, ST_EV_ABORT, 0, NULL, &why);

		if (rc < 0)
			reply_errno(st, m, rc, why);
		else
			link_reply_ok(st->link, m->req_id);
		break;
	}
	case MSG_SCAN_LIST: serve_scan_list(st, m); break;
	case MSG_SCAN_META: serve_scan_meta(st, m); break;
	case MSG_SCAN_DELETE: serve_scan_delete(st, m); break;
	case MSG_SCAN_READ: serve_scan_read(st, m); break;
	case MSG_CALIB_STEP: serve_calib(st, m); break;
	case MSG_CONFIG_GET: serve_config(st, m, false); break;
	case MSG_CONFIG_SET: serve_config(st, m, true); break;
	case MSG_FAULT_RESET: serve_fault_reset(st, m); break;
	case MSG_UNPAIR: serve_unpair(st, m); break;
	default:
		if (m->req_id && msg_type_class(m->type) == MSG_CLASS_REQ)
			link_reply_error(st->link, m->req_id, MSG_ERR_UNSUPPORTED,
					 "%s is not handled by the station", msg_type_name(m->type));
		else if (m->req_id)
			link_reply_error(st->link, m->req_id, MSG_ERR_UNSUPPORTED,
					 "message type 0x%02x is not a request", m->type);
		break;
	}
}
