#!/bin/sh
# fetch_model.sh - `make deps` step: MediaPipe's face landmark model (Apache-2.0)
# into MODELDIR, never at run time.
#
# usage: fetch_model.sh MODELDIR CACHEDIR
#
# `npm pack` (which runs no install script) fetches the pinned package into
# CACHEDIR; its SHA-256 is checked, then face_landmark.tflite is cut out of
# face_mesh_solution_packed_assets.data at the byte range that the package's
# own face_mesh_solution_packed_assets_loader.js lists, checked against the
# pinned range and SHA-256, and installed with the Apache-2.0 licence text and
# a NOTICE. Any mismatch stops with a message naming what differs; nothing
# half-made is left in MODELDIR. Does nothing when the model is in place.
set -eu

PKG="@mediapipe/face_mesh@0.4.1657299874"
TGZ="mediapipe-face_mesh-0.4.1657299874.tgz"
TGZ_SHA256="c08a7e0742a326285da666cf81d77c8b6f3a181a2ee948cadaf166008e0d3bc7"
MODEL="face_landmark.tflite"
MODEL_START=2495952
MODEL_END=3737848
MODEL_SHA256="c603fa6149219a3e9487dc9abd7a0c24474c77263273d24868378cdf40aa26d1"
# the canonical face geometry: only host/landmarks/model/mp68_register.py reads it
GEOM="geometry_pipeline_metadata_landmarks.binarypb"
GEOM_START=3737848
GEOM_END=3757224
GEOM_SHA256="bdbcda96dfcb7da883da124aaa2c55dee49770d934f0fcc71747f8c21bdc75b4"
APACHE="/usr/share/common-licenses/Apache-2.0"

die() { echo "make deps: face model: $*" >&2; exit 1; }

[ $# -eq 2 ] || die "usage: fetch_model.sh MODELDIR CACHEDIR"
MODELDIR=$1
CACHEDIR=$2
HERE=$(cd "$(dirname "$0")" && pwd)

if [ -f "$MODELDIR/$MODEL" ] && [ -f "$MODELDIR/$GEOM" ] &&
   [ "$(sha256sum "$MODELDIR/$MODEL" | cut -d' ' -f1)" = "$MODEL_SHA256" ]; then
	exit 0
fi
command -v npm >/dev/null || die "npm not found (needed once to fetch $PKG)"
mkdir -p "$CACHEDIR" "$MODELDIR"
if [ ! -f "$CACHEDIR/$TGZ" ]; then
	echo "make deps: face model: npm pack $PKG"
	(cd "$CACHEDIR" && npm pack --silent "$PKG" >/dev/null) ||
		die "npm pack $PKG failed"
fi
got=$(sha256sum "$CACHEDIR/$TGZ" | cut -d' ' -f1)
[ "$got" = "$TGZ_SHA256" ] ||
	die "$CACHEDIR/$TGZ: SHA-256 $got, expected $TGZ_SHA256 (remove it to fetch again)"

work=$(mktemp -d "$CACHEDIR/extract.XXXXXX")
trap 'rm -rf "$work"' EXIT
tar -xzf "$CACHEDIR/$TGZ" -C "$work" package/face_mesh_solution_packed_assets.data \
	package/face_mesh_solution_packed_assets_loader.js package/package.json ||
	die "$TGZ: does not hold the packed assets"

# the loader's table: {"filename": ".../NAME", "start": N, "end": M}
# extract NAME START END SHA256: cuts NAME out at the loader's range, checked
extract() {
	range=$(grep -o "\"filename\": *\"[^\"]*/$1\", *\"start\": *[0-9]*, *\"end\": *[0-9]*" \
		"$work/package/face_mesh_solution_packed_assets_loader.js" |
		sed 's/.*"start": *\([0-9]*\), *"end": *\([0-9]*\)/\1 \2/') ||
		die "the loader js lists no $1"
	set -- "$1" "$2" "$3" "$4" $range
	[ $# -eq 6 ] || die "the loader js lists $1 more than once or malformed: $range"
	[ "$5" = "$2" ] && [ "$6" = "$3" ] ||
		die "the loader js puts $1 at [$5, $6), pinned [$2, $3)"
	tail -c +$(($5 + 1)) "$work/package/face_mesh_solution_packed_assets.data" |
		head -c $(($6 - $5)) > "$work/$1"
	got=$(sha256sum "$work/$1" | cut -d' ' -f1)
	[ "$got" = "$4" ] || die "extracted $1: SHA-256 $got, expected $4"
}
extract "$MODEL" "$MODEL_START" "$MODEL_END" "$MODEL_SHA256"
extract "$GEOM" "$GEOM_START" "$GEOM_END" "$GEOM_SHA256"
licence=$(sed -n 's/.*"license": *"\([^"]*\)".*/\1/p' "$work/package/package.json")
[ "$licence" = "Apache-2.0" ] || die "$PKG declares licence '$licence', expected Apache-2.0"
[ -f "$APACHE" ] || die "$APACHE missing (package base-files)"

cp "$APACHE" "$MODELDIR/LICENSE.Apache-2.0"
cp "$HERE/NOTICE" "$MODELDIR/NOTICE"
mv "$work/$GEOM" "$MODELDIR/$GEOM"
mv "$work/$MODEL" "$MODELDIR/$MODEL.tmp"
mv "$MODELDIR/$MODEL.tmp" "$MODELDIR/$MODEL"
echo "make deps: face model: $MODELDIR/$MODEL (SHA-256 verified, Apache-2.0)"
