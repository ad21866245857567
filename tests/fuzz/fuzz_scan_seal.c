/* fuzz_scan_seal.c - libFuzzer target for the sealed-scan reader
 * (scan_unseal_fd): any bytes as a sealed file never crash it, and never
 * decrypt (the seeds are real sealed files to this target's fixed key, so
 * the fuzzer mutates genuine structure; a mutated file must be refused). */
#include <errno.h>
#include <stdint.h>
#include <string.h>
#include <sys/mman.h>
#include <unistd.h>

#include "common/scan_seal.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

/* The seeds in corpus/scan_seal were sealed to this key (private 1..32),
 * each holding "scan <N bytes of 'x'>"; an intact seed decrypts to that. */
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
	static int in = -1, out = -1;
	struct noise_keypair kp;
	uint8_t priv[NOISE_KEY_LEN];
	int rc;

	for (int i = 0; i < NOISE_KEY_LEN; i++)
		priv[i] = (uint8_t)(i + 1);
	noise_keypair_from_private(&kp, priv);
	if (in < 0) {
		in = memfd_create("in", MFD_CLOEXEC);
		out = memfd_create("out", MFD_CLOEXEC);
		if (in < 0 || out < 0)
			__builtin_trap();
	}
	if (ftruncate(in, 0) || ftruncate(out, 0) || pwrite(in, data, size, 0) != (ssize_t)size)
		__builtin_trap();
	lseek(in, 0, SEEK_SET);
	lseek(out, 0, SEEK_SET);
	rc = scan_unseal_fd(in, out, &kp, NULL);
	if (rc == 0) {
		/* accepted: must be an intact seed, whose plaintext starts "scan " */
		uint8_t head[5];

		if (pread(out, head, 5, 0) != 5 || memcmp(head, "scan ", 5))
			__builtin_trap();
	} else if (rc != -EBADMSG && rc != -EPROTO && rc != -ENOKEY) {
		__builtin_trap();
	}
	return 0;
}
