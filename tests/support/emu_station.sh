# emu_station.sh - sourced by the shell tests that run the emulated station:
# start/stop scanstation-emu in the background with a pty link, wait until
# the arm is homed, clean every started process up on any exit.
# Needs B (the build dir, absolute) and T (a temp dir) set by the caller.
#
# Pairing (issue 11): every emulator started here is paired with a test host
# user before it starts (scanstation-emu --pair-host), whose configuration
# directory is exported as XDG_CONFIG_HOME ($EMU_XDG, default $T/xdg, never
# the user's own), so scanfit talks to it encrypted without a button press.
# EMU_PAIR=0 before emu_start: an unpaired station (for the refusal tests).

EMU_PIDS=""
pass() { echo "PASS: $*"; }
fail() { echo "FAIL: $*"; FAILED=1; }
skip() { echo "SKIP: $*"; }
FAILED=0

emu_cleanup() {
	for p in $EMU_PIDS; do
		kill -TERM "$p" 2>/dev/null
	done
	for p in $EMU_PIDS; do
		for _ in $(seq 50); do kill -0 "$p" 2>/dev/null || break; sleep 0.1; done
		kill -KILL "$p" 2>/dev/null
		wait "$p" 2>/dev/null
	done
	EMU_PIDS=""
	[ -n "${T:-}" ] && rm -rf "$T"
}

# emu_start NAME [emulator options...]: port in $T/NAME.port, daemon log in
# $T/NAME.daemon.log; sets EMU_PID and PORT; returns 1 if not homed in 30 s
# (saying how the emulator ended if it did).
emu_start() {
	emu_start_once "$@" && return 0
	# An emulator that ended before it wrote a single line (before its link
	# existed) is a failure of the test bed, not of what the test checks:
	# say so and try once more. Anything later counts.
	if ! kill -0 "$EMU_PID" 2>/dev/null && [ ! -s "$T/$1.emu.log" ]; then
		echo "NOTE: emulator $1 ended before its first line; starting it once more"
		emu_start_once "$@"
		return
	fi
	return 1
}

emu_start_once() {
	local name=$1
	shift
	PORT=$T/$name.port
	XDG_CONFIG_HOME=${EMU_XDG:-$T/xdg}
	export XDG_CONFIG_HOME
	local pair=(--pair-host "$XDG_CONFIG_HOME")
	[ "${EMU_PAIR:-1}" = 0 ] && pair=()
	"$B/scanstation-emu" --pty-link "$PORT" --workdir "$T" "${pair[@]}" \
		--daemon-log "$T/$name.daemon.log" "$@" > "$T/$name.emu.log" 2>&1 &
	EMU_PID=$!
	EMU_PIDS="$EMU_PIDS $EMU_PID"
	for _ in $(seq 300); do
		if [ -e "$PORT" ] && "$B/scanfit" status --port "$PORT" 2>/dev/null | grep -q ", homed"; then
			return 0
		fi
		if [ "${EMU_PAIR:-1}" = 0 ] && [ -e "$PORT" ] &&
			"$B/scanfit" status --port "$PORT" 2>&1 | grep -qE "not paired|not the one pinned"; then
			return 0
		fi
		kill -0 "$EMU_PID" 2>/dev/null || break
		sleep 0.1
	done
	local how="still running after 30 s, not homed"
	if ! kill -0 "$EMU_PID" 2>/dev/null; then
		wait "$EMU_PID"
		local rc=$?
		how="exited with status $rc"
		[ $rc -gt 128 ] && how="killed by signal $((rc - 128)) ($(kill -l $((rc - 128))))"
	fi
	echo "emulator $name did not come up ($how): $(tail -n 3 "$T/$name.emu.log" "$T/$name.daemon.log" 2>&1 | tr '\n' ' ')"
	return 1
}

# Sanitizer reports (SAN=1 builds) in any log or stderr capture so far.
emu_sanitizer_check() {
	local bad
	bad=$(grep -l -E "ERROR: (Address|Leak)Sanitizer|runtime error:|ThreadSanitizer" "$T"/*.log "$T"/*.err 2>/dev/null)
	if [ -n "$bad" ]; then
		fail "sanitizer report in $(echo $bad | xargs -n1 basename | tr '\n' ' '): $(grep -h -m1 -E "Sanitizer|runtime error" $bad | head -2 | tr '\n' ' ')"
	fi
}

# emu_stop: ends the last started emulator, then looks for sanitizer reports.
emu_stop() {
	kill -TERM "$EMU_PID" 2>/dev/null
	for _ in $(seq 50); do kill -0 "$EMU_PID" 2>/dev/null || break; sleep 0.1; done
	kill -KILL "$EMU_PID" 2>/dev/null
	wait "$EMU_PID" 2>/dev/null
	emu_sanitizer_check
	EMU_PIDS=$(echo "$EMU_PIDS" | tr ' ' '\n' | grep -vx "$EMU_PID" | tr '\n' ' ')
}
