/* gui_test.c - the state dump (session JSON + view state) and the --test-stdio hook tests drive the real window with (host/gui/TESTING.md). */
#include <errno.h>
#include <fcntl.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include <cjson/cJSON.h>
#include <gdk/x11/gdkx.h>

#include "host/gui/gui.h"
#include "host/session/undo.h"

void gui_test_event(struct gui *g, const char *fmt, ...)
{
	va_list ap;

	if (!g->test_io)
		return;
	va_start(ap, fmt);
	vprintf(fmt, ap);
	va_end(ap);
	putchar('\n');
	fflush(stdout);
}

void gui_widget_to_window(struct gui *g, GtkWidget *w, double x, double y, double *X, double *Y)
{
	double sx = 0, sy = 0;

	if (!gtk_widget_translate_coordinates(w, GTK_WIDGET(g->win), x, y, X, Y)) {
		*X = x;
		*Y = y;
	}
	/* the toplevel's origin within its surface (client-side decorations) */
	gtk_native_get_surface_transform(GTK_NATIVE(g->win), &sx, &sy);
	*X += sx;
	*Y += sy;
}

static void dump_rect(struct gui *g, cJSON *o, const char *name, GtkWidget *w)
{
	cJSON *r = cJSON_AddObjectToObject(o, name);
	double x, y;

	gui_widget_to_window(g, w, 0, 0, &x, &y);
	cJSON_AddNumberToObject(r, "x", x);
	cJSON_AddNumberToObject(r, "y", y);
	cJSON_AddNumberToObject(r, "width", gtk_widget_get_width(w));
	cJSON_AddNumberToObject(r, "height", gtk_widget_get_height(w));
}

/* "result": the fitted mesh (bounds, a position checksum) and the panel's
 * residuals: per organ px (the session's) and mm (session_residuals_mm). */
static void gui_result_dump(struct gui *g, cJSON *o)
{
	const struct session_result *r = &g->s->result;
	cJSON *a = cJSON_AddObjectToObject(o, "result"), *b, *rs;
	struct session_organ_mm mm[RESIDUAL_GROUPS + 1];
	struct errbuf eb = { "" };
	double sum = 0;

	cJSON_AddBoolToObject(a, "valid", r->valid);
	if (!r->valid || !r->mesh.nverts)
		return;
	{
		float lo[3], hi[3];
		mesh_bounds(&r->mesh, lo, hi);
		b = cJSON_AddArrayToObject(a, "bounds");
		for (int k = 0; k < 3; k++)
			cJSON_AddItemToArray(b, cJSON_CreateNumber(lo[k]));
		for (int k = 0; k < 3; k++)
			cJSON_AddItemToArray(b, cJSON_CreateNumber(hi[k]));
	}
	for (uint32_t i = 0; i < 3 * r->mesh.nverts; i++)
		sum += (double)r->mesh.pos[i] * (double)(i % 7 + 1);
	cJSON_AddNumberToObject(a, "checksum", sum);
	rs = cJSON_AddArrayToObject(a, "residuals");
	if (session_residuals_mm(g->s, mm, &eb))
		return;
	for (int gi = 0; gi <= RESIDUAL_GROUPS; gi++) {
		cJSON *x;
		if (!mm[gi].n)
			continue;
		x = cJSON_CreateObject();
		cJSON_AddStringToObject(x, "organ", gi == RESIDUAL_GROUPS ? "overall"
					: residual_group_name((enum residual_group)gi));
		cJSON_AddNumberToObject(x, "n", mm[gi].n);
		cJSON_AddNumberToObject(x, "rms_mm", mm[gi].rms_mm);
		cJSON_AddNumberToObject(x, "median_mm", mm[gi].median_mm);
		cJSON_AddNumberToObject(x, "max_mm", mm[gi].max_mm);
		cJSON_AddItemToArray(rs, x);
	}
	cJSON_AddStringToObject(a, "panel_text", gtk_label_get_text(GTK_LABEL(g->panel.residuals)));
}

/* {"session": <the session file's JSON>, "app": {...}, "texture_view": {...},
 * "model_view": {...}}: what the tests assert on. */
static cJSON *gui_state_json(struct gui *g, struct errbuf *eb)
{
	cJSON *o, *sj, *a;
	char *txt = NULL;

	if (session_to_json(g->s, &txt, eb))
		return NULL;
	sj = cJSON_Parse(txt);
	free(txt);
	o = cJSON_CreateObject();
	if (!sj || !o) {
		cJSON_Delete(sj);
		cJSON_Delete(o);
		errbuf_set(eb, -ENOMEM, "out of memory");
		return NULL;
	}
	cJSON_AddItemToObject(o, "session", sj);
	a = cJSON_AddObjectToObject(o, "app");
	cJSON_AddStringToObject(a, "session_path", g->session_path);
	cJSON_AddBoolToObject(a, "dirty", g->dirty);
	cJSON_AddNumberToObject(a, "changes", g->changes);
	cJSON_AddNumberToObject(a, "undo_steps", undo_count(g->s->undo));
	cJSON_AddNumberToObject(a, "redo_steps", undo_redo_count(g->s->undo));
	cJSON_AddBoolToObject(a, "fitted", g->s->result.valid);
	cJSON_AddStringToObject(a, "banner", gtk_label_get_text(GTK_LABEL(g->banner)));
	cJSON_AddNumberToObject(a, "remaps", g->remaps);
	cJSON_AddNumberToObject(a, "remap_last_ms", g->remap_last_ms);
	cJSON_AddNumberToObject(a, "remap_max_ms", g->remap_max_ms);
	a = cJSON_AddObjectToObject(o, "texture_view");
	cJSON_AddNumberToObject(a, "zoom", g->tv.zoom);
	cJSON_AddNumberToObject(a, "origin_x", g->tv.ox);
	cJSON_AddNumberToObject(a, "origin_y", g->tv.oy);
	cJSON_AddNumberToObject(a, "selected_line", g->tv.sel_line);
	cJSON_AddNumberToObject(a, "selected_index", g->tv.sel_line >= 0 ? g->tv.sel_index : -1);
	cJSON_AddNumberToObject(a, "frames", g->tv.frames);
	dump_rect(g, a, "rect", g->tv.area);
	a = cJSON_AddObjectToObject(o, "model_view");
	cJSON_AddNumberToObject(a, "azimuth_deg", g->mv.view.azimuth_deg);
	cJSON_AddNumberToObject(a, "elevation_deg", g->mv.view.elevation_deg);
	cJSON_AddNumberToObject(a, "fov_deg", g->mv.view.fov_deg);
	cJSON_AddNumberToObject(a, "frames", g->mv.frames);
	cJSON_AddStringToObject(a, "gl_renderer", g->mv.gl_renderer);
	dump_rect(g, a, "rect", g->mv.area);
	cJSON_AddBoolToObject(a, "residual_colours", g->mv.residual_colours);
	cJSON_AddNumberToObject(a, "field_max_px", g->mv.field_max_px);
	cJSON_AddNumberToObject(a, "field_marks_max_px", g->mv.field_marks_max_px);
	gui_result_dump(g, o);
	params_dump(g, o);
	suggest_dump(g, o);
	shortcuts_dump(g, o);
	recent_dump(g, o);
	station_panel_dump(g, o);
	return o;
}

int gui_state_dump(struct gui *g, const char *path, struct errbuf *eb)
{
	cJSON *o = gui_state_json(g, eb);
	char *txt, tmp[SESSION_PATH_MAX + 16];
	size_t len;
	int fd, rc = 0;

	if (!o)
		return -ENOMEM;
	txt = cJSON_Print(o);
	cJSON_Delete(o);
	if (!txt)
		return errbuf_set(eb, -ENOMEM, "out of memory");
	len = strlen(txt);
	snprintf(tmp, sizeof(tmp), "%s.XXXXXX", path);
	fd = mkostemp(tmp, O_CLOEXEC);
	if (fd < 0) {
		rc = errbuf_set(eb, -errno, "%s: %s", path, strerror(errno));
		free(txt);
		return rc;
	}
	if (write(fd, txt, len) != (ssize_t)len || fsync(fd))
		rc = errbuf_set(eb, -EIO, "%s: write failed: %s", tmp, strerror(errno));
	if (close(fd) && !rc)
		rc = errbuf_set(eb, -EIO, "%s: close failed", tmp);
	if (!rc && rename(tmp, path))
		rc = errbuf_set(eb, -errno, "%s: %s", path, strerror(errno));
	if (rc)
		unlink(tmp);
	free(txt);
	return rc;
}

/* The window rendered in-process (GL content included) into a PNG. */
static int gui_snapshot(struct gui *g, const char *path, struct errbuf *eb)
{
	int w = gtk_widget_get_width(GTK_WIDGET(g->win)), h = gtk_widget_get_height(GTK_WIDGET(g->win));
	GdkPaintable *p = gtk_widget_paintable_new(GTK_WIDGET(g->win));
	GtkSnapshot *sn = gtk_snapshot_new();
	GskRenderNode *node;
	GdkTexture *tex;
	int rc = 0;

	gdk_paintable_snapshot(p, GDK_SNAPSHOT(sn), w, h);
	node = gtk_snapshot_free_to_node(sn);
	g_object_unref(p);
	if (!node)	/* the window waits for its layout: the caller retries after a frame */
		return errbuf_set(eb, -EAGAIN, "nothing to render");
	tex = gsk_renderer_render_texture(gtk_native_get_renderer(GTK_NATIVE(g->win)), node,
					  &GRAPHENE_RECT_INIT(0, 0, (float)w, (float)h));
	gsk_render_node_unref(node);
	if (!tex || !gdk_texture_save_to_png(tex, path))
		rc = errbuf_set(eb, -EIO, "%s: cannot write the PNG", path);
	if (tex)
		g_object_unref(tex);
	return rc;
}

static void gui_where_answer(struct gui *g, const char *name)
{
	GtkWidget *w = panel_widget(g, name);
	double X, Y;

	if (!w || !gtk_widget_get_mapped(w)) {
		gui_test_event(g, "where none");
		return;
	}
	gui_widget_to_window(g, w, gtk_widget_get_width(w) / 2.0, gtk_widget_get_height(w) / 2.0,
			     &X, &Y);
	gui_test_event(g, "where %.3f %.3f %d", X, Y, gtk_widget_get_sensitive(w));
}

static void gui_where_after_paint(GdkFrameClock *fc, gpointer data)
{
	struct gui *g = data;

	g_signal_handler_disconnect(fc, g->where_handler);
	g->where_handler = 0;
	gui_where_answer(g, g->where_pending);
}

/* "where NAME": a control of the side panel outside its visible part is
 * scrolled into view first, and the answer waits for the frame that shows
 * it there. */
static void gui_where(struct gui *g, const char *name)
{
	GtkWidget *w = panel_widget(g, name), *child;
	GtkAdjustment *adj;
	double x, y, top, page;

	if (!w || !gtk_widget_get_mapped(w) || !g->side_scroll || g->where_handler ||
	    !gtk_widget_is_ancestor(w, g->side_scroll)) {
		gui_where_answer(g, name);
		return;
	}
	child = g->panel.box;	/* the scrolled content, in its own coordinates */
	adj = gtk_scrolled_window_get_vadjustment(GTK_SCROLLED_WINDOW(g->side_scroll));
	if (!child || !gtk_widget_is_ancestor(w, child) ||
	    !gtk_widget_translate_coordinates(w, child, 0, 0, &x, &y)) {
		gui_where_answer(g, name);
		return;
	}
	top = gtk_adjustment_get_value(adj);
	page = gtk_adjustment_get_page_size(adj);
	if (y >= top && y + gtk_widget_get_height(w) <= top + page) {
		gui_where_answer(g, name);
		return;
	}
	/* the viewport shows the content's [top, top + page) */
	gtk_adjustment_set_value(adj, y + gtk_widget_get_height(w) / 2.0 - page / 2);
	snprintf(g->where_pending, sizeof(g->where_pending), "%s", name);
	g->where_handler = g_signal_connect(gtk_widget_get_frame_clock(GTK_WIDGET(g->win)),
					    "after-paint", G_CALLBACK(gui_where_after_paint), g);
	gtk_widget_queue_draw(GTK_WIDGET(g->win));
}

static void gui_snapshot_answer(struct gui *g, const char *path, int retry);

static void gui_snapshot_after_paint(GdkFrameClock *fc, gpointer data)
{
	struct gui *g = data;

	g_signal_handler_disconnect(fc, g->snapshot_handler);
	g->snapshot_handler = 0;
	gui_snapshot_answer(g, g->snapshot_pending, 0);
}

/* "snapshot PATH": a window in the middle of a layout renders nothing
 * (the widgets wait for their allocation); then it is taken after the next
 * frame instead. */
static void gui_snapshot_answer(struct gui *g, const char *path, int retry)
{
	struct errbuf eb = { "" };
	int rc = gui_snapshot(g, path, &eb);

	if (rc == -EAGAIN && retry && !g->snapshot_handler) {
		snprintf(g->snapshot_pending, sizeof(g->snapshot_pending), "%s", path);
		g->snapshot_handler = g_signal_connect(gtk_widget_get_frame_clock(GTK_WIDGET(g->win)),
						       "after-paint",
						       G_CALLBACK(gui_snapshot_after_paint), g);
		gtk_widget_queue_draw(GTK_WIDGET(g->win));
		return;
	}
	if (rc)
		gui_test_event(g, "error snapshot: %s", eb.msg);
	else
		gui_test_event(g, "snapshot %s", path);
}

/* One command line from the test driver; every command answers one line. */
static void gui_test_command(struct gui *g, char *line)
{
	struct errbuf eb = { "" };
	char *arg = strchr(line, ' ');
	double x, y, X, Y;

	if (arg)
		*arg++ = 0;
	if (!strcmp(line, "state") && arg) {
		if (gui_state_dump(g, arg, &eb))
			gui_test_event(g, "error state: %s", eb.msg);
		else
			gui_test_event(g, "state %s", arg);
	} else if (!strcmp(line, "snapshot") && arg) {
		gui_snapshot_answer(g, arg, 1);
	} else if (!strcmp(line, "window")) {
		GdkSurface *sf = gtk_native_get_surface(GTK_NATIVE(g->win));
		gui_test_event(g, "window %lu", GDK_IS_X11_SURFACE(sf)
			       ? (unsigned long)gdk_x11_surface_get_xid(sf) : 0ul);
	} else if (!strcmp(line, "tex2win") && arg && sscanf(arg, "%lf %lf", &x, &y) == 2) {
		/* where texture pixel (x, y) is, in window coordinates */
		double wx, wy;
		texview_to_widget(g, x, y, &wx, &wy);
		gui_widget_to_window(g, g->tv.area, wx, wy, &X, &Y);
		gui_test_event(g, "tex2win %.3f %.3f", X, Y);
	} else if (!strcmp(line, "vert2win") && arg) {
		double wx, wy;
		int rc = modelview_vertex_to_widget(g, (uint32_t)strtoul(arg, NULL, 10), &wx, &wy);
		if (rc) {
			gui_test_event(g, "vert2win none");
		} else {
			gui_widget_to_window(g, g->mv.area, wx, wy, &X, &Y);
			gui_test_event(g, "vert2win %.3f %.3f", X, Y);
		}
	} else if (!strcmp(line, "where") && arg) {
		/* the centre of a panel control, in window coordinates */
		gui_where(g, arg);
	} else if (!strcmp(line, "latency")) {
		/* edit -> frame: samples, p50, p95, max (ms); "latency reset" clears */
		unsigned n;
		double p50, p95, max;
		int kind = !arg ? -1 : !strcmp(arg, "live") ? LATENCY_LIVE
			 : !strcmp(arg, "commit") ? LATENCY_COMMIT : -2;
		if (arg && !strcmp(arg, "reset")) {
			latency_reset(g);
			gui_test_event(g, "latency reset");
		} else if (kind == -2) {
			gui_test_event(g, "error latency: '%s' is not reset, live or commit", arg);
		} else {
			/* "latency N P50 P95 MAX" of the total, then of remap, upload,
			 * model draw, texture draw */
			char buf[512];
			int k = 0;
			for (int c = 0; c <= LATENCY_PARTS && k < (int)sizeof(buf); c++) {
				if (latency_stats(g, kind, c, &n, &p50, &p95, &max))
					break;
				if (c == 0)
					k += snprintf(buf + k, sizeof(buf) - (size_t)k, "%u", n);
				k += snprintf(buf + k, sizeof(buf) - (size_t)k, " %.3f %.3f %.3f", p50, p95, max);
			}
			gui_test_event(g, "latency %s", buf);
		}
	} else if (!strcmp(line, "quit")) {
		gui_test_event(g, "bye");
		gtk_window_destroy(g->win);
		g->win = NULL;
	} else {
		gui_test_event(g, "error unknown test command '%s'", line);
	}
}

static gboolean gui_test_readable(GIOChannel *ch, GIOCondition cond, gpointer data)
{
	struct gui *g = data;
	char *line = NULL;
	gsize len = 0, term = 0;
	GIOStatus st;

	(void)cond;
	do {	/* every whole line already buffered */
		st = g_io_channel_read_line(ch, &line, &len, &term, NULL);
		if (st == G_IO_STATUS_EOF || st == G_IO_STATUS_ERROR) {
			g_free(line);
			/* the driver is gone: nobody is left to close the window */
			if (g->win)
				gtk_window_destroy(g->win);
			g->win = NULL;
			return G_SOURCE_REMOVE;
		}
		if (line && g->win) {
			line[term] = 0;
			gui_test_command(g, line);
		}
		g_free(line);
		line = NULL;
	} while (st == G_IO_STATUS_NORMAL &&
		 (g_io_channel_get_buffer_condition(ch) & G_IO_IN));
	return G_SOURCE_CONTINUE;
}

void gui_test_start(struct gui *g)
{
	if (!g->test_io || g->test_in)
		return;
	g->test_in = g_io_channel_unix_new(STDIN_FILENO);
	g_io_add_watch(g->test_in, G_IO_IN | G_IO_HUP | G_IO_ERR, gui_test_readable, g);
}
