#!/usr/bin/env bash
# calibration.sh - the technician's calibration on the emulated station,
# through `scanfit calibrate`, recovers the emulator's true parameters while
# the daemon's configuration is deliberately wrong: steps per revolution
# exactly, home offset within 0.1 deg, mm per row (on the axis) within
# 0.5 %, camera height within 1 mm; white balance and flat field measured
# under a coloured light with vignetting; then a scan's metadata carries the
# calibration (version and values) and its texture is white-balanced.
set -u
B=$(cd "${BUILDDIR:-build}" 2>/dev/null && pwd)
T=$(mktemp -d)
. "$(dirname "$0")/../support/emu_station.sh"
trap emu_cleanup EXIT
for p in scanstation-emu scanstationd scanfit libemu-shim.so; do
	[ -e "$B/$p" ] || { echo "FAIL: $B/$p not built (make builds it with the tests: a fault of this tree, not a skip)"; exit 1; }
done
command -v jq >/dev/null || { skip "jq not installed"; exit 0; }

# The emulator's truth. Its own config would be right, so the daemon is
# given wrong figures for everything calibration measures.
HOME_DEG=7.3; FOCAL=2.5; PITCH=6; RADIUS=500; TGT_R=120; CAM_H=1200
TRUE_SPR=1600	# 200 full steps x 8 microsteps x gear 1
MM_TRUE=$(awk -v p=$PITCH -v r=$RADIUS -v f=$FOCAL 'BEGIN { printf "%.6f", p * 1e-3 * r / f }')
COMMON=(--storage "$T/store" --home-deg $HOME_DEG --focal-mm $FOCAL --pixel-pitch-um $PITCH
	--camera-radius-mm $RADIUS --camera-height-mm $CAM_H --target-radius-mm $TGT_R
	--max-speed 360 --home-speed 90 --accel 2000 --supersample 1 --time-samples 1
	--allow-remote --set motor.gear_ratio=1.01 --set motor.home_offset_deg=0
	--set camera.focal_mm=2.6 --set camera.height_mm=1190)
PARAMS="{\"stripe_pitch_mm\": 70, \"target_radius_mm\": $TGT_R}"

# 1. Front target (stripes with a front marker): motor and vertical scale.
emu_start front "${COMMON[@]}" --target front || { fail "emulator with the front target"; exit 1; }
if "$B/scanfit" calibrate motor --port "$PORT" > "$T/motor.json" 2> "$T/motor.err"; then
	spr=$(jq -r '.steps_per_rev.measured' "$T/motor.json")
	cfg=$(jq -r '.steps_per_rev.configured' "$T/motor.json")
	[ "$spr" = "$TRUE_SPR" ] && pass "steps_per_rev: measured $spr == true $TRUE_SPR exactly (configuration said $cfg)" \
		|| fail "steps_per_rev: measured $spr, true $TRUE_SPR"
	ho=$(jq -r '.home_offset.measured' "$T/motor.json")
	err=$(awk -v a="$ho" -v b=$HOME_DEG 'BEGIN { d = a - b; printf "%.4f", d < 0 ? -d : d }')
	awk -v e="$err" 'BEGIN { exit !(e <= 0.1) }' && pass "home_offset: measured $ho deg, true $HOME_DEG deg, error $err <= 0.1 deg" \
		|| fail "home_offset: measured $ho deg, true $HOME_DEG, error $err > 0.1"
else
	fail "scanfit calibrate motor: $(cat "$T/motor.err")"
fi
if "$B/scanfit" calibrate vertical_scale --params "$PARAMS" --port "$PORT" > "$T/vs.json" 2> "$T/vs.err"; then
	mm=$(jq -r '.vertical_scale.measured' "$T/vs.json")
	h=$(jq -r '.vertical_scale.camera_height_mm' "$T/vs.json")
	rel=$(awk -v a="$mm" -v b="$MM_TRUE" 'BEGIN { d = (a - b) / b * 100; printf "%.4f", d < 0 ? -d : d }')
	awk -v e="$rel" 'BEGIN { exit !(e <= 0.5) }' && pass "vertical_scale: $mm mm/row on the axis, true $MM_TRUE (pitch x radius / focal), error $rel % <= 0.5 %" \
		|| fail "vertical_scale: $mm mm/row, true $MM_TRUE, error $rel %"
	herr=$(awk -v a="$h" -v b=$CAM_H 'BEGIN { d = a - b; printf "%.3f", d < 0 ? -d : d }')
	awk -v e="$herr" 'BEGIN { exit !(e <= 1) }' && pass "camera height: $h mm, true $CAM_H mm (configured 1190), error $herr <= 1 mm" \
		|| fail "camera height: $h mm, true $CAM_H"
else
	fail "scanfit calibrate vertical_scale: $(cat "$T/vs.err")"
fi
# End to end: after the motor calibration a scan of the front target puts
# its marker at angle 0, as the scan's own column -> angle metadata says.
if "$B/scanfit" scan --port "$PORT" > "$T/front.out" 2> "$T/front.err" &&
   "$B/scanfit" download latest --port "$PORT" --out "$T/front.ppm" --meta "$T/front.json" \
	> /dev/null 2> "$T/front_dl.err"; then
	mark=$(/usr/bin/python3 - "$T/front.ppm" "$T/front.json" <<'PY'
import json, sys
import numpy as np
d = open(sys.argv[1], "rb").read()
magic, dims, maxv, px = d.split(b"\n", 3)
w, h = map(int, dims.split())
img = np.frombuffer(px, np.uint8).reshape(h, w, 3).astype(float)
m = json.load(open(sys.argv[2]))
col = img[:, :, 1].mean(axis=0)             # mean green of each column
bg = np.median(col)
c0 = int(np.argmin(col))
idx = np.arange(c0 - 12, c0 + 13)
dark = np.clip(bg - col[idx % w], 0, None)
c = (dark * idx).sum() / dark.sum()        # darkness-weighted centre
ang = m["start_deg"] + (c + 0.5) * m["deg_per_column"]
ang = (ang + 180) % 360 - 180
print("%.4f %.4f" % (ang, m["deg_per_column"]))
PY
)
	ang=${mark% *}; dpc=${mark#* }
	awk -v a="$ang" 'BEGIN { exit !(a >= -0.1 && a <= 0.1) }' \
		&& pass "front marker of a scan after calibration at $ang deg (|err| <= 0.1; $dpc deg per column)" \
		|| fail "front marker of a scan after calibration at $ang deg, want 0 +- 0.1"
else
	fail "scan + download after the motor calibration: $(cat "$T/front.err" "$T/front_dl.err")"
fi
# The wrong target is refused with a reason (and stores nothing).
"$B/scanfit" calibrate white_balance --port "$PORT" > /dev/null 2> "$T/wb_wrong.err"; rc=$?
[ $rc -eq 5 ] && grep -q "not uniform" "$T/wb_wrong.err" \
	&& pass "white_balance on the stripes refused (exit 5): $(grep -o 'the view is not uniform[^:]*' "$T/wb_wrong.err")" \
	|| fail "white_balance on the stripes: exit $rc, $(cat "$T/wb_wrong.err")"
emu_stop

# 2. Grey target under a coloured light with vignetting: camera. The daemon
# starts with 600 us where the emulated sensor needs ~1054 us for level 0.5.
GREY=(--target grey --illuminant-rgb 1.25,1,0.8 --vignette 20 --set camera.exposure_us=600)
emu_start grey "${COMMON[@]}" "${GREY[@]}" || { fail "emulator with the grey target"; exit 1; }
if "$B/scanfit" calibrate exposure --port "$PORT" > "$T/ex.json" 2> "$T/ex.err" &&
   "$B/scanfit" calibrate white_balance --port "$PORT" > "$T/wb.json" 2> "$T/wb.err" &&
   "$B/scanfit" calibrate flat_field --port "$PORT" > "$T/ff.json" 2> "$T/ff.err"; then
	lvl=$(jq -r '.exposure.measured' "$T/ex.json"); exp=$(jq -r '.exposure.exposure_us' "$T/ex.json")
	# level at 600 us = 0.6 x the full-exposure level; proposal = 600 x 0.5 / level
	awk -v l="$lvl" -v e="$exp" 'BEGIN { exit !(l > 0.25 && l < 0.32 && e > 950 && e < 1150) }' \
		&& pass "exposure: grey level $lvl at 600 us -> $exp us proposed (target level 0.5)" \
		|| fail "exposure: level $lvl at 600 us, proposed $exp us"
	gr=$(jq -r '.white_balance.gains[0]' "$T/wb.json"); gb=$(jq -r '.white_balance.gains[2]' "$T/wb.json")
	awk -v r="$gr" -v b="$gb" 'BEGIN { exit !(r > 0.78 && r < 0.82 && b > 1.22 && b < 1.28) }' \
		&& pass "white_balance: gains R $gr B $gb undo the light 1.25,1,0.8 (expected 0.80, 1.25)" \
		|| fail "white_balance: gains R $gr B $gb for light 1.25,1,0.8"
	fmin=$(jq -r '.flat_field.measured.gain_min' "$T/ff.json"); fmax=$(jq -r '.flat_field.measured.gain_max' "$T/ff.json")
	# 20 % lost at the edge rows: gains from ~0.93 (centre) to ~1.16 (edge)
	awk -v a="$fmin" -v b="$fmax" 'BEGIN { exit !(b / a > 1.2 && b / a < 1.3) }' \
		&& pass "flat_field: row gains $fmin..$fmax (ratio ~1/(1-0.2) for 20 % vignetting)" \
		|| fail "flat_field: row gains $fmin..$fmax"
else
	fail "scanfit calibrate exposure/white_balance/flat_field: $(cat "$T"/ex.err "$T"/wb.err "$T"/ff.err)"
fi
hist=$(ls "$T/store/calibration/" | grep -c '^calibration-v[0-9]*\.json$')
ver=$(jq -r '.version' "$T/store/calibration/calibration.json" 2>/dev/null)
[ "$hist" -ge 6 ] && [ "$ver" = "$hist" ] && pass "stored: calibration.json version $ver, $hist versions in the history" \
	|| fail "stored: version '$ver', $hist history files"

# 3. After a restart the calibrated exposure is in force; a scan carries the
# calibration.
emu_stop
emu_start grey2 "${COMMON[@]}" "${GREY[@]}" || { fail "emulator restarted"; exit 1; }
"$B/scanfit" calibrate exposure --port "$PORT" > "$T/ex2.json" 2> "$T/ex2.err"
lvl2=$(jq -r '.exposure.measured' "$T/ex2.json" 2>/dev/null)
awk -v l="$lvl2" 'BEGIN { exit !(l > 0.475 && l < 0.525) }' \
	&& pass "after restart: grey level $lvl2 at the calibrated exposure (0.5 +- 5 %)" \
	|| fail "after restart: grey level '$lvl2': $(cat "$T/ex2.err")"
ver=$(jq -r '.version' "$T/store/calibration/calibration.json" 2>/dev/null)
exp2=$(jq -r '.exposure.exposure_us' "$T/ex2.json" 2>/dev/null)
# V4L2 exposure_absolute counts 100 us: the camera rounds the proposal.
near() { awk -v a="$1" -v b="$2" -v t="$3" 'BEGIN { d = a - b; exit !(d <= t && d >= -t) }'; }
near "$exp2" "$exp" 100 && pass "camera exposure in force $exp2 us (proposed $exp us, 100 us steps)" \
	|| fail "camera exposure $exp2 us, proposed $exp"
if "$B/scanfit" scan --port "$PORT" > "$T/scan.out" 2> "$T/scan.err" &&
   "$B/scanfit" download latest --port "$PORT" --out "$T/tex.ppm" --meta "$T/meta.json" > /dev/null 2> "$T/dl.err"; then
	m_ver=$(jq -r '.calibration_version' "$T/meta.json"); m_spr=$(jq -r '.motor.steps_per_rev' "$T/meta.json")
	m_ho=$(jq -r '.motor.home_offset_deg' "$T/meta.json"); m_mm=$(jq -r '.mm_per_row' "$T/meta.json")
	m_h=$(jq -r '.camera.height_mm' "$T/meta.json"); m_r0=$(jq -r '.row0_height_mm' "$T/meta.json")
	rows=$(jq -r '.rows' "$T/meta.json"); m_ex=$(jq -r '.camera.exposure_us' "$T/meta.json")
	r0=$(awk -v h="$m_h" -v n="$rows" -v m="$m_mm" 'BEGIN { printf "%.3f", h + n / 2 * m }')
	if [ "$m_ver" = "$ver" ] && [ "$m_spr" = "$spr" ] && near "$m_ho" "$ho" 1e-4 &&
	   near "$m_mm" "$mm" 1e-6 && near "$m_h" "$h" 1e-3 && near "$m_r0" "$r0" 0.01 &&
	   near "$m_ex" "$exp2" 0.5; then
		pass "scan metadata: calibration_version $m_ver, steps_per_rev $m_spr, home_offset_deg $m_ho, mm_per_row $m_mm, camera height $m_h, row0 $m_r0, exposure $m_ex us"
	else
		fail "scan metadata: version $m_ver/$ver spr $m_spr/$spr home $m_ho/$ho mm $m_mm/$mm row0 $m_r0/$r0 exposure $m_ex/$exp2"
	fi
	m_gr=$(jq -r '.calibration.wb_gains[0]' "$T/meta.json"); m_gb=$(jq -r '.calibration.wb_gains[2]' "$T/meta.json")
	m_ff=$(jq -r '.calibration.flat_field' "$T/meta.json")
	near "$m_gr" "$gr" 1e-4 && near "$m_gb" "$gb" 1e-4 && [ "$m_ff" = true ] \
		&& pass "scan metadata: calibration.wb_gains R $m_gr B $m_gb, flat_field $m_ff" \
		|| fail "scan metadata: wb_gains '$m_gr' '$m_gb' (want $gr $gb), flat_field '$m_ff'"
	# Balanced texture: the grey target's mean channels agree within 3 %.
	bal=$(python3 - "$T/tex.ppm" <<'PY'
import sys
d = open(sys.argv[1], 'rb').read()
parts = d.split(b'\n', 3)
w, h = map(int, parts[1].split())
px = parts[3]
rows = range(h // 3, 2 * h // 3)  # middle third (flat-field corrected everywhere)
s = [0.0, 0.0, 0.0]
n = 0
for y in rows:
    row = px[y * w * 3:(y + 1) * w * 3]
    for q in range(3):
        s[q] += sum(row[q::3])
    n += w
m = [v / n for v in s]
print("%.1f %.1f %.1f %.4f" % (m[0], m[1], m[2], (max(m) - min(m)) / m[1]))
PY
)
	spread=${bal##* }
	awk -v s="$spread" 'BEGIN { exit !(s < 0.03) }' && pass "scan texture white-balanced: mean RGB ${bal% *}, spread $spread < 0.03" \
		|| fail "scan texture not balanced: mean RGB $bal"
else
	fail "scan + download: $(cat "$T/scan.err" "$T/dl.err")"
fi
emu_stop

# 4. A damaged calibration file: the daemon says which file and what, and
# runs uncalibrated.
printf '{"format": 1, "version": "seven"}\n' > "$T/store/calibration/calibration.json"
emu_start bad "${COMMON[@]}" --target grey || { fail "emulator with a bad calibration file"; exit 1; }
msg=$(grep "calibration.json" "$T/bad.daemon.log" | grep "uncalibrated" | head -1)
[ -n "$msg" ] && grep -q '"version" must be' <<<"$msg" && pass "bad calibration file named: ${msg#*: }" \
	|| fail "bad calibration file: $(grep -i calib "$T/bad.daemon.log" | head -2 | tr '\n' ' ')"
emu_stop
exit $FAILED
