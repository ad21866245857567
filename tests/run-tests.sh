#!/usr/bin/env bash
# run-tests.sh - runs test programs and shell tests, shows their output, and
# appends "label passed failed skipped" to a results file.
#
# A cmocka program counts its own summary ("[  PASSED  ] N test(s)." ...);
# a shell test counts its "PASS:" / "FAIL:" / "SKIP:" lines. A program that
# exits non-zero without reporting a failure (a crash, a sanitizer report)
# counts as one failure, and so does one that reports no test at all.
# Every skip must name its cause on a "SKIP: cause" line (cmocka programs
# print it before skip()); a skip without one is a failure. The causes are
# appended to FILE.skips ("label name: cause") for the closing summary, and
# every failure to FILE.fails ("label name: what failed"), so the closing
# summary names each failed check, not only how many there were.
#
# TEST_RUNNER, when set, is the command that runs each program (qemu-aarch64
# for the arm64 build).
#
# usage: run-tests.sh --label NAME --results FILE [--timeout S] -- PROG...
set -u
runner=${TEST_RUNNER:-}
label=tests results=/dev/null tmo=${TEST_TIMEOUT:-900}
while [ $# -gt 0 ]; do
	case $1 in
	--label) label=$2; shift 2 ;;
	--results) results=$2; shift 2 ;;
	--timeout) tmo=$2; shift 2 ;;
	--) shift; break ;;
	*) echo "run-tests.sh: unknown option $1" >&2; exit 2 ;;
	esac
done
logdir=${BUILDDIR:-build}/test-logs/$label
mkdir -p "$logdir"
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=0:verify_asan_link_order=0}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}

tp=0 tf=0 ts=0
for prog in "$@"; do
	name=$(basename "$prog")
	log=$logdir/$name.log
	echo "=== [$label] $name"
	start=$(date +%s)
	if [ "${prog%.sh}" != "$prog" ]; then
		timeout -k 10 "$tmo" bash "$prog" > "$log" 2>&1; rc=$?
		cat "$log"
		p=$(grep -c '^PASS:' "$log"); f=$(grep -c '^FAIL:' "$log"); s=$(grep -c '^SKIP:' "$log")
	else
		# shellcheck disable=SC2086 # the runner is a command with its words
		timeout -k 10 "$tmo" $runner "$prog" > "$log" 2>&1; rc=$?
		cat "$log"
		p=$(sed -n 's/^\[  PASSED  \] \([0-9]*\) test(s)\..*/\1/p' "$log" | awk '{s+=$1} END {print s+0}')
		f=$(sed -n 's/^\[  FAILED  \] \([0-9]*\) test(s), listed below.*/\1/p' "$log" | awk '{s+=$1} END {print s+0}')
		s=$(sed -n 's/^\[  SKIPPED \] \([0-9]*\) test(s), listed below.*/\1/p' "$log" | awk '{s+=$1} END {print s+0}')
		causes=$(grep -c '^SKIP:' "$log")
		if [ "$s" -gt "$causes" ]; then
			echo "FAIL: $name skipped $s test(s) but named $causes cause(s) (print \"SKIP: cause\" before skip())" | tee -a "$log"
			f=$((f + 1))
		fi
	fi
	[ "$results" = /dev/null ] ||
		grep '^SKIP:' "$log" | sed "s|^SKIP: *|$label $name: |" >> "$results.skips"
	secs=$(( $(date +%s) - start ))
	if [ "$rc" -ne 0 ] && [ "$f" -eq 0 ]; then
		if [ "$rc" -eq 124 ] || [ "$rc" -eq 137 ]; then
			echo "FAIL: $name timed out after ${tmo}s" | tee -a "$log"
		else
			echo "FAIL: $name exited with status $rc without reporting a failed test" | tee -a "$log"
		fi
		f=$((f + 1))
	elif [ $((p + f + s)) -eq 0 ]; then
		echo "FAIL: $name ran no test" | tee -a "$log"
		f=1
	fi
	if [ "$f" -gt 0 ] && [ "$results" != /dev/null ]; then
		{ grep -E '^FAIL:|^\[  FAILED  \] [^0-9]|^\[   LINE   \]|^\[  ERROR   \] ---' "$log"
		  [ "$rc" -ne 0 ] && echo "(exit status $rc)"
		  true; } | head -20 | sed "s|^|$label $name: |" >> "$results.fails"
		grep -q "^$label $name: " "$results.fails" ||
			echo "$label $name: $f failure(s), see $log" >> "$results.fails"
	fi
	echo "--- [$label] $name: $p passed, $f failed, $s skipped (${secs}s)"
	tp=$((tp + p)) tf=$((tf + f)) ts=$((ts + s))
done
echo "$label $tp $tf $ts" >> "$results"
echo "=== [$label] total: $tp passed, $tf failed, $ts skipped"
exit 0
