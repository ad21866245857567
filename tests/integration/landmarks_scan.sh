#!/usr/bin/env bash
# landmarks_scan.sh - the default (MediaPipe) landmark detector end to end on
# an emulated 360-degree scan with known truth: fit_truth makes a headgen
# subject seated at a yaw, wearing grace_hopper.jpg warped so that the
# detector's own points on the flat photo fall on the mesh's 68 landmark
# vertices; `scanfit landmarks` on the scan must land the inner face (nose,
# eyes, mouth: 27-67) near the truth (the mesh's landmarks through the
# station's optics). Then the refusals: a blank texture and the back of the
# head exit 7 with a message and write no points (tiny and two faces:
# tests/unit/test_landmarks_mp.c).
set -u
B=${BUILDDIR:-build}
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
PY=/usr/bin/python3
GRACE=/usr/share/matplotlib/mpl-data/sample_data/grace_hopper.jpg
# bounds (mm on the skin) for the inner face; a wrong map (mirrored, turned,
# off by the cylinder's cut, wrong height) puts points tens of mm away
INNER_MEDIAN_MM=4.0
INNER_MAX_MM=12.0

for p in tests/fit_truth scanfit; do
	if [ ! -x "$B/$p" ]; then
		echo "SKIP: $B/$p not built"
		exit 0
	fi
done
if [ ! -r "$GRACE" ]; then
	echo "SKIP: $GRACE missing (python-matplotlib-data)"
	exit 0
fi
"$B/scanfit" landmarks --no-meta "$GRACE" --out "$T/photo.json" 2> "$T/err"
rc=$?
if [ $rc -eq 6 ]; then
	echo "SKIP: the face landmark model is not available: $(cat "$T/err")"
	exit 0
fi
if [ $rc -ne 0 ]; then
	echo "FAIL: scanfit landmarks on $GRACE exited $rc: $(cat "$T/err")"
	exit 0
fi
echo "PASS: scanfit landmarks finds the face of grace_hopper.jpg (exit 0, 68 points)"

D=$T/subject
if ! "$B/tests/fit_truth" --kind headgen --seed 3 --yaw 8 --columns 512 --out "$D" \
	--portrait "$GRACE" --portrait-points "$T/photo.json" > "$T/gen" 2> "$T/err"; then
	echo "FAIL: fit_truth --portrait failed: $(cat "$T/err")"
	exit 0
fi
if ! "$B/scanfit" landmarks "$D/texture.png" --meta "$D/scan.json" --out "$D/found.json" 2> "$T/err"; then
	echo "FAIL: scanfit landmarks on the emulated scan: $(cat "$T/err")"
	exit 0
fi
if out=$($PY - "$D" "$INNER_MEDIAN_MM" "$INNER_MAX_MM" <<'PYEOF'
import json, math, sys
d, med_b, max_b = sys.argv[1], float(sys.argv[2]), float(sys.argv[3])
truth = json.load(open(d + "/truth.json"))["landmarks"]
meta = json.load(open(d + "/scan.json"))
found = json.load(open(d + "/found.json"))
pts = {c["landmark"]: (c["x"], c["y"]) for c in found["correspondences"]}
W, R = meta["columns"], meta["camera"]["radius_mm"]
errs = []
for l in truth[27:]:
    if not l["visible"]:
        continue
    x, y = pts[l["landmark"]]
    dx = (x - l["x"] + W / 2) % W - W / 2
    r = math.hypot(l["world_mm"][0], l["world_mm"][1])
    mx = math.radians(dx * meta["deg_per_column"]) * r
    my = (y - l["y"]) * meta["mm_per_row"] * (R - r) / R
    errs.append(math.hypot(mx, my))
errs.sort()
med, worst = errs[len(errs) // 2], errs[-1]
print("%d inner-face landmarks: median %.2f mm (<= %g), max %.2f mm (<= %g), confidence %.3f"
      % (len(errs), med, med_b, worst, max_b, found["confidence"]))
sys.exit(0 if len(errs) >= 38 and med <= med_b and worst <= max_b else 1)
PYEOF
); then
	echo "PASS: emulated scan, subject at yaw 8: $out"
else
	echo "FAIL: emulated scan, subject at yaw 8: $out"
fi

# refusals: exit 7, a message, no output file
refuse() {
	local what=$1 want=$2
	shift 2
	rm -f "$T/none.json"
	"$B/scanfit" landmarks "$@" --out "$T/none.json" 2> "$T/err"
	local rc=$?
	if [ $rc -eq 7 ] && [ ! -e "$T/none.json" ] && grep -q "$want" "$T/err"; then
		echo "PASS: $what: exit 7, no points, '$(cat "$T/err")'"
	else
		echo "FAIL: $what: exit $rc (want 7, no file, '$want'): $(cat "$T/err")"
	fi
}
$PY - "$D" "$T" <<'PYEOF'
import sys, zlib, struct
d, t = sys.argv[1], sys.argv[2]
def png(path, w, h, rows):
    raw = b"".join(b"\0" + r for r in rows)
    def chunk(k, v):
        return struct.pack(">I", len(v)) + k + v + struct.pack(">I", zlib.crc32(k + v) & 0xffffffff)
    open(path, "wb").write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
                           + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))
png(t + "/blank.png", 512, 240, [bytes([158, 112, 96]) * 512] * 240)
PYEOF
cp "$D/scan.json" "$T/blank.json"
refuse "blank scan texture" "no face" "$T/blank.png" --meta "$T/blank.json"
# the back of the head: the same scan with its angles turned by half a turn
$PY -c 'import json,sys; m=json.load(open(sys.argv[1])); m["start_deg"]=180.0; json.dump(m,open(sys.argv[2],"w"))' \
	"$D/scan.json" "$T/back.json"
refuse "back of the head (scan angles turned by 180 deg)" "no face" "$D/texture.png" --meta "$T/back.json"
