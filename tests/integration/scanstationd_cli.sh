#!/usr/bin/env bash
# scanstationd_cli.sh - the daemon binary's command line and start-up errors:
# --help/--version, bad options (exit 2), bad configuration, pin map and
# devices (exit 1 with a message naming file, line and problem).
set -u
B=${BUILDDIR:-build}
D=$B/scanstationd
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT

pass() { echo "PASS: $*"; }
fail() { echo "FAIL: $*"; }
if [ ! -x "$D" ]; then echo "FAIL: $D not built (a fault of this tree, not a skip)"; exit 1; fi

out=$("$D" --help); rc=$?
if [ $rc -eq 0 ] && grep -q -- '--config FILE' <<<"$out" && grep -q -- '--log-level' <<<"$out" \
	&& grep -q 'Exit status' <<<"$out"; then
	pass "--help exits 0 and documents options and exit status ($(wc -l <<<"$out") lines)"
else fail "--help (rc $rc)"; fi

out=$("$D" --version); rc=$?
[ $rc -eq 0 ] && grep -Eq '^scanstationd [0-9]+\.[0-9]+\.[0-9]+$' <<<"$out" \
	&& pass "--version: '$out'" || fail "--version (rc $rc): '$out'"

"$D" --frobnicate >/dev/null 2>"$T/err"; rc=$?
[ $rc -eq 2 ] && grep -q "unrecognized option" "$T/err" && pass "unknown option -> exit 2" \
	|| fail "unknown option -> rc $rc"

"$D" --log-level loud >/dev/null 2>"$T/err"; rc=$?
[ $rc -eq 2 ] && grep -q "use error, warn, info or debug" "$T/err" \
	&& pass "bad --log-level -> exit 2" || fail "bad --log-level -> rc $rc"

check_start() {	# name, expected message regex, config text
	printf '%s\n' "$3" > "$T/station.conf"
	timeout 10 "$D" --config "$T/station.conf" --link /dev/null >/dev/null 2>"$T/err"; rc=$?
	if [ $rc -eq 1 ] && grep -Eq "$2" "$T/err"; then
		pass "$1 -> exit 1: $(grep -E "$2" "$T/err" | head -1)"
	else
		fail "$1 -> rc $rc: $(tail -2 "$T/err" | tr '\n' ' ')"
	fi
}

check_start "unknown key" "station.conf:3: unknown key 'speed' in \[motor\]" \
	"[motor]
microsteps = 8
speed = 12"
check_start "out-of-range value" "station.conf:2: camera.width: 0 is out of range" \
	"[camera]
width = 0"
cat > "$T/dup.conf" <<'PM'
[board]
name = dup
gpiochip = /dev/gpiochip0
[pins]
step = 1
dir = 1
PM
check_start "duplicate pin" "dup.conf:6: dir: line 1 is already used by step \(line 5\)" \
	"[board]
pinmap = $T/dup.conf"
sed 's|^gpiochip = .*|gpiochip = /dev/gpiochip-absent|' board/boards/emu.conf > "$T/nochip.conf"
check_start "missing GPIO chip" "nochip.conf:16: cannot open GPIO chip '/dev/gpiochip-absent'" \
	"[board]
pinmap = $T/nochip.conf"
check_start "missing pin map" "nowhere.conf: cannot open" \
	"[board]
pinmap = $T/nowhere.conf"
