/* usb_transport.h - the host's transport to a station over USB bulk (libusb async API), for the link (common/transport.h).
 *
 * The station is a vendor interface (common/usb_iface.h) with one bulk IN and
 * one bulk OUT endpoint. Several IN transfers stay submitted at all times and
 * several OUT transfers may be in flight; libusb's events are handled from
 * the transport's own read/write calls (the link's I/O thread), so there is
 * no extra thread.
 *
 * Unplug: a transfer that ends with LIBUSB_TRANSFER_NO_DEVICE (or a submit
 * that fails with LIBUSB_ERROR_NO_DEVICE) logs "station unplugged (bus B
 * address A, serial S)" once, and read/write return -ENODEV (device gone,
 * not -EPIPE's end of stream) from then on, as transport.h asks. reopen() then looks the station up again (same serial if
 * one was known or given, else same VID/PID) and returns -ENOENT while it is
 * absent; the link retries with back-off and resumes the transfer.
 * usb_transport_unplugged() tells the two cases (device gone vs. other I/O
 * error) apart for messages at the edge.
 */
#ifndef HOST_USB_TRANSPORT_H
#define HOST_USB_TRANSPORT_H

#include <stdint.h>

#include "common/errbuf.h"
#include "common/version.h"	/* STATION_USB_VID / STATION_USB_PID, the defaults */
#include "common/transport.h"

struct usb_transport_opts {
	uint16_t vid, pid;	/* 0: STATION_USB_VID / STATION_USB_PID */
	const char *serial;	/* NULL: any station; else only this serial */
	int busnum, devnum;	/* 0: any; else only this bus/address (first open only) */
	int xfer_bytes;		/* bytes per bulk transfer; 0: 64 KiB */
	int in_flight;		/* transfers per direction; 0: 4 */
};

/* Finds and opens a station, claims its vendor interface and submits the IN
 * transfers. Returns a transport (free with transport_close) or NULL + errno:
 * ENOENT no matching station, EACCES no permission (eb says to check the udev
 * rule), EBUSY interface claimed by another program, EIO otherwise; eb says
 * which device and what failed. */
struct transport *usb_transport_open(const struct usb_transport_opts *opts, struct errbuf *eb);

/* 1 if t is a USB transport whose station was unplugged since the last
 * (re)open, else 0. */
int usb_transport_unplugged(struct transport *t);

#endif
