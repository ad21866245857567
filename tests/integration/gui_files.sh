#!/usr/bin/env bash
# gui_files.sh - scanfit-gtk's keyboard shortcuts window and recent files in
# a real X window (Xvfb, XTEST keys by xdotool): Ctrl+? shows the shortcuts
# window, which lists every accelerator the application has (the truth: the
# GtkApplication's own accelerator table), Escape closes it; a texture
# opened is a recent file that a new process shows in File > Open recent
# and opens from there (F10, r, 1); a recent file deleted since is refused
# in the banner, the app keeps running. Asserted on the state dump and
# event lines (host/gui/TESTING.md).
set -u
B=$(cd "${BUILDDIR:-build}" 2>/dev/null && pwd)
PY=/usr/bin/python3

for tool in xvfb-run xdotool xauth; do
	if ! command -v "$tool" > /dev/null; then
		echo "SKIP: gui_files: $tool is not installed (make deps installs xvfb, xauth, xdotool)"
		exit 0
	fi
done
for p in scanfit-gtk tests/fit_truth; do
	[ -x "$B/$p" ] || { echo "FAIL: $B/$p not built (make builds it with the tests: a fault of this tree, not a skip)"; exit 1; }
done
if [ -z "${GUI_FILES_IN_XVFB:-}" ]; then
	GUI_FILES_IN_XVFB=1 exec xvfb-run -a -s "-screen 0 1280x800x24" bash "$0" "$@"
fi
T=$(mktemp -d)
# the recent files list lives in $XDG_DATA_HOME/recently-used.xbel
export GDK_BACKEND=x11 GTK_A11Y=none NO_AT_BRIDGE=1 GSETTINGS_BACKEND=memory XDG_DATA_HOME=$T/data
if [ "${SAN:-0}" = 1 ]; then
	export LSAN_OPTIONS="suppressions=$PWD/tests/integration/gui_lsan.supp:print_suppressions=0${LSAN_OPTIONS:+:$LSAN_OPTIONS}"
fi
. "$(dirname "$0")/../support/gui_driver.sh"
trap 'gui_stop_app; rm -rf "$T"' EXIT
pass() { echo "PASS: $*"; }
fail() { echo "FAIL: $*"; }
die() { fail "$* (the remaining steps are not run)"; exit 1; }
# menu_recent: F10 opens the File menu, r its Open recent, 1 the newest; a
# popover that has just mapped may drop keys, so it is tried again
menu_recent() {
	local i
	for i in 1 2 3 4 5; do
		move 300 300
		xdotool key F10 r 1
		QUIET=1 expect '^open recent ' 3 && return 0
		xdotool key Escape Escape Escape
	done
	return 1
}
quit_app() { send quit; expect '^bye$' && wait "$app_pid"; app_pid=; }

D=$T/subject
"$B/tests/fit_truth" --kind headgen --seed 3 --out "$D" > "$T/truth.log" 2>&1 ||
	die "fit_truth could not make the subject: $(tail -3 "$T/truth.log")"
cp "$D/texture.png" "$T/gone.png"

# --- the shortcuts window ------------------------------------------------------
start_app --texture "$T/gone.png" --meta "$D/scan.json" || die "scanfit-gtk did not show its window: $(tail -5 "$T/app.err")"
quit_app
start_app --texture "$D/texture.png" --meta "$D/scan.json" || die "scanfit-gtk did not show its window"
move 300 300
xdotool key ctrl+question
expect '^shortcuts shown$' || die "Ctrl+? did not show the shortcuts window"
dump shown
r=$($PY - "$T/shown.json" <<'EOF2'
import json, re, sys
d = json.load(open(sys.argv[1]))["shortcuts"]
def norm(a):
    mods = frozenset(m.lower().replace("primary", "control") for m in re.findall(r"<([^>]+)>", a))
    return mods, re.sub(r"<[^>]+>", "", a).lower()
listed = {norm(a) for l in d["listed"] for a in l.split()}
missing = [(act, a) for act, accs in d["app"].items() for a in accs if norm(a) not in listed]
n = sum(len(v) for v in d["app"].values())
print(d["visible"], n, len(d["listed"]), missing == [], missing)
EOF2
)
read -r vis nacc nlisted allin rest <<< "$r"
if [ "$vis" = True ] && [ "$allin" = True ] && [ "$nacc" -ge 12 ]; then
	pass "Ctrl+? shows the shortcuts window: all $nacc accelerators of the application's actions are among its $nlisted entries"
else
	fail "shortcuts window: visible $vis, $nacc accelerators, missing: $rest"
fi
xdotool key Escape
if expect '^shortcuts hidden$'; then pass "Escape closes the shortcuts window"; else fail "Escape did not close the shortcuts window"; fi

dump first
if [ "$(q first 'd["recent"][:2] == [sys.argv[2], sys.argv[3]]' "$D/texture.png" "$T/gone.png")" = True ]; then
	pass "the opened textures are recent files, newest first: $(q first 'len(d["recent"])') in File > Open recent"
else
	fail "recent files after two opens: $(q first 'd["recent"]')"
fi
quit_app

# --- a new process: File > Open recent opens the newest -----------------------
start_app || die "scanfit-gtk without files did not start"
dump empty
menu_recent || die "F10 r 1 did not open a recent file"
opened=${LINE#open recent }
expect '^change 2 open texture$' || die "the recent file did not open"
dump reopened
if [ "$opened" = "$D/texture.png" ] && [ "$(q reopened 'd["session"]["texture"] == sys.argv[2] and d["app"]["banner"] == ""' "$D/texture.png")" = True ] &&
	[ "$(q empty 'd["recent"][0]')" = "$D/texture.png" ]; then
	pass "a new process lists the texture first in File > Open recent; F10 r 1 opens it with its metadata"
else
	fail "open recent: opened '$opened', session texture $(q reopened 'd["session"]["texture"]')"
fi

# --- a recent file deleted since: refused in the banner, nothing lost ---------
rm -f "$T/gone.png"
# the newest is texture.png; the deleted gone.png is second: _2
for i in 1 2 3 4 5; do
	move 300 300
	xdotool key F10 r 2
	QUIET=1 expect '^open recent ' 3 && break
	xdotool key Escape Escape Escape
done
expect '^error ' || die "opening a deleted recent file raised no error"
err=$LINE
dump after
if [[ $err == *gone.png* ]] && [ "$(q after 'd["session"]["texture"] == sys.argv[2]' "$D/texture.png")" = True ]; then
	pass "a recent file deleted since is refused in the banner ($err); the open texture stays"
else
	fail "deleted recent file: '$err', texture $(q after 'd["session"]["texture"]')"
fi
gui_quit_checks gui_files
