/* bench_landmarks.c - `make bench-landmarks`'s detector runner: the landmarks
 * of each scan directory (texture.png + scan.json) by one detector, in one
 * process so that the per-scan time is the warm one (the model's load is
 * reported apart), as JSON on stdout for tests/bench/landmarks_bench.py. */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "host/landmarks/landmarks.h"
#include "host/session/session.h"

static double clock_ms(clockid_t c)
{
	struct timespec t;

	clock_gettime(c, &t);
	return t.tv_sec * 1e3 + t.tv_nsec / 1e6;
}

static double now_ms(void)
{
	return clock_ms(CLOCK_MONOTONIC);
}

int main(int argc, char **argv)
{
	enum landmarks_detector det;

	if (argc < 3 || landmarks_detector_parse(argv[1], &det)) {
		fprintf(stderr, "usage: bench_landmarks mediapipe|dlib DIR...\n");
		return 2;
	}
	printf("{\"detector\": \"%s\", \"scans\": [\n", argv[1]);
	for (int a = 2; a < argc; a++) {
		char tex[4096], meta[4096];
		struct errbuf eb = { "" };
		struct session *s = session_new();
		struct landmarks_result r;

		snprintf(tex, sizeof(tex), "%s/texture.png", argv[a]);
		snprintf(meta, sizeof(meta), "%s/scan.json", argv[a]);
		if (!s || session_load_texture(s, tex, meta, &eb)) {
			fprintf(stderr, "bench_landmarks: %s: %s\n", argv[a], eb.msg);
			return 1;
		}
		/* twice: the first call includes loading the model */
		double t0 = now_ms();
		int rc = landmarks_find(det, &s->texture, &s->meta, &r, &eb);
		double t1 = now_ms();
		double c1 = clock_ms(CLOCK_PROCESS_CPUTIME_ID);
		if (rc == 0)
			rc = landmarks_find(det, &s->texture, &s->meta, &r, &eb);
		double t2 = now_ms(), c2 = clock_ms(CLOCK_PROCESS_CPUTIME_ID);
		for (char *c = eb.msg; *c; c++)
			if (*c == '"' || *c == '\\' || (unsigned char)*c < 0x20)
				*c = '\'';
		printf("%s{\"dir\": \"%s\", \"rc\": %d, \"error\": \"%s\", \"first_ms\": %.2f, "
		       "\"ms\": %.2f, \"cpu_ms\": %.2f, \"confidence\": %.4f, \"points\": [",
		       a > 2 ? ",\n" : "", argv[a], rc, rc ? eb.msg : "", t1 - t0, t2 - t1, c2 - c1,
		       rc ? 0.0 : r.confidence);
		for (int i = 0; !rc && i < LANDMARKS_COUNT; i++)
			printf("%s[%.3f, %.3f]", i ? ", " : "", r.pts[i][0], r.pts[i][1]);
		printf("]}");
		session_free(s);
	}
	printf("\n]}\n");
	return 0;
}
