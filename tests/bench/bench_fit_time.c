/* bench_fit_time.c - CPU time of one thread for a full staged fit and for the re-solve after one moved mark (p50/p95 of 20), on the built-in and the ICT head.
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
#include <sys/resource.h>
#include <time.h>

#include "host/session/session.h"

#define REPEAT 20	/* refits and re-solves timed; p50 and p95 reported */

/* CPU ms of the calling thread, and of every thread of the process (the
 * mapping runs two on large meshes: the goal is checked on the latter). */
static void cpu_now(double *thread_ms, double *all_ms)
{
	struct timespec t;
	struct rusage ru;

	clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
	getrusage(RUSAGE_SELF, &ru);
	*thread_ms = t.tv_sec * 1e3 + t.tv_nsec / 1e6;
	*all_ms = (ru.ru_utime.tv_sec + ru.ru_stime.tv_sec) * 1e3 +
		  (ru.ru_utime.tv_usec + ru.ru_stime.tv_usec) / 1e3;
}

struct timing {
	double thread_ms[REPEAT], all_ms[REPEAT];
	int n;
};

static void timing_add(struct timing *t, double th0, double a0)
{
	double th1, a1;

	cpu_now(&th1, &a1);
	if (t->n < REPEAT) {
		t->thread_ms[t->n] = th1 - th0;
		t->all_ms[t->n] = a1 - a0;
		t->n++;
	}
}

static int cmp_double(const void *a, const void *b)
{
	double x = *(const double *)a, y = *(const double *)b;

	return x < y ? -1 : x > y;
}

/* Nearest-rank percentile q (0..100) of v[n] (sorted in place). */
static double percentile(double *v, int n, double q)
{
	int k;

	if (n <= 0)
		return 0;
	qsort(v, (size_t)n, sizeof(*v), cmp_double);
	k = (int)(q / 100.0 * n + 0.999999) - 1;
	return v[k < 0 ? 0 : k >= n ? n - 1 : k];
}

struct figures {
	double first_ms, first_all_ms;
	double refit_p50, refit_p95, resolve_p50, resolve_p95, resolve_max, resolve_all_p95;
};

static int run(const char *dir, const char *model, const char *annot, struct figures *f)
{
	char tex[1024], meta[1024], corr[1024];
	struct errbuf eb = { "" };
	struct session *s = session_new();
	struct timing refit = { .n = 0 }, resolve = { .n = 0 };
	double th, all;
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
	cpu_now(&th, &all);
	rc = session_fit(s, &eb);
	{
		double th1, all1;
		cpu_now(&th1, &all1);
		f->first_ms = th1 - th;
		f->first_all_ms = all1 - all;
	}
	for (int i = 0; !rc && i < REPEAT; i++) {
		cpu_now(&th, &all);
		rc = session_fit(s, &eb);
		timing_add(&refit, th, all);
	}
	/* a drag: each step moves one mark (a different one each time, back
	 * and forth so the marks stay where the subject shows them) */
	for (int i = 0; !rc && i < REPEAT; i++) {
		const struct session_corr *c = &s->st.corr[(i / 2) % s->st.ncorr];
		double dx = i % 2 ? -1.5 : 1.5, dy = i % 2 ? 1.0 : -1.0;
		rc = session_corr_move(s, c->id, c->x + dx, c->y + dy, &eb);
		if (rc)
			break;
		cpu_now(&th, &all);
		rc = session_remap(s, &eb);
		timing_add(&resolve, th, all);
	}
	if (rc)
		fprintf(stderr, "bench_fit_time: %s\n", eb.msg);
	f->refit_p50 = percentile(refit.thread_ms, refit.n, 50);
	f->refit_p95 = percentile(refit.thread_ms, refit.n, 95);
	f->resolve_p50 = percentile(resolve.thread_ms, resolve.n, 50);
	f->resolve_p95 = percentile(resolve.thread_ms, resolve.n, 95);
	f->resolve_max = percentile(resolve.thread_ms, resolve.n, 100);
	f->resolve_all_p95 = percentile(resolve.all_ms, resolve.n, 95);
	session_free(s);
	return rc;
}

static void print_figures(const char *who, const struct figures *f, double goal_fit)
{
	printf("%s: first fit %.0f ms thread / %.0f ms all threads (goal <= %.0f), refit p50 %.0f "
	       "p95 %.0f ms, re-solve after one moved mark p50 %.1f p95 %.1f max %.1f ms, all "
	       "threads p95 %.1f ms (goal p95 <= 16)\n", who, f->first_ms, f->first_all_ms, goal_fit,
	       f->refit_p50, f->refit_p95, f->resolve_p50, f->resolve_p95, f->resolve_max,
	       f->resolve_all_p95);
}

static void json_figures(FILE *out, const char *key, const struct figures *f, double goal_fit)
{
	fprintf(out, ",\n  \"%s\": {\"first_fit_ms\": %.3f, \"first_fit_all_threads_ms\": %.3f, "
		"\"refit_p50_ms\": %.3f, \"refit_p95_ms\": %.3f, \"resolve_p50_ms\": %.3f, "
		"\"resolve_p95_ms\": %.3f, \"resolve_max_ms\": %.3f, "
		"\"resolve_all_threads_p95_ms\": %.3f, \"goal_fit_ms\": %.0f, "
		"\"goal_resolve_p95_ms\": 16}", key, f->first_ms, f->first_all_ms, f->refit_p50,
		f->refit_p95, f->resolve_p50, f->resolve_p95, f->resolve_max, f->resolve_all_p95,
		goal_fit);
}

/* A goal is checked on the CPU time of every thread (the stricter figure). */
static int missed(const struct figures *f, double goal_fit)
{
	return (f->first_all_ms > goal_fit) + (f->resolve_all_p95 > 16);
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
	print_figures("built-in head", &b, 1000);
	miss += missed(&b, 1000);
	if (have_ict) {
		print_figures("ICT head", &ict, 2000);
		miss += missed(&ict, 2000);
	}
	out = fopen(argv[1], "w");
	if (!out) {
		perror(argv[1]);
		return 1;
	}
	fprintf(out, "{\n  \"clock\": \"CPU time: CLOCK_THREAD_CPUTIME_ID of the fitting thread "
		"and getrusage(RUSAGE_SELF) of all threads; %d refits and %d re-solves, nearest-"
		"rank p50/p95; goals checked on all threads\"", REPEAT, REPEAT);
	json_figures(out, "builtin", &b, 1000);
	if (have_ict)
		json_figures(out, "ict", &ict, 2000);
	fprintf(out, ",\n  \"goals_missed\": %d\n}\n", miss);
	if (fclose(out)) {
		perror(argv[1]);
		return 1;
	}
	if (miss)
		printf("bench_fit_time: %d goal(s) missed\n", miss);
	return miss ? 3 : 0;
}
