#!/usr/bin/env bash
# gui_fit.sh - scanfit-gtk in a real X window (Xvfb, Mesa llvmpipe), driven
# with real XTEST input by xdotool the way a user works: six feature points
# marked on the texture and their vertices picked in the 3D view (pairwise),
# compared with what `scanfit fit` makes of the same marks; a point dragged
# by (20, 8) px; undo and redo from the keyboard; delete; a fit stage
# unchecked and the fit run, with the same residuals as the CLI's; the
# association of all points on one side, then the other; zoom, pan and
# orbit; the unsaved-changes prompt; save through the file chooser, reopen,
# export (byte-identical to scanfit export's), a bad texture refused. Every assertion is on the app's own state dump
# (host/gui/TESTING.md); the test waits on the app's event lines, not on
# sleeps. The truth (texture pixels of the landmarks, which vertex is which
# landmark) comes from tests/support/fit_truth and the CLI, not the GUI.
set -u
B=${BUILDDIR:-build}
PY=/usr/bin/python3

for tool in xvfb-run xdotool xauth; do
	if ! command -v "$tool" > /dev/null; then
		echo "SKIP: gui_fit: $tool is not installed (make deps installs xvfb, xauth, xdotool)"
		exit 0
	fi
done
for p in scanfit-gtk scanfit tests/fit_truth; do
	if [ ! -x "$B/$p" ]; then
		echo "FAIL: $B/$p not built (make builds it with the tests: a fault of this tree, not a skip)"
		exit 1
	fi
done

# one X server per test script
if [ -z "${GUI_FIT_IN_XVFB:-}" ]; then
	GUI_FIT_IN_XVFB=1 exec xvfb-run -a -s "-screen 0 1280x800x24" bash "$0" "$@"
fi

export GDK_BACKEND=x11 GTK_A11Y=none NO_AT_BRIDGE=1
# the file chooser keeps its settings: in memory, not in a dconf nobody runs
export GSETTINGS_BACKEND=memory
# the sanitizer build: GTK, fontconfig and Mesa keep caches until exit
if [ "${SAN:-0}" = 1 ]; then
	export LSAN_OPTIONS="suppressions=$PWD/tests/integration/gui_lsan.supp:print_suppressions=0${LSAN_OPTIONS:+:$LSAN_OPTIONS}"
fi
T=$(mktemp -d)
app_pid=
cleanup() {
	if [ -n "$app_pid" ] && kill -0 "$app_pid" 2>/dev/null; then
		kill -TERM "$app_pid" 2>/dev/null
		wait "$app_pid" 2>/dev/null
	fi
	rm -rf "$T"
}
trap cleanup EXIT
pass() { echo "PASS: $*"; }
fail() { echo "FAIL: $*"; }
# the steps after a broken one depend on it
die() { echo "FAIL: $* (the remaining steps are not run)"; exit 0; }

D=$T/subject
if ! "$B/tests/fit_truth" --kind headgen --seed 3 --out "$D" > "$T/truth.log" 2>&1; then
	fail "fit_truth could not make the subject: $(tail -3 "$T/truth.log")"
	exit 0
fi

# The marks: landmarks of the face's right half (the scan's seam runs
# through the nose), their texture pixels from the truth, their model
# vertices from the CLI's reading of the same landmark file.
LMS="17 21 36 39 48 4 19 38 50"	# six pairwise, three by sides
$PY - "$D/truth.json" "$T/six.json" $LMS <<'EOF'
import json, sys
t = json.load(open(sys.argv[1]))
lm = {l["landmark"]: l for l in t["landmarks"]}
c = [{"landmark": int(k), "x": lm[int(k)]["x"], "y": lm[int(k)]["y"]} for k in sys.argv[3:]]
json.dump({"correspondences": c}, open(sys.argv[2], "w"))
EOF
if ! "$B/scanfit" fit --texture "$D/texture.png" --meta "$D/scan.json" \
	--correspondences "$T/six.json" --out "$T/cli.json" > "$T/cli.log" 2>&1; then
	fail "scanfit fit on the six marks: $(tail -3 "$T/cli.log")"
	exit 0
fi
mapfile -t MARKS < <($PY -c '
import json, sys
for c in json.load(open(sys.argv[1]))["state"]["correspondences"]:
    print(c["vertex"], c["x"], c["y"])' "$T/cli.json")

# --- the app and its event lines ---------------------------------------
EV=$T/events.log
start_app() {
	coproc APP { SCANFIT_GTK_STATE=$T/hotkey.json exec "$B/scanfit-gtk" --test-stdio "$@" 2>> "$T/app.err"; }
	app_pid=$APP_PID
	expect '^ready$' 60 || return 1
	send window
	expect '^window [0-9]+$' || return 1
	WIN=${LINE#window }
	[ "$WIN" != 0 ]
}
send() { echo "$*" >&"${APP[1]}"; }
# expect REGEX [SECONDS]: reads event lines until one matches (into LINE)
expect() {
	local re=$1 tmo=${2:-20} end=$((SECONDS + ${2:-20}))
	while [ "$SECONDS" -le "$end" ]; do
		if ! IFS= read -r -t "$tmo" -u "${APP[0]}" LINE; then
			[ -n "${QUIET:-}" ] ||
				echo "    (no event matching /$re/ within ${tmo}s; last: $(tail -2 "$EV" | tr '\n' '|'))"
			return 1
		fi
		echo "$LINE" >> "$EV"
		[[ $LINE =~ $re ]] && return 0
		case $LINE in error*) echo "    app: $LINE" ;; esac
	done
	return 1
}
# ask CMD: sends a query and reads its one-line answer into LINE
ask() { send "$*"; expect "^(${1}|error) "; }
rnd() { printf '%.0f' "$1"; }
move() { xdotool mousemove --window "$WIN" "$(rnd "$1")" "$(rnd "$2")"; }
click() { move "$1" "$2"; xdotool click "${3:-1}"; }
# drag X Y DX DY: press, ten motion steps, release
drag() {
	local x=$1 y=$2 dx=$3 dy=$4 i
	move "$x" "$y"
	xdotool mousedown 1
	for i in 1 2 3 4 5 6 7 8 9 10; do
		move "$($PY -c "print($x + $dx * $i / 10)")" "$($PY -c "print($y + $dy * $i / 10)")"
	done
	xdotool mouseup 1
}
# chooser TITLE PATH REGEX: types PATH into the file chooser TITLE until the
# app answers REGEX. No window manager: keys go to the window under the
# pointer, and a dialog that has just mapped may drop the first keys, so
# the typing is repeated (at most 5 times) while the dialog is still up.
chooser() {
	local title=$1 path=$2 re=$3 cw i
	expect "^chooser $title\$" || return 1
	for i in 1 2 3 4 5; do
		cw=$(xdotool search --sync --onlyvisible --name "^$title\$" | head -1)
		[ -n "$cw" ] || return 1
		xdotool mousemove --window "$cw" 20 20
		xdotool key ctrl+l
		xdotool key ctrl+a
		xdotool type --delay 5 "$path"
		xdotool key Return
		QUIET=1 expect "$re" 3 && return 0
		# the dialog took the path and closed: the app is still at work
		if ! xdotool search --onlyvisible --name "^$title\$" > /dev/null; then
			expect "$re" 60
			return
		fi
	done
	return 1
}
# dialog_key TITLE KEY REGEX: presses KEY over the dialog TITLE until the
# app answers REGEX (the same dropped-keys caution)
dialog_key() {
	local title=$1 key=$2 re=$3 cw i
	for i in 1 2 3 4 5; do
		cw=$(xdotool search --sync --onlyvisible --name "^$title\$" | head -1)
		[ -n "$cw" ] || return 1
		xdotool mousemove --window "$cw" 20 20
		xdotool key "$key"
		QUIET=1 expect "$re" 3 && return 0
	done
	return 1
}
NCH=0
# wait_change LABEL: the next session change, with that label
wait_change() { NCH=$((NCH + 1)); expect "^change $NCH $1\$"; }
dump() { ask state "$T/$1.json" > /dev/null; }
# q FILE EXPR: a Python expression on the dump d (and the CLI session c)
q() { $PY -c "import json,sys; d=json.load(open(sys.argv[1])); c=json.load(open(sys.argv[2])); print($2)" "$T/$1.json" "$T/cli.json"; }

if ! start_app --texture "$D/texture.png" --meta "$D/scan.json"; then
	fail "scanfit-gtk did not show its window: $(tail -5 "$T/app.err")"
	exit 0
fi
NCH=2	# open model, open texture
dump start
renderer=$(q start 'd["model_view"]["gl_renderer"]')
if [ "$(q start 'd["session"]["state"]["correspondences"] == [] and d["app"]["changes"] == 2')" = True ]; then
	pass "window up (GL renderer: $renderer), no correspondence yet"
else
	fail "start state: $(q start 'd["app"]')"
fi

# 100 % zoom from the keyboard, then a left drag on the empty texture pans
# the marks' middle to the view's centre
ask tex2win 960 110 > /dev/null
read -r _ wx wy <<< "$LINE"
move "$wx" "$wy"
xdotool key 1
if expect '^view zoom 1$'; then
	pass "key 1 zooms the texture view to 100 %"
else
	fail "key 1 did not zoom to 100 %"
fi
dump zoomed
read -r rx ry rw rh <<< "$(q zoomed '"%(x)s %(y)s %(width)s %(height)s" % d["texture_view"]["rect"]')"
ask tex2win 960 110 > /dev/null
read -r _ wx wy <<< "$LINE"
cx=$($PY -c "print($rx + $rw / 2)") cy=$($PY -c "print($ry + $rh / 2)")
drag "$wx" "$wy" "$($PY -c "print($cx - $wx)")" "$($PY -c "print($cy - $wy)")"
expect '^view pan ' || die "a drag on the empty texture did not pan"
ask tex2win 960 110 > /dev/null
read -r _ wx wy <<< "$LINE"
if [ "$($PY -c "print(abs($wx - $cx) <= 1.5 and abs($wy - $cy) <= 1.5)")" = True ]; then
	pass "left drag on the empty texture pans: texture (960, 110) now at ($wx, $wy), the view's centre ($cx, $cy) ± 1.5"
else
	fail "pan: texture (960, 110) at ($wx, $wy), wanted ($cx, $cy)"
fi

# the wheel zooms about the pointer: the texture pixel under it stays there
move "$cx" "$cy"
xdotool click 5
expect '^view zoom ' && z1=${LINE#view zoom }
ask tex2win 960 110 > /dev/null
read -r _ w1x w1y <<< "$LINE"
xdotool click 4
expect '^view zoom ' && z2=${LINE#view zoom }
ask tex2win 960 110 > /dev/null
read -r _ w2x w2y <<< "$LINE"
# the pointer sits on whole pixels: the point under it is the fixed one
px=$(rnd "$cx") py=$(rnd "$cy")
if [ "$($PY -c "print(abs($z1 - 0.8) < 1e-9 and abs($z2 - 1) < 1e-9 and max(abs($w1x - ($px + ($wx - $px) * 0.8)), abs($w1y - ($py + ($wy - $py) * 0.8)), abs($w2x - $wx), abs($w2y - $wy)) <= 0.01)")" = True ]; then
	pass "wheel down / up zooms to $z1 and back to $z2 about the pointer (the texture around it scales about it, 0.01 px)"
else
	fail "wheel zoom: $z1, $z2; pixel at ($wx, $wy) -> ($w1x, $w1y) -> ($w2x, $w2y)"
fi

# --- pairwise: a texture point, then its vertex, six times --------------
ok=1
for i in 0 1 2 3 4 5; do
	read -r v x y <<< "${MARKS[$i]}"
	ask tex2win "$x" "$y" > /dev/null
	read -r _ wx wy <<< "$LINE"
	if [ "$i" -lt 5 ]; then
		click "$wx" "$wy" 1
		wait_change "add point" || { ok=0; break; }
	else
		click "$wx" "$wy" 3	# right click: the last point, the line ends
		wait_change "end line" || { ok=0; break; }
	fi
	ask vert2win "$v" > /dev/null
	read -r _ vx vy <<< "$LINE"
	if [ "$vx" = none ]; then ok=0; echo "    vertex $v is not in view"; break; fi
	click "$vx" "$vy" 1
	wait_change "pick vertex" || { ok=0; break; }
done
dump six
# the texture clicks land on whole window pixels: 0.5 px at 100 % zoom
check_six=$(q six '
all(g["vertex"] == k["vertex"] and abs(g["x"] - k["x"]) <= 0.75 and abs(g["y"] - k["y"]) <= 0.75
    for g, k in zip(d["session"]["state"]["correspondences"], c["state"]["correspondences"]))
and len(d["session"]["state"]["correspondences"]) == 6
and [l["finished"] for l in d["session"]["state"]["lines"]] == [True]')
if [ "$ok" = 1 ] && [ "$check_six" = True ]; then
	pass "pairwise: 6 texture clicks + 6 vertex picks make the CLI's 6 correspondences (same vertices, points within 0.75 px), one finished line"
else
	die "pairwise marking (ok=$ok): GUI $(q six 'd["session"]["state"]["correspondences"]') vs CLI $(q six 'c["state"]["correspondences"]')"
fi

# the window rendered in-process: the six picked vertices are drawn as red
# feature points where vert2win says, and their texture points as red marks
# where tex2win says (the GL content is in the picture)
if ask snapshot "$T/snap.png" > /dev/null && [ "${LINE%% *}" = snapshot ] &&
	/usr/bin/convert "$T/snap.png" -alpha off -depth 8 "ppm:$T/snap.ppm"; then
	pts=
	for i in 0 1 2 3 4 5; do
		read -r v x y <<< "${MARKS[$i]}"
		ask vert2win "$v" > /dev/null
		pts="$pts ${LINE#vert2win }"
		ask tex2win "$(q six "d['session']['state']['correspondences'][$i]['x']")" \
			"$(q six "d['session']['state']['correspondences'][$i]['y']")" > /dev/null
		pts="$pts ${LINE#tex2win }"
	done
	r=$($PY - "$T/snap.ppm" $pts <<'EOF2'
import sys
data = open(sys.argv[1], "rb").read()
parts = data.split(b"\n", 3)          # P6, "W H", 255, pixels
w, h = map(int, parts[1].split())
pix = parts[3]
xy = list(map(float, sys.argv[2:]))
red = 0
for k in range(0, len(xy), 2):
    x, y = int(xy[k]), int(xy[k + 1])
    r, g, b = pix[3 * (y * w + x): 3 * (y * w + x) + 3]
    red += r > 200 and g < 90 and b < 90
print(red, len(xy) // 2, w, h)
EOF2
)
	read -r nred ntot sw sh <<< "$r"
	if [ "$nred" = "$ntot" ] && [ "$ntot" = 12 ]; then
		pass "snapshot ${sw}x${sh}: all 6 vertices and 6 texture marks are drawn red where vert2win / tex2win put them"
	else
		fail "snapshot: $nred of $ntot points red at their positions ($r)"
	fi
else
	fail "snapshot: $LINE"
fi

# --- drag the fifth point by (20, 8) window px = texture px at 100 % ----
x=$(q six 'd["session"]["state"]["correspondences"][4]["x"]')
y=$(q six 'd["session"]["state"]["correspondences"][4]["y"]')
ask tex2win "$x" "$y" > /dev/null
read -r _ wx wy <<< "$LINE"
drag "$wx" "$wy" 20 8
if wait_change "move point"; then
	dump moved
	r=$(q moved '
(lambda a, b, e: "%.3f %.3f %d %d %d %.1f %.1f" % (b["x"] - a["x"], b["y"] - a["y"], a["vertex"] == b["vertex"],
   d["app"]["undo_steps"] - e["app"]["undo_steps"], d["app"]["remaps"] - e["app"]["remaps"],
   d["app"]["remap_last_ms"], d["app"]["remap_max_ms"]))(
 json.load(open(sys.argv[1].replace("moved", "six")))["session"]["state"]["correspondences"][4],
 d["session"]["state"]["correspondences"][4], json.load(open(sys.argv[1].replace("moved", "six"))))')
	read -r ddx ddy same dundo dremap lastms maxms <<< "$r"
	if [ "$($PY -c "print(abs($ddx - 20) <= 1 and abs($ddy - 8) <= 1 and $same == 1)")" = True ]; then
		pass "drag by (20, 8) px moved correspondence 5 by ($ddx, $ddy) px (20 ± 1, 8 ± 1), same vertex"
	else
		fail "drag by (20, 8) px moved correspondence 5 by ($ddx, $ddy), same vertex: $same"
	fi
	# the mapping followed the point during the drag, and the drag is one undo step
	if [ "$dundo" = 1 ] && [ "$dremap" -ge 3 ]; then
		pass "the drag re-mapped $dremap times while moving (>= 3; last $lastms ms, max $maxms ms) and is 1 undo step"
	else
		fail "the drag: $dundo undo steps (want 1), $dremap re-maps (want >= 3)"
	fi
else
	die "the drag made no session change"
fi

# --- undo / redo from the keyboard ---------------------------------------
xdotool key ctrl+z
wait_change undo && dump undone
xdotool key ctrl+shift+z
wait_change redo && dump redone
r=$(q undone '
json.dumps(d["session"]["state"]["correspondences"]) == json.dumps(json.load(open(sys.argv[1].replace("undone", "six")))["session"]["state"]["correspondences"]) and
json.dumps(json.load(open(sys.argv[1].replace("undone", "redone")))["session"]["state"]["correspondences"]) == json.dumps(json.load(open(sys.argv[1].replace("undone", "moved")))["session"]["state"]["correspondences"])')
if [ "$r" = True ]; then
	pass "Ctrl+Z puts the point back exactly, Ctrl+Shift+Z moves it again"
else
	fail "undo/redo: the states differ from before/after the drag"
fi

# --- select a point and delete it, then undo -------------------------------
x=$(q redone 'd["session"]["state"]["correspondences"][1]["x"]')
y=$(q redone 'd["session"]["state"]["correspondences"][1]["y"]')
ask tex2win "$x" "$y" > /dev/null
read -r _ wx wy <<< "$LINE"
click "$wx" "$wy" 1
expect '^select 0 1$' && xdotool key Delete && wait_change "delete point" && dump deleted
xdotool key ctrl+z
wait_change undo && dump restored
r=$(q deleted '[x["id"] for x in d["session"]["state"]["correspondences"]] == [1, 3, 4, 5, 6] and
[x["id"] for x in json.load(open(sys.argv[1].replace("deleted", "restored")))["session"]["state"]["correspondences"]] == [1, 2, 3, 4, 5, 6]')
if [ "$r" = True ]; then
	pass "click selects point 2, Delete removes it with its correspondence, undo restores it"
else
	fail "select + Delete + undo: $(q deleted '[x["id"] for x in d["session"]["state"]["correspondences"]]')"
fi

# --- uncheck the shape stage, fit; the CLI fits the same marks the same --
ask where stage-shape > /dev/null
read -r _ bx by _ <<< "$LINE"
click "$bx" "$by" 1
wait_change "fit stages"
ask where fit > /dev/null
read -r _ bx by _ <<< "$LINE"
click "$bx" "$by" 1
if expect '^fit 0$' 60; then
	dump fitted
	$PY -c '
import json, sys
d = json.load(open(sys.argv[1]))
json.dump({"correspondences": [{"vertex": c["vertex"], "x": c["x"], "y": c["y"]}
           for c in d["session"]["state"]["correspondences"]]}, open(sys.argv[2], "w"))' \
		"$T/fitted.json" "$T/gui-corr.json"
	"$B/scanfit" fit --texture "$D/texture.png" --meta "$D/scan.json" --stages place,deform,templates \
		--correspondences "$T/gui-corr.json" --out "$T/cli2.json" > "$T/cli2.log" 2>&1
	r=$($PY -c '
import json, sys
d = json.load(open(sys.argv[1]))["session"]; c = json.load(open(sys.argv[2]))
gs = [s["name"] for s in d["result"]["stages"]]
ga = {r["name"]: r["rms_px_after"] for r in d["result"]["residuals"]}
ca = {r["name"]: r["rms_px_after"] for r in c["result"]["residuals"]}
ok = d["state"]["stages"]["run"] == ["place", "deform", "templates"] \
     and gs == ["place", "deform", "templates"] and "overall" in ga and ga.keys() == ca.keys() and all(abs(ga[k] - ca[k]) <= 1e-6 for k in ga)
print(ok, "stages", gs, "overall", ga.get("overall"), "cli", ca.get("overall"))' "$T/fitted.json" "$T/cli2.json")
	if [ "${r%% *}" = True ]; then
		pass "shape unchecked + Fit: ${r#True }: the GUI's residuals equal the CLI's on the same marks"
	else
		fail "fit in the GUI vs the CLI: $r"
	fi
else
	fail "the Fit button did not fit"
fi

# --- association: all points on one side, then the other ---------------
ask where assoc-sides > /dev/null
read -r _ bx by _ <<< "$LINE"
click "$bx" "$by" 1
wait_change "association mode"
for i in 6 7 8; do
	read -r _ x y <<< "${MARKS[$i]}"
	ask tex2win "$x" "$y" > /dev/null
	read -r _ wx wy <<< "$LINE"
	click "$wx" "$wy" "$([ "$i" = 8 ] && echo 3 || echo 1)"
	wait_change "$([ "$i" = 8 ] && echo "end line" || echo "add point")"
done
for i in 6 7 8; do
	read -r v _ <<< "${MARKS[$i]}"
	ask vert2win "$v" > /dev/null
	read -r _ vx vy <<< "$LINE"
	click "$vx" "$vy" 1
	wait_change "pick vertex"
done
dump sides_pending
ask where associate > /dev/null
read -r _ bx by _ <<< "$LINE"
click "$bx" "$by" 1
wait_change associate && dump sides
r=$($PY -c '
import json, sys
p = json.load(open(sys.argv[1]))["session"]["state"]; d = json.load(open(sys.argv[2]))["session"]["state"]
c = json.load(open(sys.argv[3]))["state"]["correspondences"][6:]
new = d["correspondences"][6:]
print(len(p["correspondences"]) == 6 and p["pending"] == [x["vertex"] for x in c] and d["pending"] == []
      and len(new) == 3 and [x["vertex"] for x in new] == [x["vertex"] for x in c]
      and all(abs(a["x"] - b["x"]) <= 0.75 and abs(a["y"] - b["y"]) <= 0.75 for a, b in zip(new, c)))' \
	"$T/sides_pending.json" "$T/sides.json" "$T/cli.json")
if [ "$r" = True ]; then
	pass "sides mode: 3 points, then 3 vertices pending, Associate pairs them in order as the CLI's landmark file does"
else
	fail "sides mode: pending $(q sides_pending 'd["session"]["state"]["pending"]'), after $(q sides 'd["session"]["state"]["correspondences"][6:]')"
fi

# --- the 3D view: the wheel zooms (field of view), a drag orbits --------
dump view0
read -r gx gy gw gh <<< "$(q view0 '"%(x)s %(y)s %(width)s %(height)s" % d["model_view"]["rect"]')"
read -r v _ <<< "${MARKS[0]}"
ask vert2win "$v" > /dev/null
read -r _ p0x p0y <<< "$LINE"
move "$($PY -c "print($gx + $gw / 2)")" "$($PY -c "print($gy + $gh - 40)")"
xdotool click 5
expect '^view fov ' && fov=${LINE#view fov }
drag "$($PY -c "print($gx + $gw / 2)")" "$($PY -c "print($gy + $gh - 40)")" 50 0
expect '^view orbit ' && orbit=${LINE#view orbit }
ask vert2win "$v" > /dev/null
read -r _ p1x p1y <<< "$LINE"
if [ "$fov" = 27.5 ] && [ "$($PY -c "a, e = map(float, '$orbit'.split()); print(abs(a + 20) < 1e-9 and e == 0 and abs($p1x - $p0x) > 5)")" = True ]; then
	pass "3D view: wheel widens the field of view 25 -> $fov deg, a 50 px drag orbits to azimuth/elevation $orbit, vertex $v moved ($p0x, $p0y) -> ($p1x, $p1y)"
else
	fail "3D view: fov $fov (want 27.5), orbit '$orbit' (want -20 0), vertex $v ($p0x, $p0y) -> ($p1x, $p1y)"
fi

# the Profile preset: camera on +X, so the face (+Z) turns to the view's left
ask where view-profile > /dev/null
read -r _ bx by _ <<< "$LINE"
click "$bx" "$by" 1
expect '^view preset Profile$' && dump profile
ask vert2win "$v" > /dev/null
read -r _ p2x _ <<< "$LINE"
if [ "$(q profile 'd["model_view"]["azimuth_deg"] == 90 and d["model_view"]["elevation_deg"] == 0')" = True ] &&
	[ "$($PY -c "print($p2x < $gx + $gw / 2)")" = True ]; then
	pass "the Profile button turns the 3D view to azimuth 90: vertex $v (the face's right side) is now left of the centre (x $p2x)"
else
	fail "Profile preset: $(q profile 'd["model_view"]'), vertex $v at x $p2x"
fi

# --- Ctrl+Alt+D writes the same dump to $SCANFIT_GTK_STATE -------------
xdotool key ctrl+alt+d
if expect "^state $T/hotkey.json\$" && dump hotkey_ref &&
	[ "$(q hotkey 'd["session"] == json.load(open(sys.argv[1].replace("hotkey", "hotkey_ref")))["session"]')" = True ]; then
	pass "Ctrl+Alt+D wrote the state dump to \$SCANFIT_GTK_STATE, the same session as the test hook's"
else
	fail "Ctrl+Alt+D did not write the state dump"
fi

# --- Ctrl+Q with unsaved changes asks first; Escape cancels -------------
move 100 100
xdotool key ctrl+q
if expect '^prompt unsaved$' && dialog_key "Unsaved changes" Escape '^prompt cancel$' &&
	ask state "$T/after_prompt.json" > /dev/null && [ "$(q after_prompt 'd["app"]["dirty"]')" = True ]; then
	pass "Ctrl+Q with unsaved changes asks first; Escape cancels and the window stays"
else
	fail "the unsaved-changes prompt on Ctrl+Q"
fi

# --- Ctrl+S asks where (file chooser), saves; a new app reopens it -----
xdotool key ctrl+s
if chooser "Save session" "$T/gui-session.json" "^saved $T/gui-session.json\$" && [ -s "$T/gui-session.json" ]; then
	dump saved
	pass "Ctrl+S: the file chooser saved $(basename "$T/gui-session.json") ($(stat -c %s "$T/gui-session.json") bytes)"
else
	fail "Ctrl+S did not save through the file chooser"
fi
# saved: Ctrl+Q closes at once
move 100 100
xdotool key ctrl+q
wait "$app_pid" 2>/dev/null
rc=$?
app_pid=
if [ "$rc" = 0 ]; then
	pass "saved, Ctrl+Q closes without asking; the app exits with status 0"
else
	fail "the app exited with status $rc: $(tail -5 "$T/app.err")"
fi

if [ -s "$T/gui-session.json" ]; then
	NCH=0
	if start_app --session "$T/gui-session.json"; then
		NCH=1
		dump reopened
		reopened_ok=1
		r=$($PY -c '
import json, sys
a = json.load(open(sys.argv[1]))["session"]; b = json.load(open(sys.argv[2]))["session"]
if a["state"] == b["state"] and a["result"]["residuals"] == b["result"]["residuals"]: print(True)
else: print([k for k in a["state"] if a["state"][k] != b["state"].get(k)], a["result"]["residuals"][-1], b["result"]["residuals"][-1])' \
			"$T/saved.json" "$T/reopened.json")
		if [ "$r" = True ]; then
			pass "the saved session reopens with the identical state and residuals"
		else
			fail "reopened session differs from the saved one: $r"
		fi
		# Ctrl+E exports the fitted model: the same file as scanfit export's
		xdotool key ctrl+e
		if chooser "Export model" "$T/gui.glb" "^exported $T/gui.glb\$" &&
			"$B/scanfit" export "$T/gui-session.json" --glb "$T/cli.glb" > "$T/export.log" 2>&1 &&
			cmp -s "$T/gui.glb" "$T/cli.glb"; then
			pass "Ctrl+E: the app's glb export is byte-identical to scanfit export's of the saved session ($(stat -c %s "$T/gui.glb") bytes)"
		else
			fail "Ctrl+E export: $(ls -la "$T"/*.glb 2>&1 | tr '\n' ' ') $(tail -2 "$T/export.log" 2>/dev/null)"
		fi
		# Ctrl+O: the texture chooser opens a copy (its metadata beside it)
		cp "$D/texture.png" "$T/copy.png"
		cp "$D/scan.json" "$T/copy.json"
		move 100 100
		xdotool key ctrl+o
		NCH=$((NCH + 1))
		if chooser "Open texture" "$T/copy.png" "^change $NCH open texture\$" && dump opened &&
			[ "$(q opened 'd["session"]["texture"] == sys.argv[1].replace("opened.json", "copy.png") and d["session"]["meta"].endswith("copy.json")')" = True ]; then
			pass "Ctrl+O: the file chooser opened copy.png with its metadata copy.json"
		else
			fail "Ctrl+O did not open the texture through the chooser"
		fi
		# a file that is not an image: the banner says so, nothing changes
		echo "not an image" > "$T/bad.png"
		xdotool key ctrl+o
		if chooser "Open texture" "$T/bad.png" '^error ' && dump after_bad &&
			[ "$(q after_bad 'd["session"]["texture"].endswith("copy.png") and "bad.png" in d["app"]["banner"]')" = True ]; then
			pass "a bad texture file is refused in the banner ($(q after_bad 'd["app"]["banner"]')); the open one stays"
		else
			fail "bad texture: $(q after_bad 'd["app"]["banner"], d["session"]["texture"]' 2>&1)"
		fi
		send quit
		expect '^bye$' 10
		wait "$app_pid" 2>/dev/null
		rc=$?
		app_pid=
		if [ "$rc" = 0 ]; then
			pass "the reopened app exits with status 0"
		else
			fail "the reopened app exited with status $rc: $(tail -5 "$T/app.err")"
		fi
	else
		fail "scanfit-gtk --session did not open: $(tail -5 "$T/app.err")"
	fi
fi

# sanitizer reports (SAN=1) or GTK criticals from either run
if grep -q "ERROR: AddressSanitizer\|ERROR: LeakSanitizer\|runtime error:\|Gtk-CRITICAL\|GLib-CRITICAL" "$T/app.err"; then
	fail "the app's stderr has sanitizer or GTK critical reports: $(grep -m3 "ERROR\|runtime error\|CRITICAL" "$T/app.err")"
else
	pass "no sanitizer report, no GTK/GLib critical on the app's stderr ($(wc -l < "$T/app.err") lines)"
fi
