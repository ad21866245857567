#!/usr/bin/env bash
# refuse_input.sh - "refuse rather than guess" through the real CLI: template
# overrides (--param, session JSON) that name no template or lie outside the
# documented ranges, and scan ids over 47 characters (against the emulated
# station: a 47-character id reaches the station whole, a 48-character one
# is refused before anything is sent). Each case: documented exit code and a
# message naming the problem. Also a text file named .png.
set -u
B=$(cd "${BUILDDIR:-build}" 2>/dev/null && pwd)
T=$(mktemp -d)
. "$(dirname "$0")/../support/emu_station.sh"
trap emu_cleanup EXIT
S=$B/scanfit
G=/usr/share/matplotlib/mpl-data/sample_data/grace_hopper.jpg
[ -x "$S" ] || { echo "FAIL: $S not built (make builds it with the tests: a fault of this tree, not a skip)"; exit 1; }

# expect CODE MESSAGE-REGEX DESCRIPTION -- command...
expect() {
	local want=$1 re=$2 what=$3
	shift 4
	"$@" > "$T/out" 2> "$T/err"; local rc=$?
	if [ $rc -eq "$want" ] && grep -Eq -- "$re" "$T/err"; then
		pass "$what: exit $rc: $(grep -E -m1 -- "$re" "$T/err" | cut -c1-150)"
	else
		fail "$what: exit $rc (want $want, /$re/): $(head -c 300 "$T/err")"
	fi
}

# A text file named .png: the decoder's own reason, not a sandbox kill (it
# probes with access(2), which the sandbox answers ENOENT).
printf 'not an image at all\n' > "$T/text.png"
expect 3 "text.png: cannot open image: Not a PNG file" "a text file named .png" -- \
	"$S" fit --texture "$T/text.png" --no-meta --out "$T/s.json"
[ ! -e "$T/s.json" ] && pass "no session written for the text file" || fail "a session was written for the text file"

# --param: refused before anything is loaded (exit 2).
expect 2 "'nose' does not exist: a curve \(mouth_upper1" "--param nose.w_rel" -- \
	"$S" fit --texture "$G" --out "$T/s.json" --param nose.w_rel=0.1
expect 2 "mouth.l_scale: 1e\+308 is outside the allowed range \[0.9, 1.1\]" "--param mouth.l_scale=1e308" -- \
	"$S" fit --texture "$G" --out "$T/s.json" --param mouth.l_scale=1e308
expect 2 "mouth_upper1 has no parameter 'w' \(its parameters: w_rel, h_rel in \[-1, 1\]\)" "--param mouth_upper1.w" -- \
	"$S" fit --texture "$G" --out "$T/s.json" --param mouth_upper1.w=0.1
expect 2 "mouth_lower.h_rel: -1.5 is outside the allowed range \[-1, 1\]" "--param mouth_lower.h_rel=-1.5" -- \
	"$S" fit --texture "$G" --out "$T/s.json" --param mouth_lower.h_rel=-1.5
expect 2 "'nan' is not a number" "--param mouth.l_scale=nan" -- \
	"$S" fit --texture "$G" --out "$T/s.json" --param mouth.l_scale=nan

# A valid override is kept, and a session file whose overrides are bad is refused (exit 3).
"$S" fit --texture "$G" --auto --out "$T/s.json" --param mouth_lower.w_rel=0.05 \
	--param mouth.l_scale=1.05 > "$T/fit.out" 2> "$T/fit.err"; rc=$?
if [ $rc -eq 6 ]; then
	skip "session JSON cases: fit --auto unavailable in this build ($(head -c 120 "$T/fit.err"))"
elif [ $rc -ne 0 ]; then
	fail "fit with valid --param: exit $rc: $(head -c 300 "$T/fit.err")"
else
	n=$(python3 -c "import json; t=json.load(open('$T/s.json'))['state']['templates']; print(len(t), *sorted((x['curve'], x['param'], x['value']) for x in t))")
	[ "${n%% *}" = 2 ] && pass "fit with 2 valid --param: exit 0, kept: $n" || fail "fit with valid --param kept '$n'"
	python3 - "$T" <<'PY'
import json, sys
t = sys.argv[1]
for name, i, key, val in (("curve", 0, "curve", "nose"), ("value", 1, "value", 1e308),
                          ("param", 0, "param", "l_scale")):
    d = json.load(open(f"{t}/s.json"))
    d["state"]["templates"][i][key] = val
    json.dump(d, open(f"{t}/bad_{name}.json", "w"))
PY
	expect 3 "state.templates\[0\]: template 'nose' does not exist" "session JSON with curve nose" -- \
		"$S" info "$T/bad_curve.json"
	expect 3 "state.templates\[1\]: template mouth.l_scale: 1e\+308 is outside the allowed range" \
		"session JSON with l_scale 1e308" -- "$S" info "$T/bad_value.json"
	expect 3 "state.templates\[0\]: template curve mouth_lower has no parameter 'l_scale'" \
		"session JSON with mouth_lower.l_scale" -- "$S" info "$T/bad_param.json"
fi

# Scan ids: refused over 47 characters, never cut.
ID48=$(printf 'A%.0s' $(seq 48))
ID47=${ID48:1}
expect 2 "scan id \"A{20}...\" has 48 characters, at most 47" "download with a 48-character id" -- \
	"$S" download "$ID48" --port /dev/null --out "$T/x.png"
expect 2 "scan id \"A{20}...\" has 48 characters, at most 47" "scans delete with a 48-character id" -- \
	"$S" scans delete "$ID48" --port /dev/null
expect 2 "character 1 \('.'\) not allowed" "download ../x" -- "$S" download "../x" --port /dev/null
for p in scanstation-emu scanstationd libemu-shim.so; do
	[ -e "$B/$p" ] || { echo "FAIL: emulator cases: $B/$p not built (a fault of this tree, not a skip)"; exit 1; }
done
emu_start ids --storage "$T/store" || { fail "emulator"; exit 1; }
expect 5 "NOT_FOUND.*$ID47" "download with a 47-character id: sent whole, the station has none" -- \
	"$S" download "$ID47" --port "$PORT" --out "$T/x.png"
expect 2 "has 48 characters" "download with a 48-character id against the station" -- \
	"$S" download "$ID48" --port "$PORT" --out "$T/x.png"
emu_stop
[ -e "$T/x.png" ] && fail "an output file was written" || pass "no output file written by the refused downloads"
exit $FAILED
