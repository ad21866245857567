#!/usr/bin/env bash
# gui_panel.sh - scanfit-gtk's side panel in a real X window (Xvfb, XTEST
# input by xdotool): the model scale sliders and the template parameter
# sliders (a drag re-maps at every step and is one undo step at release;
# the height factor scales the fitted mesh's height exactly, the mouth's
# half-width changes the mesh and the picture, undo restores the mesh bit
# for bit), the per-organ residuals in px (the CLI's figures) and mm, and
# the colouring of the model by the residual field (its value at the marks
# is the session's own patch correction). Asserted on the app's state dump
# and event lines (host/gui/TESTING.md); it waits on lines, never sleeps.
set -u
B=$(cd "${BUILDDIR:-build}" 2>/dev/null && pwd)
PY=/usr/bin/python3

for tool in xvfb-run xdotool xauth; do
	if ! command -v "$tool" > /dev/null; then
		echo "SKIP: gui_panel: $tool is not installed (make deps installs xvfb, xauth, xdotool)"
		exit 0
	fi
done
for p in scanfit-gtk scanfit tests/fit_truth; do
	[ -x "$B/$p" ] || { echo "FAIL: $B/$p not built (make builds it with the tests: a fault of this tree, not a skip)"; exit 1; }
done
if [ -z "${GUI_PANEL_IN_XVFB:-}" ]; then
	GUI_PANEL_IN_XVFB=1 exec xvfb-run -a -s "-screen 0 1280x800x24" bash "$0" "$@"
fi
export GDK_BACKEND=x11 GTK_A11Y=none NO_AT_BRIDGE=1 GSETTINGS_BACKEND=memory
if [ "${SAN:-0}" = 1 ]; then
	export LSAN_OPTIONS="suppressions=$PWD/tests/integration/gui_lsan.supp:print_suppressions=0${LSAN_OPTIONS:+:$LSAN_OPTIONS}"
fi
T=$(mktemp -d)
. "$(dirname "$0")/../support/gui_driver.sh"
trap 'gui_stop_app; rm -rf "$T"' EXIT
pass() { echo "PASS: $*"; }
fail() { echo "FAIL: $*"; }
die() { fail "$* (the remaining steps are not run)"; exit 1; }
# drag X Y DX: press, ten motion steps, release
hdrag() {
	local x=$1 y=$2 dx=$3 i
	move "$x" "$y"
	xdotool mousedown 1
	for i in 1 2 3 4 5 6 7 8 9 10; do
		move "$($PY -c "print($x + $dx * $i / 10)")" "$y"
	done
	xdotool mouseup 1
}
# pixdiff A B X Y W H: pixels of the rectangle differing by more than 24 in a channel
pixdiff() {
	/usr/bin/convert "$1" -crop "${5}x${6}+${3}+${4}" +repage -alpha off -depth 8 "ppm:$T/a.ppm" &&
	/usr/bin/convert "$2" -crop "${5}x${6}+${3}+${4}" +repage -alpha off -depth 8 "ppm:$T/b.ppm" &&
	$PY - "$T/a.ppm" "$T/b.ppm" <<'EOF2'
import sys
def rd(p):
    d = open(p, "rb").read().split(b"\n", 3)
    return d[1], d[3]
(sa, a), (sb, b) = rd(sys.argv[1]), rd(sys.argv[2])
assert sa == sb
print(sum(1 for i in range(0, len(a), 3) if max(abs(a[i + k] - b[i + k]) for k in range(3)) > 24))
EOF2
}
# snap NAME: the window rendered in-process into $T/NAME.png
snap() { ask snapshot "$T/$1.png" > /dev/null && [ "$LINE" = "snapshot $T/$1.png" ] || { echo "    snapshot: $LINE"; return 1; }; }
NCH=0
wait_change() { NCH=$((NCH + 1)); expect "^change $NCH $1\$"; }
# a panel control's centre (scrolled into view first: the panel scrolls)
where_ctl() {
	ask where "$1" > /dev/null
	read -r _ WX WY WS <<< "$LINE"
	[ "$WX" != none ]
}

D=$T/subject
"$B/tests/fit_truth" --kind headgen --seed 3 --out "$D" > "$T/truth.log" 2>&1 ||
	die "fit_truth could not make the subject: $(tail -3 "$T/truth.log")"
# six landmarks of the face's right half, their pixels from the truth
$PY - "$D/truth.json" "$T/six.json" 17 21 36 39 48 4 <<'EOF'
import json, sys
t = json.load(open(sys.argv[1]))
lm = {l["landmark"]: l for l in t["landmarks"]}
c = [{"landmark": int(k), "x": lm[int(k)]["x"], "y": lm[int(k)]["y"]} for k in sys.argv[3:]]
json.dump({"correspondences": c}, open(sys.argv[2], "w"))
EOF
# placement and shape only: the scale acts on the mesh as it is
"$B/scanfit" fit --texture "$D/texture.png" --meta "$D/scan.json" --correspondences "$T/six.json" \
	--stages place,shape --out "$T/cli.json" --json > "$T/cli_fit.json" 2> "$T/cli.log" ||
	die "scanfit fit: $(tail -3 "$T/cli.log")"

start_app --session "$T/cli.json" || die "scanfit-gtk did not show its window: $(tail -5 "$T/app.err")"
NCH=1	# open session
dump start
[ "$(q start 'd["result"]["valid"] and len(d["params"]) >= 3')" = True ] ||
	die "start: result $(q start 'd["result"].get("valid")'), params $(q start 'len(d["params"])')"

# --- the height slider: dragged, it re-maps live, one undo step ----------
where_ctl fit || die "no fit button"
click "$WX" "$WY"
expect '^fit 0$' 60 || die "the fit did not run"
dump fitted
where_ctl scale-height || die "no scale-height slider ($LINE)"
hdrag "$WX" "$WY" 40
wait_change "set model scale" || die "the height slider's release made no session change"
dump scaled
r=$(q scaled '(lambda e: "%d %d %.9g %.9g" % (
  d["app"]["undo_steps"] - e["app"]["undo_steps"], d["app"]["remaps"] - e["app"]["remaps"],
  [t["value"] for t in d["session"]["state"]["templates"] if t["curve"] == "model" and t["param"] == "height"][0],
  (d["result"]["bounds"][4] - d["result"]["bounds"][1]) / (e["result"]["bounds"][4] - e["result"]["bounds"][1])))(
  json.load(open(sys.argv[1].replace("scaled", "fitted"))))' 2>&1)
read -r dundo dremap hv ratio <<< "$r"
ok=$($PY -c "print($dundo == 1 and $dremap >= 3 and 1.025 < $hv <= 1.25 and abs($ratio - $hv) < 1e-5)" 2>&1)
if [ "$ok" = True ]; then
	pass "height slider dragged 40 px right: model.height = $hv (right of the middle 1.025), $dremap re-maps while dragging, 1 undo step; the fitted mesh's height x$ratio (= the factor, 1e-5)"
else
	fail "height slider: $r"
fi
r=$(q scaled '(lambda e: "%.9g %.9g" % tuple((d["result"]["bounds"][k + 3] - d["result"]["bounds"][k]) / (e["result"]["bounds"][k + 3] - e["result"]["bounds"][k]) for k in (0, 2)))(
  json.load(open(sys.argv[1].replace("scaled", "fitted"))))')
read -r rw rd <<< "$r"
if [ "$($PY -c "print(abs($rw - 1) < 1e-5 and abs($rd - 1) < 1e-5)")" = True ]; then
	pass "width and depth stay (x$rw, x$rd)"
else
	fail "width and depth changed with the height: x$rw, x$rd"
fi
xdotool key ctrl+z
wait_change undo || die "ctrl+z made no change"
dump undone
if [ "$(q undone '(lambda e: d["result"]["checksum"] == e["result"]["checksum"] and not [t for t in d["session"]["state"]["templates"] if t["curve"] == "model"] and [p["value"] for p in d["params"] if p["name"] == "scale-height"] == [1])(json.load(open(sys.argv[1].replace("undone", "fitted"))))')" = True ]; then
	pass "undo removes the override, the slider is back at 1, the mesh is bit for bit the one before"
else
	fail "undo of the height slider: $(q undone 'd["session"]["state"]["templates"], [p for p in d["params"] if p["name"] == "scale-height"]')"
fi

# --- the mouth's half-width: templates on, the slider changes the mesh ---
where_ctl stage-templates || die "no templates stage box"
click "$WX" "$WY"
wait_change "fit stages" || die "the templates stage did not toggle"
where_ctl fit
click "$WX" "$WY"
expect '^fit 0$' 60 || die "the fit with templates did not run"
dump tfit
snap before || die "no snapshot"
where_ctl param-mouth.l_scale || die "no param-mouth.l_scale slider ($LINE)"
hdrag "$WX" "$WY" 50
wait_change "set template parameter" || die "the mouth slider's release made no session change"
dump tset
snap after || die "no snapshot"
r=$(q tset '(lambda e: "%d %s %d" % (d["app"]["undo_steps"] - e["app"]["undo_steps"],
  [t["value"] for t in d["session"]["state"]["templates"] if t["curve"] == "mouth" and t["param"] == "l_scale"],
  d["result"]["checksum"] != e["result"]["checksum"]))(json.load(open(sys.argv[1].replace("tset", "tfit"))))')
read -r dundo lv changed <<< "$r"
lv=${lv//[\[\]]/}
mx=$(q tset 'd["model_view"]["rect"]["x"]'); my=$(q tset 'd["model_view"]["rect"]["y"]')
mw=$(q tset 'd["model_view"]["rect"]["width"]'); mh=$(q tset 'd["model_view"]["rect"]["height"]')
ndiff=$(pixdiff "$T/before.png" "$T/after.png" "$mx" "$my" "$mw" "$mh")
if [ "$dundo" = 1 ] && [ -n "$lv" ] && [ "$($PY -c "print(1.0 < $lv <= 1.1)")" = True ] && [ "$changed" = 1 ] &&
	[ "$($PY -c "print(${ndiff:-0} >= 20)")" = True ]; then
	pass "mouth L slider dragged right: mouth.l_scale = $lv (in (1, 1.1]), 1 undo step, the mesh changed and $ndiff pixels of the 3D view (>= 20)"
else
	fail "mouth slider: undo steps $dundo, value '$lv', mesh changed $changed, $ndiff pixels changed"
fi
xdotool key ctrl+z
wait_change undo
dump tundo
if [ "$(q tundo '(lambda e: d["result"]["checksum"] == e["result"]["checksum"])(json.load(open(sys.argv[1].replace("tundo", "tfit"))))')" = True ]; then
	pass "undo of the mouth slider: the mesh is bit for bit the one before"
else
	fail "undo of the mouth slider left a different mesh"
fi

# --- residuals: px as the CLI's, mm beside them --------------------------
r=$($PY - "$T/tundo.json" "$T/cli_fit.json" <<'EOF'
import json, sys
d = json.load(open(sys.argv[1]))
res = {x["name"]: x for x in d["session"]["result"]["residuals"]}
mm = {x["organ"]: x for x in d["result"]["residuals"]}
text = d["result"]["panel_text"]
ok = "overall" in mm and mm["overall"]["n"] == 6 and sum(x["n"] for k, x in mm.items() if k != "overall") == 6
# every organ row of the panel shows its px and its mm figure
for name, x in res.items():
    row = [l.split() for l in text.splitlines() if l.split()[:1] == [name]]
    ok = ok and len(row) == 1 and abs(float(row[0][3]) - x["rms_px_after"]) <= 0.006
    if name in mm:
        ok = ok and abs(float(row[0][5]) - mm[name]["rms_mm"]) <= 0.006
# the overall median is the stage report's (same marks, same result)
st = d["session"]["result"]["stages"]
ok = ok and abs(mm["overall"]["median_mm"] - st[-1]["ray_median_mm"]) < 1e-6
print(ok, len(res), "%.3f" % mm["overall"]["rms_mm"], "%.3f" % res["overall"]["rms_px_after"])
EOF
)
read -r ok nrows rmsmm rmspx <<< "$r"
if [ "$ok" = True ]; then
	pass "residual panel: $nrows rows with px and mm (overall $rmspx px, $rmsmm mm; the organ counts add up to the 6 marks; overall median = the stage report's)"
else
	fail "residual panel: $r; $(q tundo 'd["result"]')"
fi

# --- colour by residual ------------------------------------------------------
where_ctl colour-residual || die "no colour-residual toggle"
click "$WX" "$WY"
expect '^view residual-colours 1$' || die "the toggle did not turn residual colours on"
expect '^frame model ' || die "no 3D frame after the toggle"
dump coloured
snap coloured || die "no snapshot"
r=$(q coloured '"%.6f %.6f %s" % (d["model_view"]["field_marks_max_px"], d["session"]["result"]["patch_correction_px"]["max"], d["model_view"]["residual_colours"])')
read -r fm pm on <<< "$r"
# the 3D view's pixels: the ramp's colours (saturated blue..red) instead of the skin
blue=$(/usr/bin/convert "$T/coloured.png" -crop "${mw}x${mh}+${mx}+${my}" +repage -alpha off -depth 8 txt:- |
	$PY -c '
import re, sys
n = 0
for l in sys.stdin:
    m = re.search(r"\((\d+),(\d+),(\d+)", l)
    if m:
        r, g, b = map(int, m.groups())
        n += b > 120 and b > 2 * r and b > g + 40
print(n)')
if [ "$on" = True ] && [ "$($PY -c "print(abs($fm - $pm) <= 0.01 and $blue >= 500)")" = True ]; then
	pass "colour by residual: the field's largest value at the marks is $fm px = the session's patch correction max $pm px (0.01); $blue bluish pixels in the 3D view (>= 500)"
else
	fail "colour by residual: on $on, field at the marks $fm px vs patch max $pm px, $blue bluish pixels"
fi

# --- Reset sliders: every override in one step ------------------------------
where_ctl scale-width || die "no scale-width slider"
hdrag "$WX" "$WY" -30
wait_change "set model scale" || die "the width slider's release made no session change"
where_ctl param-mouth.l_scale
hdrag "$WX" "$WY" 30
wait_change "set template parameter" || die "the mouth slider's release made no session change"
dump two
where_ctl params-reset || die "no Reset sliders button"
[ "$WS" = 1 ] || fail "Reset sliders is not sensitive with 2 overrides"
click "$WX" "$WY"
wait_change "reset parameters" || die "Reset sliders made no change"
dump reset
r=$(q reset '(lambda e: "%d %d %s %s" % (len(e["session"]["state"]["templates"]), d["app"]["undo_steps"] - e["app"]["undo_steps"],
  d["session"]["state"]["templates"] == [], all(p["value"] == p["rest"] and not p["override"] for p in d["params"])))(
  json.load(open(sys.argv[1].replace("reset", "two"))))')
read -r nbefore dundo none atrest <<< "$r"
if [ "$nbefore" = 2 ] && [ "$dundo" = 1 ] && [ "$none" = True ] && [ "$atrest" = True ]; then
	pass "Reset sliders removes both overrides in 1 undo step; every slider is back at its rest value"
else
	fail "Reset sliders: $r"
fi
gui_quit_checks gui_panel
