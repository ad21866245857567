#!/usr/bin/env bash
# hostile_files.sh - every hostile file tests/hostile/make-hostile.py makes, through
# scanfit info / fit --model --texture --meta --correspondences / render / export:
# each exits with its documented code (README "Exit codes"), names the file and the
# problem, leaves no output behind, ends within its time bound and provokes no
# sanitizer report (this runs in the ASan+UBSan build too). HOSTILE_ALL=1 adds the
# "extra" tier of the manifest; HOSTILE_TIMEOUT sets the per-run bound (s).
set -u
B=${BUILDDIR:-build}
S="$B/scanfit"
HERE=$(cd "$(dirname "$0")" && pwd)
T=$(mktemp -d /tmp/hostile_files.XXXXXX)
trap 'rm -rf "$T"' EXIT
CASE_TIMEOUT=${HOSTILE_TIMEOUT:-30}	# seconds per scanfit run (the importer's own limit is larger)

pass() { echo "PASS: $*"; }
fail() { echo "FAIL: $*"; }
[ -x "$S" ] || { echo "FAIL: $S not built"; exit 0; }

# ---- seeds: real product output (a texture + metadata, a fit, its exports) --------------
mkdir -p "$T/seeds" "$T/out"
python3 - "$HERE/../fuzz/corpus/scanmeta/valid-360.json" "$T/seeds" <<'PY' || { fail "seed texture"; exit 0; }
import hashlib, json, sys
m = json.load(open(sys.argv[1])); d = sys.argv[2]
W, H = 1024, 240
px = bytearray()
for y in range(H):
    for x in range(W):
        v = (x * 3 + y * 5) & 255
        px += bytes((200 - (v >> 3), 150 + (v >> 4), 120 - (y >> 2)))
ppm = b"P6\n%d %d\n255\n" % (W, H) + px
open(d + "/scan.ppm", "wb").write(ppm)
m.update(columns=W, rows=H, columns_per_rev=W, deg_per_column=360 / W, mm_per_row=0.75,
         texture_file="scan.ppm", texture_bytes=len(ppm),
         texture_sha256=hashlib.sha256(ppm).hexdigest())
json.dump(m, open(d + "/scan.json", "w"), indent=1)
PY
if ! "$S" -q fit --texture "$T/seeds/scan.ppm" --out "$T/seeds/s.session.json" --json \
	> "$T/seeds/fit.json" 2> "$T/err" ||
   ! "$S" -q export "$T/seeds/s.session.json" --thesis "$T/seeds/head.txt" 2>> "$T/err"; then
	fail "seed fit/export: $(head -c 300 "$T/err")"; exit 0
fi
python3 - "$T/seeds" <<'PY' || { fail "seed correspondences"; exit 0; }
import json, sys
d = sys.argv[1]
lm = json.load(open(d + "/fit.json"))["predicted_landmarks"]
# a dozen well-spread landmarks (jaw, brows, nose, eyes, mouth), nudged by 2 px
keep = [0, 8, 16, 19, 24, 30, 36, 45, 48, 54, 57, 62]
# (those the station's camera shows inside this short scan: its perspective
# puts the unfitted chin near the bottom edge)
m = json.load(open(d + "/scan.json"))
inside = lambda p: 1 <= p["x"] + 2 < m["columns"] - 1 and 1 <= p["y"] - 1 < m["rows"] - 1
json.dump({"correspondences": [dict(landmark=p["landmark"], x=p["x"] + 2, y=p["y"] - 1)
                               for p in lm if p["landmark"] in keep and inside(p)]},
          open(d + "/corr.json", "w"))
PY
python3 "$HERE/../hostile/make-hostile.py" "$T/seeds" "$T/h" > "$T/gen.log" 2>&1 ||
	{ fail "make-hostile.py: $(tail -5 "$T/gen.log")"; exit 0; }
pass "$(cat "$T/gen.log")"

sanitizer_re='AddressSanitizer|UndefinedBehaviorSanitizer|LeakSanitizer|runtime error:|Sanitizer'
start=$SECONDS
n=0
skipped=0
while IFS=$'\t' read -r action file codes why named tier; do
	if [ "$tier" != core ] && [ -z "${HOSTILE_ALL:-}" ]; then skipped=$((skipped + 1)); continue; fi
	f="$T/h/$file"
	out="$T/out/o"
	rm -rf "$T/out" && mkdir -p "$T/out"
	case $action in
	info)        cmd=("$S" info "$f") ;;
	info-unchecked) # PLY check off: the importer's own crash must stay in its sandbox
		     cmd=(env SCANFIT_PLY_CHECK=0 "$S" info "$f") ;;
	fit-model)   cmd=("$S" fit --model "$f" --texture "$T/seeds/scan.ppm" --out "$out.session.json") ;;
	fit-texture) cmd=("$S" fit --texture "$f" --no-meta --correspondences "$T/h/corr_small.json"
			  --out "$out.session.json") ;;
	fit-meta)    cmd=("$S" fit --texture "$T/seeds/scan.ppm" --meta "$f" --out "$out.session.json") ;;
	fit-corr)    cmd=("$S" fit --texture "$T/seeds/scan.ppm" --correspondences "$f"
			  --out "$out.session.json") ;;
	fit-annot)   # annotations are read beside their model: M.annot.json
		     cp "$T/h/seed.obj" "$T/out/m.obj" && cp "$f" "$T/out/m.obj.annot.json"
		     named=m.obj.annot.json
		     cmd=("$S" info "$T/out/m.obj") ;;
	render)      cmd=("$S" render "$f" --out "$out.views" --size 64x80) ;;
	export)      cmd=("$S" export "$f" --glb "$out.glb" --obj "$out.obj" --ply "$out.ply") ;;
	*) fail "$file: unknown action $action"; continue ;;
	esac
	n=$((n + 1))
	t0=$SECONDS
	timeout -k 5 "$CASE_TIMEOUT" "${cmd[@]}" > "$T/stdout" 2> "$T/err"
	rc=$?
	dt=$((SECONDS - t0))
	msg=$(grep -v '^scanfit fit: no correspondences' "$T/err" | head -c 400 | tr '\n' ' ')
	what="$action $file ($why)"
	if [ "$rc" -eq 124 ] || [ "$rc" -eq 137 ]; then
		fail "$what: no answer within ${CASE_TIMEOUT}s"; continue
	fi
	if grep -Eq "$sanitizer_re" "$T/err"; then
		fail "$what: sanitizer report: $(grep -E -m3 "$sanitizer_re" "$T/err" | tr '\n' ' ')"; continue
	fi
	if ! [[ "|$codes|" == *"|$rc|"* ]]; then
		fail "$what: exit $rc, want $codes; stderr: $msg"; continue
	fi
	if [ "$rc" -ne 0 ]; then
		# the message names the file and says more than its name
		if ! grep -qF "$named:" "$T/err"; then
			fail "$what: exit $rc but the message does not name $named: $msg"; continue
		fi
		if [ "$action" = info-unchecked ] && ! grep -q "importer failed on this file" "$T/err"; then
			fail "$what: not the importer-failure message: $msg"; continue
		fi
		left=$(cd "$T/out" && find . -mindepth 1 ! -name m.obj ! -name m.obj.annot.json | head -3 | tr '\n' ' ')
		if [ -n "$left" ]; then
			fail "$what: exit $rc but left output behind: $left"; continue
		fi
	fi
	pass "$what: exit $rc in ${dt}s: ${msg:-ok}"
done < "$T/h/manifest.tsv"
echo "hostile_files: $n files run in $((SECONDS - start))s"
[ "$skipped" -eq 0 ] || echo "SKIP: $skipped extra hostile variants (same failure paths as core ones; HOSTILE_ALL=1 runs them)"
