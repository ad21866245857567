#!/usr/bin/env bash
# gui_desktop.sh - scanfit-gtk's packaging: the .desktop file passes
# desktop-file-validate, the AppStream metainfo passes appstreamcli validate,
# both name the application id the program registers (host/gui/gui.mk
# GUI_ID, read from the binary), and `make install DESTDIR=... PREFIX=...`
# puts the programs, the desktop file, the metainfo and the icon where the
# desktop looks for them.
set -u
B=${BUILDDIR:-build}
D=host/gui/data

for tool in desktop-file-validate appstreamcli; do
	if ! command -v "$tool" > /dev/null; then
		echo "SKIP: gui_desktop: $tool is not installed (make deps installs desktop-file-utils, appstream)"
		exit 0
	fi
done
if [ ! -x "$B/scanfit-gtk" ]; then
	echo "FAIL: $B/scanfit-gtk not built (make builds it with the tests: a fault of this tree, not a skip)"
	exit 1
fi

T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT

id=$(sed -n 's/^GUI_ID *:= *//p' host/gui/gui.mk)
if [ -n "$id" ] && grep -qaF "$id" "$B/scanfit-gtk" && [ -f "$D/$id.desktop" ] &&
	[ -f "$D/$id.metainfo.xml" ] && [ -f "$D/$id.svg" ]; then
	echo "PASS: application id $id is in the binary and names the .desktop, metainfo and icon files"
else
	echo "FAIL: application id '$id': binary or data files do not match ($(ls $D))"
fi

if out=$(desktop-file-validate "$D/$id.desktop" 2>&1) && [ -z "$out" ]; then
	echo "PASS: desktop-file-validate $id.desktop: no error, no warning"
else
	echo "FAIL: desktop-file-validate $id.desktop: $out"
fi

if out=$(appstreamcli validate --no-net "$D/$id.metainfo.xml" 2>&1); then
	echo "PASS: appstreamcli validate --no-net $id.metainfo.xml: $(echo "$out" | tail -1)"
else
	echo "FAIL: appstreamcli validate: $out"
fi
if grep -q "<id>$id</id>" "$D/$id.metainfo.xml" &&
	grep -q "<launchable type=\"desktop-id\">$id.desktop</launchable>" "$D/$id.metainfo.xml" &&
	grep -qx "Icon=$id" "$D/$id.desktop" && grep -qx "Exec=scanfit-gtk" "$D/$id.desktop"; then
	echo "PASS: the metainfo's id and launchable and the desktop file's Icon and Exec agree with $id"
else
	echo "FAIL: metainfo id / launchable or desktop Icon / Exec do not match $id"
fi

# the files make install puts there: the programs, their man pages and
# desktop files, the udev rule (board/install.mk's UDEVRULESDIR) and the
# landmark model if fetched
want="bin/scanfit bin/scanfit-gtk share/man/man1/scanfit.1 share/man/man1/scanfit-gtk.1
	share/applications/$id.desktop share/metainfo/$id.metainfo.xml
	share/icons/hicolor/scalable/apps/$id.svg udev/70-scanstation.rules"
[ -f models/face_landmark.onnx ] && want="$want share/scanfit/models/face_landmark.onnx
	share/scanfit/models/NOTICE share/scanfit/models/LICENSE.Apache-2.0"
nwant=$(wc -w <<<"$want")
if make --no-print-directory -s BUILDDIR="$B" SAN="${SAN:-0}" DESTDIR="$T/root" PREFIX=/opt/sf \
	UDEVRULESDIR=/opt/sf/udev install > "$T/install.log" 2>&1; then
	missing=
	for f in $want; do
		[ -s "$T/root/opt/sf/$f" ] || missing="$missing $f"
	done
	if [ -z "$missing" ] && [ -x "$T/root/opt/sf/bin/scanfit-gtk" ] &&
		"$T/root/opt/sf/bin/scanfit-gtk" --help | grep -q "TEXTURE VIEW" &&
		[ "$(find "$T/root" -type f | wc -l)" = "$nwant" ]; then
		echo "PASS: make install DESTDIR=... PREFIX=/opt/sf installs exactly the $nwant files, the installed scanfit-gtk runs"
	else
		echo "FAIL: make install: missing:$missing; installed: $(cd "$T/root" && find . -type f)"
	fi
else
	echo "FAIL: make install failed: $(tail -3 "$T/install.log")"
fi
