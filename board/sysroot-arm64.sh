#!/usr/bin/env bash
# board/sysroot-arm64.sh ROOT PACKAGE... - an arm64 sysroot for cross-building
# the host side (scanfit), without installing :arm64 packages: on bookworm
# libopenimageio-dev:arm64 and libpq-dev:arm64 are not co-installable with
# their amd64 packages. The PACKAGEs (name:arm64) and every arm64 package
# they depend on are fetched with apt-get download into ROOT.debs/ (their
# SHA-256 checked against apt's lists) and unpacked into ROOT as dpkg-deb -x
# does, less their documentation; absolute symlinks are made relative to
# ROOT, .pc files' absolute library paths -l options, the BLAS/LAPACK
# alternatives made as their postinsts would, and
# ROOT/shlibs.local collects the packages' shlibs files (for dpkg-shlibdeps
# -L, debian/rules). Idempotent: ROOT/.stamp records the package set; a
# second run with the same set and the same .debs does nothing. Downloads
# are bounded by SYSROOT_TIMEOUT seconds (default 900).
set -eu
root=$1; shift
debs=$root.debs
me=sysroot-arm64
stamp=$root/.stamp

dpkg --print-foreign-architectures | grep -qx arm64 ||
	{ echo "$me: dpkg knows no arm64 architecture (make deps adds it, as root)" >&2; exit 1; }
# the closure: every arm64 package reachable by Depends/Pre-Depends, and
# the architecture-independent development packages among them (headers
# and .pc files such as x11proto-dev's; the other "all" packages hold
# nothing to compile with, link or load)
closure=$(apt-cache depends --recurse --no-recommends --no-suggests --no-conflicts \
	--no-breaks --no-replaces --no-enhances "$@" | grep -E '^[a-z0-9]' | sort -u)
pkgs=$(grep -E ':arm64$' <<<"$closure" || true)
[ -n "$pkgs" ] || { echo "$me: apt-cache knows none of: $* (apt-get update?)" >&2; exit 1; }
alldev=$(grep -E '^[^:]*-dev$' <<<"$closure" | grep -vx dpkg-dev || true)
uris=$(apt-get download --print-uris $pkgs $alldev) ||
	{ echo "$me: apt-get cannot locate them (run apt-get update as root)" >&2; exit 1; }
uris=$(grep -E "_(arm64|all)\.deb' " <<<"$uris" || true)
# 'URI' FILE SIZE SHA256:HASH per package
want=$(awk '{print $2, $3}' <<<"$uris" | sort)
# (and how they were unpacked: a change below unpacks them again)
want="unpacked by $me 3: without doc, man, locale, info; .pc files with -l
$want"
if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
	echo "$me: $root is up to date ($(($(wc -l <<<"$want") - 1)) packages)"
	exit 0
fi

mkdir -p "$debs"
cd "$debs"
get=""
while read -r f size; do
	[ -f "$f" ] && [ "$(stat -c %s "$f")" = "$size" ] || get="$get $f"
done <<<"$(tail -n +2 <<<"$want")"
# (an older version of a package is removed once the new one is wanted)
for f in *.deb; do
	[ -e "$f" ] || continue
	awk -v f="$f" '$1 == f {found = 1} END {exit !found}' <<<"$want" || rm -f "$f"
done
if [ -n "$get" ]; then
	n=$(wc -w <<<"$get")
	echo "$me: downloading $n of $(($(wc -l <<<"$want") - 1)) arm64 packages into $debs"
	names=$(for f in $get; do case $f in *_all.deb) echo "${f%%_*}";; *) echo "${f%%_*}:arm64";; esac; done)
	timeout "${SYSROOT_TIMEOUT:-900}" apt-get download -q $names >/dev/null ||
		{ echo "$me: apt-get download failed or took over ${SYSROOT_TIMEOUT:-900} s" >&2; exit 1; }
fi
# every file is there and has the size and hash apt knows
while read -r uri f size hash; do
	[ "$(sha256sum < "$f" | cut -d' ' -f1)" = "${hash#SHA256:}" ] ||
		{ echo "$me: $f: SHA-256 differs from the archive's" >&2; rm -f "$f"; exit 1; }
done <<<"$uris"
cd - >/dev/null

echo "$me: unpacking $(($(wc -l <<<"$want") - 1)) packages into $root"
rm -rf "$root.tmp"
mkdir -p "$root.tmp"
# (documentation and translations left out: they are a quarter of it)
unpack() {
	dpkg-deb --fsys-tarfile "$debs/$1" | tar -xf - -C "$root.tmp" --exclude=./usr/share/doc \
		--exclude=./usr/share/man --exclude=./usr/share/locale --exclude=./usr/share/info || exit 1
	dpkg-deb --ctrl-tarfile "$debs/$1" | tar -xOf - ./shlibs > "$root.tmp/.shlibs.$1" 2>/dev/null
	exit 0
}
export -f unpack
export debs root
tail -n +2 <<<"$want" | awk '{print $1}' | xargs -P 2 -I{} bash -c 'unpack "$1"' _ {} ||
	{ echo "$me: unpacking failed" >&2; exit 1; }
cat "$root.tmp"/.shlibs.* > "$root.tmp/shlibs.local"
rm -f "$root.tmp"/.shlibs.*
# absolute links (libfoo.so -> /lib/...) would point into this machine
find "$root.tmp" -type l -lname '/*' | while read -r l; do
	ln -sfn "$(realpath -m --relative-to="$(dirname "$l")" "$root.tmp$(readlink "$l")")" "$l"
done
# .pc files naming libraries by their absolute path (dlib-1.pc) would link
# this machine's: -lNAME finds them in the sysroot
find "$root.tmp/usr/lib/aarch64-linux-gnu/pkgconfig" "$root.tmp/usr/share/pkgconfig" -name '*.pc' \
	-exec perl -pi -e 's{(?<=\s)/(?:usr/)?lib/aarch64-linux-gnu/lib([^/\s]+)\.so(?=\s|$)}{-l$1}g if /^Libs/' {} +
# what update-alternatives does in the BLAS and LAPACK postinsts
lib=$root.tmp/usr/lib/aarch64-linux-gnu
for a in blas/libblas lapack/liblapack; do
	for so in .so .so.3; do
		[ -e "$lib/$a$so" ] && ln -sfn "$a$so" "$lib/$(basename "$a")$so"
	done
done
echo "$want" > "$root.tmp/.stamp"
rm -rf "$root"
mv "$root.tmp" "$root"
echo "$me: $root: $(du -sh "$root" | cut -f1), $(($(wc -l <<<"$want") - 1)) packages"
