/* fuzz_noise_channel.c - libFuzzer target for the encrypted-record parser
 * (noise_channel_open) as a relay on the wire would drive it: the input is a
 * script that delivers, replays, reorders, flips bytes of, truncates or
 * injects records between two channels with fixed keys. Never a crash;
 * never a modified or injected record accepted; never one record accepted
 * twice; the payload of an accepted record is the one sealed.
 *
 * Script: per step one opcode byte: op % 4 = 0 seal a new record, 1 deliver
 * record (next byte) unchanged, 2 deliver it with byte (next) flipped by
 * (next), 3 inject (next byte) raw bytes from the input as a record. */
#include <errno.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "common/noise_channel.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

#define MAXREC 64

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
	static uint8_t rec[MAXREC][64];
	static size_t len[MAXREC];
	static int opened[MAXREC];
	struct noise_channel tx, rx;
	struct noise_cipher k1, k2;
	uint8_t key[NOISE_KEY_LEN], out[512], bad[256];
	size_t p = 0, m;
	int nrec = 0;

	for (int i = 0; i < NOISE_KEY_LEN; i++)
		key[i] = (uint8_t)(i * 5 + 3);
	noise_cipher_init(&k1, key);
	key[0] ^= 1;
	noise_cipher_init(&k2, key);
	noise_channel_init(&tx, &k1, &k2);
	noise_channel_init(&rx, &k2, &k1);
	memset(opened, 0, sizeof(opened));
	while (p < size) {
		uint8_t op = data[p++];
		int rc;

		switch (op % 4) {
		case 0:
			if (nrec < MAXREC) {
				char text[32];
				int n = snprintf(text, sizeof(text), "record %d", nrec);

				if (noise_channel_seal(&tx, (const uint8_t *)"hd", 2, (const uint8_t *)text,
						       (size_t)n, rec[nrec], sizeof(rec[0]), &len[nrec]))
					__builtin_trap();
				nrec++;
			}
			break;
		case 1:
			if (p >= size || !nrec)
				break;
			{
				int r = data[p++] % nrec;

				rc = noise_channel_open(&rx, (const uint8_t *)"hd", 2, rec[r], len[r], out,
							sizeof(out), &m);
				if (rc == 0) {
					char want[32];
					int n = snprintf(want, sizeof(want), "record %d", r);

					if (opened[r]++ || m != (size_t)n || memcmp(out, want, m))
						__builtin_trap();
				} else if (rc != -EALREADY && rc != -ESTALE) {
					__builtin_trap();
				}
			}
			break;
		case 2:
			if (p + 2 >= size || !nrec)
				break;
			{
				int r = data[p] % nrec;
				size_t at = data[p + 1] % len[r];
				uint8_t x = data[p + 2] ? data[p + 2] : 1;

				p += 3;
				memcpy(bad, rec[r], len[r]);
				bad[at] ^= x;
				rc = noise_channel_open(&rx, (const uint8_t *)"hd", 2, bad, len[r], out,
							sizeof(out), &m);
				if (rc == 0)
					__builtin_trap();	/* a modified record accepted */
			}
			break;
		case 3:
			if (p >= size)
				break;
			{
				size_t n = data[p++];

				if (n > size - p)
					n = size - p;
				rc = noise_channel_open(&rx, (const uint8_t *)"hd", 2, data + p, n, out,
							sizeof(out), &m);
				if (rc == 0) {
					/* only a byte-exact copy of a sealed, unopened record */
					int r = 0;

					while (r < nrec && (len[r] != n || memcmp(rec[r], data + p, n)))
						r++;
					if (r == nrec || opened[r]++)
						__builtin_trap();
				}
				p += n;
			}
			break;
		}
	}
	noise_channel_wipe(&tx);
	noise_channel_wipe(&rx);
	return 0;
}
