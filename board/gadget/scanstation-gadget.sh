#!/bin/sh
# scanstation-gadget.sh - sets up (start) or removes (stop) the station's USB
# gadget through configfs: one configuration with either a FunctionFS vendor
# interface (the bulk link, mounted at /dev/usb-ffs/scanstation; chosen when
# station.conf's [link] device is "ffs:...") or an ACM serial function
# (/dev/ttyGS0, the tty link). The vendor/product ids are those of
# common/version.h (STATION_USB_VID/PID).
#
# usage: scanstation-gadget.sh start|stop|bind  (SCANSTATION_CONF: config path)
# Needs: root, the libcomposite module and a UDC (dwc2 on the Pi 4/5 with
# dtoverlay=dwc2 in config.txt; musb on the BeagleBone).
set -eu

VID=0x1209
PID=0x5c4e
NAME=scanstation
G=/sys/kernel/config/usb_gadget/$NAME
FFS=/dev/usb-ffs/$NAME
CONF=${SCANSTATION_CONF:-/etc/scanstation/station.conf}
SERIAL=$(cat /proc/device-tree/serial-number 2>/dev/null | tr -d '\0' || true)
[ -n "$SERIAL" ] || SERIAL=$(cat /etc/machine-id 2>/dev/null | cut -c1-16 || echo 0)

start() {
	modprobe libcomposite
	mountpoint -q /sys/kernel/config || mount -t configfs none /sys/kernel/config
	if [ -d "$G" ]; then
		echo "scanstation-gadget: $G already exists" >&2
		return 0
	fi
	mkdir -p "$G"
	echo $VID > "$G/idVendor"
	echo $PID > "$G/idProduct"
	echo 0x0100 > "$G/bcdDevice"
	echo 0x0200 > "$G/bcdUSB"
	# Composite device with interface association (ACM needs IAD).
	echo 0xEF > "$G/bDeviceClass"
	echo 0x02 > "$G/bDeviceSubClass"
	echo 0x01 > "$G/bDeviceProtocol"
	mkdir -p "$G/strings/0x409"
	echo "$SERIAL" > "$G/strings/0x409/serialnumber"
	echo "scanstation" > "$G/strings/0x409/manufacturer"
	echo "Scanner station" > "$G/strings/0x409/product"
	mkdir -p "$G/configs/c.1/strings/0x409"
	echo "link" > "$G/configs/c.1/strings/0x409/configuration"
	echo 250 > "$G/configs/c.1/MaxPower"

	if grep -Eq '^[[:space:]]*device[[:space:]]*=[[:space:]]*ffs:' "$CONF" 2>/dev/null; then
		# FunctionFS vendor interface: the daemon writes its descriptors
		# to ep0; a UDC can only be bound after that, so the daemon (or
		# "scanstation-gadget.sh bind") binds it.
		mkdir -p "$G/functions/ffs.$NAME"
		ln -s "$G/functions/ffs.$NAME" "$G/configs/c.1/"
		mkdir -p "$FFS"
		# the endpoint files belong to the daemon's user when it exists
		opts=""
		if uid=$(id -u scanstation 2>/dev/null); then
			opts="-o uid=$uid,gid=$(id -g scanstation)"
		fi
		mountpoint -q "$FFS" || mount -t functionfs $opts "$NAME" "$FFS"
	else
		# Serial function: /dev/ttyGS0, usable as soon as the UDC is bound.
		mkdir -p "$G/functions/acm.usb0"
		ln -s "$G/functions/acm.usb0" "$G/configs/c.1/"
		bind_udc
	fi
}

bind_udc() {
	[ -d "$G" ] || { echo "scanstation-gadget: $G not set up" >&2; return 1; }
	[ -n "$(cat "$G/UDC" 2>/dev/null)" ] && return 0	# already bound
	udc=$(ls /sys/class/udc | head -n1)
	[ -n "$udc" ] || { echo "scanstation-gadget: no USB device controller" >&2; return 1; }
	echo "$udc" > "$G/UDC"
}

stop() {
	[ -d "$G" ] || return 0
	echo "" > "$G/UDC" 2>/dev/null || true
	rm -f "$G/configs/c.1/ffs.$NAME" "$G/configs/c.1/acm.usb0"
	rmdir "$G/configs/c.1/strings/0x409" "$G/configs/c.1" 2>/dev/null || true
	rmdir "$G/functions/ffs.$NAME" "$G/functions/acm.usb0" 2>/dev/null || true
	mountpoint -q "$FFS" && umount "$FFS"
	rmdir "$G/strings/0x409" "$G" 2>/dev/null || true
}

case "${1:-}" in
start) start ;;
stop) stop ;;
bind) bind_udc ;;
*) echo "usage: $0 start|stop|bind" >&2; exit 2 ;;
esac
