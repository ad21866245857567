#!/usr/bin/env bash
# pairing_link.sh - issue 11 over the emulated serial link with the real
# daemon and scanfit: a paired host's session is Noise KK encrypted (both
# logs say so) and works; an unpaired host gets "not paired" for every
# station command and the station's application never sees them (no scan is
# deleted, the arm does not move, nothing is logged as served); a station
# whose key differs from the one pinned under its board id (a man in the
# middle with its own keys) is refused with a message that says so.
set -u
B=$(cd "${BUILDDIR:-build}" && pwd)
T=$(mktemp -d /tmp/pairing_link.XXXXXX)
. "$(dirname "$0")/../support/emu_station.sh"
trap emu_cleanup EXIT
for p in scanstation-emu scanstationd scanfit libemu-shim.so; do
	[ -e "$B/$p" ] || { echo "FAIL: $B/$p not built"; exit 1; }
done
NP="not paired: press and hold the scan button at the station, then run scanfit pair"

# 1. paired (the fixture): encrypted and working
EMU_OPTS="--target stripes --height 128 --columns-per-rev 1024 --home-speed 60 --accel 2000
	--supersample 1 --time-samples 1 --allow-remote"
# shellcheck disable=SC2086 # options are words
if emu_start paired --storage "$T/store" $EMU_OPTS; then
	out=$("$B/scanfit" status --port "$PORT" 2>&1); rc=$?
	[ $rc -eq 0 ] && grep -q "homed" <<<"$out" && pass "paired host: scanfit status works" ||
		fail "paired host: status exit $rc: $out"
	grep -q "encrypted (Noise KK with host" "$T/paired.daemon.log" &&
		pass "the daemon logs the session as encrypted: $(grep -m1 -o 'session [0-9a-f]* encrypted (Noise KK with host[^)]*)' "$T/paired.daemon.log")" ||
		fail "no 'encrypted (Noise KK' in the daemon log: $(grep link "$T/paired.daemon.log" | tail -3)"
	out=$("$B/scanfit" -v status --port "$PORT" 2>&1)
	grep -q "encrypted (Noise KK with station" <<<"$out" &&
		pass "scanfit -v logs its session as encrypted" || fail "scanfit -v: $out"
	# a stored scan for the unpaired host to try to delete
	out=$(timeout 120 "$B/scanfit" scan --port "$PORT" 2>&1 | tail -1)
	id=$("$B/scanfit" scans --port "$PORT" 2>/dev/null | grep -o '^[0-9TZ-]*' | head -1)
	[ -n "$id" ] && pass "paired host: scanned and listed $id" || fail "no scan stored: $out"
	emu_stop
else
	fail "paired emulator did not start"
fi

# 2. the same station, unpaired host user (its own key, nothing pinned)
if EMU_XDG=$T/xdg-stranger EMU_PAIR=0 emu_start unpaired --storage "$T/store"; then
	n=0 bad=""
	for cmd in "status" "home" "scans" "scans delete ${id:-X}" "download ${id:-latest} --out $T/x.png" \
		"config get" "config set log.level debug" "scan --no-wait" "abort" "reset" \
		"calibrate camera" "logs --seconds 1"; do
		# shellcheck disable=SC2086 # cmd is words
		out=$(timeout 30 "$B/scanfit" $cmd --port "$PORT" 2>&1); rc=$?
		n=$((n + 1))
		if [ $rc -eq 0 ] || ! grep -q "$NP" <<<"$out"; then bad="$bad [$cmd: exit $rc: $(tail -1 <<<"$out")]"; fi
	done
	[ -z "$bad" ] && pass "unpaired host: all $n station commands fail with '$NP'" ||
		fail "unpaired host got more than 'not paired':$bad"
	[ ! -e "$T/x.png" ] && pass "unpaired host: no file downloaded" || fail "unpaired host downloaded $T/x.png"
	[ -n "${id:-}" ] && ls -R "$T/store" | grep -qF "$id" &&
		pass "unpaired host: scan $id still stored" || fail "scan ${id:-?} gone from the store: $(ls "$T/store")"
	# what the daemon did after its start-up homing: only sessions
	served=$(sed -n '/state: homing -> idle/,$p' "$T/unpaired.daemon.log" | tail -n +2 |
		grep -v "link .*: session .* \(up with\|ended\)\|is not paired: every request is refused" | grep -c .)
	grep -q "is not paired: every request is refused" "$T/unpaired.daemon.log" && [ "$served" -eq 0 ] &&
		pass "the daemon logs the host as not paired and did nothing else after homing" ||
		fail "daemon did more for an unpaired host: $(sed -n '/state: homing -> idle/,$p' "$T/unpaired.daemon.log" | tail -n +2 | grep -v 'session\|not paired' | head -5)"
	emu_stop
else
	fail "unpaired emulator did not start"
fi

# 3. a station with another key under the pinned board id (a man in the middle)
if EMU_PAIR=0 emu_start impostor --storage "$T/store-impostor"; then
	out=$(timeout 30 "$B/scanfit" status --port "$PORT" 2>&1); rc=$?
	[ $rc -ne 0 ] && grep -q "is not the one pinned when it was paired: refused" <<<"$out" &&
		pass "changed station key refused: exit $rc: $(grep -o 'station emu-station presented.*refused' <<<"$out")" ||
		fail "changed key: exit $rc: $out"
	emu_stop
else
	fail "impostor emulator did not start"
fi
# 4. scanfit unpair: the station forgets this host, the host its pin
if emu_start unpairing --storage "$T/store"; then
	key=$(awk '{print $1}' "$T/store/identity/allowed_hosts" | grep -v '^#' | head -1)
	out=$("$B/scanfit" unpair --port "$PORT" 2>&1); rc=$?
	[ $rc -eq 0 ] && grep -q "^unpaired: station emu-station" <<<"$out" &&
		pass "scanfit unpair: $out" || fail "scanfit unpair: exit $rc: $out"
	grep -q "$key" "$T/store/identity/allowed_hosts" && fail "the host's key is still on the allow-list" ||
		pass "the station's allow-list no longer has the host's key"
	[ -z "$(grep -v '^#' "$T/xdg/scanfit/stations")" ] && pass "the host's pin file is empty" ||
		fail "pins left: $(cat "$T/xdg/scanfit/stations")"
	out=$("$B/scanfit" scans --port "$PORT" 2>&1); rc=$?
	[ $rc -ne 0 ] && grep -q "$NP" <<<"$out" && pass "after unpair: scans refused, 'not paired'" ||
		fail "after unpair: exit $rc: $out"
	out=$("$B/scanfit" unpair --port "$PORT" 2>&1); rc=$?
	[ $rc -ne 0 ] && grep -q "not paired with it" <<<"$out" && pass "unpair again: exit $rc, $out" ||
		fail "unpair again: exit $rc: $out"
	emu_stop
else
	fail "emulator for unpair did not start"
fi
emu_sanitizer_check
exit 0
