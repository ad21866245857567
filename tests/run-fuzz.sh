#!/usr/bin/env bash
# run-fuzz.sh - runs each libFuzzer target for a bounded time on a scratch
# copy of its seed corpus (tests/fuzz/corpus/NAME), so the tree stays clean.
# A crash, leak or timeout is a failure; its reproducer is kept in
# $BUILDDIR/fuzz-artifacts/NAME/. So is a run that executed no input (a
# target that returns at once, or stats that are not there).
#
# Failures are also appended to FILE.fails for the closing summary.
# usage: run-fuzz.sh --seconds S --results FILE -- NAME...
set -u
secs=10 results=/dev/null
while [ $# -gt 0 ]; do
	case $1 in
	--seconds) secs=$2; shift 2 ;;
	--results) results=$2; shift 2 ;;
	--) shift; break ;;
	*) echo "run-fuzz.sh: unknown option $1" >&2; exit 2 ;;
	esac
done
bd=${BUILDDIR:-build}
fails=/dev/null
[ "$results" = /dev/null ] || fails=$results.fails
tp=0 tf=0
for name in "$@"; do
	bin=$bd/fuzz/fuzz_$name
	work=$bd/fuzz-work/$name art=$bd/fuzz-artifacts/$name/
	rm -rf "$work"; mkdir -p "$work" "$art"
	[ -d "tests/fuzz/corpus/$name" ] && cp -r "tests/fuzz/corpus/$name/." "$work/"
	echo "=== [fuzz] $name for ${secs}s"
	if "$bin" -max_total_time="$secs" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
		-artifact_prefix="$art" "$work" > "$bd/fuzz-work/$name.log" 2>&1; then
		runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$bd/fuzz-work/$name.log")
		if [ -n "$runs" ] && [ "$runs" -gt 0 ] 2>/dev/null; then
			echo "PASS: fuzz_$name: $runs inputs in ${secs}s, no crash, leak or timeout"
			tp=$((tp + 1))
		else
			echo "FAIL: fuzz_$name ran '${runs:-no}' inputs: nothing was fuzzed" | tee -a "$fails"
			tf=$((tf + 1))
		fi
	else
		tail -40 "$bd/fuzz-work/$name.log"
		echo "FAIL: fuzz_$name found a problem; reproducer in $art" | tee -a "$fails"
		tf=$((tf + 1))
	fi
done
echo "fuzz $tp $tf 0" >> "$results"
exit 0
