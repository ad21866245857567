#!/usr/bin/env bash
# demo.sh - `make demo`: the emulated station scans a virtual subject, the
# host downloads the scan over the emulated serial link and fits the default
# generic head to it. Outputs land in $BUILDDIR/demo/.
set -euo pipefail

B=${BUILDDIR:-build}
OUT=$B/demo
EMU=$B/scanstation-emu
FIT=$B/scanfit
PORT=$OUT/station.tty
COLUMNS=${DEMO_COLUMNS:-2048}	# texture columns per revolution
ROWS=${DEMO_ROWS:-960}		# sensor rows = texture rows
PITCH_UM=${DEMO_PITCH_UM:-3}	# pixel pitch: with ROWS, the height covered

say() { printf '\n== %s\n' "$*"; }
die() { printf 'demo: %s\n' "$*" >&2; exit 1; }

[ -x "$EMU" ] && [ -x "$FIT" ] || die "build first: make"
rm -rf "$OUT"
mkdir -p "$OUT/station"
# The demo's host user, paired with the emulated station before it starts
# (scanstation-emu --pair-host), so the session runs encrypted as a paired
# one does; the user's own ~/.config/scanfit is neither read nor changed.
export XDG_CONFIG_HOME=$OUT/host-config

emu_pid=
cleanup() {
	if [ -n "$emu_pid" ] && kill -0 "$emu_pid" 2>/dev/null; then
		kill -TERM "$emu_pid" 2>/dev/null || true
		wait "$emu_pid" 2>/dev/null || true
	fi
}
trap cleanup EXIT

say "starting the emulated station (daemon log: $OUT/station/daemon.log)"
"$EMU" --storage "$OUT/station/store" --workdir "$OUT/station" \
	--pair-host "$XDG_CONFIG_HOME" --pty-link "$PORT" --daemon-log "$OUT/station/daemon.log" \
	--record "$OUT/station/emulator-record.txt" \
	--columns-per-rev "$COLUMNS" --height "$ROWS" --width 640 --slit-x 319 \
	--pixel-pitch-um "$PITCH_UM" --max-speed 60 \
	> "$OUT/station/emulator.log" 2>&1 &
emu_pid=$!

for _ in $(seq 100); do
	[ -e "$PORT" ] && break
	kill -0 "$emu_pid" 2>/dev/null || die "the emulator exited: $(tail -5 "$OUT/station/emulator.log")"
	sleep 0.1
done
[ -e "$PORT" ] || die "the emulator did not create $PORT"

say "station"
# The daemon homes the arm at boot; wait until it is ready.
for _ in $(seq 120); do
	"$FIT" status --port "$PORT" > "$OUT/station/status.txt" 2>&1 || true
	grep -Eq '^state: *(idle|ready), homed' "$OUT/station/status.txt" && break
	sleep 0.5
done
cat "$OUT/station/status.txt"
grep -Eq '^state: *(idle|ready), homed' "$OUT/station/status.txt" || die "the station did not become ready"

say "operator presses the scan button: 360-degree scan"
"$FIT" scan --attach --port "$PORT" --progress &
attach_pid=$!
sleep 1
kill -USR1 "$emu_pid"	# the emulator's operator presses the scan button
wait "$attach_pid" || die "the scan failed"

say "downloading the scan"
"$FIT" download latest --port "$PORT" --out "$OUT/texture.png" --meta "$OUT/scan.json" --progress

say "fitting the default generic head to the texture"
# Automatic landmarks use MediaPipe's Apache-2.0 face model (make deps
# installs it). The emulator's default subject wears a drawn face, not a
# photo, and MediaPipe does not take it for a face; then this demo (only)
# uses dlib's model, whose training data forbids commercial use; without
# either, the fit falls back to the scan's metric cylindrical mapping alone.
set +e
"$FIT" fit --texture "$OUT/texture.png" --meta "$OUT/scan.json" --auto \
	--out "$OUT/session.json" --json > "$OUT/fit-report.json" 2> "$OUT/fit.log"
rc=$?
if [ "$rc" -eq 7 ]; then
	cat "$OUT/fit.log" >&2
	echo "MediaPipe found no face on the drawn subject: the demo uses dlib's landmarks (non-commercial model) instead"
	"$FIT" fit --texture "$OUT/texture.png" --meta "$OUT/scan.json" --auto --detector dlib \
		--out "$OUT/session.json" --json > "$OUT/fit-report.json" 2> "$OUT/fit.log"
	rc=$?
fi
set -e
cat "$OUT/fit.log" >&2
if [ "$rc" -eq 6 ] || [ "$rc" -eq 7 ]; then
	echo "automatic landmarks unavailable: fitting with the scan's metric cylindrical mapping alone"
	"$FIT" fit --texture "$OUT/texture.png" --meta "$OUT/scan.json" \
		--out "$OUT/session.json" --json > "$OUT/fit-report.json"
elif [ "$rc" -ne 0 ]; then
	die "fit failed (exit $rc)"
fi
cat "$OUT/fit-report.json"

say "exporting and rendering"
"$FIT" export "$OUT/session.json" --obj "$OUT/head.obj"
"$FIT" export "$OUT/session.json" --glb "$OUT/head.glb"
"$FIT" render "$OUT/session.json" --out "$OUT" --overlay

cleanup
emu_pid=
say "done: outputs in $OUT/"
ls -l "$OUT" | sed 1d
