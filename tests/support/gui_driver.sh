# gui_driver.sh - sourced by the shell tests and benchmarks that drive
# scanfit-gtk in a real X window: the app as a coproc with --test-stdio, its
# event lines (host/gui/TESTING.md), XTEST input through xdotool.
# Needs B (the build dir), T (a temp dir) and PY (python3) set by the caller.

EV=$T/events.log
app_pid=
# start_app [OPTIONS]: the app up (its "ready" line), its X window id in WIN
start_app() {
	coproc APP { exec "$B/scanfit-gtk" --test-stdio "$@" 2>> "$T/app.err"; }
	app_pid=$APP_PID
	expect '^ready$' 60 || return 1
	send window
	expect '^window [0-9]+$' || return 1
	WIN=${LINE#window }
	[ "$WIN" != 0 ]
}
# gui_stop_app: ends the app if it still runs
gui_stop_app() {
	if [ -n "$app_pid" ] && kill -0 "$app_pid" 2>/dev/null; then
		kill -TERM "$app_pid" 2>/dev/null
		wait "$app_pid" 2>/dev/null
	fi
	app_pid=
}
send() { echo "$*" >&"${APP[1]}"; }
# expect REGEX [SECONDS]: reads event lines until one matches (into LINE)
expect() {
	local re=$1 tmo=${2:-20} end=$((SECONDS + ${2:-20}))
	while [ "$SECONDS" -le "$end" ]; do
		if ! IFS= read -r -t "$tmo" -u "${APP[0]}" LINE; then
			[ -n "${QUIET:-}" ] ||
				echo "    (no event matching /$re/ within ${tmo}s; last: $(tail -2 "$EV" | tr '\n' '|'))"
			return 1
		fi
		echo "$LINE" >> "$EV"
		[[ $LINE =~ $re ]] && return 0
		case $LINE in error*) echo "    app: $LINE" ;; esac
	done
	return 1
}
# ask CMD: sends a query and reads its one-line answer into LINE
ask() { send "$*"; expect "^(${1}|error) "; }
rnd() { printf '%.0f' "$1"; }
move() { xdotool mousemove --window "$WIN" "$(rnd "$1")" "$(rnd "$2")"; }
click() { move "$1" "$2"; xdotool click "${3:-1}"; }
# dump NAME: the state dump into $T/NAME.json
dump() { ask state "$T/$1.json" > /dev/null && [ "${LINE%% *}" = state ]; }
# q NAME EXPR [ARGS...]: a Python expression on the dump d (ARGS in sys.argv[2:])
q() { local f=$1 e=$2; shift 2; $PY -c "import json,sys; d=json.load(open(sys.argv[1])); print($e)" "$T/$f.json" "$@"; }
# gui_quit_checks NAME: quits the app, then passes when it exited 0 and its
# stderr has no sanitizer report (SAN=1) nor GTK/GLib critical
gui_quit_checks() {
	local rc
	send quit
	expect '^bye$' || { echo "FAIL: $1: the app did not answer quit"; return; }
	wait "$app_pid"; rc=$?
	app_pid=
	if [ "$rc" != 0 ]; then
		echo "FAIL: $1: the app exited with status $rc: $(tail -3 "$T/app.err")"
	elif grep -q "ERROR: AddressSanitizer\|ERROR: LeakSanitizer\|runtime error:\|Gtk-CRITICAL\|GLib-CRITICAL" "$T/app.err"; then
		echo "FAIL: $1: the app's stderr has sanitizer or GTK critical reports: $(grep -m3 "ERROR\|runtime error\|CRITICAL" "$T/app.err")"
	else
		echo "PASS: $1: the app exits with status 0, no sanitizer report nor GTK/GLib critical on its stderr"
	fi
}
