/* suggest.c - automatic landmarks as suggestions: the finder (host/landmarks/) runs in a worker thread on a copy of the texture; its points are drawn apart from the marks until the user accepts them (all at once or one by one: session_corr_add_many / session_corr_add, undoable), moves or rejects them.
 *
 * A suggestion is the GUI's, not the session's: it becomes part of the
 * session only when accepted. The job is dropped when the inputs changed
 * while it ran (its texture or model is not the one shown any more).
 */
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cjson/cJSON.h>

#include "host/gui/gui.h"
#include "host/landmarks/landmarks.h"

struct suggest_job {
	struct image img;		/* a copy: the session is the main loop's */
	struct scan_meta meta;
	int has_meta;
	unsigned gen;			/* g->suggest.gen when started */
	struct landmarks_result lr;
	int rc;
	char msg[512];
};

static void suggest_job_free(gpointer p)
{
	struct suggest_job *j = p;

	image_free(&j->img);
	free(j);
}

static void suggest_thread(GTask *task, gpointer src, gpointer data, GCancellable *c)
{
	struct suggest_job *j = data;
	struct errbuf eb = { "" };

	(void)src;
	(void)c;
	j->rc = landmarks_find(LANDMARKS_DETECTOR_DEFAULT, &j->img, j->has_meta ? &j->meta : NULL,
			       &j->lr, &eb);
	snprintf(j->msg, sizeof(j->msg), "%s", eb.msg);
	g_task_return_boolean(task, TRUE);
}

static void suggest_status(struct gui *g, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static void suggest_status(struct gui *g, const char *fmt, ...)
{
	char msg[512];
	va_list ap;

	va_start(ap, fmt);
	vsnprintf(msg, sizeof(msg), fmt, ap);
	va_end(ap);
	if (g->suggest.status)
		gtk_label_set_text(GTK_LABEL(g->suggest.status), msg);
}

/* The panel's buttons follow the suggestions. */
static void suggest_sensitive(struct gui *g)
{
	struct gui_suggest *sg = &g->suggest;

	if (!sg->find)
		return;
	gtk_widget_set_sensitive(sg->find, !sg->running && g->s->texture.pixels &&
				 g->s->has_annot);
	gtk_widget_set_sensitive(sg->accept_all, !sg->running && sg->n > 0);
}

/* Is vertex v already a correspondence's? */
static int vertex_used(const struct session *s, uint32_t v)
{
	for (uint32_t i = 0; i < s->st.ncorr; i++)
		if (s->st.corr[i].vertex == v)
			return 1;
	return 0;
}

static void suggest_done(GObject *src, GAsyncResult *res, gpointer data)
{
	struct gui *g = data;
	struct gui_suggest *sg = &g->suggest;
	struct suggest_job *j = g_task_get_task_data(G_TASK(res));
	const struct session *s = g->s;

	(void)src;
	sg->running = 0;
	if (g->closing)
		return;	/* the window is gone */
	if (j->gen != sg->gen) {	/* the texture or model changed meanwhile */
		suggest_status(g, "the landmarks found belong to a texture no longer open");
		gui_test_event(g, "suggest stale");
		suggest_sensitive(g);
		return;
	}
	if (j->rc) {
		suggest_status(g, "no suggestions");
		gui_banner(g, 1, "automatic landmarks: %s%s", j->msg, j->rc == -ENOTSUP ||
			   j->rc == -ENOENT ? "; mark the points by hand" : "");
		gui_test_event(g, "suggest done %d", j->rc);
		suggest_sensitive(g);
		return;
	}
	sg->n = 0;
	sg->sel = -1;
	sg->confidence = j->lr.confidence;
	for (int i = 0; i < LANDMARKS_COUNT; i++) {
		uint32_t v = s->annot.landmarks[i];
		int dup = 0;
		if (v == ANNOT_NO_VERTEX || vertex_used(s, v))
			continue;
		for (int k = 0; k < sg->n; k++)
			dup |= sg->pt[k].vertex == v;	/* closed mouth: shared vertices */
		if (dup)
			continue;
		sg->pt[sg->n].landmark = i;
		sg->pt[sg->n].vertex = v;
		sg->pt[sg->n].x = fmin(fmax(j->lr.pts[i][0], 0), s->texture.width - 1e-6);
		sg->pt[sg->n].y = fmin(fmax(j->lr.pts[i][1], 0), s->texture.height - 1e-6);
		sg->n++;
	}
	if (j->lr.confidence < LANDMARKS_LOW_CONFIDENCE)
		gui_banner(g, 0, "automatic landmarks: found with a confidence of %.2f only: check "
			   "each point before accepting it", j->lr.confidence);
	suggest_status(g, "%d suggestions (confidence %.2f): click one, then Return accepts it "
		       "and Delete rejects it; drag to move it", sg->n, j->lr.confidence);
	gtk_widget_queue_draw(g->tv.area);
	suggest_sensitive(g);
	gui_test_event(g, "suggest done 0 %d", sg->n);
}

void suggest_start(struct gui *g)
{
	struct gui_suggest *sg = &g->suggest;
	const struct session *s = g->s;
	struct suggest_job *j;
	GTask *task;

	if (sg->running)
		return;
	if (!s->texture.pixels || !s->has_annot) {
		gui_banner(g, 1, "automatic landmarks: %s", !s->texture.pixels ? "open a texture first"
			   : "the model has no landmark annotations");
		return;
	}
	j = calloc(1, sizeof(*j));
	if (!j || image_alloc(&j->img, s->texture.width, s->texture.height, s->texture.channels)) {
		free(j);
		gui_banner(g, 1, "automatic landmarks: out of memory");
		return;
	}
	memcpy(j->img.pixels, s->texture.pixels,
	       (size_t)s->texture.width * s->texture.height * s->texture.channels);
	j->meta = s->meta;
	j->has_meta = s->has_meta;
	j->gen = sg->gen;
	sg->running = 1;
	suggest_sensitive(g);
	suggest_status(g, "looking for the face's landmarks...");
	task = g_task_new(NULL, NULL, suggest_done, g);
	g_task_set_task_data(task, j, suggest_job_free);
	g_task_run_in_thread(task, suggest_thread);
	g_object_unref(task);
	gui_test_event(g, "suggest start");
}

void suggest_clear(struct gui *g)
{
	g->suggest.n = 0;
	g->suggest.sel = -1;
	g->suggest.drag = -1;
	g->suggest.gen++;	/* a job running now is for the old inputs */
	suggest_status(g, "%s", "");
	suggest_sensitive(g);
}

static void suggest_remove(struct gui *g, int i)
{
	struct gui_suggest *sg = &g->suggest;

	memmove(&sg->pt[i], &sg->pt[i + 1], (size_t)(sg->n - i - 1) * sizeof(sg->pt[0]));
	sg->n--;
	sg->sel = -1;
	suggest_sensitive(g);
	gtk_widget_queue_draw(g->tv.area);
}

int suggest_accept(struct gui *g, int i)
{
	struct errbuf eb = { "" };
	struct gui_suggestion p;
	int rc;

	if (i < 0 || i >= g->suggest.n)
		return -ENOENT;
	p = g->suggest.pt[i];
	rc = session_corr_add(g->s, p.vertex, p.x, p.y, NULL, &eb);
	if (!rc)
		suggest_remove(g, i);
	return gui_did(g, rc, &eb, "accept landmark", "accept landmark");
}

void suggest_reject(struct gui *g, int i)
{
	if (i < 0 || i >= g->suggest.n)
		return;
	gui_test_event(g, "suggest reject %d", g->suggest.pt[i].landmark);
	suggest_remove(g, i);
	suggest_status(g, "%d suggestions left", g->suggest.n);
}

static void on_accept_all(GtkButton *b, gpointer data)
{
	struct gui *g = data;
	struct gui_suggest *sg = &g->suggest;
	struct session_corr c[GUI_SUGGEST_MAX];
	struct errbuf eb = { "" };
	int rc;

	(void)b;
	for (int i = 0; i < sg->n; i++) {
		c[i].id = 0;
		c[i].vertex = sg->pt[i].vertex;
		c[i].x = sg->pt[i].x;
		c[i].y = sg->pt[i].y;
	}
	rc = session_corr_add_many(g->s, c, (uint32_t)sg->n, NULL, &eb);
	if (!rc) {
		sg->n = 0;
		sg->sel = -1;
		suggest_sensitive(g);
		suggest_status(g, "accepted: the landmarks are correspondences now");
	}
	gui_did(g, rc, &eb, "accept landmarks", "accept landmarks");
}

static void on_find(GtkButton *b, gpointer data)
{
	(void)b;
	suggest_start(data);
}

int suggest_hit(const struct gui *g, double wx, double wy)
{
	double best = GUI_HIT_PX * GUI_HIT_PX;
	int found = -1;

	for (int i = 0; i < g->suggest.n; i++) {
		double px, py, d2;
		texview_to_widget(g, g->suggest.pt[i].x, g->suggest.pt[i].y, &px, &py);
		d2 = (px - wx) * (px - wx) + (py - wy) * (py - wy);
		if (d2 <= best) {
			best = d2;
			found = i;
		}
	}
	return found;
}

void suggest_select(struct gui *g, int i)
{
	g->suggest.sel = i;
	if (i >= 0) {
		g->tv.sel_line = -1;
		gui_test_event(g, "suggest select %d", g->suggest.pt[i].landmark);
	}
	gtk_widget_queue_draw(g->tv.area);
}

void suggest_move(struct gui *g, int i, double x, double y)
{
	const struct image *t = &g->s->texture;

	if (i < 0 || i >= g->suggest.n)
		return;
	g->suggest.pt[i].x = fmin(fmax(x, 0), t->width - 1e-6);
	g->suggest.pt[i].y = fmin(fmax(y, 0), t->height - 1e-6);
	gtk_widget_queue_draw(g->tv.area);
}

/* Hollow green diamonds with their landmark numbers: not marks yet. */
void suggest_draw(struct gui *g, cairo_t *cr)
{
	for (int i = 0; i < g->suggest.n; i++) {
		const struct gui_suggestion *p = &g->suggest.pt[i];
		double px, py, r = i == g->suggest.sel ? 7 : 5;
		char id[8];

		texview_to_widget(g, p->x, p->y, &px, &py);
		cairo_move_to(cr, px, py - r);
		cairo_line_to(cr, px + r, py);
		cairo_line_to(cr, px, py + r);
		cairo_line_to(cr, px - r, py);
		cairo_close_path(cr);
		cairo_set_source_rgb(cr, 0, 0, 0);
		cairo_set_line_width(cr, 3.5);
		cairo_stroke_preserve(cr);
		cairo_set_source_rgb(cr, 0.2, 1.0, 0.3);
		cairo_set_line_width(cr, i == g->suggest.sel ? 2.5 : 1.5);
		cairo_stroke(cr);
		if (i == g->suggest.sel || g->tv.zoom >= 1) {
			snprintf(id, sizeof(id), "%d", p->landmark);
			cairo_move_to(cr, px + r + 1, py + r + 8);
			cairo_set_source_rgb(cr, 0.2, 1.0, 0.3);
			cairo_show_text(cr, id);
		}
	}
}

GtkWidget *suggest_panel_new(struct gui *g)
{
	struct gui_suggest *sg = &g->suggest;
	GtkWidget *row;

	sg->sel = sg->drag = -1;
	sg->box = gtk_box_new(GTK_ORIENTATION_VERTICAL, 2);
	row = gtk_box_new(GTK_ORIENTATION_HORIZONTAL, 4);
	sg->find = gtk_button_new_with_label("Suggest landmarks");
	gtk_widget_set_tooltip_text(sg->find, "find the face's 68 landmarks automatically "
				    "(MediaPipe); they are suggestions until accepted");
	g_signal_connect(sg->find, "clicked", G_CALLBACK(on_find), g);
	sg->accept_all = gtk_button_new_with_label("Accept all");
	g_signal_connect(sg->accept_all, "clicked", G_CALLBACK(on_accept_all), g);
	gtk_box_append(GTK_BOX(row), sg->find);
	gtk_box_append(GTK_BOX(row), sg->accept_all);
	gtk_box_append(GTK_BOX(sg->box), row);
	sg->status = gtk_label_new("");
	gtk_label_set_xalign(GTK_LABEL(sg->status), 0);
	gtk_label_set_wrap(GTK_LABEL(sg->status), TRUE);
	gtk_box_append(GTK_BOX(sg->box), sg->status);
	suggest_sensitive(g);
	return sg->box;
}

void suggest_update(struct gui *g)
{
	/* an accepted or undone correspondence may take a suggestion's vertex */
	suggest_sensitive(g);
}

GtkWidget *suggest_widget(struct gui *g, const char *name)
{
	if (!strcmp(name, "suggest-find"))
		return g->suggest.find;
	if (!strcmp(name, "suggest-accept-all"))
		return g->suggest.accept_all;
	return NULL;
}

void suggest_dump(struct gui *g, cJSON *o)
{
	cJSON *a = cJSON_AddObjectToObject(o, "suggestions"), *pts;

	cJSON_AddBoolToObject(a, "running", g->suggest.running);
	cJSON_AddNumberToObject(a, "confidence", g->suggest.confidence);
	cJSON_AddNumberToObject(a, "selected", g->suggest.sel >= 0
				? g->suggest.pt[g->suggest.sel].landmark : -1);
	pts = cJSON_AddArrayToObject(a, "points");
	for (int i = 0; i < g->suggest.n; i++) {
		cJSON *x = cJSON_CreateObject();
		cJSON_AddNumberToObject(x, "landmark", g->suggest.pt[i].landmark);
		cJSON_AddNumberToObject(x, "vertex", g->suggest.pt[i].vertex);
		cJSON_AddNumberToObject(x, "x", g->suggest.pt[i].x);
		cJSON_AddNumberToObject(x, "y", g->suggest.pt[i].y);
		cJSON_AddItemToArray(pts, x);
	}
}
