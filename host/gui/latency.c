/* latency.c - edit -> new frame latency of scanfit-gtk, measured in the real window: from the start of an edit's input handler to the frame clock's after-paint of the first frame in which both views have drawn the edited state. */
#include <stdlib.h>
#include <string.h>

#include "host/gui/gui.h"

#define LATENCY_MAX_SAMPLES 100000
#define ROW (LATENCY_PARTS + 2)	/* total, the parts, the kind */

void latency_edit(struct gui *g, enum latency_kind kind)
{
	struct gui_latency *l = &g->lat;

	if (l->t0)	/* edits before the frame: the first one waits longest */
		return;
	l->t0 = g_get_monotonic_time();
	l->kind = kind;
	l->tv_drawn = l->mv_drawn = 0;
	memset(l->cur, 0, sizeof(l->cur));
}

void latency_part(struct gui *g, enum latency_part part, double ms)
{
	if (g->lat.t0)
		g->lat.cur[part] += ms;
}

void latency_view_drawn(struct gui *g, int model_view)
{
	struct gui_latency *l = &g->lat;

	if (!l->t0)
		return;
	if (model_view)
		l->mv_drawn = 1;
	else
		l->tv_drawn = 1;
	l->t_drawn = g_get_monotonic_time();
}

static void on_after_paint(GdkFrameClock *fc, gpointer data)
{
	struct gui *g = data;
	struct gui_latency *l = &g->lat;

	(void)fc;
	if (!l->t0 || !l->tv_drawn || !l->mv_drawn)
		return;
	if (l->n == l->cap && l->cap < LATENCY_MAX_SAMPLES) {
		unsigned cap = l->cap ? 2 * l->cap : 1024;
		double *ms = realloc(l->ms, cap * ROW * sizeof(*ms));

		if (ms) {
			l->ms = ms;
			l->cap = cap;
		}
	}
	l->cur[LATENCY_COMPOSE] = (double)(g_get_monotonic_time() - l->t_drawn) / 1000.0;
	if (l->n < l->cap) {
		double *row = &l->ms[l->n++ * ROW];

		row[0] = (double)(g_get_monotonic_time() - l->t0) / 1000.0;
		memcpy(row + 1, l->cur, sizeof(l->cur));
		row[ROW - 1] = l->kind;
	}
	l->t0 = 0;
}

void latency_start(struct gui *g)
{
	GdkFrameClock *fc = gtk_widget_get_frame_clock(GTK_WIDGET(g->win));

	if (fc && !g->lat.after_paint)
		g->lat.after_paint = g_signal_connect(fc, "after-paint", G_CALLBACK(on_after_paint), g);
}

void latency_reset(struct gui *g)
{
	g->lat.n = 0;
	g->lat.t0 = 0;
}

static int cmp_double(const void *a, const void *b)
{
	double x = *(const double *)a, y = *(const double *)b;

	return x < y ? -1 : x > y;
}

/* Nearest-rank percentile of sorted v[0..n). */
static double pct(const double *v, unsigned n, double p)
{
	unsigned k = (unsigned)(p / 100.0 * n + 0.999999);

	return v[k ? k - 1 : 0];
}

int latency_stats(struct gui *g, int kind, int col, unsigned *n, double *p50, double *p95,
		  double *max)
{
	struct gui_latency *l = &g->lat;
	unsigned k = 0;
	double *v;

	*n = 0;
	*p50 = *p95 = *max = 0;
	if (!l->n)
		return 0;
	v = malloc(l->n * sizeof(*v));
	if (!v)
		return -1;
	for (unsigned i = 0; i < l->n; i++)
		if (kind < 0 || l->ms[i * ROW + ROW - 1] == kind)
			v[k++] = l->ms[i * ROW + col];
	*n = k;
	if (!k) {
		free(v);
		return 0;
	}
	qsort(v, k, sizeof(*v), cmp_double);
	*p50 = pct(v, k, 50);
	*p95 = pct(v, k, 95);
	*max = v[k - 1];
	free(v);
	return 0;
}

void latency_free(struct gui *g)
{
	free(g->lat.ms);
	g->lat.ms = NULL;
	g->lat.n = g->lat.cap = 0;
}
