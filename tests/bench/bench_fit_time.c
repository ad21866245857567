/* bench_fit_time.c - CPU time of one thread for a full staged fit and for the re-solve after one moved mark, on the built-in and the ICT head.
 *
 * usage: bench_fit_time OUT.json SUBJECT_DIR [ICT_MODEL ICT_ANNOT]
 * SUBJECT_DIR is a fit_truth subject (texture.png, scan.json, corr68.json).
 * Issue 8's goals: full fit <= 1 s (built-in) / <= 2 s (ICT); re-solve
 * after one moved point <= 16 ms. The fit's own stages are timed
 * (session_fit), not loading or saving; the shape modes and the deformation's
 * factorisation are built by the first fit of a model and reused, so both the
 * first fit and a refit are reported. Exits 3 when a goal is missed.
 */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "host/session/session.h"

#define REPEAT 5

static double thread_cpu_ms(void)
{
	struct timespec t;

	clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
	return t.tv_sec * 1e3 + t.tv_nsec / 1e6;
}

struct figures {
	double first_ms, refit_ms, resolve_ms;
	int ok;
};

static int run(const char *dir, const char *model, const char *annot, struct figures *f)
{
	char tex[1024], meta[1024], corr[1024];
	struct errbuf eb = { "" };
	struct session *s = session_new();
	double t;
	int rc;

	snprintf(tex, sizeof(tex), "%s/texture.png", dir);
	snprintf(meta, sizeof(meta), "%s/scan.json", dir);
	snprintf(corr, sizeof(corr), "%s/corr68.json", dir);
	if (!s)
		return -ENOMEM;
	rc = session_load_model(s, model, annot, &eb);
	if (!rc)
		rc = session_load_texture(s, tex, meta, &eb);
	if (!rc)
		rc = session_corr_load(s, corr, &eb);
	if (rc) {
		fprintf(stderr, "bench_fit_time: %s\n", eb.msg);
		session_free(s);
		return rc;
	}
	t = thread_cpu_ms();
	rc = session_fit(s, &eb);
	f->first_ms = thread_cpu_ms() - t;
	f->refit_ms = f->resolve_ms = 1e30;
	for (int i = 0; !rc && i < REPEAT; i++) {
		t = thread_cpu_ms();
		rc = session_fit(s, &eb);
		t = thread_cpu_ms() - t;
		f->refit_ms = t < f->refit_ms ? t : f->refit_ms;
	}
	for (int i = 0; !rc && i < REPEAT; i++) {
		const struct session_corr *c = &s->st.corr[i % s->st.ncorr];
		rc = session_corr_move(s, c->id, c->x + 1.5, c->y - 1.0, &eb);
		if (rc)
			break;
		t = thread_cpu_ms();
		rc = session_remap(s, &eb);
		t = thread_cpu_ms() - t;
		f->resolve_ms = t < f->resolve_ms ? t : f->resolve_ms;
	}
	if (rc)
		fprintf(stderr, "bench_fit_time: %s\n", eb.msg);
	session_free(s);
	return rc;
}

int main(int argc, char **argv)
{
	struct figures b = { 0 }, ict = { 0 };
	int have_ict = argc >= 5, miss = 0;
	FILE *out;

	if (argc != 3 && argc != 5) {
		fprintf(stderr, "usage: bench_fit_time OUT.json SUBJECT_DIR [ICT_MODEL ICT_ANNOT]\n");
		return 2;
	}
	if (run(argv[2], NULL, NULL, &b))
		return 1;
	if (have_ict && run(argv[2], argv[3], argv[4], &ict))
		return 1;
	printf("built-in head: first fit %.0f ms, refit %.0f ms (goal <= 1000), re-solve after one "
	       "moved mark %.1f ms (goal <= 16)\n", b.first_ms, b.refit_ms, b.resolve_ms);
	miss += b.first_ms > 1000 || b.resolve_ms > 16;
	if (have_ict) {
		printf("ICT head: first fit %.0f ms, refit %.0f ms (goal <= 2000), re-solve %.1f ms "
		       "(goal <= 16)\n", ict.first_ms, ict.refit_ms, ict.resolve_ms);
		miss += ict.first_ms > 2000 || ict.resolve_ms > 16;
	}
	out = fopen(argv[1], "w");
	if (!out) {
		perror(argv[1]);
		return 1;
	}
	fprintf(out, "{\n  \"clock\": \"CLOCK_THREAD_CPUTIME_ID, best of %d for refit and re-solve\",\n"
		"  \"builtin\": {\"first_fit_ms\": %.3f, \"refit_ms\": %.3f, \"resolve_ms\": %.3f, "
		"\"goal_fit_ms\": 1000, \"goal_resolve_ms\": 16}", REPEAT, b.first_ms, b.refit_ms,
		b.resolve_ms);
	if (have_ict)
		fprintf(out, ",\n  \"ict\": {\"first_fit_ms\": %.3f, \"refit_ms\": %.3f, \"resolve_ms\": "
			"%.3f, \"goal_fit_ms\": 2000, \"goal_resolve_ms\": 16}", ict.first_ms,
			ict.refit_ms, ict.resolve_ms);
	fprintf(out, ",\n  \"goals_missed\": %d\n}\n", miss);
	fclose(out);
	if (miss)
		printf("bench_fit_time: %d goal(s) missed\n", miss);
	return miss ? 3 : 0;
}
