#!/usr/bin/env bash
# gui_suggest.sh - scanfit-gtk's automatic landmarks as suggestions, in a
# real X window (Xvfb, XTEST input by xdotool), on a photo: the finder runs
# off the main loop (the app answers while it works), its points are the
# CLI's `scanfit landmarks` points and change nothing in the session until
# accepted; one is accepted by click + Return (one undo step), one rejected
# by click + Delete (no session change), one dragged and then all accepted
# at once (one undo step, the dragged one where it was dropped); undo takes
# them back. Asserted on the app's state dump and event lines
# (host/gui/TESTING.md), the truth from the CLI.
set -u
B=$(cd "${BUILDDIR:-build}" 2>/dev/null && pwd)
PY=/usr/bin/python3
G=/usr/share/matplotlib/mpl-data/sample_data/grace_hopper.jpg

for tool in xvfb-run xdotool xauth; do
	if ! command -v "$tool" > /dev/null; then
		echo "SKIP: gui_suggest: $tool is not installed (make deps installs xvfb, xauth, xdotool)"
		exit 0
	fi
done
for p in scanfit-gtk scanfit; do
	[ -x "$B/$p" ] || { echo "FAIL: $B/$p not built (make builds it with the tests: a fault of this tree, not a skip)"; exit 1; }
done
if [ ! -r "$G" ]; then
	echo "SKIP: gui_suggest: $G is missing (python3-matplotlib, make deps)"
	exit 0
fi
if [ -z "${GUI_SUGGEST_IN_XVFB:-}" ]; then
	GUI_SUGGEST_IN_XVFB=1 exec xvfb-run -a -s "-screen 0 1280x800x24" bash "$0" "$@"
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
NCH=0
wait_change() { NCH=$((NCH + 1)); expect "^change $NCH $1\$"; }
drag() {
	local x=$1 y=$2 dx=$3 dy=$4 i
	move "$x" "$y"
	xdotool mousedown 1
	for i in 1 2 3 4 5 6 7 8 9 10; do
		move "$($PY -c "print($x + $dx * $i / 10)")" "$($PY -c "print($y + $dy * $i / 10)")"
	done
	xdotool mouseup 1
}
# sug NAME L FIELD: a suggestion's field by landmark id in dump NAME
sug() { q "$1" '[p[sys.argv[3]] for p in d["suggestions"]["points"] if p["landmark"] == int(sys.argv[2])][0]' "$2" "$3"; }
# at NAME L: the window position of suggestion L into SX SY
at() { ask tex2win "$(sug "$1" "$2" x)" "$(sug "$1" "$2" y)" > /dev/null; read -r _ SX SY <<< "$LINE"; }

# the truth: the CLI's detector on the same photo
if ! "$B/scanfit" landmarks "$G" --no-meta --out "$T/cli.json" > "$T/cli.log" 2>&1; then
	rc=$?
	if [ "$rc" = 6 ]; then
		echo "SKIP: gui_suggest: the landmark model or runtime is missing: $(tail -1 "$T/cli.log")"
		exit 0
	fi
	die "scanfit landmarks: exit $rc $(tail -2 "$T/cli.log")"
fi

start_app --texture "$G" || die "scanfit-gtk did not show its window: $(tail -5 "$T/app.err")"
NCH=2	# open model, open texture
dump start
ask where suggest-find > /dev/null
read -r _ bx by sens <<< "$LINE"
[ "$sens" = 1 ] || die "Suggest landmarks is not sensitive ($LINE)"
click "$bx" "$by"
expect '^suggest start$' || die "the button did not start the finder"
# the main loop answers while the finder runs: the button is insensitive now
send where suggest-find
expect '^(where|suggest done) ' 60
first=$LINE
if [ "${first%% *}" = where ]; then
	expect '^suggest done ' 60 || die "the finder did not end"
fi
read -r _ _ frc nsug <<< "$LINE"
if [ "${first%% *}" = where ] && [ "${first##* }" = 0 ]; then
	pass "while the finder ran the app answered (the button insensitive: $first)"
else
	fail "the app did not answer while the finder ran, or the button stayed sensitive ($first)"
fi
[ "$frc" = 0 ] || die "the finder failed ($frc): $(grep '^error' "$EV" | tail -1)"
dump found
r=$($PY - "$T/found.json" "$T/cli.json" <<'EOF'
import json, sys
d = json.load(open(sys.argv[1])); c = json.load(open(sys.argv[2]))
cli = {p["landmark"]: p for p in c["correspondences"]}
pts = d["suggestions"]["points"]
err = max(max(abs(p["x"] - cli[p["landmark"]]["x"]), abs(p["y"] - cli[p["landmark"]]["y"])) for p in pts)
verts = [p["vertex"] for p in pts]
print(len(pts), "%.2g" % err, len(set(verts)) == len(verts),
      d["session"]["state"]["correspondences"] == [] and d["app"]["undo_steps"] == 0)
EOF
)
read -r n err uniq untouched <<< "$r"
if [ "$n" = "$nsug" ] && [ "$n" -ge 40 ] && [ "$($PY -c "print($err <= 1e-6)")" = True ] && [ "$uniq" = True ] && [ "$untouched" = True ]; then
	pass "$n suggestions (>= 40 of the built-in head's landmarks), each at the CLI's point (max diff $err px), distinct vertices; the session is untouched"
else
	fail "suggestions: $r (the finder said $nsug)"
fi

# --- click + Return accepts one (one undo step) ------------------------------
at found 30
click "$SX" "$SY"
expect '^suggest select 30$' || die "a click on suggestion 30 did not select it"
xdotool key Return
wait_change "accept landmark" || die "Return did not accept the suggestion"
dump one
r=$(q one '(lambda c: "%d %d %d %s" % (len(d["session"]["state"]["correspondences"]), d["app"]["undo_steps"], len(d["suggestions"]["points"]),
  c["vertex"] == [p["vertex"] for p in json.load(open(sys.argv[1].replace("one", "found")))["suggestions"]["points"] if p["landmark"] == 30][0]
  and [c["x"], c["y"]] == [[p["x"], p["y"]] for p in json.load(open(sys.argv[1].replace("one", "found")))["suggestions"]["points"] if p["landmark"] == 30][0]))(
  d["session"]["state"]["correspondences"][0])')
read -r nc nu ns same <<< "$r"
if [ "$nc" = 1 ] && [ "$nu" = 1 ] && [ "$ns" = $((n - 1)) ] && [ "$same" = True ]; then
	pass "click + Return: suggestion 30 became correspondence 1 at its point and vertex, 1 undo step, $ns suggestions left"
else
	fail "accept one: $r"
fi

# --- click + Delete rejects one (the session does not change) ----------------
at one 8
click "$SX" "$SY"
expect '^suggest select 8$' || die "a click on suggestion 8 did not select it"
xdotool key Delete
expect '^suggest reject 8$' || die "Delete did not reject suggestion 8"
dump rejected
if [ "$(q rejected 'len(d["suggestions"]["points"]) == int(sys.argv[2]) and 8 not in [p["landmark"] for p in d["suggestions"]["points"]] and d["app"]["undo_steps"] == 1 and d["app"]["changes"] == 3' "$((n - 2))")" = True ]; then
	pass "click + Delete: suggestion 8 is gone, the session did not change (1 undo step, 3 changes)"
else
	fail "reject: $(q rejected 'len(d["suggestions"]["points"]), d["app"]')"
fi

# --- drag one, then accept all (one undo step) -------------------------------
x0=$(sug rejected 36 x) y0=$(sug rejected 36 y)
zoom=$(q rejected 'd["texture_view"]["zoom"]')
at rejected 36
drag "$SX" "$SY" 15 -6
expect '^suggest moved 36 ' || die "dragging suggestion 36 did not move it"
dump dragged
x1=$(sug dragged 36 x) y1=$(sug dragged 36 y)
if [ "$($PY -c "print(abs(($x1 - $x0) * $zoom - 15) <= 1 and abs(($y1 - $y0) * $zoom + 6) <= 1 and $(q dragged 'd["app"]["undo_steps"]') == 1)")" = True ]; then
	pass "a 15, -6 px drag moved suggestion 36 by ($($PY -c "print('%.2f, %.2f' % (($x1 - $x0) * $zoom, ($y1 - $y0) * $zoom))")) window px (± 1) without a session change"
else
	fail "drag of suggestion 36: ($x0, $y0) -> ($x1, $y1) at zoom $zoom"
fi
ask where suggest-accept-all > /dev/null
read -r _ bx by _ <<< "$LINE"
click "$bx" "$by"
wait_change "accept landmarks" || die "Accept all made no change"
dump all
r=$(q all '"%d %d %d %s" % (len(d["session"]["state"]["correspondences"]), d["app"]["undo_steps"], len(d["suggestions"]["points"]),
  [[c["x"], c["y"]] for c in d["session"]["state"]["correspondences"] if c["vertex"] == int(sys.argv[2])] == [[float(sys.argv[3]), float(sys.argv[4])]])' \
  "$(sug dragged 36 vertex)" "$x1" "$y1")
read -r nc nu ns moved <<< "$r"
if [ "$nc" = $((n - 1)) ] && [ "$nu" = 2 ] && [ "$ns" = 0 ] && [ "$moved" = True ]; then
	pass "Accept all: $((n - 2)) more correspondences in 1 undo step ($nc in all), landmark 36 where it was dropped"
else
	fail "accept all: $r"
fi
xdotool key ctrl+z
wait_change undo || die "ctrl+z"
dump undone
if [ "$(q undone 'len(d["session"]["state"]["correspondences"])')" = 1 ]; then
	pass "undo takes the accepted-all back at once (1 correspondence left)"
else
	fail "undo of accept all: $(q undone 'len(d["session"]["state"]["correspondences"])') correspondences"
fi
gui_quit_checks "gui_suggest (photo)"

# --- no face: the finder's refusal is in the banner, the app goes on ----------
/usr/bin/convert -size 320x240 xc:gray60 "$T/noface.png" || die "convert"
start_app --texture "$T/noface.png" || die "scanfit-gtk did not show its window on a plain image"
ask where suggest-find > /dev/null
read -r _ bx by _ <<< "$LINE"
click "$bx" "$by"
# the banner's error line comes first, then the job's end
expect '^error ' 60 || die "the finder's refusal on a plain image is not in the banner"
err=$LINE
expect '^suggest done ' || die "the finder did not end on a plain image"
rc=${LINE#suggest done }
dump noface
if [ "$rc" = -3 ] && [[ $err == *"no face"* ]] && [ "$(q noface 'd["suggestions"]["points"] == [] and d["session"]["state"]["correspondences"] == [] and d["suggestions"]["running"] is False')" = True ]; then
	pass "a plain image: the finder refuses (-ESRCH) in the banner ($err), no suggestion, the app answers"
else
	fail "no face: rc $rc, banner '$err', $(q noface 'd["suggestions"]')"
fi
gui_quit_checks gui_suggest
