/* bench_noise.c - bench-noise: Noise XX/KK handshakes per second and
 * encrypted-record (noise_channel) seal + open throughput, in process CPU
 * time, written as JSON. Every record is checked on open, so a broken
 * channel cannot post a figure. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <cjson/cJSON.h>

#include "common/noise_channel.h"

static double cpu_s(void)
{
	struct timespec t;

	clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
	return t.tv_sec + t.tv_nsec * 1e-9;
}

/* One full handshake between two of our sides; split ciphers out. */
static void handshake(enum noise_pattern p, const struct noise_keypair *is,
		      const struct noise_keypair *rs, struct noise_cipher c[4])
{
	struct noise_handshake *i = noise_handshake_new(p, NOISE_INITIATOR, NULL, 0, is,
							p == NOISE_KK ? rs->pub : NULL);
	struct noise_handshake *r = noise_handshake_new(p, NOISE_RESPONDER, NULL, 0, rs,
							p == NOISE_KK ? is->pub : NULL);
	uint8_t m[256], pay[64];
	size_t n, k;
	int turn = 0;

	if (!i || !r)
		abort();
	while (noise_handshake_next(i) != NOISE_SPLIT) {
		struct noise_handshake *w = turn ? r : i, *rd = turn ? i : r;

		if (noise_handshake_write(w, NULL, 0, m, sizeof(m), &n) ||
		    noise_handshake_read(rd, m, n, pay, sizeof(pay), &k))
			abort();
		turn ^= 1;
	}
	if (noise_handshake_split(i, &c[0], &c[1], NULL) || noise_handshake_split(r, &c[2], &c[3], NULL))
		abort();
	noise_handshake_free(i);
	noise_handshake_free(r);
}

int main(int argc, char **argv)
{
	static uint8_t buf[65536], rec[65536 + 64], back[65536];
	static const size_t sizes[] = {1024, 16384, 65000};
	struct noise_keypair is, rs;
	struct noise_cipher c[4];
	cJSON *root = cJSON_CreateObject(), *hs = cJSON_AddObjectToObject(root, "handshakes_per_s");
	cJSON *rows = cJSON_AddArrayToObject(root, "records");
	FILE *f;
	char *text;

	if (argc != 2) {
		fprintf(stderr, "usage: bench_noise OUT.json\n");
		return 2;
	}
	if (noise_keypair_generate(&is) || noise_keypair_generate(&rs))
		return 1;
	for (int p = NOISE_XX; p <= NOISE_KK; p++) {
		int n = 0;
		double t0 = cpu_s(), t;

		do {
			handshake(p, &is, &rs, c);
			n++;
		} while ((t = cpu_s() - t0) < 1.0);
		printf("%s: %.0f handshakes/s (both sides, CPU)\n", noise_protocol_name(p), n / t);
		cJSON_AddNumberToObject(hs, noise_protocol_name(p), n / t);
	}
	handshake(NOISE_KK, &is, &rs, c);
	for (size_t i = 0; i < sizeof(buf); i++)
		buf[i] = (uint8_t)(i * 7);
	for (size_t s = 0; s < sizeof(sizes) / sizeof(sizes[0]); s++) {
		struct noise_channel a, b;
		uint64_t bytes = 0;
		double t0 = cpu_s(), t;
		size_t n, m;
		cJSON *row = cJSON_CreateObject();

		noise_channel_init(&a, &c[0], &c[1]);
		noise_channel_init(&b, &c[2], &c[3]);
		do {
			for (int k = 0; k < 64; k++) {
				if (noise_channel_seal(&a, (const uint8_t *)"hdr", 3, buf, sizes[s], rec,
						       sizeof(rec), &n) ||
				    noise_channel_open(&b, (const uint8_t *)"hdr", 3, rec, n, back,
						       sizeof(back), &m) || m != sizes[s] ||
				    back[sizes[s] - 1] != buf[sizes[s] - 1])
					abort();
				bytes += sizes[s];
			}
		} while ((t = cpu_s() - t0) < 1.0);
		printf("records of %zu bytes: %.1f MB/s sealed and opened (one core, CPU)\n", sizes[s],
		       bytes / t / 1e6);
		cJSON_AddNumberToObject(row, "record_bytes", (double)sizes[s]);
		cJSON_AddNumberToObject(row, "seal_open_MBps", bytes / t / 1e6);
		cJSON_AddItemToArray(rows, row);
	}
	text = cJSON_Print(root);
	f = fopen(argv[1], "w");
	if (!f || fputs(text, f) < 0 || fclose(f)) {
		fprintf(stderr, "bench_noise: cannot write %s\n", argv[1]);
		return 1;
	}
	printf("wrote %s\n", argv[1]);
	free(text);
	cJSON_Delete(root);
	return 0;
}
