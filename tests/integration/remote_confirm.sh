#!/usr/bin/env bash
# remote_confirm.sh - a host-started scan on a station that requires the
# operator's confirmation: refused (exit 5, "did not confirm") when nobody
# presses the button within safety.confirm_timeout_s, and carried out when
# the operator presses it (SIGUSR1 to scanstation-emu) while it waits.
set -u
B=$(cd "${BUILDDIR:-build}" 2>/dev/null && pwd)
T=$(mktemp -d)
. "$(dirname "$0")/../support/emu_station.sh"
trap emu_cleanup EXIT
for p in scanstation-emu scanstationd scanfit libemu-shim.so; do
	[ -e "$B/$p" ] || { echo "FAIL: $B/$p not built (make builds it with the tests: a fault of this tree, not a skip)"; exit 1; }
done

emu_start confirm --storage "$T/store" --target stripes --max-speed 360 --home-speed 90 \
	--accel 2000 --supersample 1 --time-samples 1 --set safety.allow_remote_start=0 \
	--set safety.confirm_timeout_s=3 || { fail "emulator"; exit 1; }

# Nobody at the station.
t0=$(date +%s.%N)
"$B/scanfit" scan --port "$PORT" > "$T/a.out" 2> "$T/a.err"; rc=$?
dt=$(awk -v a="$t0" -v b="$(date +%s.%N)" 'BEGIN { printf "%.1f", b - a }')
# The refusal comes when the configured 3 s are up: not before, and not
# at some other timeout (connecting and the request take well under 5 s).
in_time=$(awk -v d="$dt" 'BEGIN { print (d >= 3.0 && d <= 8.0) ? 1 : 0 }')
if [ $rc -eq 5 ] && grep -qi "did not confirm" "$T/a.err" && [ "$in_time" = 1 ]; then
	pass "unconfirmed remote scan: exit 5 after $dt s (timeout 3 s: 3.0 .. 8.0): $(grep -i 'did not confirm' "$T/a.err" | head -1)"
else
	fail "unconfirmed remote scan: exit $rc after $dt s (want 5 after 3.0 .. 8.0 s): $(tr '\n' ' ' < "$T/a.err")"
fi
n=$("$B/scanfit" list --port "$PORT" 2>/dev/null | grep -c 'Z-')
[ "$n" -eq 0 ] && pass "no scan stored after the refusal ($n)" || fail "$n scans stored after the refusal"

# The operator presses the button once the station waits for it.
"$B/scanfit" scan --port "$PORT" > "$T/b.out" 2> "$T/b.err" &
host=$!
EMU_PIDS="$EMU_PIDS $host"
waited=""
for i in $(seq 100); do
	if grep -q "s left" "$T/b.err" 2>/dev/null; then waited=$i; break; fi
	sleep 0.05
done
kill -USR1 "$EMU_PID"
wait "$host"; rc=$?
if [ -n "$waited" ] && [ $rc -eq 0 ] && grep -q 'Z-' "$T/b.out"; then
	pass "confirmed remote scan: button (SIGUSR1) after $(awk -v i="$waited" 'BEGIN { print i * 0.05 }') s of waiting, exit 0, scan $(grep -o '[0-9TZ]*Z-[0-9]*' "$T/b.out" | head -1)"
else
	fail "confirmed remote scan: waited '$waited', exit $rc: $(tr '\n' ' ' < "$T/b.err")"
fi
grep -q "operator: scan button pressed" "$T/confirm.daemon.log" && pass "the daemon saw the button press" \
	|| fail "the daemon log has no button press"

# Calibration that moves the arm follows the same rule.
"$B/scanfit" calibrate steps_per_rev --port "$PORT" > /dev/null 2> "$T/c.err"; rc=$?
[ $rc -eq 5 ] && grep -q "did not confirm" "$T/c.err" \
	&& pass "unconfirmed remote calibration: exit 5: $(grep -o 'calibration steps_per_rev: the operator did not confirm[^(]*' "$T/c.err")" \
	|| fail "unconfirmed remote calibration: exit $rc: $(tr '\n' ' ' < "$T/c.err")"

# SIGUSR2 opens the e-stop chain (fault latched), again closes it.
kill -USR2 "$EMU_PID"; sleep 0.5
s1=$("$B/scanfit" status --port "$PORT" 2>&1)
kill -USR2 "$EMU_PID"; sleep 0.5
s2=$("$B/scanfit" status --port "$PORT" 2>&1)
if grep -q "e-stop chain OPEN" <<<"$s1" && grep -q "^fault:" <<<"$s1" &&
   grep -q "e-stop chain closed" <<<"$s2"; then
	pass "SIGUSR2: chain OPEN with '$(grep '^fault:' <<<"$s1" | head -1)', SIGUSR2 again: closed"
else
	fail "SIGUSR2 e-stop toggle: '$(tr '\n' ' ' <<<"$s1")' then '$(tr '\n' ' ' <<<"$s2")'"
fi
emu_stop
exit $FAILED
