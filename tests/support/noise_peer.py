#!/usr/bin/python3
# noise_peer.py - an independent Noise peer for test_noise_interop: Debian's
# python3-dissononce (on pyca/cryptography) plays one side of
# Noise_XX/KK_25519_ChaChaPoly_SHA256 over stdin/stdout, each message as a
# 2-byte big-endian length and its bytes (the specification's framing).
#
# usage: noise_peer.py XX|KK initiator|responder STATIC_PRIV_HEX PROLOGUE_HEX [REMOTE_PUB_HEX]
# Handshake payloads: ours "py-hs-N", the C side's must be "c-hs-N". After
# Split() the peer sends h || the static key it knows for the C side, then
# echoes every message back reversed until an empty one, which ends it.
# Exit 0 on success; 3 if the C side's payloads are wrong; 4 if dissononce
# is missing; a Python traceback (exit 1) on any Noise failure.
import struct
import sys

try:
    from dissononce.processing.impl.handshakestate import HandshakeState
    from dissononce.processing.impl.symmetricstate import SymmetricState
    from dissononce.processing.impl.cipherstate import CipherState
    from dissononce.processing.handshakepatterns.interactive.XX import XXHandshakePattern
    from dissononce.processing.handshakepatterns.interactive.KK import KKHandshakePattern
    from dissononce.cipher.chachapoly import ChaChaPolyCipher
    from dissononce.dh.x25519.x25519 import X25519DH
    from dissononce.dh.x25519.private import PrivateKey
    from dissononce.dh.x25519.public import PublicKey
    from dissononce.hash.sha256 import SHA256Hash
except ImportError as e:
    print("noise_peer: python3-dissononce is not installed: %s" % e, file=sys.stderr)
    sys.exit(4)

rin, wout = sys.stdin.buffer, sys.stdout.buffer


def recv():
    hdr = rin.read(2)
    if len(hdr) != 2:
        raise EOFError("link closed")
    n = struct.unpack(">H", hdr)[0]
    data = rin.read(n)
    if len(data) != n:
        raise EOFError("short message")
    return data


def send(data):
    wout.write(struct.pack(">H", len(data)) + data)
    wout.flush()


def main():
    pattern, role, spriv, prologue = sys.argv[1:5]
    initiator = role == "initiator"
    dh = X25519DH()
    s = dh.generate_keypair(PrivateKey(bytes.fromhex(spriv)))
    rs = PublicKey(bytes.fromhex(sys.argv[5])) if len(sys.argv) > 5 else None
    hs = HandshakeState(SymmetricState(CipherState(ChaChaPolyCipher()), SHA256Hash()), dh)
    pat = XXHandshakePattern() if pattern == "XX" else KKHandshakePattern()
    hs.initialize(pat, initiator, bytes.fromhex(prologue), s=s, rs=rs)
    nmsgs = 3 if pattern == "XX" else 2
    ciphers = None
    for i in range(nmsgs):
        if (i % 2 == 0) == initiator:
            buf = bytearray()
            ciphers = hs.write_message(b"py-hs-%d" % i, buf)
            send(bytes(buf))
        else:
            payload = bytearray()
            ciphers = hs.read_message(recv(), payload)
            if bytes(payload) != b"c-hs-%d" % i:
                print("noise_peer: message %d payload %r" % (i, bytes(payload)), file=sys.stderr)
                sys.exit(3)
    c1, c2 = ciphers
    tx, rx = (c1, c2) if initiator else (c2, c1)
    send(tx.encrypt_with_ad(b"", hs.symmetricstate.get_handshake_hash() + hs.rs.data))
    while True:
        msg = rx.decrypt_with_ad(b"", recv())
        if not msg:
            break
        send(tx.encrypt_with_ad(b"", msg[::-1]))
    return 0


sys.exit(main())
