#!/usr/bin/env bash
# landmarks_model.sh - make deps' face model step (host/landmarks/model/fetch_model.sh)
# from the cached package, without the network: a good package installs the
# model, licence and NOTICE with the pinned SHA-256; a tampered package, and a
# loader that lists another byte range, stop it with a message and leave no
# model behind.
set -u
MODELDIR=${MODELDIR:-models}
TGZ=$MODELDIR/.cache/mediapipe-face_mesh-0.4.1657299874.tgz
FETCH=host/landmarks/model/fetch_model.sh
SHA=c603fa6149219a3e9487dc9abd7a0c24474c77263273d24868378cdf40aa26d1
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT

if [ ! -f "$TGZ" ]; then
	echo "SKIP: $TGZ not cached (make deps fetches it)"
	exit 0
fi
mkdir -p "$T/good/.cache" "$T/bad/.cache"
cp "$TGZ" "$T/good/.cache/"
if out=$(sh "$FETCH" "$T/good" "$T/good/.cache" 2>&1) &&
	[ "$(sha256sum "$T/good/face_landmark.tflite" | cut -d' ' -f1)" = "$SHA" ] &&
	grep -q "Apache License" "$T/good/LICENSE.Apache-2.0" && grep -q "MediaPipe" "$T/good/NOTICE"; then
	echo "PASS: cached package -> face_landmark.tflite with the pinned SHA-256, LICENSE.Apache-2.0, NOTICE ($out)"
else
	echo "FAIL: cached package: $out"
fi

cp "$TGZ" "$T/bad/.cache/" && printf 'x' >> "$T/bad/.cache/$(basename "$TGZ")"
if out=$(sh "$FETCH" "$T/bad" "$T/bad/.cache" 2>&1); then
	echo "FAIL: a tampered package was accepted: $out"
elif echo "$out" | grep -q "SHA-256" && [ ! -e "$T/bad/face_landmark.tflite" ]; then
	echo "PASS: tampered package refused, no model: $out"
else
	echo "FAIL: tampered package: unclear refusal or a model left: $out"
fi

# the pinned range against the loader's: a script expecting another range refuses
sed 's/^MODEL_END=3737848$/MODEL_END=3737840/' "$FETCH" > "$T/fetch.sh"
cp host/landmarks/model/NOTICE "$T/NOTICE"
rm -rf "$T/bad" && mkdir -p "$T/bad/.cache" && cp "$TGZ" "$T/bad/.cache/"
if out=$(sh "$T/fetch.sh" "$T/bad" "$T/bad/.cache" 2>&1); then
	echo "FAIL: a byte range other than the loader's was accepted: $out"
elif echo "$out" | grep -q "loader js puts face_landmark.tflite at \[2495952, 3737848)" &&
	[ ! -e "$T/bad/face_landmark.tflite" ]; then
	echo "PASS: a pinned range that differs from the loader's is refused: $out"
else
	echo "FAIL: byte range check: $out"
fi
