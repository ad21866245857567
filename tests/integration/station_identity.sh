#!/usr/bin/env bash
# station_identity.sh - the station's static key: `scanstationd --fingerprint`
# makes it once (0600 file in a 0700 directory under the store) and prints
# the same fingerprint every time, equal to the one Python's cryptography +
# hashlib + base64 compute from the key file; an unsafe key file stops the
# daemon naming it; the daemon logs the fingerprint at start (emulator);
# scanfit devices and status show it, and devices makes and shows the host
# user's own key (0600 under $XDG_CONFIG_HOME/scanfit).
set -u
B=$(cd "${BUILDDIR:-build}" && pwd)
D=$B/scanstationd
T=$(mktemp -d)
HERE=$(cd "$(dirname "$0")" && pwd)
. "$HERE/../support/emu_station.sh"
trap emu_cleanup EXIT
PY=/usr/bin/python3
CONF=$HERE/../../board/station.conf.example

if [ ! -x "$D" ]; then skip "$D not built"; exit 0; fi

f1=$("$D" -c "$CONF" -s "$T/store" --fingerprint 2>"$T/err"); rc1=$?
f2=$("$D" -c "$CONF" -s "$T/store" --fingerprint 2>>"$T/err"); rc2=$?
key=$T/store/identity/station.key
if [ $rc1 -eq 0 ] && [ $rc2 -eq 0 ] && [ "$f1" = "$f2" ] &&
	grep -Eqx '[A-Z2-7]{4}(-[A-Z2-7]{4}){3}' <<<"$f1"; then
	pass "--fingerprint twice: '$f1' both times (base32, 4 groups of 4)"
else fail "--fingerprint: rc $rc1/$rc2, '$f1' / '$f2': $(cat "$T/err")"; fi

m=$(stat -c %a "$key" 2>/dev/null) dm=$(stat -c %a "$T/store/identity" 2>/dev/null)
[ "$m" = 600 ] && [ "$dm" = 700 ] && pass "key file mode $m, its directory $dm" \
	|| fail "key file mode '$m', directory '$dm'"

key_fpr() {
	"$PY" - "$1" <<'PY'
import base64, hashlib, sys
from cryptography.hazmat.primitives.asymmetric import x25519
from cryptography.hazmat.primitives import serialization
line = [l for l in open(sys.argv[1]) if l.startswith("x25519-private ")][0]
priv = x25519.X25519PrivateKey.from_private_bytes(bytes.fromhex(line.split()[1]))
pub = priv.public_key().public_bytes(serialization.Encoding.Raw, serialization.PublicFormat.Raw)
b = base64.b32encode(hashlib.sha256(pub).digest()[:10]).decode()
print("-".join(b[i:i + 4] for i in range(0, 16, 4)))
PY
}
ref=
if "$PY" -c 'import cryptography' 2>/dev/null; then
	ref=$(key_fpr "$key")
	[ "$ref" = "$f1" ] && pass "the fingerprint equals Python's from the key file ($ref)" \
		|| fail "fingerprint '$f1', Python says '$ref'"
else
	skip "python3-cryptography not installed: fingerprint not checked independently"
fi

cp -p "$key" "$T/key.before"
chmod 644 "$key"
"$D" -c "$CONF" -s "$T/store" --fingerprint >"$T/out" 2>"$T/err"; rc=$?
if [ $rc -eq 1 ] && grep -q "$key: mode 0644" "$T/err" && [ ! -s "$T/out" ] &&
	cmp -s "$key" "$T/key.before"; then
	pass "a key file others can read: exit 1, '$(head -c 90 "$T/err")...', file unchanged"
else fail "mode 0644 key: rc $rc, '$(cat "$T/err")'"; fi
chmod 600 "$key"

if [ ! -x "$B/scanstation-emu" ] || [ ! -x "$B/scanfit" ]; then
	skip "scanstation-emu or scanfit not built: start-up log line not checked"
	exit 0
fi
if emu_start a --storage "$T/store"; then
	if grep -q "identity: station key fingerprint $f1\$" "$T/a.daemon.log"; then
		pass "the daemon logs 'identity: station key fingerprint $f1' at start"
	else fail "no fingerprint line in the daemon log: $(grep -m2 identity "$T/a.daemon.log")"; fi
	out=$(XDG_CONFIG_HOME=$T/xdg "$B/scanfit" devices --port "$PORT" 2>"$T/dev.err"); rc=$?
	hk=$T/xdg/scanfit/identity.key
	if [ $rc -eq 0 ] && grep -q "^serial $PORT .* key $f1\$" <<<"$out"; then
		pass "scanfit devices shows the station's key: '$(grep "^serial" <<<"$out" | tr -s ' ')'"
	else fail "scanfit devices (rc $rc): $out $(cat "$T/dev.err")"; fi
	hf=$(sed -n 's/^this host user *key \([A-Z2-7-]*\) .*/\1/p' <<<"$out")
	if [ -n "$hf" ] && [ "$(stat -c %a "$hk" 2>/dev/null)" = 600 ] &&
		[ "$(stat -c %a "$T/xdg/scanfit")" = 700 ] &&
		{ [ -z "${ref:-}" ] || [ "$(key_fpr "$hk")" = "$hf" ]; }; then
		pass "scanfit devices made this host user's key ($hk, 0600) and shows $hf${ref:+ (as Python computes it)}"
	else fail "host key: '$hf', file $(stat -c %a "$hk" 2>&1), Python '$(key_fpr "$hk" 2>&1)'"; fi
	hf2=$(XDG_CONFIG_HOME=$T/xdg "$B/scanfit" devices --port "$PORT" 2>/dev/null |
		sed -n 's/^this host user *key \([A-Z2-7-]*\) .*/\1/p')
	[ "$hf2" = "$hf" ] && pass "the host user's key is kept: same fingerprint the second time" ||
		fail "host key changed: '$hf' then '$hf2'"
	out=$(XDG_CONFIG_HOME=$T/xdg "$B/scanfit" status --port "$PORT" 2>&1)
	grep -q "^key: *$f1 " <<<"$out" && pass "scanfit status: '$(grep '^key:' <<<"$out")'" ||
		fail "scanfit status has no key line: $out"
	emu_stop
	# unpaired: a pairing provisioned before start would make the key first
	EMU_XDG=$T/xdg-b EMU_PAIR=0 emu_start b --storage "$T/store2" >/dev/null && {
		grep -q "identity: station key fingerprint [A-Z2-7-]* (new key: put this on the station's label)" \
			"$T/b.daemon.log" && [ -f "$T/store2/identity/station.key" ] &&
			pass "first start of a new station makes its key and says so" ||
			fail "first start: $(grep -m2 identity "$T/b.daemon.log")"
		emu_stop
	}
else
	fail "emulator did not start"
fi
exit 0
