#!/usr/bin/env bash
# gui_station.sh - scanfit-gtk's "From a station" panel in a real X window
# (Xvfb) against the emulated station (scanstation-emu, its serial link as a
# pty, a line paced to 460800 baud so that a download takes seconds): the
# list shows the station and its confirmation rule; Scan (clicked with
# XTEST) makes the app say it waits for the operator, and only the button
# (SIGUSR1 to the emulator) starts the arm; the download shows progress
# while the main loop keeps answering (state dumps timed); Cancel leaves no
# texture and opens nothing; Download newest resumes and opens the texture,
# whose SHA-256 is the station's. Asserted on the app's state dump and event
# lines (host/gui/TESTING.md), the truth from the station's own metadata.
set -u
B=$(cd "${BUILDDIR:-build}" 2>/dev/null && pwd)
PY=/usr/bin/python3

for tool in xvfb-run xdotool xauth; do
	if ! command -v "$tool" > /dev/null; then
		echo "SKIP: gui_station: $tool is not installed (make deps installs xvfb, xauth, xdotool)"
		exit 0
	fi
done
for p in scanfit-gtk scanfit scanstation-emu scanstationd libemu-shim.so; do
	[ -e "$B/$p" ] || { echo "FAIL: $B/$p not built (make builds it with the tests: a fault of this tree, not a skip)"; exit 1; }
done
# one X server per test script
if [ -z "${GUI_STATION_IN_XVFB:-}" ]; then
	GUI_STATION_IN_XVFB=1 exec xvfb-run -a -s "-screen 0 1280x800x24" bash "$0" "$@"
fi
export GDK_BACKEND=x11 GTK_A11Y=none NO_AT_BRIDGE=1 GSETTINGS_BACKEND=memory
if [ "${SAN:-0}" = 1 ]; then
	export LSAN_OPTIONS="suppressions=$PWD/tests/integration/gui_lsan.supp:print_suppressions=0${LSAN_OPTIONS:+:$LSAN_OPTIONS}"
fi
T=$(mktemp -d)
. "$(dirname "$0")/../support/emu_station.sh"
. "$(dirname "$0")/../support/gui_driver.sh"
trap 'gui_stop_app; emu_cleanup' EXIT
die() { fail "$* (the remaining steps are not run)"; exit 1; }

emu_start gs --storage "$T/store" --target stripes --max-speed 360 --home-speed 90 \
	--accel 2000 --supersample 1 --time-samples 1 --line-baud 460800 \
	--set safety.allow_remote_start=0 --set safety.confirm_timeout_s=60 ||
	die "emulator"

SCANS=$T/scans
start_app --port "$PORT" --scan-dir "$SCANS" || die "scanfit-gtk did not show its window: $(tail -5 "$T/app.err")"

# --- the list: found by the app's own worker at start ---------------------
expect '^station listed [0-9]+$' 30 || die "the station list did not fill"
dump listed
r=$(q listed 'len(d["station"]["stations"]) == 1 and d["station"]["stations"][0]["port"] == sys.argv[2] and d["station"]["stations"][0]["answered"] and ", homed" in d["station"]["stations"][0]["text"] and "waits for the operator" in d["station"]["stations"][0]["text"]' "$PORT")
if [ "$r" = True ]; then
	pass "the list shows the emulated station: $(q listed 'd["station"]["stations"][0]["text"]')"
else
	die "station list: $(q listed 'd["station"]')"
fi

# --- Scan: the station waits for the operator, the app says so -----------
ask where station-scan > /dev/null
read -r _ bx by sens <<< "$LINE"
[ "$sens" = 1 ] || die "the Scan button is not sensitive ($LINE)"
click "$bx" "$by" 1
expect '^station waiting [0-9]+$' 30 || die "the app did not say it waits for the operator"
dump waiting
if [ "$(q waiting 'd["station"]["waiting_operator"] and d["station"]["busy"] and d["station"]["status"].startswith("Waiting for the operator to press the scan button at the station")')" = True ]; then
	pass "Scan clicked: the app says '$(q waiting 'd["station"]["status"]')'"
else
	fail "waiting for the operator: $(q waiting 'd["station"]')"
fi
# the arm does not move without the button: the daemon's own log says it
# is armed (waiting for the button) and has not begun scanning
sleep 1	# a second of nobody at the station (the daemon's log is the truth)
last=$(grep 'state: ' "$T/gs.daemon.log" | tail -1)
if [[ $last == *"-> armed"* ]] && ! grep -q -- '-> scanning' "$T/gs.daemon.log"; then
	pass "before the button the station daemon is armed, not scanning: '${last##*state: }'"
else
	fail "station daemon before the button: '$last'"
fi
kill -USR1 "$EMU_PID"	# the operator presses the scan button
expect '^station scanned ' 120 || die "no scan stored after the button"
ID=${LINE#station scanned }

# --- the download: progress, and the window answers while it runs ----------
expect '^station progress download [1-9][0-9]* [0-9]+$' 60 || die "no download progress"
read -r _ _ _ d0 tot <<< "$LINE"
worst=0 n=0 busy_ok=1
for i in 1 2 3 4 5; do
	t0=$EPOCHREALTIME
	dump "during$i" || { busy_ok=0; break; }
	ms=$($PY -c "print(round(($EPOCHREALTIME - $t0) * 1000))")
	[ "$ms" -gt "$worst" ] && worst=$ms
	n=$((n + 1))
	[ "$(q "during$i" 'd["station"]["busy"] and 0 < d["station"]["done"] < d["station"]["total"]')" = True ] || busy_ok=0
done
if [ "$busy_ok" = 1 ] && [ "$worst" -le 1000 ]; then
	pass "during the download ($d0 of $tot bytes at first) $n state dumps answered, the slowest in $worst ms (<= 1000), each showing 0 < done < total"
else
	fail "main loop during the download: $n dumps, slowest $worst ms, busy+partial in each: $busy_ok ($(q "during$n" 'd["station"]'))"
fi
# the scan's progress went to the bar too
grep -q '^station progress download ' "$EV" && pass "the download reported its progress ($(grep -c '^station progress download ' "$EV") progress events)" ||
	fail "no download progress events"

# --- Cancel: nothing presented as done ---------------------------------
ask where station-cancel > /dev/null
read -r _ bx by sens <<< "$LINE"
click "$bx" "$by" 1
expect '^station done ' 30 || die "Cancel: the job did not end"
rc=$(echo "$LINE" | cut -d' ' -f3)
dump cancelled
tex_after=$(q cancelled 'd["session"].get("texture") or ""')
if [ "$rc" = -125 ] && [ ! -e "$SCANS/$ID.ppm" ] && [ ! -e "$SCANS/$ID.json" ] && [ -z "$tex_after" ] &&
	! grep -q '^change .* open texture$' "$EV" && ! grep -q '^station downloaded' "$EV"; then
	pass "Cancel: rc -ECANCELED, no $ID.ppm nor $ID.json, no texture opened ('$(q cancelled 'd["station"]["status"]')')"
else
	fail "Cancel: rc $rc, ppm $(ls "$SCANS" 2>&1 | tr '\n' ' '), session texture '$tex_after'"
fi

# --- Download newest: resumes, verifies, opens ----------------------------
ask where station-download > /dev/null
read -r _ bx by sens <<< "$LINE"
[ "$sens" = 1 ] || fail "Download newest is not sensitive after the cancel"
click "$bx" "$by" 1
expect '^station downloaded ' 120 || die "Download newest did not finish"
path=${LINE#station downloaded }
expect '^change [0-9]+ open texture$' 30 || die "the downloaded texture was not opened"
expect '^station done ' 30
done_text=$LINE
dump opened
"$B/scanfit" download "$ID" --port "$PORT" --out "$T/cli.ppm" --meta "$T/cli.json" > /dev/null 2> "$T/cli.err" ||
	fail "scanfit download for the truth: $(tail -2 "$T/cli.err")"
want=$($PY -c 'import json,sys; print(json.load(open(sys.argv[1]))["texture_sha256"])' "$T/cli.json")
have=$(sha256sum "$path" | cut -d' ' -f1)
if [ "$path" = "$SCANS/$ID.ppm" ] && [ "$have" = "$want" ] && cmp -s "$SCANS/$ID.json" "$T/cli.json" &&
	[ "$(q opened 'd["session"]["texture"] == sys.argv[2] and d["app"]["banner"] == ""' "$path")" = True ]; then
	pass "Download newest: $ID.ppm SHA-256 = the station's ($want), metadata = scanfit download's, opened in the session"
else
	fail "download: path $path, sha $have vs $want, session texture $(q opened 'd["session"].get("texture")')"
fi
case $done_text in
	*"(resumed)"*) pass "the download after the cancel resumed: $done_text" ;;
	*) fail "the download after the cancel did not resume: $done_text" ;;
esac
mode=$(stat -c %a "$SCANS" "$path" | tr '\n' ' ')
[ "$mode" = "700 600 " ] && pass "scan folder 700, texture 600 (biometric data: private)" || fail "modes: $mode"

# --- Cancel while the station waits for the operator: the scan is aborted
# at the station (the daemon's log says so) and no new scan is stored
ask where station-scan > /dev/null
read -r _ bx by sens <<< "$LINE"
click "$bx" "$by" 1
if expect '^station waiting [0-9]+$' 30; then
	ask where station-cancel > /dev/null
	read -r _ bx by sens <<< "$LINE"
	click "$bx" "$by" 1
	expect '^station done ' 30
	rc=$(echo "$LINE" | cut -d' ' -f3)
	nstored=$("$B/scanfit" scans --port "$PORT" 2>/dev/null | grep -c 'Z-')
	last=$(grep 'state: ' "$T/gs.daemon.log" | tail -1)
	if [ "$rc" = -125 ] && [ "$nstored" = 1 ] && [[ $last != *"-> armed"* ]] && [[ $last != *"-> scanning"* ]]; then
		pass "Cancel while waiting for the operator: rc -ECANCELED, the daemon left 'armed' ('${last##*state: }'), still $nstored scan stored"
	else
		fail "Cancel while waiting: rc $rc, $nstored scans stored, daemon '$last'"
	fi
else
	fail "the second Scan did not wait for the operator"
fi

send quit
expect '^bye$' 10 || fail "quit"
gui_stop_app
emu_stop
exit $FAILED
