#!/usr/bin/env bash
# scan_end.sh - `scanfit scan` always ends, through the real CLI and the
# emulated station: a line cut at the end of a scan's motion (the station
# stores the scan and sends its end event while the line is dead) still ends
# with "stored as ID", the id the station stored; a daemon killed (-9)
# mid-scan is reported by the emulator (stderr and records: signal 9) and
# the host says "station daemon stopped" within a bounded time.
set -u
B=$(cd "${BUILDDIR:-build}" 2>/dev/null && pwd)
T=$(mktemp -d)
. "$(dirname "$0")/../support/emu_station.sh"
trap emu_cleanup EXIT
for p in scanstation-emu scanstationd scanfit libemu-shim.so; do
	[ -e "$B/$p" ] || { echo "FAIL: $B/$p not built (make builds it with the tests: a fault of this tree, not a skip)"; exit 1; }
done
SF="$B/scanfit"
EMU_OPTS="--target stripes --height 128 --columns-per-rev 1024 --home-speed 60 --accel 2000
	--supersample 1 --time-samples 1 --allow-remote"

# --- a cut at the end of the scan: the end event is lost ---
emu_start cut --storage "$T/store-cut" $EMU_OPTS --max-speed 360 --cut-after-scan 5 \
	--record "$T/cut.rec" || { fail "emulator"; exit 1; }
timeout 60 "$SF" scan --port "$PORT" > "$T/cut.out" 2> "$T/cut.err"; rc=$?	# 900 s before
stored=$(ls "$T/store-cut" | sed -n 's/\.ppm$//p' | head -1)
id=$(head -1 "$T/cut.out")
if grep -q "link cut for 5.000 s" "$T/cut.rec"; then
	pass "the emulator cut the line at the end of the scan motion: $(grep 'link cut' "$T/cut.rec")"
else
	fail "the line was not cut: $(tail -3 "$T/cut.rec" | tr '\n' ' ')"
fi
if [ $rc -eq 0 ] && [ -n "$stored" ] && [ "$id" = "$stored" ] && grep -q "stored as $stored" "$T/cut.err"; then
	pass "scan across the cut ended with the stored id $id: $(grep 'stored as' "$T/cut.err")"
else
	fail "scan across the cut: exit $rc, printed '$id', station stored '$stored': $(tr '\n' ' ' < "$T/cut.err")"
fi
grep -q "lost the station" "$T/cut.err" && pass "the host said it lost the station during the cut" \
	|| fail "no word about the lost station: $(tr '\n' ' ' < "$T/cut.err")"
emu_stop

# --- the daemon killed mid-scan (a slow 6 s revolution) ---
emu_start dead --storage "$T/store-dead" $EMU_OPTS --max-speed 60 --record "$T/dead.rec" \
	|| { fail "emulator"; exit 1; }
"$SF" scan --port "$PORT" > "$T/dead.out" 2> "$T/dead.err" &
host=$!
EMU_PIDS="$EMU_PIDS $host"
for _ in $(seq 100); do grep -q -- "-> scanning" "$T/dead.err" && break; sleep 0.1; done
dpid=$(sed -n 's/.* daemon started pid=\([0-9]*\).*/\1/p' "$T/dead.rec")
kill -KILL "$dpid"
t0=$(date +%s.%N)
for _ in $(seq 300); do kill -0 "$host" 2>/dev/null || break; sleep 0.1; done
dt=$(echo "$(date +%s.%N) - $t0" | bc)
if kill -0 "$host" 2>/dev/null; then
	fail "scanfit scan still waiting 30 s after the daemon was killed"
	kill "$host"
fi
wait "$host"; rc=$?
if [ $rc -ne 0 ] && grep -q "station daemon stopped: pid $dpid killed by signal 9" "$T/dead.err" \
	&& [ "$(echo "$dt < 25" | bc)" = 1 ]; then
	pass "host ended (exit $rc) $dt s after the kill: $(grep '^scanfit scan' "$T/dead.err" | tail -1)"
else
	fail "host after the kill: exit $rc after $dt s: $(tr '\n' ' ' < "$T/dead.err")"
fi
grep -q "daemon stopped pid=$dpid signal=9 requested=0" "$T/dead.rec" \
	&& pass "records: $(grep 'daemon stopped' "$T/dead.rec")" \
	|| fail "no death in the records: $(tail -3 "$T/dead.rec" | tr '\n' ' ')"
grep -q "scanstation-emu: station daemon stopped: pid $dpid killed by signal 9 (SIGKILL)" "$T/dead.emu.log" \
	&& pass "emulator stderr: $(grep 'daemon stopped' "$T/dead.emu.log")" \
	|| fail "emulator stderr lacks the death: $(tr '\n' ' ' < "$T/dead.emu.log")"
emu_stop
exit $FAILED
