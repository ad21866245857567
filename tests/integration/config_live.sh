#!/usr/bin/env bash
# config_live.sh - through the real CLI against the emulated station: a key
# the running station can take on (camera.exposure_us) is in force at once:
# the emulated sensor's grey level (measured by `scanfit calibrate exposure`)
# follows the new exposure without a restart, and neither the reply to
# `config set` nor `config get` mentions a restart; a key it cannot
# (camera.buffers: the capture is set up at start) is saved to station.conf
# and says "applies at restart (running: OLD)" in the reply and in
# `config get`, and the dump marks exactly the keys that apply at restart.
set -u
B=$(cd "${BUILDDIR:-build}" 2>/dev/null && pwd)
T=$(mktemp -d)
. "$(dirname "$0")/../support/emu_station.sh"
trap emu_cleanup EXIT
for p in scanstation-emu scanstationd scanfit libemu-shim.so; do
	[ -e "$B/$p" ] || { echo "FAIL: $B/$p not built (make builds it with the tests: a fault of this tree, not a skip)"; exit 1; }
done
command -v jq >/dev/null || { echo "FAIL: jq not installed (make deps installs it)"; exit 1; }

emu_start live --storage "$T/store" --target grey --max-speed 360 --home-speed 90 \
	--accel 2000 --supersample 1 --time-samples 1 --allow-remote \
	--set camera.exposure_us=600 || { fail "emulator"; exit 1; }
CONF=$T/station.conf

level() {	# the emulated sensor's grey level 0..1 at the exposure in force
	"$B/scanfit" calibrate exposure --port "$PORT" 2> "$T/lvl.err" | jq -r '.exposure.measured'
}

# 1. Live: exposure. A linear sensor: the level scales with the exposure.
l1=$(level)
out=$("$B/scanfit" config set camera.exposure_us 400 --port "$PORT" 2> "$T/set1.err"); rc=$?
[ $rc -eq 0 ] && [ "$out" = "camera.exposure_us=400" ] \
	&& pass "config set camera.exposure_us 400: exit 0, '$out' (no restart note)" \
	|| fail "config set camera.exposure_us 400: exit $rc, '$out' $(cat "$T/set1.err")"
l2=$(level)
ratio=$(awk -v a="$l1" -v b="$l2" 'BEGIN { if (a > 0) printf "%.4f", b / a; else print "nan" }')
awk -v r="$ratio" 'BEGIN { exit !(r > 0.6367 && r < 0.6967) }' \
	&& pass "exposure in force without a restart: grey level $l1 at 600 us -> $l2 at 400 us, ratio $ratio (400/600 = 0.667 +- 0.03)" \
	|| fail "exposure not in force: level $l1 at 600 us -> '$l2' after setting 400 us (ratio $ratio, want 0.667): $(cat "$T/lvl.err")"
grep -q "camera: exposure now 400 us" "$T/live.daemon.log" \
	&& pass "daemon log: $(grep -o 'camera: exposure now 400 us' "$T/live.daemon.log" | head -1)" \
	|| fail "daemon log has no 'camera: exposure now 400 us'"
out=$("$B/scanfit" config get scan.columns_per_rev --port "$PORT" 2>&1); rc=$?
[ $rc -eq 0 ] && [[ "$out" =~ ^scan.columns_per_rev=[0-9]+$ ]] \
	&& pass "config get scan.columns_per_rev (live): '$out'" \
	|| fail "config get scan.columns_per_rev: exit $rc '$out'"

# The exposure calibration's new exposure (proposed from level $l2 at 400
# us for the target level 0.5) is in force at once too.
prop=$(jq -r '.exposure.exposure_us' < <("$B/scanfit" calibrate exposure --port "$PORT" 2>/dev/null))
l3=$(level)
awk -v l="$l3" 'BEGIN { exit !(l > 0.475 && l < 0.525) }' \
	&& pass "calibrated exposure in force without a restart: level $l3 at the proposed $prop us (0.5 +- 5 %)" \
	|| fail "calibrated exposure: level '$l3' after the proposal of '$prop' us (want 0.5 +- 5 %)"

# 2. At restart: the capture's buffers are set up when the daemon starts.
out=$("$B/scanfit" config set camera.buffers 6 --port "$PORT" 2> "$T/set2.err"); rc=$?
[ $rc -eq 0 ] && [ "$out" = "camera.buffers=6  # applies at restart (running: 4)" ] \
	&& pass "config set camera.buffers 6: exit 0, '$out'" \
	|| fail "config set camera.buffers 6: exit $rc, '$out' $(cat "$T/set2.err")"
out=$("$B/scanfit" config get camera.buffers --port "$PORT" 2>&1); rc=$?
[ $rc -eq 0 ] && [ "$out" = "camera.buffers=6  # applies at restart (running: 4)" ] \
	&& pass "config get camera.buffers: '$out'" \
	|| fail "config get camera.buffers: exit $rc '$out'"
grep -Eq '^buffers *= *6$' "$CONF" && pass "station.conf has buffers = 6 (saved for the restart)" \
	|| fail "station.conf: $(grep buffers "$CONF")"
# Unchanged at-restart key: marked, without a running value.
out=$("$B/scanfit" config get camera.width --port "$PORT" 2>&1); rc=$?
[ $rc -eq 0 ] && [[ "$out" =~ ^camera.width=[0-9]+\ \ #\ applies\ at\ restart$ ]] \
	&& pass "config get camera.width: '$out'" \
	|| fail "config get camera.width: exit $rc '$out'"

# 3. The dump: exactly the keys that are neither live nor station-only are
# marked.
"$B/scanfit" config get --port "$PORT" > "$T/get.out" 2> "$T/get.err"; rc=$?
marked=$(grep '# applies at restart' "$T/get.out" | cut -d= -f1 | tr '\n' ' ')
want="board.id motor.full_steps_per_rev motor.microsteps motor.gear_ratio motor.home_on_boot camera.pixel_format camera.width camera.height camera.slit_x camera.slit_width camera.buffers storage.limit_mb link.baud "
[ $rc -eq 0 ] && [ "$marked" = "$want" ] && grep -Eqx "camera.exposure_us=[0-9]+" "$T/get.out" \
	&& pass "config get: marked as applying at restart: $marked; $(grep exposure_us "$T/get.out") unmarked" \
	|| fail "config get: exit $rc, marked '$marked' (want '$want'), $(grep exposure_us "$T/get.out")"
emu_stop
exit $FAILED
