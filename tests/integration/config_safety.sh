#!/usr/bin/env bash
# config_safety.sh - the station's safety and reachability belong to the
# station: through the real CLI against the emulated station, the host's
# 'config set' of a station-only key (safety.*, the arm's speed, acceleration
# and stall tolerance, devices, paths) is refused
# (exit 5, message naming the key), station.conf is unchanged and the
# station behaves as before (a host scan still waits for the operator);
# 'config get' marks the station-only keys; negative values are taken
# (also after --); the daemon refuses to start on a system directory as
# its store or /dev/null as its camera (exit 1, message naming the key).
set -u
B=$(cd "${BUILDDIR:-build}" 2>/dev/null && pwd)
T=$(mktemp -d)
. "$(dirname "$0")/../support/emu_station.sh"
trap emu_cleanup EXIT
for p in scanstation-emu scanstationd scanfit libemu-shim.so; do
	[ -e "$B/$p" ] || { echo "FAIL: $B/$p not built (make builds it with the tests: a fault of this tree, not a skip)"; exit 1; }
done

emu_start safe --storage "$T/store" --target stripes --max-speed 360 --home-speed 90 \
	--accel 2000 --supersample 1 --time-samples 1 --set safety.allow_remote_start=0 \
	--set safety.confirm_timeout_s=2 || { fail "emulator"; exit 1; }
CONF=$T/station.conf
[ -f "$CONF" ] || { fail "no station.conf at $CONF"; exit 1; }
sum0=$(sha256sum < "$CONF")

# config get: every station-only key marked, no other.
"$B/scanfit" config get --port "$PORT" > "$T/get.out" 2> "$T/get.err"; rc=$?
marked=$(grep '# station-only$' "$T/get.out" | cut -d= -f1 | tr '\n' ' ')
want="board.pinmap motor.max_speed_dps motor.accel_dps2 motor.home_speed_dps motor.stall_tolerance_deg camera.device storage.dir link.device safety.allow_remote_start safety.confirm_timeout_s "
if [ $rc -eq 0 ] && [ "$marked" = "$want" ] && [ "$(wc -l < "$T/get.out")" -gt 20 ]; then
	pass "config get: exit 0, $(wc -l < "$T/get.out") keys, station-only marked: $marked"
else
	fail "config get: exit $rc, marked '$marked' (want '$want'): $(head -c 300 "$T/get.err")"
fi
out=$("$B/scanfit" config get safety.allow_remote_start --port "$PORT" 2>&1); rc=$?
[ $rc -eq 0 ] && [ "$out" = "safety.allow_remote_start=no  # station-only" ] \
	&& pass "config get safety.allow_remote_start: '$out'" \
	|| fail "config get safety.allow_remote_start: exit $rc '$out'"
out=$("$B/scanfit" config get motor.max_speed_dps --port "$PORT" 2>&1); rc=$?
[ $rc -eq 0 ] && [ "$out" = "motor.max_speed_dps=360  # station-only" ] \
	&& pass "config get motor.max_speed_dps (station-only: it bounds the arm's speed): '$out'" \
	|| fail "config get motor.max_speed_dps: exit $rc '$out'"

# Each station-only key refused from the host, whatever the value.
refuse() {	# key value
	"$B/scanfit" config set "$1" "$2" --port "$PORT" > "$T/set.out" 2> "$T/set.err"; rc=$?
	if [ $rc -eq 5 ] && grep -q "DENIED: $1 is station-only" "$T/set.err" &&
	   grep -q "edit $CONF at the station" "$T/set.err" && [ ! -s "$T/set.out" ]; then
		pass "config set $1 $2: exit 5: $(cut -c1-110 "$T/set.err")..."
	else
		fail "config set $1 $2: exit $rc: $(cat "$T/set.out" "$T/set.err" | tr '\n' ' ')"
	fi
}
refuse safety.allow_remote_start yes
refuse safety.confirm_timeout_s 3600
refuse link.device /dev/null
refuse camera.device /dev/null
refuse storage.dir /etc
refuse board.pinmap /etc/passwd
refuse motor.max_speed_dps 720
refuse motor.accel_dps2 10000
refuse motor.home_speed_dps 720
refuse motor.stall_tolerance_deg 45
[ "$(sha256sum < "$CONF")" = "$sum0" ] && pass "station.conf unchanged after 10 refused sets" \
	|| fail "station.conf changed: $(diff <(echo) "$CONF" | head -5)"
grep -q "refused (station-only)" "$T/safe.daemon.log" \
	&& pass "the daemon logged the refusals ($(grep -c 'refused (station-only)' "$T/safe.daemon.log"))" \
	|| fail "the daemon log has no refusal"
out=$("$B/scanfit" status --port "$PORT" 2>&1)
grep -q "host-started scans wait for the operator's button" <<<"$out" \
	&& pass "status after the refusal: $(grep '^remote:' <<<"$out")" \
	|| fail "status after the refusal: $(tr '\n' ' ' <<<"$out")"

# The station's behaviour is unchanged: a host scan still waits for the operator.
"$B/scanfit" scan --port "$PORT" > "$T/scan.out" 2> "$T/scan.err"; rc=$?
if [ $rc -eq 5 ] && grep -q "Waiting for the operator" "$T/scan.err" &&
   grep -qi "did not confirm" "$T/scan.err"; then
	pass "host scan after the refused set: waited for the operator, exit 5: $(grep -i 'did not confirm' "$T/scan.err" | head -1)"
else
	fail "host scan after the refused set: exit $rc: $(tr '\n' ' ' < "$T/scan.err")"
fi

# Negative numbers are values, not options (also after --).
out=$("$B/scanfit" config set motor.home_offset_deg -3.5 --port "$PORT" 2>&1); rc=$?
[ $rc -eq 0 ] && [ "$out" = "motor.home_offset_deg=-3.5" ] && grep -Eq '^home_offset_deg = -3.5$' "$CONF" \
	&& pass "config set motor.home_offset_deg -3.5: exit 0, '$out', saved as '$(grep '^home_offset_deg' "$CONF")'" \
	|| fail "config set motor.home_offset_deg -3.5: exit $rc '$out'"
out=$("$B/scanfit" config set --port "$PORT" -- motor.home_offset_deg -2.25 2>&1); rc=$?
[ $rc -eq 0 ] && [ "$out" = "motor.home_offset_deg=-2.25" ] \
	&& pass "config set --port P -- motor.home_offset_deg -2.25: '$out'" \
	|| fail "config set ... -- motor.home_offset_deg -2.25: exit $rc '$out'"
out=$("$B/scanfit" config get motor.home_offset_deg --port "$PORT" 2>&1)
[ "$out" = "motor.home_offset_deg=-2.25" ] && pass "read back: '$out'" || fail "read back: '$out'"
out=$("$B/scanfit" config set motor.home_offset_deg -400 --port "$PORT" 2>&1); rc=$?
[ $rc -eq 5 ] && grep -q "motor.home_offset_deg: -400 is out of range \[-360, 360\]" <<<"$out" \
	&& pass "config set motor.home_offset_deg -400: exit 5: $out" \
	|| fail "config set motor.home_offset_deg -400: exit $rc '$out'"
out=$("$B/scanfit" config set motor.home_offset_deg --port "$PORT" 2>&1); rc=$?
[ $rc -eq 2 ] && grep -q "usage: scanfit config" <<<"$out" \
	&& pass "config set without a value: exit 2" || fail "config set without a value: exit $rc '$out'"
out=$("$B/scanfit" status --timeout -3 --port "$PORT" 2>&1); rc=$?
[ $rc -eq 2 ] && grep -q -- "--timeout takes seconds" <<<"$out" \
	&& pass "an option's negative argument is still its argument: --timeout -3 -> exit 2" \
	|| fail "--timeout -3: exit $rc '$out'"
emu_stop

# The station itself refuses to start on a system directory or a non-camera.
start_refused() {	# file name, what, expected message, emulator options...
	local name=$1 what=$2 want=$3
	shift 3
	timeout 30 "$B/scanstation-emu" --pty-link "$T/$name.port" --workdir "$T" \
		--daemon-log "$T/$name.daemon.log" "$@" > "$T/$name.emu.log" 2>&1; rc=$?
	if [ $rc -ne 0 ] && grep -q "$want" "$T/$name.daemon.log"; then
		pass "daemon start with $what: refused (emulator exit $rc): $(grep -o "error: .*" "$T/$name.daemon.log" | head -1)"
	else
		fail "daemon start with $what: exit $rc: $(tail -n 2 "$T/$name.daemon.log" | tr '\n' ' ')"
	fi
}
start_refused etc "storage /etc" "storage.dir: /etc is the system directory /etc" --storage /etc
start_refused null "camera /dev/null" "camera.device: /dev/null: device 1:3 is not a V4L2 video device" \
	--storage "$T/store2" --set camera.device=/dev/null
emu_sanitizer_check
exit $FAILED
