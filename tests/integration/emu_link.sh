#!/usr/bin/env bash
# emu_link.sh - scanstation-emu's command line and serial link: --help
# documents the flags, bad flags are refused, the host pty (--pty-link,
# --pty-file) relays bytes both ways to the daemon's pty, and
# --corrupt-rate flips bits at about the asked rate, and --line-baud paces
# it to the asked rate. A stand-in daemon (a script echoing its link) is
# used so that only the emulator is tested.
set -u
B=${BUILDDIR:-build}
EMU=$B/scanstation-emu
if [ ! -x "$EMU" ]; then echo "FAIL: $EMU not built (a fault of this tree, not a skip)"; exit 1; fi
T=$(mktemp -d /tmp/emu_link.XXXXXX)
EPID=
trap '[ -n "$EPID" ] && kill $EPID 2>/dev/null; wait 2>/dev/null; rm -rf "$T"' EXIT

missing=""
for f in --daemon --storage --pty-file --pty-link --record --target --subject --subject-texture \
	--drop-rate --ripple --unplug-at --stall-at --estop-at --button-at --corrupt-rate \
	--microsteps --miss-above-dps --home-deg --home-width-deg --focal-mm --pixel-pitch-um \
	--camera-height-mm --camera-radius-mm --exposure-us --supersample --line-baud --cut-after-scan; do
	"$EMU" --help | grep -q -- "$f" || missing="$missing $f"
done
if [ -z "$missing" ]; then echo "PASS: --help documents every flag (27 checked)"
else echo "FAIL: --help lacks:$missing"; fi

out=$("$EMU" --drop-rate 2 2>&1); rc=$?
if [ $rc -eq 2 ] && echo "$out" | grep -q -- "--drop-rate 2: expected a number in \[0, 1\]"; then
	echo "PASS: bad flag refused with exit 2: $out"
else echo "FAIL: bad flag: rc=$rc: $out"; fi
out=$("$EMU" --daemon /nonexistent/scanstationd 2>&1); rc=$?
if [ $rc -ne 0 ] && echo "$out" | grep -q "/nonexistent/scanstationd"; then
	echo "PASS: missing daemon named, exit $rc: $out"
else echo "FAIL: missing daemon: rc=$rc: $out"; fi

cat > "$T/echo-daemon" <<'EOS'
#!/bin/sh
# stand-in daemon: echo every byte of the link back
dev=$(sed -n '/^\[link\]/,/^\[/s/^device = //p' "$2")
exec python3 -c '
import os, sys
fd = os.open(sys.argv[1], os.O_RDWR | os.O_NOCTTY)
while True:
    d = os.read(fd, 4096)
    if not d: break
    os.write(fd, d)
' "$dev"
EOS
chmod +x "$T/echo-daemon"

relay() {	# relay RATE [EMULATOR OPTIONS] -> prints "sent got differing seconds"
	local rate=$1
	shift
	rm -f "$T/link" "$T/ptyfile"
	"$EMU" --daemon "$T/echo-daemon" --target stripes --pty-link "$T/link" --pty-file "$T/ptyfile" \
		--corrupt-rate "$rate" --seed 3 --workdir "$T" --storage "$T" "$@" > "$T/emu.out" 2>&1 &
	EPID=$!
	for _ in $(seq 100); do [ -e "$T/link" ] && [ -s "$T/ptyfile" ] && break; sleep 0.05; done
	python3 - "$T/link" <<'EOP'
import os, sys, termios, tty, time
fd = os.open(sys.argv[1], os.O_RDWR | os.O_NOCTTY)
tty.setraw(fd)
time.sleep(0.3)
data = bytes((i * 37 + 11) & 0xff for i in range(20000))
got = b""
t0 = time.time()
for off in range(0, len(data), 500):
    os.write(fd, data[off:off + 500])
    end = time.time() + 2
    while len(got) < off + 500 and time.time() < end:
        got += os.read(fd, 4096)
diff = sum(1 for a, b in zip(data, got) if a != b) + abs(len(data) - len(got))
print(len(data), len(got), diff, "%.3f" % (time.time() - t0))
EOP
	kill $EPID; wait $EPID 2>/dev/null; EPID=
}

relay 0 > "$T/r0"
read -r sent got diff secs < "$T/r0"
clean=$secs
if [ "$sent" = "$got" ] && [ "$diff" = 0 ]; then
	echo "PASS: clean link: $sent bytes echoed through host pty -> relay -> daemon pty and back, 0 differ"
else echo "FAIL: clean link: sent $sent got $got, $diff differ"; fi
relay 0.01 > "$T/r1"
read -r sent got diff secs < "$T/r1"
# each byte crosses the relay twice: expect about 2 % differing
if [ -n "$diff" ] && [ "$diff" -ge 200 ] && [ "$diff" -le 650 ]; then
	echo "PASS: --corrupt-rate 0.01: $diff of $sent bytes differ after two crossings (200..650 expected)"
else echo "FAIL: --corrupt-rate 0.01: sent $sent got $got, $diff differ (expected 200..650)"; fi
relay 0 --line-baud 96000 > "$T/r2"
read -r sent got diff secs < "$T/r2"
# 9600 bytes/s each way; the echo overlaps the way there: 20000 / 9600 =
# 2.08 s at least (the clean run above takes a fraction of that: $clean s)
if [ "$sent" = "$got" ] && [ "$diff" = 0 ] && [ "$(echo "$secs >= 2.0 && $secs <= 6" | bc)" = 1 ]; then
	echo "PASS: --line-baud 96000: $sent bytes echoed in $secs s (paced: >= 2.08 s at 9600 bytes/s; unpaced $clean s)"
else echo "FAIL: --line-baud 96000: sent $sent got $got, $diff differ in $secs s (want 2.08..6 s)"; fi
if [ -e "$T/link" ]; then echo "FAIL: --pty-link symlink left behind"; else echo "PASS: --pty-link symlink removed at exit"; fi
