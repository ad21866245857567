#!/usr/bin/env bash
# gui_bench.sh - scanfit-gtk's edit -> new frame latency in the real window
# (Xvfb, Mesa llvmpipe): on the built-in head and on the ICT-FaceKit head
# (26,719 vertices; skipped, and said so, without ../shared/data/ict-facekit),
# DRAGS scripted drags (XTEST through xdotool, 10 motion steps 16 ms apart,
# the release 100 ms after the last)
# of a marked texture point; every step re-maps the texture and redraws both
# views. The app times each edit from its input handler to the frame clock's
# after-paint of the first frame in which both views drew it (host/gui/
# latency.c); p50 / p95 / max per head go to OUT (JSON) against the goal.
# usage: gui_bench.sh OUT [DRAGS]
set -u
OUT=${1:?usage: gui_bench.sh OUT [DRAGS]}
DRAGS=${2:-200}
B=$(cd "${BUILDDIR:-build}" && pwd)
SHARED=${SHARED_DIR:-../shared}
PY=/usr/bin/python3
GOAL_MS=16
for tool in xvfb-run xdotool xauth; do
	command -v "$tool" > /dev/null || { echo "bench-gui: $tool is not installed (make deps)"; exit 1; }
done
if [ -z "${GUI_BENCH_IN_XVFB:-}" ]; then
	GUI_BENCH_IN_XVFB=1 exec xvfb-run -a -s "-screen 0 1280x800x24" bash "$0" "$@"
fi
export GDK_BACKEND=x11 GTK_A11Y=none NO_AT_BRIDGE=1 GSETTINGS_BACKEND=memory
T=$(mktemp -d)
. "$(dirname "$0")/../support/gui_driver.sh"
trap 'gui_stop_app; rm -rf "$T"' EXIT
RESULTS=$T/results.jsonl
: > "$RESULTS"

# The marks: eight visible landmarks at their truth pixels (fit_truth).
LMS="17 21 36 39 48 4 30 54"
marks() {	# marks TRUTH OUT
	$PY - "$1" "$2" $LMS <<'EOF'
import json, sys
lm = {l["landmark"]: l for l in json.load(open(sys.argv[1]))["landmarks"]}
json.dump({"correspondences": [{"landmark": int(k), "x": lm[int(k)]["x"], "y": lm[int(k)]["y"]}
                               for k in sys.argv[3:]]}, open(sys.argv[2], "w"))
EOF
}

# bench_head NAME KIND [MODEL ANNOTATIONS]: one head, DRAGS drags
bench_head() {
	local name=$1 kind=$2 model=${3:-} annot=${4:-} d=$T/$1 mopt=() x y wx wy i sx sy nch
	mkdir -p "$d"
	if ! "$B/tests/fit_truth" --kind "$kind" --seed 3 --out "$d" --shared "$SHARED" > "$d/truth.log" 2>&1; then
		echo "bench-gui: fit_truth $kind: $(tail -2 "$d/truth.log")"; return 1
	fi
	marks "$d/truth.json" "$d/marks.json"
	[ -n "$model" ] && mopt=(--model "$model" --annotations "$annot")
	if ! "$B/scanfit" fit "${mopt[@]}" --texture "$d/texture.png" --meta "$d/scan.json" \
		--correspondences "$d/marks.json" --out "$d/session.json" > "$d/fit.log" 2>&1; then
		echo "bench-gui: scanfit fit ($name): $(tail -2 "$d/fit.log")"; return 1
	fi
	# the marks as the texture view's points (one finished segmented line,
	# host/session/SESSION.md), so that the window can drag them
	$PY - "$d/session.json" <<'EOP'
import json, sys
s = json.load(open(sys.argv[1]))
st = s["state"]
st["lines"] = [{"finished": True, "points": [{"x": c["x"], "y": c["y"], "corr": c["id"]}
                                             for c in st["correspondences"]]}]
json.dump(s, open(sys.argv[1], "w"))
EOP
	EV=$T/$name.events
	start_app --session "$d/session.json" || { echo "bench-gui: the app did not start: $(tail -3 "$T/app.err")"; return 1; }
	dump "$name-start"
	nverts=$("$B/scanfit" info "${model:-$d/session.json}" 2>/dev/null | sed -n 's/^ *vertices: *//p' | head -1)
	[ -n "$nverts" ] || nverts=$(q "$name-start" 'len(d["session"]["result"].get("uv", [])) or -1')
	# the fifth mark (the mouth corner) is dragged back and forth by (12, 6)
	x=$(q "$name-start" 'd["session"]["state"]["correspondences"][4]["x"]')
	y=$(q "$name-start" 'd["session"]["state"]["correspondences"][4]["y"]')
	ask tex2win "$x" "$y" > /dev/null
	read -r _ wx wy <<< "$LINE"
	ask latency reset > /dev/null
	nch=$(q "$name-start" 'd["app"]["changes"]')
	local t0=$EPOCHREALTIME
	for i in $(seq "$DRAGS"); do
		if [ $((i % 2)) = 1 ]; then sx=1; else sx=-1; fi
		local cmd=(mousemove --window "$WIN" "$(rnd "$wx")" "$(rnd "$wy")" mousedown 1) k
		for k in 1 2 3 4 5 6 7 8 9 10; do
			cmd+=(sleep 0.016 mousemove --window "$WIN"
			      "$(rnd "$($PY -c "print($wx + $sx * 12 * $k / 10)")")"
			      "$(rnd "$($PY -c "print($wy + $sx * 6 * $k / 10)")")")
		done
		# the release a moment after the last step: the drag's end (one
		# session change) is timed on its own, not folded into that step
		cmd+=(sleep 0.1 mouseup 1)
		xdotool "${cmd[@]}"
		nch=$((nch + 1))
		expect "^change $nch move point\$" 30 || { echo "bench-gui: drag $i made no change"; return 1; }
		wx=$($PY -c "print($wx + $sx * 12)") wy=$($PY -c "print($wy + $sx * 6)")
	done
	local secs
	secs=$($PY -c "print(round($EPOCHREALTIME - $t0, 1))")
	ask latency > /dev/null
	read -r _ n p50 p95 max parts <<< "$LINE"
	ask latency live > /dev/null
	local live=${LINE#latency }
	ask latency commit > /dev/null
	local commit=${LINE#latency }
	dump "$name-end"
	$PY - "$T/$name-end.json" "$RESULTS" "$name" "$nverts" "$DRAGS" "$n" "$p50" "$p95" "$max" "$secs" "$GOAL_MS" "$parts" "$live" "$commit" <<'EOF'
import json, sys
d = json.load(open(sys.argv[1]))
name, nv, drags, n, p50, p95, mx, secs, goal, parts, live, commit = sys.argv[3:]
pv = [float(x) for x in parts.split()]
names = ["remap", "upload", "draw_model", "draw_texture", "compose"]
r = {"head": name, "vertices": int(nv), "drags": int(drags), "edits": int(n),
     "p50_ms": float(p50), "p95_ms": float(p95), "max_ms": float(mx), "goal_p95_ms": float(goal),
     "meets_goal": float(p95) <= float(goal), "remaps": d["app"]["remaps"],
     "remap_max_ms": d["app"]["remap_max_ms"], "seconds": float(secs),
     "load_average": __import__("os").getloadavg(),
     "gl_renderer": d["model_view"]["gl_renderer"],
     "parts_ms": {names[i]: {"p50": pv[3 * i], "p95": pv[3 * i + 1], "max": pv[3 * i + 2]}
                  for i in range(len(names))}}
# the steps of a drag (live) and its end (commit: one session change) apart
for kind, text in (("live", live), ("commit", commit)):
    v = text.split()
    f = [float(x) for x in v[1:]]
    r[kind] = {"edits": int(v[0]), "p50_ms": f[0], "p95_ms": f[1], "max_ms": f[2],
               "remap_p50_ms": f[3], "remap_p95_ms": f[4]}
open(sys.argv[2], "a").write(json.dumps(r) + "\n")
print("bench-gui: %-8s %6d vertices, %d drags, %d edits: edit -> frame p50 %.2f ms, p95 %.2f ms, max %.2f ms (goal p95 <= %s ms: %s)"
      % (name, r["vertices"], r["drags"], r["edits"], r["p50_ms"], r["p95_ms"], r["max_ms"], goal,
         "met" if r["meets_goal"] else "NOT met"))
print("bench-gui: %-8s where (p50 / p95 ms): %s" % (name, ", ".join(
      "%s %.2f / %.2f" % (k, v["p50"], v["p95"]) for k, v in r["parts_ms"].items())))
for kind in ("live", "commit"):
    k = r[kind]
    print("bench-gui: %-8s %-6s %4d edits: p50 %.2f ms, p95 %.2f ms, max %.2f ms (remap p50 %.2f, p95 %.2f)"
          % (name, kind, k["edits"], k["p50_ms"], k["p95_ms"], k["max_ms"], k["remap_p50_ms"], k["remap_p95_ms"]))
EOF
	send quit
	expect '^bye$' 10
	gui_stop_app
}

skips=()
bench_head built-in headgen || exit 1
ICT=$SHARED/data/ict-facekit
if [ -f "$ICT/generic_neutral_mesh.obj" ] && [ -f "$ICT/landmarks68.json" ]; then
	"$B/scanfit" annotate "$ICT/generic_neutral_mesh.obj" --landmarks "$ICT/landmarks68.json" \
		--out "$T/ict.annot.json" > "$T/annotate.log" 2>&1 ||
		{ echo "bench-gui: scanfit annotate ICT: $(tail -2 "$T/annotate.log")"; exit 1; }
	bench_head ict ict "$ICT/generic_neutral_mesh.obj" "$T/ict.annot.json" || exit 1
else
	skips+=("ict: $ICT/generic_neutral_mesh.obj or landmarks68.json not found (SHARED_DIR)")
	echo "bench-gui: SKIP the ICT head: ${skips[0]}"
fi
mkdir -p "$(dirname "$OUT")"
$PY - "$RESULTS" "$OUT" "${skips[@]}" <<'EOF'
import json, os, sys
heads = [json.loads(l) for l in open(sys.argv[1])]
json.dump({"bench": "gui", "load_average_end": os.getloadavg(), "cpus": os.cpu_count(), "what": "edit -> new frame latency in the real window (Xvfb, "
           "xdotool drags of a marked texture point; input handler -> frame clock after-paint "
           "with both views drawn)", "heads": heads, "skipped": sys.argv[3:]},
          open(sys.argv[2], "w"), indent=1)
print("bench-gui: wrote", sys.argv[2])
EOF
