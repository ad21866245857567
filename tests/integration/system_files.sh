#!/usr/bin/env bash
# system_files.sh - runs the station's system files instead of trusting them:
# the USB VID/PID agree across common/version.h, the gadget script and the
# udev rule; systemd-analyze verify on the units; systemd-sysusers and
# systemd-tmpfiles on the user and directory files; udevadm test on the udev
# rules against umockdev-emulated devices; the gadget script against a fake
# configfs tree; and the .deb packages (make deb) installed, run, removed and
# purged in a scratch root.
#
# The scratch root is an overlay of / with a tmpfs upper layer, in a private
# mount namespace (unshare -m), entered with chroot: whatever the files or
# the packages' maintainer scripts write lands in the upper layer, which is
# thrown away, and is listed to show what an installation leaves behind.
set -u
B=$(cd "${BUILDDIR:-build}" && pwd)
SRC=$(cd "$(dirname "$0")/../.." && pwd)
DEB_DIR=${DEB_DIR:-$SRC/build/deb}	# make deb's, also for the sanitizer run

pass() { echo "PASS: $*"; }
fail() { echo "FAIL: $*"; }
skip() { echo "SKIP: $*"; }
hexnorm() { printf '%04x' "$(( $1 ))"; }

if [ "${SYSTEM_FILES_INNER:-}" != 1 ]; then
	# --- outside the namespace: the checks that need no root -------------
	vid=$(sed -n 's/^#define STATION_USB_VID *\(0x[0-9A-Fa-f]*\).*/\1/p' "$SRC/common/version.h")
	pid=$(sed -n 's/^#define STATION_USB_PID *\(0x[0-9A-Fa-f]*\).*/\1/p' "$SRC/common/version.h")
	gvid=$(sed -n 's/^VID=\(0x[0-9A-Fa-f]*\)$/\1/p' "$SRC/board/gadget/scanstation-gadget.sh")
	gpid=$(sed -n 's/^PID=\(0x[0-9A-Fa-f]*\)$/\1/p' "$SRC/board/gadget/scanstation-gadget.sh")
	if [ -z "$vid" ] || [ -z "$pid" ] || [ -z "$gvid" ] || [ -z "$gpid" ]; then
		fail "USB identity: not found (version.h '$vid:$pid', gadget script '$gvid:$gpid')"
	else
		want="$(hexnorm "$vid"):$(hexnorm "$pid")"
		bad=""
		[ "$(hexnorm "$gvid"):$(hexnorm "$gpid")" = "$want" ] || bad="$bad gadget=$gvid:$gpid"
		# every rule line naming a vendor names this vendor and product
		n=0
		while read -r line; do
			n=$((n + 1))
			rv=$(sed -n 's/.*ATTRS\{0,1\}{idVendor}=="\([^"]*\)".*/\1/p' <<<"$line")
			rp=$(sed -n 's/.*ATTRS\{0,1\}{idProduct}=="\([^"]*\)".*/\1/p' <<<"$line")
			[ "$rv:$rp" = "$want" ] || bad="$bad udev-line-$n=$rv:$rp"
		done < <(grep -v '^#' "$SRC/board/udev/70-scanstation.rules" | grep idVendor)
		[ "$n" -ge 2 ] || bad="$bad udev-rule-has-$n-matching-lines"
		if [ -z "$bad" ]; then
			pass "USB identity $want agrees: common/version.h, scanstation-gadget.sh, $n lines of 70-scanstation.rules"
		else
			fail "USB identity: version.h says $want, but$bad"
		fi
	fi
	# --- the rest runs as root in a private mount namespace ---------------
	if [ "$(id -u)" != 0 ]; then
		skip "install-station, systemd-analyze verify, sysusers, tmpfiles, 4 udevadm tests, 6 gadget and the package checks: need root (mount namespace, overlay, chroot)"
		exit 0
	fi
	if ! unshare -m true 2>/dev/null; then
		skip "systemd, udev, gadget and package checks: unshare -m is not permitted here"
		exit 0
	fi
	for t in systemd-analyze systemd-sysusers systemd-tmpfiles udevadm umockdev-run dpkg; do
		command -v $t >/dev/null || { fail "$t not installed (make deps installs it)"; exit 1; }
	done
	[ -x "$B/scanstationd" ] || { fail "$B/scanstationd not built (a fault of this tree, not a skip)"; exit 1; }
	SYSTEM_FILES_INNER=1 BUILDDIR=$B DEB_DIR=$DEB_DIR exec unshare -m --propagation private "$0"
fi

# --- inside the namespace ------------------------------------------------
T=$(mktemp -d)
trap 'cd /; umount -R "$T/root" 2>/dev/null; umount "$T/up" 2>/dev/null; rm -rf "$T"' EXIT
R=$T/root

# scratch_root: a fresh overlay of / at $R (upper layer $T/up/u)
scratch_root() {
	umount -R "$R" 2>/dev/null
	umount "$T/up" 2>/dev/null
	mkdir -p "$T/up" "$R"
	mount -t tmpfs scratch "$T/up" && mkdir "$T/up/u" "$T/up/w" &&
		mount -t overlay scratch -o "lowerdir=/,upperdir=$T/up/u,workdir=$T/up/w" "$R" || return 1
	mount -t proc proc "$R/proc" || return 1
	# /dev and /run of the root file system are empty directories here: a
	# few real nodes are bound in; what udev writes stays in the overlay
	for d in null zero urandom random; do
		touch "$R/dev/$d" && mount --bind "/dev/$d" "$R/dev/$d" || return 1
	done
	mkdir -p "$R/dev/pts" && ln -sf pts/ptmx "$R/dev/ptmx" &&	# umockdev's emulated ttys
		mount -t devpts -o newinstance,ptmxmode=0666 devpts "$R/dev/pts" || return 1
	echo 0123456789abcdef0123456789abcdef > "$R/etc/machine-id"
}
inroot() { chroot "$R" "$@"; }

if ! scratch_root; then
	skip "systemd, udev, gadget and package checks: cannot make an overlay scratch root here"
	exit 0
fi

# ---- systemd units, system user, directories -----------------------------
# the tree's files, by the Makefile's own installation (board/install.mk)
out=$(make --no-print-directory -s -C "$SRC" BUILDDIR="$B" SAN="${SAN:-0}" DESTDIR="$R" install-station 2>&1) \
	&& pass "make install-station DESTDIR=<scratch root>" \
	|| { fail "make install-station DESTDIR=<scratch root>: $(tail -3 <<<"$out" | tr '\n' ' ')"; exit 1; }
units=$(cd "$SRC/board/systemd" && ls *.service | tr '\n' ' ')
out=$(inroot systemd-analyze verify $(for u in $units; do echo /etc/systemd/system/$u; done) 2>&1); rc=$?
if [ $rc -eq 0 ] && [ -z "$out" ]; then
	pass "systemd-analyze verify: $units: no error, no warning"
else
	fail "systemd-analyze verify $units (rc $rc): $(tr '\n' ' ' <<<"$out" | cut -c1-500)"
fi
# what the unit asks of the system exists once the sysusers file ran
unit_user=$(sed -n 's/^User=//p' "$SRC/board/systemd/scanstationd.service")
unit_groups=$(sed -n 's/^SupplementaryGroups=//p' "$SRC/board/systemd/scanstationd.service")
out=$(inroot systemd-sysusers scanstation.conf 2>&1); rc=$?
if [ $rc -ne 0 ]; then
	fail "systemd-sysusers scanstation.conf (rc $rc): $out"
elif ! inroot getent passwd "$unit_user" >/dev/null; then
	fail "systemd-sysusers: no user '$unit_user' (scanstationd.service User=)"
else
	missing=""
	for g in $unit_groups; do
		inroot id -nG "$unit_user" | tr ' ' '\n' | grep -qx "$g" || missing="$missing $g"
	done
	shell=$(inroot getent passwd "$unit_user" | cut -d: -f7)
	uid=$(inroot id -u "$unit_user")
	if [ -z "$missing" ] && [ "$uid" -lt 1000 ] && [ "$shell" = /usr/sbin/nologin ]; then
		pass "systemd-sysusers: system user $unit_user (uid $uid, $shell) in the unit's groups: $unit_groups"
	else
		fail "systemd-sysusers: user $unit_user uid $uid shell $shell, not in:$missing"
	fi
fi
out=$(inroot systemd-tmpfiles --create scanstation.conf 2>&1); rc=$?
own=$(inroot stat -c '%U:%G' /etc/scanstation /etc/scanstation/station.conf | tr '\n' ' ')
if [ $rc -eq 0 ] && [ "$own" = "$unit_user:$unit_user $unit_user:$unit_user " ]; then
	pass "systemd-tmpfiles: /etc/scanstation and station.conf belong to $unit_user (CONFIG_SET saves there)"
else
	fail "systemd-tmpfiles (rc $rc): owners '$own' $out"
fi

# ---- udev rules against emulated devices ---------------------------------
# (umockdev needs the real /sys under its emulated one)
mount --rbind /sys "$R/sys"
# (the host's rule comes with scanfit: make install; the station's is there)
install -m 644 "$SRC/board/udev/70-scanstation.rules" "$R/etc/udev/rules.d/"
cat > "$R/tmp/devices.umockdev" <<'EOF'
P: /devices/pci0000:00/0000:00:14.0/usb1/1-1
N: bus/usb/001/002
E: DEVNAME=/dev/bus/usb/001/002
E: DEVTYPE=usb_device
E: SUBSYSTEM=usb
E: MAJOR=189
E: MINOR=1
A: idVendor=1209
A: idProduct=5c4e
A: busnum=1
A: devnum=2
A: dev=189:1

P: /devices/pci0000:00/0000:00:14.0/usb1/1-1/1-1:1.0
E: DEVTYPE=usb_interface
E: SUBSYSTEM=usb
A: bInterfaceClass=02

P: /devices/pci0000:00/0000:00:14.0/usb1/1-1/1-1:1.0/tty/ttyACM0
N: ttyACM0
E: DEVNAME=/dev/ttyACM0
E: SUBSYSTEM=tty
E: MAJOR=166
E: MINOR=0
A: dev=166:0

P: /devices/pci0000:00/0000:00:14.0/usb1/1-2
N: bus/usb/001/003
E: DEVNAME=/dev/bus/usb/001/003
E: DEVTYPE=usb_device
E: SUBSYSTEM=usb
E: MAJOR=189
E: MINOR=2
A: idVendor=1209
A: idProduct=0001
A: busnum=1
A: devnum=3
A: dev=189:2

P: /devices/platform/soc/fe200000.gpio/gpiochip0
N: gpiochip0
E: DEVNAME=/dev/gpiochip0
E: SUBSYSTEM=gpio
E: MAJOR=254
E: MINOR=0
A: dev=254:0
EOF
# udev_test SYSPATH: the rule actions udevadm test applies (our files only)
udev_test() {
	inroot umockdev-run -d /tmp/devices.umockdev -- udevadm test --action=add "/sys$1" 2>&1 |
		grep -E '^[^ :]+: /etc/udev/rules.d/[0-9]+-scanstation[^:]*:[0-9]+ |^(TAGS|DEVLINKS)='
}
plugdev=$(getent group plugdev | cut -d: -f3)
gpio=$(inroot getent group gpio | cut -d: -f3)
u=$(udev_test /devices/pci0000:00/0000:00:14.0/usb1/1-1)
if grep -q "70-scanstation.rules:[0-9]* GROUP $plugdev\$" <<<"$u" && grep -q "70-scanstation.rules:[0-9]* MODE 0660\$" <<<"$u" \
	&& grep -q '^TAGS=.*:uaccess:' <<<"$u"; then
	pass "udevadm test, USB device 1209:5c4e: group plugdev ($plugdev), mode 0660, tag uaccess"
else
	fail "udevadm test, USB device 1209:5c4e: $(tr '\n' ' ' <<<"$u")"
fi
u=$(udev_test /devices/pci0000:00/0000:00:14.0/usb1/1-1/1-1:1.0/tty/ttyACM0)
if grep -q "70-scanstation.rules:[0-9]* LINK 'scanstation'" <<<"$u" && grep -q "GROUP $plugdev\$" <<<"$u" \
	&& grep -q "MODE 0660\$" <<<"$u"; then
	pass "udevadm test, its ttyACM0: symlink /dev/scanstation, group plugdev, mode 0660"
else
	fail "udevadm test, its ttyACM0: $(tr '\n' ' ' <<<"$u")"
fi
u=$(udev_test /devices/pci0000:00/0000:00:14.0/usb1/1-2)
if [ -n "$plugdev" ] && ! grep -q 'scanstation' <<<"$u"; then
	pass "udevadm test, another device 1209:0001: no rule of ours applies"
else
	fail "udevadm test, another device 1209:0001: $(tr '\n' ' ' <<<"$u")"
fi
u=$(udev_test /devices/platform/soc/fe200000.gpio/gpiochip0)
if [ -n "$gpio" ] && grep -q "60-scanstation-gpio.rules:[0-9]* GROUP $gpio\$" <<<"$u" \
	&& grep -q "60-scanstation-gpio.rules:[0-9]* MODE 0660\$" <<<"$u"; then
	pass "udevadm test, station's gpiochip0: group gpio ($gpio, made by the sysusers file), mode 0660"
else
	fail "udevadm test, station's gpiochip0 (gpio group '$gpio'): $(tr '\n' ' ' <<<"$u")"
fi

umount -R "$R/sys"

# ---- the gadget script against a fake configfs ---------------------------
# configfs and the UDC class are tmpfs/directories of the scratch root;
# modprobe and mount are stubs that log their arguments
G=/sys/kernel/config/usb_gadget/scanstation
mkdir -p "$R/sys/kernel/config" "$R/sys/class/udc/fe980000.usb" "$R/tmp/stub"
mount -t tmpfs configfs "$R/sys/kernel/config"
for s in modprobe mount; do
	printf '#!/bin/sh\necho "%s $*" >> /tmp/stub.log\n' "$s" > "$R/tmp/stub/$s"
	chmod 755 "$R/tmp/stub/$s"
done
gadget() {	# gadget start|stop|bind, with $CONF as its station.conf
	inroot env PATH=/tmp/stub:/usr/sbin:/usr/bin:/sbin:/bin SCANSTATION_CONF="$CONF" \
		/usr/lib/scanstation/scanstation-gadget.sh "$@" 2>&1 </dev/null
}
CONF=/etc/scanstation/station.conf
rd() { cat "$R$G/$1" 2>/dev/null; }
out=$(gadget start); rc=$?
got="vid=$(rd idVendor) pid=$(rd idProduct) class=$(rd bDeviceClass) manufacturer='$(rd strings/0x409/manufacturer)' product='$(rd strings/0x409/product)' serial=$(rd strings/0x409/serialnumber) config='$(rd configs/c.1/strings/0x409/configuration)' udc=$(rd UDC)"
cvid=$(sed -n 's/^#define STATION_USB_VID *\(0x[0-9A-Fa-f]*\).*/\1/p' "$SRC/common/version.h")
cpid=$(sed -n 's/^#define STATION_USB_PID *\(0x[0-9A-Fa-f]*\).*/\1/p' "$SRC/common/version.h")
if [ $rc -eq 0 ] && [ "$(( $(rd idVendor) ))" = "$(( cvid ))" ] && [ "$(( $(rd idProduct) ))" = "$(( cpid ))" ] \
	&& [ "$(rd strings/0x409/manufacturer)" = scanstation ] && [ "$(rd strings/0x409/product)" = "Scanner station" ] \
	&& [ "$(rd strings/0x409/serialnumber)" = 0123456789abcdef ] && [ "$(rd bDeviceClass)" = 0xEF ] \
	&& [ "$(readlink "$R$G/configs/c.1/acm.usb0")" = "$G/functions/acm.usb0" ] && [ -d "$R$G/functions/acm.usb0" ] \
	&& [ ! -e "$R$G/functions/ffs.scanstation" ] && [ "$(rd UDC)" = fe980000.usb ] \
	&& grep -qx 'modprobe libcomposite' "$R/tmp/stub.log"; then
	pass "gadget start (tty link): $got, acm.usb0 linked into c.1, UDC bound"
else
	fail "gadget start (tty link) rc $rc: $got; links: $(ls "$R$G/configs/c.1" 2>&1 | tr '\n' ' ') $out"
fi
out=$(gadget stop); rc=$?
if [ $rc -eq 0 ] && [ -z "$(rd UDC)" ] && [ ! -L "$R$G/configs/c.1/acm.usb0" ]; then
	pass "gadget stop: UDC unbound, function unlinked from the configuration"
else
	fail "gadget stop rc $rc: UDC='$(rd UDC)' links: $(ls "$R$G/configs/c.1" 2>&1 | tr '\n' ' ') $out"
fi
# tmpfs cannot rmdir non-empty directories as configfs does: start afresh
umount "$R/sys/kernel/config" && mount -t tmpfs configfs "$R/sys/kernel/config"
: > "$R/tmp/stub.log"
printf '[link]\ndevice = ffs:/dev/usb-ffs/scanstation\n' > "$R/tmp/ffs.conf"
CONF=/tmp/ffs.conf
out=$(gadget start); rc=$?
suid=$(inroot id -u scanstation 2>/dev/null); sgid=$(inroot id -g scanstation 2>/dev/null)
if [ $rc -eq 0 ] && [ "$(readlink "$R$G/configs/c.1/ffs.scanstation")" = "$G/functions/ffs.scanstation" ] \
	&& [ ! -e "$R$G/functions/acm.usb0" ] && [ -z "$(rd UDC)" ] && [ -d "$R/dev/usb-ffs/scanstation" ] \
	&& grep -qx "mount -t functionfs -o uid=$suid,gid=$sgid scanstation /dev/usb-ffs/scanstation" "$R/tmp/stub.log"; then
	pass "gadget start (FunctionFS link): ffs.scanstation linked, mounted for uid $suid, UDC left for the daemon"
else
	fail "gadget start (FunctionFS) rc $rc: UDC='$(rd UDC)' links: $(ls "$R$G/configs/c.1" 2>&1 | tr '\n' ' ') log: $(tr '\n' ';' < "$R/tmp/stub.log") $out"
fi
out=$(gadget bind); rc=$?
[ $rc -eq 0 ] && [ "$(rd UDC)" = fe980000.usb ] && pass "gadget bind: UDC fe980000.usb bound after the descriptors" \
	|| fail "gadget bind rc $rc: UDC='$(rd UDC)' $out"
rm -rf "$R/sys/class/udc/fe980000.usb"
echo "" > "$R$G/UDC"
out=$(gadget bind); rc=$?
[ $rc -ne 0 ] && grep -q "no USB device controller" <<<"$out" && pass "gadget bind without a UDC: exit $rc, '$out'" \
	|| fail "gadget bind without a UDC: rc $rc '$out'"

# ---- the packages in a scratch root --------------------------------------
ver() { sed -n "s/^#define $1 *\"\\(.*\\)\"/\\1/p" "$SRC/common/version.h"; }
fwv=$(ver FIRMWARE_VERSION); hostv=$(ver HOST_VERSION)

# ---- the arm64 station package (make deb-arm64) --------------------------
arm_deb=$DEB_DIR/scanstation_${fwv}_arm64.deb
if [ ! -f "$arm_deb" ]; then
	skip "arm64 package checks: $(basename "$arm_deb") not built (make deb-arm64)"
elif [ ! -f "$DEB_DIR/scanstation_${fwv}_amd64.deb" ]; then
	skip "arm64 package checks: no amd64 package to compare with (make deb)"
else
	a=$(dpkg-deb -c "$arm_deb" | awk '{print $6}' | sort)
	b=$(dpkg-deb -c "$DEB_DIR/scanstation_${fwv}_amd64.deb" | awk '{print $6}' | sort)
	[ "$a" = "$b" ] && pass "arm64 scanstation package holds the same $(wc -l <<<"$a") paths as the amd64 one" \
		|| fail "arm64 and amd64 scanstation packages differ: $(diff <(echo "$a") <(echo "$b") | grep '^[<>]' | tr '\n' ' ')"
	mkdir -p "$T/arm" && dpkg-deb -x "$arm_deb" "$T/arm"
	mach=$(od -An -tx1 -j18 -N2 "$T/arm/usr/sbin/scanstationd" | tr -d ' ')
	if ! command -v qemu-aarch64 >/dev/null; then
		skip "arm64 scanstationd --help: qemu-aarch64 not installed (make deps installs qemu-user)"
	else
		out=$(qemu-aarch64 -L / "$T/arm/usr/sbin/scanstationd" --help 2>&1); rc=$?
		[ "$mach" = b700 ] && [ $rc -eq 0 ] && grep -q -- '--config FILE' <<<"$out" \
			&& pass "arm64 package's scanstationd is an AArch64 ELF (e_machine 183) and --help runs under qemu-aarch64" \
			|| fail "arm64 package's scanstationd: e_machine bytes $mach, --help rc $rc"
	fi
fi
# ---- the arm64 host package (make deb-arm64, against make sysroot-arm64) --
arm_sf=$DEB_DIR/scanfit_${hostv}_arm64.deb
SYSROOT=${SYSROOT_ARM64:-$SRC/build/sysroot-arm64}
if [ ! -f "$arm_sf" ]; then
	skip "arm64 scanfit package checks: $(basename "$arm_sf") not built (make deb-arm64)"
elif [ ! -f "$DEB_DIR/scanfit_${hostv}_amd64.deb" ]; then
	skip "arm64 scanfit package checks: no amd64 package to compare with (make deb)"
elif [ ! -f "$SYSROOT/.stamp" ]; then
	fail "arm64 scanfit package checks: $(basename "$arm_sf") built but no sysroot in $SYSROOT to run it in"
elif ! command -v qemu-aarch64 >/dev/null; then
	skip "arm64 scanfit checks: qemu-aarch64 not installed (make deps installs qemu-user)"
else
	a=$(dpkg-deb -c "$arm_sf" | awk '{print $6}' | sort)
	b=$(dpkg-deb -c "$DEB_DIR/scanfit_${hostv}_amd64.deb" | awk '{print $6}' | sort)
	[ "$a" = "$b" ] && pass "arm64 scanfit package holds the same $(wc -l <<<"$a") paths as the amd64 one" \
		|| fail "arm64 and amd64 scanfit packages differ: $(diff <(echo "$a") <(echo "$b") | grep '^[<>]' | tr '\n' ' ')"
	# the same libraries' packages (dpkg-shlibdeps through the sysroot's shlibs)
	deps() { dpkg-deb -f "$1" Depends | tr ',' '\n' | sed 's/^ *//; s/ .*//' | sort -u; }
	a=$(deps "$arm_sf"); b=$(deps "$DEB_DIR/scanfit_${hostv}_amd64.deb")
	[ "$a" = "$b" ] && [ "$(wc -l <<<"$a")" -ge 10 ] \
		&& pass "arm64 scanfit Depends on the same $(wc -l <<<"$a") packages as the amd64 one" \
		|| fail "arm64 and amd64 scanfit Depends differ: $(diff <(echo "$a") <(echo "$b") | grep '^[<>]' | tr '\n' ' ')"
	mkdir -p "$T/armsf" && dpkg-deb -x "$arm_sf" "$T/armsf"
	q() { qemu-aarch64 -L "$SYSROOT" "$@"; }
	for p in scanfit scanfit-gtk; do
		mach=$(od -An -tx1 -j18 -N2 "$T/armsf/usr/bin/$p" | tr -d ' ')
		[ "$mach" = b700 ] && pass "arm64 package's $p is an AArch64 ELF (e_machine 183)" \
			|| fail "arm64 package's $p: e_machine bytes '$mach'"
	done
	out=$(q "$T/armsf/usr/bin/scanfit" --version 2>&1); rc=$?
	[ $rc -eq 0 ] && [ "$out" = "$("$B/scanfit" --version 2>&1)" ] \
		&& pass "arm64 scanfit --version under qemu-aarch64 -L <sysroot>: '$out'" \
		|| fail "arm64 scanfit --version (rc $rc): '$out'"
	out=$(q "$T/armsf/usr/bin/scanfit-gtk" --help 2>&1); rc=$?
	[ $rc -eq 0 ] && grep -q -- '--scan-dir DIR' <<<"$out" && pass "arm64 scanfit-gtk --help runs under qemu-aarch64: its libraries load" \
		|| fail "arm64 scanfit-gtk --help (rc $rc): $(head -3 <<<"$out" | tr '\n' ' ')"
	# a small model through both builds: the arm64 description is the amd64 one
	printf 'v 0 0 0\nv 10 0 0\nv 0 10 0\nv 0 0 10\nvt 0 0\nvt 1 0\nvt 0 1\nf 1/1 2/2 3/3\nf 1/1 2/2 4/3\nf 1/1 3/2 4/3\nf 2/1 3/2 4/3\n' > "$T/tetra.obj"
	# (not a PLY nor an image: those are read in a child under a seccomp
	# filter of arm64 system calls, which qemu-user cannot apply to itself)
	for f in tetra.obj; do
		out=$(cd "$T" && q "$T/armsf/usr/bin/scanfit" info "$f" 2>&1); rc=$?
		ref=$(cd "$T" && "$B/scanfit" info "$f" 2>&1); rrc=$?
		if [ $rc -eq 0 ] && [ $rrc -eq 0 ] && [ "$out" = "$ref" ] && grep -Eq '^  vertices: +[1-9]' <<<"$out"; then
			pass "arm64 scanfit info $f under qemu: exit 0, the same $(wc -l <<<"$out") lines as the amd64 build ('$(head -1 <<<"$out")')"
		else
			fail "arm64 scanfit info $f (rc $rc, amd64 rc $rrc): $(diff <(echo "$out") <(echo "$ref") | head -6 | tr '\n' ' ')"
		fi
	done
fi
st_deb=$DEB_DIR/scanstation_${fwv}_amd64.deb
sf_deb=$DEB_DIR/scanfit_${hostv}_amd64.deb
if [ ! -f "$st_deb" ] || [ ! -f "$sf_deb" ]; then
	skip "package install/remove checks: $(basename "$st_deb") or $(basename "$sf_deb") not built (make deb builds them; make test builds them before the suites)"
	exit 0
fi
if ! scratch_root; then fail "second scratch root"; exit 1; fi
mkdir -p "$R/tmp/debs" && cp "$st_deb" "$sf_deb" "$R/tmp/debs/"
out=$(inroot dpkg -i /tmp/debs/"$(basename "$st_deb")" /tmp/debs/"$(basename "$sf_deb")" 2>&1); rc=$?
if [ $rc -eq 0 ] && [ "$(inroot dpkg-query -W -f='${Status} ${Version}' scanstation)" = "install ok installed $fwv" ] \
	&& [ "$(inroot dpkg-query -W -f='${Status} ${Version}' scanfit)" = "install ok installed $hostv" ]; then
	pass "dpkg -i scanstation $fwv and scanfit $hostv into a scratch root (versions of common/version.h)"
else
	fail "dpkg -i (rc $rc): $(tail -5 <<<"$out" | tr '\n' ' ')"
fi
out=$(inroot /usr/sbin/scanstationd --help 2>&1); rc=$?
[ $rc -eq 0 ] && grep -q -- '--config FILE' <<<"$out" && pass "installed scanstationd --help: exit 0, $(wc -l <<<"$out") lines" \
	|| fail "installed scanstationd --help: rc $rc"
# the man pages are installed and man-db's trigger indexed them
out=$(inroot whatis scanstationd scanfit scanfit-gtk 2>&1); rc=$?
if [ $rc -eq 0 ] && grep -q '^scanstationd (8) *- drive the scanner station' <<<"$out" \
	&& grep -q '^scanfit (1) *- fit a generic 3D head model' <<<"$out" && grep -q '^scanfit-gtk (1) *- ' <<<"$out" \
	&& [ "$(inroot man -w scanstationd)" = /usr/share/man/man8/scanstationd.8.gz ]; then
	pass "installed man pages: whatis finds scanstationd(8), scanfit(1), scanfit-gtk(1) by their NAME lines"
else
	fail "installed man pages: whatis (rc $rc): $(tr '\n' ' ' <<<"$out")"
fi
out=$(inroot /usr/bin/scanfit --version 2>&1); rc=$?
[ $rc -eq 0 ] && grep -q "$hostv" <<<"$out" && pass "installed scanfit --version: '$out'" \
	|| fail "installed scanfit --version: rc $rc '$out'"
# the packaged landmark model is the one found (a blank image: no face, exit 7)
if [ -f "$SRC/models/face_landmark.onnx" ]; then
	head -c 30000 /dev/zero | tr '\0' '\200' | { printf 'P5\n200 150\n255\n'; cat; } > "$R/tmp/debs/blank.pgm"
	out=$(inroot env -u SCANFIT_FACE_MODEL /usr/bin/scanfit landmarks /tmp/debs/blank.pgm 2>&1); rc=$?
	[ $rc -eq 7 ] && [ -f "$R/usr/share/scanfit/models/face_landmark.onnx" ] && ! grep -q 'model not found' <<<"$out" \
		&& pass "installed scanfit landmarks loads /usr/share/scanfit/models/face_landmark.onnx (blank image: exit 7, '$(head -1 <<<"$out")')" \
		|| fail "installed scanfit landmarks (rc $rc): $(tr '\n' ' ' <<<"$out" | cut -c1-300)"
else
	skip "installed landmark model: models/face_landmark.onnx not fetched (make deps), so not packaged"
fi
out=$(inroot ldd /usr/bin/scanfit-gtk 2>&1); rc=$?
[ $rc -eq 0 ] && ! grep -q 'not found' <<<"$out" && pass "installed scanfit-gtk: every library it links is found" \
	|| fail "installed scanfit-gtk: $(grep 'not found' <<<"$out" | tr '\n' ' ')"
out=$(inroot systemd-analyze verify /lib/systemd/system/scanstationd.service /lib/systemd/system/scanstation-gadget.service 2>&1); rc=$?
[ $rc -eq 0 ] && [ -z "$out" ] && pass "systemd-analyze verify on the installed units" \
	|| fail "systemd-analyze verify on the installed units (rc $rc): $(tr '\n' ' ' <<<"$out")"
own=$(inroot stat -c '%U' /etc/scanstation /etc/scanstation/station.conf 2>&1 | tr '\n' ' ')
en=$(ls "$R/etc/systemd/system/multi-user.target.wants/" 2>/dev/null | grep scanstation | tr '\n' ' ')
if [ "$own" = "scanstation scanstation " ] && grep -q scanstationd.service <<<"$en" && grep -q scanstation-gadget.service <<<"$en"; then
	pass "postinst: user scanstation owns /etc/scanstation and station.conf; units enabled: $en"
else
	fail "postinst: /etc/scanstation owner '$own', enabled: '$en'"
fi
# the daemon as its user: the state directory made as StateDirectory= makes
# it, the packaged station.conf read, the station key made in the store
inroot install -d -o scanstation -g scanstation -m 755 /var/lib/scanstation
out=$(inroot runuser -u scanstation -- /usr/sbin/scanstationd --fingerprint 2>&1); rc=$?
if [ $rc -eq 0 ] && grep -Eqx '[A-Z0-9]{4}(-[A-Z0-9]{4}){3}' <<<"$out" && [ -n "$(inroot find /var/lib/scanstation -user scanstation -type f)" ]; then
	pass "installed scanstationd --fingerprint as user scanstation: '$out', its key written under /var/lib/scanstation"
else
	fail "installed scanstationd --fingerprint as user scanstation (rc $rc): $out"
fi
# (the daemon's data is not the package's: no package removes scans)
rm -rf "$R/var/lib/scanstation"
conffiles=$(inroot dpkg-query -W -f='${Conffiles}\n' scanstation scanfit | awk 'NF {print $1}' | sort)
[ "$conffiles" = /etc/scanstation/station.conf ] && pass "conffiles: $conffiles" \
	|| fail "conffiles: '$(tr '\n' ' ' <<<"$conffiles")' (want /etc/scanstation/station.conf)"
echo "# edited by the technician" >> "$R/etc/scanstation/station.conf"
out=$(inroot dpkg -r scanfit scanstation 2>&1); rc=$?
[ $rc -eq 0 ] && pass "dpkg -r scanfit scanstation" || fail "dpkg -r (rc $rc): $(tail -3 <<<"$out" | tr '\n' ' ')"
# What the install left behind: every file of the upper layer that differs
# from the real root (a cache that another package's trigger rewrote to the
# same bytes is not left), less dpkg's own records and logs, the system user
# (kept on removal, Debian policy 9.2.2), deb-systemd-helper's state, this
# test's own files (the packages, /dev nodes), what systemd-analyze
# wrote in /run and man-db's index (/var/cache/man, man-db's own: its
# trigger rewrites it when a package brings or takes man pages; in this
# scratch root whatis still finds the pages after the purge);
# leftover -r also allows the enable symlinks, which
# deb-systemd-helper keeps until purge so that a reinstall keeps them.
leftover() {
	local f keep='^$'
	[ "${1:-}" = -r ] && keep='^/etc/systemd/system/multi-user\.target\.wants/scanstation(d|-gadget)\.service$'
	(cd "$T/up/u" && find . ! -type d | sed 's|^\.||') | grep -Ev -e "$keep" \
		-e '^/var/lib/dpkg/' -e '^/var/log/(dpkg|alternatives)\.log$' -e '^/var/cache/debconf/' \
		-e '^/etc/(passwd|group|shadow|gshadow)-?$' -e '^/etc/\.pwd\.lock$' \
		-e '^/var/lib/systemd/deb-systemd-helper-(enabled|masked)/' -e '^/run/systemd/' -e '^/var/cache/man/' \
		-e '^/(tmp/debs/.*|etc/machine-id|dev/(null|zero|urandom|random|ptmx))$' |
	while read -r f; do
		[ -f "$f" ] && [ ! -L "$f" ] && cmp -s "$f" "$R$f" && continue
		echo "$f"
	done | sort
}
left=$(leftover -r)
if [ "$left" = "/etc/scanstation/station.conf" ] && grep -q 'edited by the technician' "$R/etc/scanstation/station.conf"; then
	pass "after dpkg -r only the conffile is left, with the technician's edit: $left"
else
	fail "after dpkg -r left: $(tr '\n' ' ' <<<"$left")"
fi
out=$(inroot dpkg -P scanfit scanstation 2>&1); rc=$?
left=$(leftover)
if [ $rc -eq 0 ] && [ -z "$left" ] && ! inroot dpkg-query -W scanstation >/dev/null 2>&1; then
	pass "after dpkg -P nothing is left (the system user stays, Debian policy)"
else
	fail "after dpkg -P (rc $rc) left: $(tr '\n' ' ' <<<"$left")"
fi
