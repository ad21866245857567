/* usb_discover.h - finds stations on USB by VID/PID and lists them with bus, address and serial. */
#ifndef HOST_USB_DISCOVER_H
#define HOST_USB_DISCOVER_H

#include <stddef.h>
#include <stdint.h>

#include "common/errbuf.h"
#include "common/version.h"	/* STATION_USB_VID / STATION_USB_PID, the defaults */

struct usb_station_info {
	int busnum, devnum;		/* bus number and device address */
	uint16_t vid, pid;
	int has_iface;			/* 1 if the station vendor interface is present */
	int opened;			/* 1 if it could be opened (strings read) */
	char serial[64];		/* "" if unknown (no permission, no string) */
	char product[64];
};

/* Lists every device with vid:pid (0, 0: STATION_USB_VID/PID) into a newly
 * allocated array *out (free with free(); NULL if none) and its length *n.
 * Devices that cannot be opened are still listed (opened = 0). Returns 0 or
 * a negative errno (eb says what failed). Uses its own libusb context; safe
 * to call from any thread. */
int usb_discover_list(uint16_t vid, uint16_t pid, struct usb_station_info **out, size_t *n, struct errbuf *eb);

/* Formats one entry as "bus 001 address 002  1209:5c4e  serial EMU0001  scanstation"
 * into buf (always NUL-terminated). Returns buf. */
const char *usb_discover_format(const struct usb_station_info *s, char *buf, size_t len);

#endif
