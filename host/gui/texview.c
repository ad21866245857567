/* texview.c - the texture view: the scan drawn with cairo, zoom and pan, the method's segmented lines, points dragged and deleted. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "host/gui/gui.h"

void texview_to_widget(const struct gui *g, double tx, double ty, double *wx, double *wy)
{
	*wx = (tx - g->tv.ox) * g->tv.zoom;
	*wy = (ty - g->tv.oy) * g->tv.zoom;
}

void texview_from_widget(const struct gui *g, double wx, double wy, double *tx, double *ty)
{
	*tx = wx / g->tv.zoom + g->tv.ox;
	*ty = wy / g->tv.zoom + g->tv.oy;
}

/* The texture as a cairo surface (RGB24 is 0x00RRGGBB in native words). */
static cairo_surface_t *texview_surface(const struct image *img)
{
	cairo_surface_t *cs;
	unsigned char *d;
	int stride;

	if (!img->pixels || img->width <= 0 || img->height <= 0)
		return NULL;
	cs = cairo_image_surface_create(CAIRO_FORMAT_RGB24, img->width, img->height);
	if (cairo_surface_status(cs) != CAIRO_STATUS_SUCCESS) {
		cairo_surface_destroy(cs);
		return NULL;
	}
	cairo_surface_flush(cs);
	d = cairo_image_surface_get_data(cs);
	stride = cairo_image_surface_get_stride(cs);
	for (int y = 0; y < img->height; y++) {
		uint32_t *row = (uint32_t *)(d + (size_t)y * stride);
		const uint8_t *p = img->pixels + (size_t)y * img->width * img->channels;
		for (int x = 0; x < img->width; x++, p += img->channels) {
			uint8_t r = p[0], gg = img->channels >= 3 ? p[1] : p[0],
				b = img->channels >= 3 ? p[2] : p[0];
			row[x] = (uint32_t)r << 16 | (uint32_t)gg << 8 | b;
		}
	}
	cairo_surface_mark_dirty(cs);
	return cs;
}

/* The zoom that shows the whole texture, centred (no redraw queued). */
static void texview_fit_compute(struct gui *g)
{
	int w = gtk_widget_get_width(g->tv.area), h = gtk_widget_get_height(g->tv.area);
	const struct image *t = &g->s->texture;

	g->tv.fitted = 1;
	if (!t->pixels || w <= 0 || h <= 0) {
		g->tv.zoom = 1;
		g->tv.ox = g->tv.oy = 0;
		return;
	}
	g->tv.zoom = fmin((double)w / t->width, (double)h / t->height);
	/* centred */
	g->tv.ox = -(w / g->tv.zoom - t->width) / 2;
	g->tv.oy = -(h / g->tv.zoom - t->height) / 2;
}

void texview_zoom_fit(struct gui *g)
{
	texview_fit_compute(g);
	gtk_widget_queue_draw(g->tv.area);
}

void texview_zoom_set(struct gui *g, double zoom, double wx, double wy)
{
	double tx, ty;

	zoom = fmin(fmax(zoom, GUI_ZOOM_MIN), GUI_ZOOM_MAX);
	texview_from_widget(g, wx, wy, &tx, &ty);
	g->tv.zoom = zoom;
	/* the texture pixel under (wx, wy) stays there */
	g->tv.ox = tx - wx / zoom;
	g->tv.oy = ty - wy / zoom;
	g->tv.fitted = 0;
	gtk_widget_queue_draw(g->tv.area);
	gui_test_event(g, "view zoom %.6g", g->tv.zoom);
}

void texview_zoom_at(struct gui *g, double factor, double wx, double wy)
{
	texview_zoom_set(g, g->tv.zoom * factor, wx, wy);
}

/* The zoom keys act about the pointer when it is over the view, else the centre. */
static void texview_anchor(struct gui *g, double *wx, double *wy)
{
	if (g->tv.mx >= 0) {
		*wx = g->tv.mx;
		*wy = g->tv.my;
	} else {
		*wx = gtk_widget_get_width(g->tv.area) / 2.0;
		*wy = gtk_widget_get_height(g->tv.area) / 2.0;
	}
}

void texview_texture_changed(struct gui *g)
{
	if (g->tv.surface)
		cairo_surface_destroy(g->tv.surface);
	g->tv.surface = texview_surface(&g->s->texture);
	g->tv.sel_line = -1;
	texview_zoom_fit(g);
}

/* The line point under widget point (wx, wy), nearest within GUI_HIT_PX. */
static int texview_hit(const struct gui *g, double wx, double wy, int *line, int *index)
{
	const struct session_state *st = &g->s->st;
	double best = GUI_HIT_PX * GUI_HIT_PX;
	int found = 0;

	for (uint32_t l = 0; l < st->nlines; l++)
		for (uint32_t i = 0; i < st->lines[l].n; i++) {
			double px, py, d2;
			texview_to_widget(g, st->lines[l].pts[i].x, st->lines[l].pts[i].y, &px, &py);
			d2 = (px - wx) * (px - wx) + (py - wy) * (py - wy);
			if (d2 <= best) {
				best = d2;
				*line = (int)l;
				*index = (int)i;
				found = 1;
			}
		}
	return found;
}

static void texview_point_pos(const struct gui *g, uint32_t l, uint32_t i, double *x, double *y)
{
	const struct session_point *p = &g->s->st.lines[l].pts[i];

	if (g->tv.dragging && g->tv.drag_line == (int)l && g->tv.drag_index == (int)i) {
		*x = g->tv.drag_tx;
		*y = g->tv.drag_ty;
	} else {
		*x = p->x;
		*y = p->y;
	}
}

static void texview_draw(GtkDrawingArea *area, cairo_t *cr, int w, int h, gpointer data)
{
	struct gui *g = data;
	const struct session_state *st = &g->s->st;
	double z = g->tv.zoom;
	gint64 t_start = g_get_monotonic_time();

	(void)area;
	if (g->tv.fitted)
		texview_fit_compute(g);
	z = g->tv.zoom;
	cairo_set_source_rgb(cr, 0.16, 0.16, 0.18);
	cairo_paint(cr);
	if (g->tv.surface) {
		cairo_save(cr);
		cairo_scale(cr, z, z);
		cairo_translate(cr, -g->tv.ox, -g->tv.oy);
		cairo_set_source_surface(cr, g->tv.surface, 0, 0);
		cairo_pattern_set_filter(cairo_get_source(cr),
					 z >= 2 ? CAIRO_FILTER_NEAREST : CAIRO_FILTER_GOOD);
		cairo_rectangle(cr, 0, 0, g->s->texture.width, g->s->texture.height);
		cairo_fill(cr);
		cairo_restore(cr);
		if (z >= 8) {	/* the pixel grid */
			double x0, y0, x1, y1;
			texview_from_widget(g, 0, 0, &x0, &y0);
			texview_from_widget(g, w, h, &x1, &y1);
			cairo_set_source_rgba(cr, 0, 0, 0, 0.35);
			cairo_set_line_width(cr, 1);
			for (double x = floor(fmax(x0, 0)); x <= fmin(x1, g->s->texture.width); x++) {
				double px, py;
				texview_to_widget(g, x, 0, &px, &py);
				cairo_move_to(cr, floor(px) + 0.5, 0);
				cairo_line_to(cr, floor(px) + 0.5, h);
			}
			for (double y = floor(fmax(y0, 0)); y <= fmin(y1, g->s->texture.height); y++) {
				double px, py;
				texview_to_widget(g, 0, y, &px, &py);
				cairo_move_to(cr, 0, floor(py) + 0.5);
				cairo_line_to(cr, w, floor(py) + 0.5);
			}
			cairo_stroke(cr);
		}
	}
	/* segmented lines: the order of the points is the association order */
	cairo_select_font_face(cr, "sans-serif", CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_BOLD);
	cairo_set_font_size(cr, 11);
	for (uint32_t l = 0; l < st->nlines; l++) {
		const struct session_line *ln = &st->lines[l];
		cairo_set_line_width(cr, 1.5);
		if (ln->finished)
			cairo_set_source_rgb(cr, 0.2, 0.8, 1.0);
		else
			cairo_set_source_rgb(cr, 1.0, 0.85, 0.2);
		for (uint32_t i = 0; i < ln->n; i++) {
			double x, y, px, py;
			texview_point_pos(g, l, i, &x, &y);
			texview_to_widget(g, x, y, &px, &py);
			if (i)
				cairo_line_to(cr, px, py);
			else
				cairo_move_to(cr, px, py);
		}
		cairo_stroke(cr);
		for (uint32_t i = 0; i < ln->n; i++) {
			double x, y, px, py;
			int sel = g->tv.sel_line == (int)l && g->tv.sel_index == (int)i;
			texview_point_pos(g, l, i, &x, &y);
			texview_to_widget(g, x, y, &px, &py);
			cairo_arc(cr, px, py, sel ? 5.5 : 4, 0, 2 * M_PI);
			if (ln->pts[i].corr)
				cairo_set_source_rgb(cr, 1.0, 0.2, 0.15);	/* paired */
			else
				cairo_set_source_rgb(cr, 1.0, 1.0, 1.0);
			cairo_fill_preserve(cr);
			cairo_set_source_rgb(cr, 0, 0, 0);
			cairo_set_line_width(cr, sel ? 2.5 : 1);
			cairo_stroke(cr);
			if (ln->pts[i].corr) {
				char id[16];
				snprintf(id, sizeof(id), "%u", ln->pts[i].corr);
				cairo_move_to(cr, px + 6, py - 6);
				cairo_text_path(cr, id);
				cairo_set_source_rgb(cr, 0, 0, 0);
				cairo_set_line_width(cr, 2.5);
				cairo_stroke_preserve(cr);
				cairo_set_source_rgb(cr, 1, 1, 1);
				cairo_fill(cr);
			}
		}
	}
	/* correspondences made without a line (a loaded file, automatic ones) */
	for (uint32_t c = 0; c < st->ncorr; c++) {
		int on_line = 0;
		for (uint32_t l = 0; l < st->nlines && !on_line; l++)
			for (uint32_t i = 0; i < st->lines[l].n && !on_line; i++)
				on_line = st->lines[l].pts[i].corr == st->corr[c].id;
		if (on_line)
			continue;
		double px, py;
		char id[16];
		texview_to_widget(g, st->corr[c].x, st->corr[c].y, &px, &py);
		cairo_rectangle(cr, px - 3, py - 3, 6, 6);
		cairo_set_source_rgb(cr, 1.0, 0.2, 0.15);
		cairo_fill(cr);
		snprintf(id, sizeof(id), "%u", st->corr[c].id);
		cairo_move_to(cr, px + 5, py - 5);
		cairo_set_source_rgb(cr, 1, 1, 1);
		cairo_show_text(cr, id);
	}
	suggest_draw(g, cr);
	g->tv.frames++;
	latency_part(g, LATENCY_DRAW_TEXTURE, (double)(g_get_monotonic_time() - t_start) / 1000);
	latency_view_drawn(g, 0);
	if (!g->ready_sent && g->mv.frames) {
		g->ready_sent = 1;
		gui_test_event(g, "ready");
	}
	gui_test_event(g, "frame texture %u", g->tv.frames);
}

static void texview_select(struct gui *g, int line, int index)
{
	g->tv.sel_line = line;
	g->tv.sel_index = index;
	gtk_widget_queue_draw(g->tv.area);
}

/* Moves the dragged point to (drag_tx, drag_ty), replacing the drag's
 * previous step so that the whole drag is one undo step. */
static int texview_live_move(struct gui *g, struct errbuf *eb)
{
	int rc;

	if (g->tv.live_moved)
		session_undo(g->s, NULL);
	rc = session_line_move_point(g->s, (uint32_t)g->tv.drag_line, (uint32_t)g->tv.drag_index,
				     g->tv.drag_tx, g->tv.drag_ty, eb);
	g->tv.live_moved = !rc;
	return rc;
}

static void on_drag_begin(GtkGestureDrag *gd, double x, double y, gpointer data)
{
	struct gui *g = data;
	int line, index;

	gtk_widget_grab_focus(g->tv.area);
	g->tv.drag_button = (int)gtk_gesture_single_get_current_button(GTK_GESTURE_SINGLE(gd));
	g->tv.drag_x0 = x;
	g->tv.drag_y0 = y;
	g->tv.drag_ox = g->tv.ox;
	g->tv.drag_oy = g->tv.oy;
	g->tv.dragging = 0;
	g->tv.drag_line = -1;
	g->tv.live_moved = 0;
	g->suggest.drag = g->tv.drag_button == GDK_BUTTON_PRIMARY ? suggest_hit(g, x, y) : -1;
	if (g->suggest.drag < 0 && g->suggest.sel >= 0) {
		g->suggest.sel = -1;	/* a press elsewhere drops the selection */
		gtk_widget_queue_draw(g->tv.area);
	}
	if (g->suggest.drag >= 0) {
		g->suggest.drag_x0 = g->suggest.pt[g->suggest.drag].x;
		g->suggest.drag_y0 = g->suggest.pt[g->suggest.drag].y;
	} else if (g->tv.drag_button == GDK_BUTTON_PRIMARY && texview_hit(g, x, y, &line, &index)) {
		g->tv.drag_line = line;
		g->tv.drag_index = index;
		g->tv.drag_tx = g->tv.drag_px0 = g->s->st.lines[line].pts[index].x;
		g->tv.drag_ty = g->tv.drag_py0 = g->s->st.lines[line].pts[index].y;
	}
}

static void on_drag_update(GtkGestureDrag *gd, double dx, double dy, gpointer data)
{
	struct gui *g = data;

	(void)gd;
	if (!g->tv.dragging && hypot(dx, dy) < GUI_DRAG_PX)
		return;
	g->tv.dragging = 1;
	if (g->tv.drag_button == GDK_BUTTON_SECONDARY)
		return;
	if (g->suggest.drag >= 0) {	/* editing a suggestion: not the session's yet */
		suggest_move(g, g->suggest.drag, g->suggest.drag_x0 + dx / g->tv.zoom,
			     g->suggest.drag_y0 + dy / g->tv.zoom);
		return;
	}
	if (g->tv.drag_line >= 0) {
		latency_edit(g, LATENCY_LIVE);
		/* the method's feedback: the mapping follows the point while it
		 * moves; the drag stays one undo step (each step replaces the last) */
		struct errbuf eb = { "" };
		g->tv.drag_tx = g->tv.drag_px0 + dx / g->tv.zoom;
		g->tv.drag_ty = g->tv.drag_py0 + dy / g->tv.zoom;
		texview_live_move(g, &eb);
		gui_live(g);
	} else {
		g->tv.ox = g->tv.drag_ox - dx / g->tv.zoom;
		g->tv.oy = g->tv.drag_oy - dy / g->tv.zoom;
		g->tv.fitted = 0;
	}
	gtk_widget_queue_draw(g->tv.area);
}

/* A press that did not move is a click (GTK also runs the drag gesture for
 * plain clicks): left adds a point, right ends the line. */
static void on_drag_end(GtkGestureDrag *gd, double dx, double dy, gpointer data)
{
	struct gui *g = data;
	struct errbuf eb = { "" };
	double tx, ty;
	int rc;

	(void)gd;
	if (g->suggest.drag >= 0) {
		int i = g->suggest.drag;
		g->suggest.drag = -1;
		g->tv.dragging = 0;
		if (hypot(dx, dy) >= GUI_DRAG_PX) {
			suggest_move(g, i, g->suggest.drag_x0 + dx / g->tv.zoom,
				     g->suggest.drag_y0 + dy / g->tv.zoom);
			gui_test_event(g, "suggest moved %d %.3f %.3f", g->suggest.pt[i].landmark,
				       g->suggest.pt[i].x, g->suggest.pt[i].y);
		}
		suggest_select(g, i);
		return;
	}
	if (g->tv.dragging || hypot(dx, dy) >= GUI_DRAG_PX) {
		if (g->tv.drag_button == GDK_BUTTON_PRIMARY && g->tv.drag_line >= 0) {
			int line = g->tv.drag_line, index = g->tv.drag_index;
			latency_edit(g, LATENCY_COMMIT);
			g->tv.drag_tx = g->tv.drag_px0 + dx / g->tv.zoom;
			g->tv.drag_ty = g->tv.drag_py0 + dy / g->tv.zoom;
			rc = texview_live_move(g, &eb);
			g->tv.dragging = 0;
			g->tv.drag_line = -1;
			g->tv.live_moved = 0;
			texview_select(g, line, index);
			gui_did(g, rc, &eb, "move point", "move point");
		} else if (g->tv.drag_line < 0) {
			gui_test_event(g, "view pan %.3f %.3f", g->tv.ox, g->tv.oy);
		}
		g->tv.dragging = 0;
		g->tv.drag_line = -1;
		gtk_widget_queue_draw(g->tv.area);
		return;
	}
	g->tv.dragging = 0;
	texview_from_widget(g, g->tv.drag_x0, g->tv.drag_y0, &tx, &ty);
	if (g->tv.drag_button == GDK_BUTTON_PRIMARY && g->tv.drag_line >= 0) {
		texview_select(g, g->tv.drag_line, g->tv.drag_index);
		g->tv.drag_line = -1;
		gui_test_event(g, "select %d %d", g->tv.sel_line, g->tv.sel_index);
		return;
	}
	g->tv.drag_line = -1;
	if (!g->s->texture.pixels)
		return;
	if (g->tv.drag_button == GDK_BUTTON_PRIMARY) {
		uint32_t line = 0, index = 0;
		rc = session_line_add_point(g->s, tx, ty, &line, &index, &eb);
		if (!rc)
			texview_select(g, (int)line, (int)index);
		gui_did(g, rc, &eb, "add point", "add point");
	} else if (g->tv.drag_button == GDK_BUTTON_SECONDARY) {
		rc = session_line_finish(g->s, tx, ty, &eb);
		if (!rc && g->s->st.nlines) {
			const struct session_line *l = &g->s->st.lines[g->s->st.nlines - 1];
			texview_select(g, (int)g->s->st.nlines - 1, (int)l->n - 1);
		}
		gui_did(g, rc, &eb, "end line", "end line");
	}
}

static gboolean on_scroll(GtkEventControllerScroll *sc, double dx, double dy, gpointer data)
{
	struct gui *g = data;
	double wx, wy;

	(void)sc;
	(void)dx;
	texview_anchor(g, &wx, &wy);
	texview_zoom_at(g, pow(GUI_ZOOM_STEP, -dy), wx, wy);
	return TRUE;
}

static void on_motion(GtkEventControllerMotion *m, double x, double y, gpointer data)
{
	struct gui *g = data;
	double tx, ty;
	char s[96];

	(void)m;
	g->tv.mx = x;
	g->tv.my = y;
	texview_from_widget(g, x, y, &tx, &ty);
	snprintf(s, sizeof(s), "texture %.1f, %.1f px   zoom %.0f %%", tx, ty, g->tv.zoom * 100);
	gtk_label_set_text(GTK_LABEL(g->status), s);
}

static void on_leave(GtkEventControllerMotion *m, gpointer data)
{
	struct gui *g = data;

	(void)m;
	g->tv.mx = g->tv.my = -1;
}

void texview_delete_selected(struct gui *g)
{
	struct errbuf eb = { "" };
	int line = g->tv.sel_line, index = g->tv.sel_index, rc;

	if (line < 0 || (uint32_t)line >= g->s->st.nlines ||
	    (uint32_t)index >= g->s->st.lines[line].n) {
		gtk_label_set_text(GTK_LABEL(g->status), "no point selected");
		return;
	}
	rc = session_line_delete_point(g->s, (uint32_t)line, (uint32_t)index, &eb);
	if (!rc)
		g->tv.sel_line = -1;
	gui_did(g, rc, &eb, "delete point", "delete point");
}

static gboolean on_key(GtkEventControllerKey *k, guint keyval, guint keycode,
		       GdkModifierType state, gpointer data)
{
	struct gui *g = data;
	double wx, wy, step = 40 / g->tv.zoom;

	(void)k;
	(void)keycode;
	if (state & (GDK_CONTROL_MASK | GDK_ALT_MASK))
		return FALSE;
	texview_anchor(g, &wx, &wy);
	switch (keyval) {
	case GDK_KEY_plus: case GDK_KEY_equal: case GDK_KEY_KP_Add:
		texview_zoom_at(g, GUI_ZOOM_STEP, wx, wy);
		return TRUE;
	case GDK_KEY_minus: case GDK_KEY_KP_Subtract:
		texview_zoom_at(g, 1 / GUI_ZOOM_STEP, wx, wy);
		return TRUE;
	case GDK_KEY_1: case GDK_KEY_KP_1:
		texview_zoom_set(g, 1, wx, wy);
		return TRUE;
	case GDK_KEY_0: case GDK_KEY_KP_0:
		texview_zoom_fit(g);
		gui_test_event(g, "view zoom %.6g", g->tv.zoom);
		return TRUE;
	case GDK_KEY_Left: g->tv.ox -= step; break;
	case GDK_KEY_Right: g->tv.ox += step; break;
	case GDK_KEY_Up: g->tv.oy -= step; break;
	case GDK_KEY_Down: g->tv.oy += step; break;
	case GDK_KEY_Delete: case GDK_KEY_KP_Delete: case GDK_KEY_BackSpace:
		if (g->suggest.sel >= 0)
			suggest_reject(g, g->suggest.sel);	/* the selected suggestion */
		else
			texview_delete_selected(g);
		return TRUE;
	case GDK_KEY_Return: case GDK_KEY_KP_Enter:
		if (g->suggest.sel < 0)
			return FALSE;
		suggest_accept(g, g->suggest.sel);
		return TRUE;
	default:
		return FALSE;
	}
	g->tv.fitted = 0;
	gtk_widget_queue_draw(g->tv.area);
	return TRUE;
}

static void on_resize(GtkDrawingArea *a, int w, int h, gpointer data)
{
	struct gui *g = data;

	(void)a;
	(void)w;
	(void)h;
	if (g->tv.fitted)
		texview_zoom_fit(g);
}

GtkWidget *texview_new(struct gui *g)
{
	GtkWidget *a = gtk_drawing_area_new();
	GtkGesture *drag = gtk_gesture_drag_new();
	GtkEventController *scroll =
		gtk_event_controller_scroll_new(GTK_EVENT_CONTROLLER_SCROLL_VERTICAL);
	GtkEventController *motion = gtk_event_controller_motion_new();
	GtkEventController *key = gtk_event_controller_key_new();

	g->tv.area = a;
	g->tv.zoom = 1;
	g->tv.fitted = 1;
	g->tv.mx = g->tv.my = -1;
	gtk_widget_set_hexpand(a, TRUE);
	gtk_widget_set_vexpand(a, TRUE);
	gtk_widget_set_size_request(a, 200, 200);
	gtk_widget_set_focusable(a, TRUE);
	gtk_widget_set_focus_on_click(a, TRUE);
	gtk_drawing_area_set_draw_func(GTK_DRAWING_AREA(a), texview_draw, g, NULL);
	g_signal_connect(a, "resize", G_CALLBACK(on_resize), g);

	gtk_gesture_single_set_button(GTK_GESTURE_SINGLE(drag), 0);	/* any button */
	g_signal_connect(drag, "drag-begin", G_CALLBACK(on_drag_begin), g);
	g_signal_connect(drag, "drag-update", G_CALLBACK(on_drag_update), g);
	g_signal_connect(drag, "drag-end", G_CALLBACK(on_drag_end), g);
	gtk_widget_add_controller(a, GTK_EVENT_CONTROLLER(drag));
	g_signal_connect(scroll, "scroll", G_CALLBACK(on_scroll), g);
	gtk_widget_add_controller(a, scroll);
	g_signal_connect(motion, "motion", G_CALLBACK(on_motion), g);
	g_signal_connect(motion, "enter", G_CALLBACK(on_motion), g);
	g_signal_connect(motion, "leave", G_CALLBACK(on_leave), g);
	gtk_widget_add_controller(a, motion);
	g_signal_connect(key, "key-pressed", G_CALLBACK(on_key), g);
	gtk_widget_add_controller(a, key);
	return a;
}
