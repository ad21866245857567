/* station_worker.h - scanfit-gtk's station jobs (list, scan, download) run
 * in a worker thread, so that the window never waits on the link.
 *
 * The worker thread owns every link it opens; the main loop only starts a
 * job, asks to cancel it and receives its events. Events are delivered on
 * the GLib main context (g_idle_add), in the order the worker posted them;
 * the last event of every job is STATION_EV_DONE.
 */
#ifndef HOST_GUI_STATION_WORKER_H
#define HOST_GUI_STATION_WORKER_H

#include <stdbool.h>
#include <stdint.h>

#define STATION_WORKER_PORTS_MAX 16
#define STATION_WORKER_PATH_MAX  4096
/* a file in the scan folder: the folder, '/', the scan id and ".json" */
#define STATION_WORKER_FILE_MAX  (STATION_WORKER_PATH_MAX + 64)

enum station_job_kind {
	STATION_JOB_LIST,	/* every USB station and every named serial port, with status */
	STATION_JOB_SCAN,	/* start a scan, follow it, then download it */
	STATION_JOB_DOWNLOAD,	/* download a stored scan (the newest when no id) */
};

/* Where one station is: a serial port, or a USB device by bus and address. */
struct station_where {
	char port[STATION_WORKER_PATH_MAX];	/* "" for USB */
	int busnum, devnum;
};

struct station_job {
	enum station_job_kind kind;
	/* LIST: the serial ports to ask (USB is always looked at) */
	const char *ports[STATION_WORKER_PORTS_MAX];
	int nports;
	/* SCAN, DOWNLOAD: the station, and where the scan is written */
	struct station_where where;
	char scan_dir[STATION_WORKER_PATH_MAX];
	char scan_id[48];		/* DOWNLOAD: "" = the newest */
	int range_deg;			/* SCAN: 360 or 180 */
};

enum station_event_kind {
	STATION_EV_FOUND,	/* LIST: one station (where; name: "serial PATH" or
				 * "usb BUS:DEV SERIAL"; text: its status line) */
	STATION_EV_STATUS,	/* the station's state changed or a note (text) */
	STATION_EV_WAITING,	/* the station waits for the operator's button (seconds) */
	STATION_EV_PROGRESS,	/* op ("scan", "stitch", "download"...), done of total */
	STATION_EV_SCANNED,	/* SCAN: the station stored scan_id */
	STATION_EV_DOWNLOADED,	/* path and meta hold the verified texture and its metadata */
	STATION_EV_DONE,	/* the job ended: rc 0, -ECANCELED or an error (text) */
};

struct station_event {
	enum station_event_kind kind;
	struct station_where where;		/* FOUND */
	bool found_ok;				/* FOUND: it answered */
	char text[512];
	char name[STATION_WORKER_PATH_MAX + 16];	/* FOUND */
	char op[16];				/* PROGRESS */
	uint64_t done, total;			/* PROGRESS */
	int seconds;				/* WAITING: the time left to press */
	char scan_id[48];			/* SCANNED, DOWNLOADED */
	char path[STATION_WORKER_FILE_MAX];	/* DOWNLOADED: the texture (PPM) */
	char meta[STATION_WORKER_FILE_MAX];	/* DOWNLOADED: its scan metadata JSON */
	int rc;					/* DONE */
};

/* Called on the main loop for each event; ev is valid during the call. */
typedef void (*station_event_fn)(const struct station_event *ev, void *ctx);

struct station_worker;

/* A worker that delivers its events to fn(ctx). NULL on out of memory. */
struct station_worker *station_worker_new(station_event_fn fn, void *ctx);
/* Starts job (copied; the port strings must stay valid until its DONE).
 * -EBUSY while another job runs. */
int station_worker_start(struct station_worker *w, const struct station_job *job);
/* Asks the running job to stop: a scan is aborted at the station, a
 * download stops at its next chunk (the verified part is kept for resume,
 * the texture is not written). Its DONE event then has rc -ECANCELED. */
void station_worker_cancel(struct station_worker *w);
bool station_worker_busy(const struct station_worker *w);
/* Cancels, waits for the thread and frees. Events still queued are not
 * delivered; call only when the main loop has stopped. NULL is fine. */
void station_worker_free(struct station_worker *w);

#endif
