#!/usr/bin/env bash
# download_resume.sh - an interrupted download resumes: `scanfit download`
# is killed (SIGKILL) in mid-transfer of a ~50 MB texture from the emulated
# station; the same command run again says it resumed and ends with a file
# whose SHA-256 is the station's (texture_sha256 of the metadata).
set -u
B=$(cd "${BUILDDIR:-build}" 2>/dev/null && pwd)
T=$(mktemp -d)
. "$(dirname "$0")/../support/emu_station.sh"
trap emu_cleanup EXIT
for p in scanstation-emu scanstationd scanfit libemu-shim.so; do
	[ -e "$B/$p" ] || { echo "FAIL: $B/$p not built (make builds it with the tests: a fault of this tree, not a skip)"; exit 1; }
done
command -v jq >/dev/null || { skip "jq not installed"; exit 0; }

# 16384 columns x 1024 rows x 3 = 48 MiB of texture.
emu_start big --storage "$T/store" --target stripes --height 1024 --columns-per-rev 16384 \
	--max-speed 360 --home-speed 90 --accel 2000 --supersample 1 --time-samples 1 \
	--allow-remote || { fail "emulator"; exit 1; }
if ! "$B/scanfit" scan --port "$PORT" > "$T/scan.out" 2> "$T/scan.err"; then
	fail "scan: $(tr '\n' ' ' < "$T/scan.err")"
	exit 1
fi
id=$(grep -o '[0-9TZ]*Z-[0-9]*' "$T/scan.out" | head -1)
"$B/scanfit" download "$id" --port "$PORT" --out "$T/meta-only.ppm" --meta "$T/meta.json" \
	> /dev/null 2>&1
want=$(jq -r '.texture_sha256' "$T/meta.json" 2>/dev/null)
bytes=$(jq -r '.texture_bytes' "$T/meta.json" 2>/dev/null)
rm -f "$T/meta-only.ppm"
[ -n "$want" ] && [ "$want" != null ] || { fail "no metadata for $id"; exit 1; }

# Kill the host once more than one checkpoint (8 MiB) is on disk.
"$B/scanfit" download "$id" --port "$PORT" --out "$T/tex.ppm" > "$T/d1.out" 2> "$T/d1.err" &
host=$!
EMU_PIDS="$EMU_PIDS $host"
got=0
for _ in $(seq 2000); do
	got=$(stat -c %s "$T/tex.ppm.part" 2>/dev/null || echo 0)
	[ "$got" -gt $((10 << 20)) ] && break
	kill -0 "$host" 2>/dev/null || break
	sleep 0.005
done
kill -KILL "$host" 2>/dev/null; killed=$?
wait "$host" 2>/dev/null
if [ $killed -ne 0 ] || [ -e "$T/tex.ppm" ]; then
	fail "could not interrupt the download (finished before the kill; $got bytes seen)"
	exit 1
fi
pass "download killed (SIGKILL) with $got of $bytes bytes in tex.ppm.part"

"$B/scanfit" download "$id" --port "$PORT" --out "$T/tex.ppm" > "$T/d2.out" 2> "$T/d2.err"; rc=$?
have=$(sha256sum "$T/tex.ppm" 2>/dev/null | cut -d' ' -f1)
# Resumed by the bytes: from a verified checkpoint (every 8 MiB), so at
# least 8 MiB and no more than was on disk at the kill.
from=$(sed -n 's/.*resumed at \([0-9]*\) bytes.*/\1/p' "$T/d2.err" | head -1)
if [ $rc -eq 0 ] && [ -n "$from" ] && [ "$from" -ge $((8 << 20)) ] && [ "$from" -le "$got" ]; then
	pass "second run resumed at $from bytes (a checkpoint: >= 8 MiB, <= the $got on disk at the kill)"
else
	fail "second run (exit $rc) resumed at '${from:-nothing}' bytes (want 8 MiB .. $got): $(tr '\n' ' ' < "$T/d2.err")"
fi
[ "$have" = "$want" ] && pass "SHA-256 of the resumed texture = station's texture_sha256 ($have, $(stat -c %s "$T/tex.ppm") bytes)" \
	|| fail "SHA-256 $have != station's $want"
[ ! -e "$T/tex.ppm.part" ] && pass "no .part file left" || fail ".part file left behind"

# --subject: the verified scan goes into the scan library as that subject's
"$B/scanfit" download "$id" --port "$PORT" --out "$T/lib.png" --subject P-7 \
	--library "$T/lib.sqlite" > "$T/d3.out" 2> "$T/d3.err"; rc=$?
lst=$("$B/scanfit" library list --library "$T/lib.sqlite" --json 2>&1)
if [ $rc -eq 0 ] && grep -q "imported as scan" "$T/d3.err" && grep -q "\"P-7\"" <<<"$lst" &&
   grep -q "$want" <<<"$lst"; then
	pass "download --subject P-7: $(grep 'scan library' "$T/d3.err"); the library lists it with the station's SHA-256"
else
	fail "download --subject (exit $rc): $(tr '\n' ' ' < "$T/d3.err") / list: $(head -c 300 <<<"$lst")"
fi
emu_stop
exit $FAILED
