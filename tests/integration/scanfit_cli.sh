#!/usr/bin/env bash
# scanfit_cli.sh - the scanfit command line: help, version, exit codes, landmarks (MediaPipe; dlib) and --auto fit on a photo, render.
set -u
B=${BUILDDIR:-build}
S="$B/scanfit"
G=/usr/share/matplotlib/mpl-data/sample_data/grace_hopper.jpg
T=$(mktemp -d /tmp/scanfit_cli.XXXXXX)
trap 'rm -rf "$T"' EXIT

pass() { echo "PASS: $*"; }
fail() { echo "FAIL: $*"; }
# expect CODE DESCRIPTION -- command...: checks the exit status
expect() {
	local want=$1 what=$2; shift 3
	"$@" >"$T/out" 2>"$T/err"; local rc=$?
	if [ "$rc" -eq "$want" ]; then pass "$what: exit $rc ($(head -c 120 "$T/err" | tr '\n' ' '))"
	else fail "$what: exit $rc, want $want; stderr: $(head -c 300 "$T/err")"; fi
}

[ -x "$S" ] || { echo "FAIL: $S not built"; exit 0; }

expect 0 "--help" -- "$S" --help
for k in SYNOPSIS COMMANDS "EXIT STATUS" EXAMPLES "CORRESPONDENCE FILES" "excludes commercial use" \
	"info" "landmarks" "fit" "render" "export" "download" "rms_px_before"; do
	if grep -q -- "$k" "$T/out"; then pass "--help mentions '$k'"; else fail "--help lacks '$k'"; fi
done
expect 0 "--version" -- "$S" --version
grep -q '^scanfit [0-9]' "$T/out" && pass "--version prints '$(cat "$T/out")'" || fail "--version: $(cat "$T/out")"
expect 0 "fit --help" -- "$S" fit --help
grep -q -- "--correspondences" "$T/out" && pass "fit --help lists --correspondences" || fail "fit --help"
expect 2 "no command" -- "$S"
expect 2 "unknown command" -- "$S" frobnicate
grep -q "unknown command 'frobnicate'" "$T/err" && pass "unknown command named" || fail "unknown command not named"
expect 2 "unknown option" -- "$S" fit --bogus
expect 2 "fit without --out" -- "$S" fit --texture x.png
expect 2 "--correspondences with --auto" -- "$S" fit --texture x.png --auto --correspondences c.json --out s.json
expect 2 "bad --param" -- "$S" fit --texture x.png --param nodot --out s.json
expect 3 "info on a missing file" -- "$S" info "$T/missing.obj"
grep -q "missing.obj" "$T/err" && pass "missing file named in the error" || fail "missing file not named"
printf 'garbage' > "$T/x.session.json"
printf '{"format":"scanfit-session","version":9}' > "$T/v.session.json"
expect 3 "render a garbage session" -- "$S" render "$T/x.session.json" --out "$T/v"
expect 3 "export a session of a future version" -- "$S" export "$T/v.session.json" --glb "$T/a.glb"
grep -q "version 9 is not supported" "$T/err" && pass "version named" || fail "version not named: $(cat "$T/err")"

if ! "$S" --help | grep -q "this build: dlib"; then
	expect 6 "dlib landmarks without dlib" -- "$S" landmarks "$G" --detector dlib
	echo "SKIP: dlib landmarks (built without dlib)"
	exit 0
fi
if [ ! -r "$G" ]; then echo "SKIP: $G missing (python-matplotlib-data)"; exit 0; fi

expect 0 "landmarks on grace_hopper.jpg" -- "$S" landmarks "$G" --out "$T/lm.json"
python3 - "$T/lm.json" <<'PY' && pass "68 landmarks inside the face box, eyes above the mouth" || fail "landmark check"
import json, sys
d = json.load(open(sys.argv[1]))
c = d["correspondences"]; l, t, r, b = d["face_box"]
assert len(c) == 68, len(c)
w, h = r - l, b - t
inside = sum(1 for p in c if l - .15*w <= p["x"] <= r + .15*w and t - .15*h <= p["y"] <= b + .15*h)
eyes = sum(p["y"] for p in c[36:48]) / 12; mouth = sum(p["y"] for p in c[48:68]) / 20
print(f"checked: {inside}/68 inside box {l:.0f},{t:.0f}-{r:.0f},{b:.0f}; eyes y {eyes:.0f} < mouth y {mouth:.0f}")
assert inside == 68 and eyes < mouth
PY
"$S" fit --texture "$G" --auto --out "$T/gh.session.json" --json > "$T/fit.json" 2>"$T/err"
rc=$?
if [ $rc -eq 0 ] && python3 - "$T/fit.json" <<'PY'
import json, math, sys
d = json.load(open(sys.argv[1]))
b, a = d["rms_px_before"], d["rms_px_after"]
print(f"checked: photo --auto fit rms {b:.2f} -> {a:.2f} px, {d['correspondences']} corrs, metric {d['metric']}")
assert math.isfinite(b) and math.isfinite(a) and a <= b * 1.05 and a < 30 and d["correspondences"] >= 60
assert d["metric"] is False
cpu = d["fit_cpu_s"]
print(f"checked: fit_cpu_s main thread {cpu['main_thread']:.3f} s <= all threads {cpu['all_threads']:.3f} s, both > 0")
assert 0 < cpu["main_thread"] <= cpu["all_threads"] + 0.01 and cpu["all_threads"] < 60
PY
then pass "fit --auto on a photo (perspective camera)"; else fail "fit --auto: exit $rc $(cat "$T/err")"; fi
expect 0 "render the photo session" -- "$S" render "$T/gh.session.json" --out "$T/views" --size 240x300
for v in front three_quarter profile; do
	sz=$(stat -c %s "$T/views/$v.png" 2>/dev/null || echo 0)
	[ "$sz" -gt 5000 ] && pass "$v.png written ($sz bytes > 5000)" || fail "$v.png: $sz bytes"
done
python3 - "$T/blank.ppm" <<'PY'
import sys
open(sys.argv[1], "wb").write(b"P6\n64 64\n255\n" + bytes([128]) * (64 * 64 * 3))
PY
expect 7 "landmarks on a picture without a face" -- "$S" landmarks "$T/blank.ppm"
grep -q "no face" "$T/err" && pass "'no face' said" || fail "no-face message: $(cat "$T/err")"
SCANFIT_DLIB_MODEL=/nonexistent/model.dat expect 6 "dlib landmarks with the model file missing" -- "$S" landmarks "$G" --detector dlib
grep -q "/nonexistent/model.dat" "$T/err" && pass "missing model file named" || fail "model path not named"
SCANFIT_FACE_MODEL=/nonexistent/face.onnx expect 6 "landmarks with the face model missing" -- "$S" landmarks "$G"
grep -q "/nonexistent/face.onnx" "$T/err" && pass "missing face model named" || fail "face model path not named: $(cat "$T/err")"
