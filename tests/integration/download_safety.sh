#!/usr/bin/env bash
# download_safety.sh - what `scanfit download` keeps is what the station
# stored, through the real CLI and the emulated station on a paced serial
# line (--line-baud): bad outputs (--out = --meta, a directory, /dev/full,
# an unknown extension, a missing directory) are refused with exit 8 before
# any byte moves; a write error in mid-download exits 8 too; a .part held
# by another process is refused naming its PID; of two concurrent downloads
# to one target one wins and the kept file hashes to the station's SHA-256;
# a kill -9 of a 1.5 MB download resumes from > 0; a second client on the
# same tty is refused at once with the holder's PID.
set -u
B=$(cd "${BUILDDIR:-build}" 2>/dev/null && pwd)
T=$(mktemp -d)
. "$(dirname "$0")/../support/emu_station.sh"
trap emu_cleanup EXIT
for p in scanstation-emu scanstationd scanfit libemu-shim.so; do
	[ -e "$B/$p" ] || { echo "FAIL: $B/$p not built (make builds it with the tests: a fault of this tree, not a skip)"; exit 1; }
done
command -v jq >/dev/null || { skip "jq not installed"; exit 0; }
command -v python3 >/dev/null || { skip "python3 not installed"; exit 0; }

# 2048 columns x 256 rows x 3 = 1.5 MiB; 3 Mbaud = 300 kB/s: ~5 s uncompressed.
EMU_OPTS="--target stripes --height 256 --columns-per-rev 2048 --max-speed 360 --home-speed 90
	--accel 2000 --supersample 1 --time-samples 1 --allow-remote --line-baud 3000000"
SF="$B/scanfit"

# --- outputs refused before the station is asked (no station needed) ---
expect_out_refusal() {	# DESCRIPTION PATTERN ARGS...
	local what=$1 pat=$2
	shift 2
	out=$("$SF" download some-id --port "$T/no-such-port" "$@" 2>&1); rc=$?
	if [ $rc -eq 8 ] && echo "$out" | grep -q -- "$pat"; then
		pass "$what: exit 8: $out"
	else
		fail "$what: exit $rc (want 8, '$pat'): $out"
	fi
}
expect_out_refusal "--out = --meta" "name the same file" --out "$T/x.ppm" --meta "$T/x.ppm"
expect_out_refusal "--out = --meta by another spelling" "name the same file" \
	--out "$T/x.ppm" --meta "$T/./x.ppm"
mkdir -p "$T/adir"
expect_out_refusal "--out a directory" "is a directory" --out "$T/adir"
expect_out_refusal "--out /dev/full" "device or special file" --out /dev/full
[ ! -e /dev/full.download.ppm ] && pass "no /dev/full.download.ppm created" \
	|| fail "/dev/full.download.ppm exists"
expect_out_refusal "--meta /dev/full" "device or special file" --out "$T/y.png" --meta /dev/full
expect_out_refusal "unknown extension" "unknown texture format" --out "$T/y.xyz"
expect_out_refusal "missing directory" "directory $T/nodir" --out "$T/nodir/y.png"
[ ! -e "$T/y.xyz.download.ppm.part" ] && [ ! -e "$T/y.png.download.ppm.part" ] \
	&& pass "no .part file was created by the refused runs" || fail "a refused run left a .part"

emu_start a --storage "$T/store-a" $EMU_OPTS || { fail "emulator a"; exit 1; }
PA=$PORT
EA=$EMU_PID
"$SF" scan --port "$PA" -q > "$T/scan-a.out" 2> "$T/scan-a.err" || { fail "scan a: $(cat "$T/scan-a.err")"; exit 1; }
ida=$(head -1 "$T/scan-a.out")
"$SF" download "$ida" --port "$PA" -q --out "$T/ref-a.png" --meta "$T/meta-a.json" > /dev/null 2>&1
want_a=$(jq -r '.texture_sha256' "$T/meta-a.json" 2>/dev/null)
bytes=$(jq -r '.texture_bytes' "$T/meta-a.json" 2>/dev/null)
[ -n "$want_a" ] && [ "$want_a" != null ] || { fail "no metadata for $ida"; exit 1; }
pass "station a: scan $ida, $bytes bytes, SHA-256 $want_a"

# --- two clients on one tty: the second is refused at once ---
"$SF" logs --port "$PA" --seconds 20 > /dev/null 2>&1 &
holder=$!
EMU_PIDS="$EMU_PIDS $holder"
sleep 1
t0=$(date +%s.%N)
out=$("$SF" status --port "$PA" 2>&1); rc=$?
dt=$(echo "$(date +%s.%N) - $t0" | bc)
# "at once": before the 5 s connect timeout (DEFAULT_CONNECT_MS) a wait would run into
# (3.45 s was seen once for the whole command under a load average of 10)
if [ $rc -eq 4 ] && echo "$out" | grep -q "port in use by PID $holder\$" && [ "$(echo "$dt < 4.5" | bc)" = 1 ]; then
	pass "second client refused in $dt s: $out"
else
	fail "second client: exit $rc after $dt s (want 4, 'port in use by PID $holder'): $out"
fi
kill -KILL "$holder"; wait "$holder" 2>/dev/null
out=$("$SF" status --port "$PA" 2>&1) && echo "$out" | grep -q "homed" \
	&& pass "after the holder was killed (-9) the port is free again" \
	|| fail "port still refused after the holder died: $out"

# --- a write error in mid-download (file size limit): exit 8, not 4 ---
out=$(ulimit -f 200; "$SF" download "$ida" --port "$PA" --no-compress --no-progress --out "$T/big.ppm" 2>&1); rc=$?
if [ $rc -eq 8 ] && echo "$out" | grep -q "big.ppm.part: File too large"; then
	pass "write error in mid-download (ulimit -f 200): exit 8: $(echo "$out" | tail -1)"
else
	fail "write error in mid-download: exit $rc (want 8): $out"
fi
[ ! -e "$T/big.ppm" ] && pass "nothing renamed into place after the write error" || fail "big.ppm created"

# --- a .part locked by another process: refused, naming its PID ---
: > "$T/held.ppm.part"
python3 -c 'import fcntl, sys, time
f = open(sys.argv[1], "r+"); fcntl.lockf(f, fcntl.LOCK_EX); print("locked", flush=True); time.sleep(30)' \
	"$T/held.ppm.part" > "$T/locker.out" &
locker=$!
EMU_PIDS="$EMU_PIDS $locker"
for _ in $(seq 50); do grep -q locked "$T/locker.out" 2>/dev/null && break; sleep 0.1; done
out=$("$SF" download "$ida" --port "$PA" --no-progress --out "$T/held.ppm" 2>&1); rc=$?
if [ $rc -eq 8 ] && echo "$out" | grep -q "being downloaded by PID $locker"; then
	pass "locked .part refused with exit 8: $out"
else
	fail "locked .part: exit $rc (want 8, 'PID $locker'): $out"
fi
[ ! -e "$T/held.ppm" ] && pass "nothing renamed into place while locked" || fail "held.ppm created"
kill "$locker"; wait "$locker" 2>/dev/null

# --- kill -9 of a small download resumes from > 0 ---
"$SF" download "$ida" --port "$PA" --no-compress --out "$T/k.ppm" > "$T/k1.out" 2> "$T/k1.err" &
host=$!
EMU_PIDS="$EMU_PIDS $host"
got=0
for _ in $(seq 400); do
	got=$(stat -c %s "$T/k.ppm.part" 2>/dev/null || echo 0)
	[ "$got" -gt 400000 ] && break
	kill -0 "$host" 2>/dev/null || break
	sleep 0.02
done
kill -KILL "$host" 2>/dev/null; killed=$?
wait "$host" 2>/dev/null
if [ $killed -ne 0 ] || [ -e "$T/k.ppm" ]; then
	fail "could not interrupt the small download ($got bytes seen)"
else
	pass "small download killed (SIGKILL) with $got of $bytes bytes in k.ppm.part"
	"$SF" download "$ida" --port "$PA" --no-compress --out "$T/k.ppm" > "$T/k2.out" 2> "$T/k2.err"; rc=$?
	from=$(sed -n 's/.*resumed at \([0-9]*\) bytes.*/\1/p' "$T/k2.err")
	have=$(sha256sum "$T/k.ppm" 2>/dev/null | cut -d' ' -f1)
	if [ $rc -eq 0 ] && [ -n "$from" ] && [ "$from" -gt 0 ]; then
		pass "second run resumed from $from > 0 bytes: $(grep resumed "$T/k2.err")"
	else
		fail "second run (exit $rc) did not resume from > 0: $(tr '\n' ' ' < "$T/k2.err")"
	fi
	[ "$have" = "$want_a" ] && pass "resumed file's SHA-256 = station's ($have)" \
		|| fail "resumed file's SHA-256 $have != station's $want_a"
fi

# --- two concurrent downloads to one target from two stations ---
emu_start b --storage "$T/store-b" $EMU_OPTS --seed 5 || { fail "emulator b"; exit 1; }
PB=$PORT
"$SF" scan --port "$PB" -q > "$T/scan-b.out" 2> /dev/null || { fail "scan b"; exit 1; }
idb=$(head -1 "$T/scan-b.out")
"$SF" download "$ida" --port "$PA" --baud 3000000 --no-compress --no-progress --out "$T/same.ppm" > "$T/c1.out" 2> "$T/c1.err" &
first=$!
EMU_PIDS="$EMU_PIDS $first"
for _ in $(seq 300); do
	[ "$(stat -c %s "$T/same.ppm.part" 2>/dev/null || echo 0)" -gt 0 ] && break
	sleep 0.02
done
"$SF" download "$idb" --port "$PB" --no-compress --no-progress --out "$T/same.ppm" > "$T/c2.out" 2> "$T/c2.err"; rc2=$?
wait "$first"; rc1=$?
have=$(sha256sum "$T/same.ppm" 2>/dev/null | cut -d' ' -f1)
if [ $rc1 -eq 0 ] && [ $rc2 -eq 8 ] && grep -q "being downloaded by PID $first" "$T/c2.err"; then
	pass "concurrent downloads: the first won, the second refused: $(cat "$T/c2.err")"
else
	fail "concurrent downloads: exits $rc1 and $rc2 (want 0 and 8): $(tr '\n' ' ' < "$T/c2.err")"
fi
[ "$have" = "$want_a" ] && pass "kept same.ppm hashes to station a's SHA-256 ($have)" \
	|| fail "kept same.ppm SHA-256 $have != station a's $want_a"
grep -q "verified on disk" "$T/c1.err" && pass "winner: $(grep verified "$T/c1.err")" \
	|| fail "winner did not say verified: $(cat "$T/c1.err")"
grep -q "slow line: .* on a 3000000 baud serial line" "$T/c1.err" \
	&& pass "progress says the line is slow and why: $(grep 'slow line' "$T/c1.err")" \
	|| fail "no slow-line note: $(cat "$T/c1.err")"
emu_stop
EMU_PID=$EA
emu_stop
exit $FAILED
