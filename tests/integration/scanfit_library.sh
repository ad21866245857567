#!/usr/bin/env bash
# scanfit_library.sh - `scanfit library` end to end, the same cases on SQLite
# (a temporary directory) and on a PostgreSQL server this test starts on a
# Unix socket (tests/support/pg_cluster.sh; SKIP lines without one): import,
# list/search/show with --json, export, verify, gc, erasure (SQLite: the
# erased subject's marker is in no byte of the database files), and bad
# input (hash mismatch, damaged database, newer schema, server down) changing
# nothing. Concurrency and kill -9 are tested on the library itself
# (tests/unit/test_library.c): scanfit takes ~0.2-0.5 s to start.
set -u
B=$(cd "${BUILDDIR:-build}" 2>/dev/null && pwd)
S=$(cd "$(dirname "$0")/../.." && pwd)
T=$(mktemp -d /tmp/scanfit_library.XXXXXX)
PGD=
FAILED=0
pass() { echo "PASS: $*"; }
fail() { echo "FAIL: $*"; FAILED=1; }
skip() { echo "SKIP: $*"; }
cleanup() {
	[ -n "$PGD" ] && "$S/tests/support/pg_cluster.sh" stop "$PGD"
	rm -rf "$T"
}
trap cleanup EXIT
[ -x "$B/scanfit" ] || { echo "FAIL: $B/scanfit not built (a fault of this tree, not a skip)"; exit 1; }
command -v jq >/dev/null || { skip "jq not installed"; exit 0; }
MARK=ERASEMARK5521

out=$("$B/scanfit" library --help); rc=$?
miss=
for k in list show search import export delete verify gc --library --store --json --subject \
	--station --from --to --max-rms --min-age "EXIT STATUS" postgresql://; do
	grep -q -- "$k" <<< "$out" || miss="$miss $k"
done
[ $rc -eq 0 ] && [ -z "$miss" ] && pass "library --help documents every subcommand and option" \
	|| fail "library --help (exit $rc) lacks:$miss"
"$B/scanfit" library > /dev/null 2>&1; rc=$?
[ $rc -eq 2 ] && pass "library without a subcommand: exit 2" || fail "library without a subcommand: exit $rc"
"$B/scanfit" library --library "$T/u.sqlite" search --from yesterday > /dev/null 2>&1; rc=$?
[ $rc -eq 2 ] && [ ! -e "$T/u.sqlite" ] && pass "a bad --from date: exit 2, no library made" \
	|| fail "bad --from: exit $rc"

# mkscan DIR NAME SCANID BOARD TIME: a 16x8 PPM texture with random pixels and
# the station metadata beside it, its texture_sha256 computed by sha256sum.
mkscan() {
	local d=$1 n=$2 id=$3 board=$4 t=$5 hash bytes
	{ printf 'P6\n16 8\n255\n'; head -c 384 /dev/urandom; } > "$d/$n.ppm"
	hash=$(sha256sum "$d/$n.ppm" | cut -d' ' -f1)
	bytes=$(stat -c %s "$d/$n.ppm")
	cat > "$d/$n.json" <<JSON
{"format": 1, "id": "$id", "time_unix": $t, "start_deg": 0, "range_deg": 360,
 "columns": 16, "rows": 8, "columns_per_rev": 16, "deg_per_column": 22.5,
 "row0_height_mm": 1300, "mm_per_row": 1, "frames_captured": 16, "frames_dropped": 0,
 "calibration_version": 2, "firmware_version": "0.1.0", "board_id": "$board",
 "texture_file": "$n.ppm", "texture_bytes": $bytes, "texture_sha256": "$hash",
 "camera": {"device": "/dev/video0", "pixel_format": "RGB3", "frame_width": 640,
  "frame_height": 8, "slit_x": 0, "slit_width": 1, "exposure_us": 1000, "focal_mm": 4,
  "pixel_pitch_um": 3, "height_mm": 1200, "radius_mm": 500},
 "motor": {"steps_per_rev": 3200, "home_offset_deg": 0, "max_speed_dps": 30, "accel_dps2": 60}}
JSON
}

# mksession DIR NAME TEXTURE RMS: a fitted session file of that texture.
mksession() {
	cat > "$1/$2" <<JSON
{"format": "scanfit-session", "version": 1, "model": "", "texture": "$1/$3.ppm",
 "meta": "$1/$3.json", "state": {}, "result": {"method": "test", "metric": true,
 "nmapped": 3, "residuals": [{"name": "overall", "n": 9, "rms_px_before": 8,
 "rms_px_after": $4, "max_px_after": 4}], "nverts": 3, "ntris": 1,
 "pos": [0, 0, 0, 1, 0, 0, 0, 1, 0]}}
JSON
}

# store_files STORE: the number of files in the content-addressed store.
store_files() { find "$1" -mindepth 2 -maxdepth 2 -path "$1/??/*" -type f | wc -l; }

# suite NAME WHERE STORE: every case against one library.
suite() {
	local name=$1 where=$2 store=$3 d=$T/$1 n out rc
	local L=("$B/scanfit" library --library "$where" --store "$store")
	mkdir -p "$d"
	mkscan "$d" a "$MARK-S1" st1 1796000000   # 2026-11-30T00:53:20Z
	mkscan "$d" b "$MARK-S2" st2 1796100000   # 2026-12-01T04:40:00Z
	mkscan "$d" k KEEP-S3 st1 1796200000      # 2026-12-02T08:26:40Z

	out=$("${L[@]}" import --subject "$MARK" "$d/a.ppm" "$d/a.json" "$d/b.ppm" 2>&1); rc=$?
	[ $rc -eq 0 ] && [ "$(grep -c '^imported .* as scan' <<< "$out")" = 2 ] \
		&& pass "[$name] import: 2 scans (a.json taken with a.ppm)" \
		|| fail "[$name] import (exit $rc): $out"
	"${L[@]}" import --subject keeper --fields '{"age_band": "30-39"}' "$d/k.ppm" > /dev/null 2>&1
	krow=$("${L[@]}" --json search --subject keeper 2>/dev/null | jq -r '.[0].row')
	n=$("${L[@]}" --json show "$krow" 2>/dev/null | jq -r '.subject_fields.age_band')
	[ "$n" = 30-39 ] && pass "[$name] import --fields: show gives the subject's age_band $n" \
		|| fail "[$name] subject fields: '$n'"
	"${L[@]}" import --subject "$MARK" --fields "{\"note\": \"$MARK-in-a-field\"}" > /dev/null 2>&1 \
		|| fail "[$name] import --fields without files"
	out=$("${L[@]}" import --subject "$MARK" "$d/a.ppm" 2>&1); rc=$?
	[ $rc -eq 0 ] && grep -q "already in the library" <<< "$out" \
		&& pass "[$name] importing a scan again skips it: $(head -1 <<< "$out" | cut -c1-90)" \
		|| fail "[$name] re-import (exit $rc): $out"
	n=$("${L[@]}" --json list 2>/dev/null | jq length)
	[ "$n" = 3 ] && pass "[$name] list --json: 3 scans" || fail "[$name] list: '$n' scans, want 3"

	n=$("${L[@]}" --json search --subject "$MARK" 2>/dev/null | jq -r '[.[].scan_id] | sort | join(",")')
	[ "$n" = "$MARK-S1,$MARK-S2" ] && pass "[$name] search --subject: $n" || fail "[$name] search --subject: '$n'"
	n=$("${L[@]}" --json search --station st1 2>/dev/null | jq -r '[.[].scan_id] | sort | join(",")')
	[ "$n" = "$MARK-S1,KEEP-S3" ] && pass "[$name] search --station st1: $n" || fail "[$name] search --station: '$n'"
	n=$("${L[@]}" --json search --from 2026-12-01 --to 2026-12-01 2>/dev/null | jq -r '[.[].scan_id] | join(",")')
	[ "$n" = "$MARK-S2" ] && pass "[$name] search --from/--to one day: $n" || fail "[$name] search dates: '$n'"

	# a fitted session and an export of it
	mksession "$d" a.session.json a 1.5
	printf 'glTF-test-%s' "$name" > "$d/head.glb"
	out=$("${L[@]}" import --who tester "$d/a.session.json" "$d/head.glb" 2>&1); rc=$?
	[ $rc -eq 0 ] && grep -q "as session" <<< "$out" && grep -q "as export" <<< "$out" \
		&& pass "[$name] import session + export" || fail "[$name] import session (exit $rc): $out"
	row=$("${L[@]}" --json search --subject "$MARK" --max-rms 2 2>/dev/null | jq -r '.[0].row')
	n=$("${L[@]}" --json show "$row" 2>/dev/null | jq -r '"\(.scan_id) \(.session_list[0].rms_px) \(.session_list[0].who) \(.session_list[0].exports[0].format)"')
	[ "$n" = "$MARK-S1 1.5 tester glb" ] && pass "[$name] search --max-rms 2 + show: $n" \
		|| fail "[$name] show: '$n'"
	n=$("${L[@]}" --json search --max-rms 1 2>/dev/null | jq length)
	[ "$n" = 0 ] && pass "[$name] search --max-rms 1: none" || fail "[$name] --max-rms 1: $n"

	# export a subject's files with a manifest
	"${L[@]}" export --subject "$MARK" --out "$d/out" > /dev/null 2>&1; rc=$?
	n=$(jq '.scans | length' "$d/out/manifest.json" 2>/dev/null)
	ok=1
	for f in "$d"/out/*.*; do
		case $f in */manifest.json) continue ;; esac
		h=$(basename "$f"); h=${h%%.*}
		[ "$(sha256sum "$f" | cut -d' ' -f1)" = "$h" ] || ok=0
	done
	[ $rc -eq 0 ] && [ "$n" = 2 ] && [ $ok = 1 ] && [ "$(ls "$d/out" | wc -l)" = 5 ] \
		&& pass "[$name] export --subject: manifest with 2 scans, 4 files each hashing to its name" \
		|| fail "[$name] export (exit $rc, $n scans, hashes ok=$ok): $(ls "$d/out")"

	# verify, a damaged stored file, gc
	out=$("${L[@]}" verify 2>&1); rc=$?
	[ $rc -eq 0 ] && grep -q "5 files: all present" <<< "$out" && pass "[$name] verify: $out" \
		|| fail "[$name] verify (exit $rc): $out"
	h=$(jq -r '.texture_sha256' <<< "$("${L[@]}" --json show "$row")")
	cp "$store/${h:0:2}/$h" "$T/keep"
	printf 'X' | dd of="$store/${h:0:2}/$h" bs=1 seek=30 conv=notrunc status=none
	out=$("${L[@]}" verify 2>&1); rc=$?
	[ $rc -eq 1 ] && grep -q "altered texture $h" <<< "$out" && pass "[$name] verify names the altered texture (exit 1)" \
		|| fail "[$name] verify of an altered file (exit $rc): $out"
	cp "$T/keep" "$store/${h:0:2}/$h"
	printf 'orphan-%s' "$name" > "$T/orph"
	oh=$(sha256sum "$T/orph" | cut -d' ' -f1)
	mkdir -p "$store/${oh:0:2}" && cp "$T/orph" "$store/${oh:0:2}/$oh"
	out=$("${L[@]}" gc 2>&1)
	grep -q "removed 0" <<< "$out" || fail "[$name] gc removed a young file: $out"
	touch -d '2 hours ago' "$store/${oh:0:2}/$oh"
	out=$("${L[@]}" gc 2>&1)
	[ ! -e "$store/${oh:0:2}/$oh" ] && grep -q "removed 1 " <<< "$out" && [ "$(store_files "$store")" = 5 ] \
		&& pass "[$name] gc: a young orphan kept, an old one removed, 5 referenced files kept" \
		|| fail "[$name] gc: $out"

	# erasure
	if [ "$name" = sqlite ]; then
		n=$(cat "$where" "$where-wal" 2>/dev/null | grep -c -a "$MARK")
		[ "$n" -gt 0 ] || fail "[$name] negative control: the marker is not in the database before the erasure"
	fi
	out=$("${L[@]}" delete --subject "$MARK" 2>&1); rc=$?
	if [ $rc -eq 0 ] && grep -q "erased subject $MARK: 2 scans, 1 session, 1 export; 4 files removed" <<< "$out" \
		&& grep -q "station st1 $MARK-S1" <<< "$out" && grep -q "station st2 $MARK-S2" <<< "$out"; then
		pass "[$name] delete --subject: $(head -1 <<< "$out"); station copies listed"
	else
		fail "[$name] delete (exit $rc): $out"
	fi
	n=$("${L[@]}" --json list 2>/dev/null | jq -r '[.[].subject] | join(",")')
	[ "$n" = keeper ] && [ "$(store_files "$store")" = 1 ] && pass "[$name] after erasure: only keeper's scan and file left" \
		|| fail "[$name] after erasure: subjects '$n', $(store_files "$store") files"
	if [ "$name" = sqlite ]; then
		n=$(cat "$where"* 2>/dev/null | grep -c -a "$MARK")
		[ "$n" = 0 ] && pass "[$name] marker $MARK in no byte of $(ls "$where"* | xargs -n1 basename | tr '\n' ' ')" \
			|| fail "[$name] marker still in the database files ($n lines)"
	fi
	out=$("${L[@]}" delete --subject "$MARK" 2>&1); rc=$?
	[ $rc -eq 3 ] && grep -q "no subject" <<< "$out" && pass "[$name] deleting it again: exit 3, $out" \
		|| fail "[$name] second delete (exit $rc): $out"

	# bad input: a texture whose hash does not match its metadata
	mkscan "$d" bad BAD-1 st1 1796300000
	printf 'Z' | dd of="$d/bad.ppm" bs=1 seek=40 conv=notrunc status=none
	out=$("${L[@]}" import --subject x "$d/bad.ppm" 2>&1); rc=$?
	n=$("${L[@]}" --json list 2>/dev/null | jq length)
	[ $rc -eq 3 ] && grep -q "does not match" <<< "$out" && [ "$n" = 1 ] && [ "$(store_files "$store")" = 1 ] \
		&& pass "[$name] hash mismatch refused (exit 3), nothing added" || fail "[$name] bad hash (exit $rc, $n scans): $out"

}

# SQLite
suite sqlite "$T/lib/library.sqlite" "$T/lib/files"

# A real session and export: scanfit fit and export on a 64x32 synthetic scan
R=$T/real
mkdir -p "$R"
{ printf 'P6\n64 32\n255\n'; head -c 6144 /dev/urandom; } > "$R/r.ppm"
mkscan "$R" tmp REAL-1 st1 1796000000
jq --arg h "$(sha256sum "$R/r.ppm" | cut -d' ' -f1)" --argjson b "$(stat -c %s "$R/r.ppm")" \
	'.columns = 64 | .rows = 32 | .columns_per_rev = 64 | .deg_per_column = 5.625 |
	 .texture_file = "r.ppm" | .texture_sha256 = $h | .texture_bytes = $b | .camera.frame_height = 32' \
	"$R/tmp.json" > "$R/r.json"
if "$B/scanfit" -q fit --texture "$R/r.ppm" --meta "$R/r.json" --out "$R/r.session.json" > /dev/null 2>&1 &&
   "$B/scanfit" -q export "$R/r.session.json" --glb "$R/r.glb" > /dev/null 2>&1; then
	RL=("$B/scanfit" library --library "$R/lib.sqlite")
	out=$("${RL[@]}" import --subject real-1 "$R/r.ppm" "$R/r.session.json" "$R/r.glb" 2>&1); rc=$?
	n=$("${RL[@]}" --json show 1 2>/dev/null | jq -r '"\(.session_list[0].inputs.texture == .texture_sha256) \(.session_list[0].report.method != null) \(.session_list[0].exports[0].format)"')
	[ $rc -eq 0 ] && [ "$n" = "true true glb" ] \
		&& pass "a real 'scanfit fit' session and its glb import: inputs by the texture's hash, report kept" \
		|| fail "real session import (exit $rc, '$n'): $out"
else
	fail "scanfit fit/export on the synthetic scan failed"
fi

# SQLite-only bad input: a damaged file and a schema from a newer version
head -c 8192 /dev/urandom > "$T/damaged.sqlite"
sum=$(sha256sum < "$T/damaged.sqlite")
out=$("$B/scanfit" library --library "$T/damaged.sqlite" list 2>&1); rc=$?
[ $rc -eq 1 ] && grep -q "not a database" <<< "$out" && [ "$(sha256sum < "$T/damaged.sqlite")" = "$sum" ] \
	&& pass "damaged database: exit 1, '$out', file unchanged" || fail "damaged database (exit $rc): $out"
if command -v sqlite3 >/dev/null; then
	cp "$T/lib/library.sqlite" "$T/newer.sqlite"
	sqlite3 "$T/newer.sqlite" "UPDATE library_info SET value = '99' WHERE key = 'schema_version'"
	sum=$(sha256sum < "$T/newer.sqlite")
	out=$("$B/scanfit" library --library "$T/newer.sqlite" list 2>&1); rc=$?
	[ $rc -eq 1 ] && grep -q "newer than" <<< "$out" && [ "$(sha256sum < "$T/newer.sqlite")" = "$sum" ] \
		&& pass "newer schema: exit 1, '$out', file unchanged" || fail "newer schema (exit $rc): $out"
else
	skip "newer schema case: the sqlite3 command is not installed"
fi

# PostgreSQL
PGD=$(mktemp -d /tmp/scanfit_library_pg.XXXXXX)
ci=$("$S/tests/support/pg_cluster.sh" start "$PGD"); rc=$?
if [ $rc -ne 0 ]; then
	skip "PostgreSQL cases: ${ci#SKIP: }"
	PGD=
else
	suite postgresql "pg:$ci" "$T/pgfiles"
	out=$("$B/scanfit" library --library "pg:host=$T/nothere dbname=x connect_timeout=2" --store "$T/none" list 2>&1); rc=$?
	[ $rc -eq 1 ] && grep -q "cannot connect" <<< "$out" && [ ! -e "$T/none" ] \
		&& pass "server down: exit 1, nothing made: $(cut -c1-100 <<< "$out")" || fail "server down (exit $rc): $out"
fi
exit 0
