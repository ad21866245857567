#!/usr/bin/env bash
# calibration_status.sh - through the real CLI against the emulated station:
# a calibration that turns the arm for ~26 s keeps running when the host
# that started it dies (kill -9), `scanfit status` meanwhile answers within
# 5 s and says "calibrating", `scanfit abort` ends it, and the next status
# is the homed idle station again with the driver off (emulator record).
set -u
B=$(cd "${BUILDDIR:-build}" 2>/dev/null && pwd)
T=$(mktemp -d)
. "$(dirname "$0")/../support/emu_station.sh"
trap emu_cleanup EXIT
for p in scanstation-emu scanstationd scanfit libemu-shim.so; do
	[ -e "$B/$p" ] || { echo "FAIL: $B/$p not built (make builds it with the tests: a fault of this tree, not a skip)"; exit 1; }
done

emu_start cal --storage "$T/store" --target front --max-speed 360 --home-speed 90 \
	--accel 2000 --supersample 1 --time-samples 1 --allow-remote \
	--record "$T/record.txt" || { fail "emulator"; exit 1; }

"$B/scanfit" calibrate steps_per_rev --params '{"revolutions": 3, "speed_dps": 45}' \
	--port "$PORT" > "$T/c.out" 2> "$T/c.err" &
host=$!
EMU_PIDS="$EMU_PIDS $host"
for _ in $(seq 100); do
	grep -q "state: idle -> calibrating" "$T/cal.daemon.log" && break
	sleep 0.05
done
sleep 1
kill -KILL "$host"
wait "$host" 2>/dev/null

t0=$(date +%s.%N)
out=$("$B/scanfit" status --port "$PORT" 2>&1); rc=$?
dt=$(awk -v a="$t0" -v b="$(date +%s.%N)" 'BEGIN { printf "%.2f", b - a }')
line=$(grep -i "state" <<<"$out" | head -1)
if [ $rc -eq 0 ] && grep -q "calibrating" <<<"$out" && awk -v d="$dt" 'BEGIN { exit !(d <= 5) }'; then
	pass "scanfit status during the calibration: exit 0 in $dt s (<= 5; the calibration takes ~26 s): $line"
else
	fail "scanfit status during the calibration: exit $rc in $dt s: $(tr '\n' ' ' <<<"$out")"
fi

"$B/scanfit" abort --port "$PORT" > "$T/a.out" 2> "$T/a.err"; rc=$?
state=""
for _ in $(seq 30); do
	state=$("$B/scanfit" status --port "$PORT" 2>/dev/null)
	grep -q "calibrating" <<<"$state" || break
	sleep 0.1
done
if [ $rc -eq 0 ] && ! grep -q "calibrating" <<<"$state" && grep -q ", homed" <<<"$state" &&
   grep -q "calibration steps_per_rev aborted" "$T/cal.daemon.log"; then
	pass "scanfit abort: exit 0, then $(grep -i state <<<"$state" | head -1 | sed 's/^ *//'); daemon: $(grep -o 'calibrating -> idle ([^)]*)' "$T/cal.daemon.log")"
else
	fail "scanfit abort: exit $rc $(cat "$T/a.err"), then: $(tr '\n' ' ' <<<"$state")"
fi
# The emulator's driver line: off after it was last switched on.
last_on=$(grep "enable line=0 on" "$T/record.txt" | tail -1 | cut -d' ' -f1)
last_off=$(grep "enable line=1 off" "$T/record.txt" | tail -1 | cut -d' ' -f1)
[ -n "$last_on" ] && [ -n "$last_off" ] && awk -v a="$last_on" -v b="$last_off" 'BEGIN { exit !(b > a) }' \
	&& pass "emulator: the motor driver was switched off at $last_off after its last switch-on at $last_on" \
	|| fail "emulator: driver last on '$last_on', last off '$last_off'"
emu_stop
exit $FAILED
