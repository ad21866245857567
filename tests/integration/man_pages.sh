#!/usr/bin/env bash
# man_pages.sh - the manual pages in doc/man/ against the programs they
# describe: every installed program (make install-station install, into a
# scratch directory) gets its page installed, each page renders through
# groff and man without a warning and has the usual sections, and the
# options it documents are exactly those the program's --help lists.
set -u
B=$(cd "${BUILDDIR:-build}" && pwd)
SRC=$(cd "$(dirname "$0")/../.." && pwd)
M=$SRC/doc/man
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT

pass() { echo "PASS: $*"; }
fail() { echo "FAIL: $*"; }

for t in groff man; do
	command -v $t >/dev/null || { fail "$t not installed (make deps installs groff-base and man-db)"; exit 1; }
done

# options NAME: the option names (--long, -x) in a text on stdin, one a line
options() {
	grep -oE '(^|[][ ,|(=])--?[A-Za-z][A-Za-z0-9-]*' | sed 's/^[][ ,|(=]//' |
		grep -E '^(--[a-z][a-z0-9-]*[a-z0-9]|-[A-Za-z])$' | sort -u
}
# rendered PAGE: the page as plain text, no hyphenation, no line breaks in words
rendered() { groff -man -Tascii -P-cbou -rHY=0 -rLL=400n "$1" 2>/dev/null; }

# ---- every installed program has its page installed ----------------------
out=$(make --no-print-directory -s -C "$SRC" BUILDDIR="$B" SAN="${SAN:-0}" DESTDIR="$T/root" \
	PREFIX=/usr install-station install 2>&1) \
	|| { fail "make install-station install DESTDIR=<scratch>: $(tail -3 <<<"$out" | tr '\n' ' ')"; exit 1; }
progs=$(cd "$T/root" && ls usr/bin/* usr/sbin/* 2>/dev/null)
missing=""; n=0
for p in $progs; do
	sec=1; case $p in usr/sbin/*) sec=8;; esac
	n=$((n + 1))
	[ -f "$T/root/usr/share/man/man$sec/$(basename "$p").$sec" ] || missing="$missing $p(man$sec)"
done
if [ "$n" -ge 3 ] && [ -z "$missing" ]; then
	pass "make install: each of the $n programs ($(tr '\n' ' ' <<<"$progs" | sed 's/ $//')) has its page in usr/share/man"
else
	fail "make install: $n programs, no manual page for:$missing"
fi
extra=$(cd "$T/root/usr/share/man" 2>/dev/null && ls man*/* | while read -r f; do
	b=$(basename "$f"); b=${b%.*}
	grep -qx "usr/s\{0,1\}bin/$b" <<<"$progs" || echo "$f"; done)
[ -z "$extra" ] && pass "make install: no page without its program" || fail "make install: pages of no program: $extra"

# ---- each page ------------------------------------------------------------
# check_page PAGE PROGRAM [HELP-ARGS]
check_page() {
	local page=$M/$1 prog=$2 name sec err help hopts mopts
	name=$(basename "$1"); sec=${name##*.}; name=${name%.*}
	if [ ! -f "$page" ]; then fail "$1: missing (a fault of this tree)"; return; fi
	err=$(groff -man -Tutf8 -ww -z "$page" 2>&1); rc=$?
	[ $rc -eq 0 ] && [ -z "$err" ] && pass "$1: groff -man -Tutf8 -ww -z: no warning" \
		|| fail "$1: groff -ww (rc $rc): $(tr '\n' ' ' <<<"$err" | cut -c1-300)"
	err=$(LC_ALL=C.UTF-8 MANWIDTH=80 man --warnings -E UTF-8 -l "$page" 2>&1 >/dev/null); rc=$?
	[ $rc -eq 0 ] && [ -z "$err" ] && pass "$1: man --warnings -l: no warning" \
		|| fail "$1: man --warnings -l (rc $rc): $(tr '\n' ' ' <<<"$err" | cut -c1-300)"
	th=$(sed -n 's/^\.TH \([^ ]*\) \([0-9]\) .*/\1 \2/p' "$page")
	[ "$th" = "$(tr a-z A-Z <<<"$name" | sed 's/-/\\-/g') $sec" ] && pass "$1: .TH names $name in section $sec" \
		|| fail "$1: .TH says '$th', want $name section $sec"
	local s miss=""
	for s in NAME SYNOPSIS DESCRIPTION OPTIONS "EXIT STATUS" FILES EXAMPLES "SEE ALSO"; do
		grep -Eq "^\.SH \"?$s\"?\$" "$page" || miss="$miss '$s'"
	done
	[ -z "$miss" ] && pass "$1: has NAME, SYNOPSIS, DESCRIPTION, OPTIONS, EXIT STATUS, FILES, EXAMPLES, SEE ALSO" \
		|| fail "$1: sections missing:$miss"
	rendered "$page" | sed -n '/^NAME/,/^[A-Z]/p' | grep -q "^ *$name - ." \
		&& pass "$1: NAME line '$name - ...' (whatis, lintian)" || fail "$1: NAME section is not '$name - description'"
	if [ ! -x "$prog" ]; then fail "$prog not built (a fault of this tree)"; return; fi
	help=$("$prog" --help 2>&1); rc=$?
	[ $rc -eq 0 ] || { fail "$prog --help: exit $rc"; return; }
	hopts=$(options <<<"$help")
	mopts=$(rendered "$page" | options)
	local only_help only_man
	only_help=$(comm -23 <(echo "$hopts") <(echo "$mopts") | tr '\n' ' ')
	only_man=$(comm -13 <(echo "$hopts") <(echo "$mopts") | tr '\n' ' ')
	if [ "$(wc -l <<<"$hopts")" -ge 3 ] && [ -z "$only_help$only_man" ]; then
		pass "$1: the same $(wc -l <<<"$hopts") options as $(basename "$prog") --help: $(tr '\n' ' ' <<<"$hopts" | cut -c1-120)..."
	else
		fail "$1 vs $(basename "$prog") --help: only in --help: '$only_help', only in the page: '$only_man'"
	fi
}
check_page scanstationd.8 "$B/scanstationd"
check_page scanfit.1 "$B/scanfit"
check_page scanfit-gtk.1 "$B/scanfit-gtk"
