#!/usr/bin/env bash
# summary.sh - adds up the results of every suite, lists every skip with its
# cause (FILE.skips, written by run-tests.sh), names every failure
# (FILE.fails), and prints the one closing
# line "N passed, N failed, N skipped"; exits 1 if anything failed.
set -u
f=${1:-build/test-results.txt}
if [ ! -s "$f" ]; then echo "0 passed, 1 failed"; exit 1; fi
awk '{ printf "suite %-12s %5d passed, %d failed, %d skipped\n", $1, $2, $3, $4 }' "$f"
if [ -s "$f.skips" ]; then
	echo "skipped, with their causes:"
	sed 's/^/  /' "$f.skips"
fi
if [ -s "$f.fails" ]; then
	echo "failed:"
	sed 's/^/  /' "$f.fails"
fi
read -r p fl s < <(awk '{p+=$2; f+=$3; s+=$4} END {print p+0, f+0, s+0}' "$f")
echo "$p passed, $fl failed, $s skipped"
[ "$fl" -eq 0 ]
