/* modelview.c - the 3D view: a GtkGLArea running the project's renderer (host/render/render.c) on the current mapping; orbit, zoom, pick. */
#include <epoxy/gl.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "host/gui/gui.h"

#define MV_ORBIT_DEG_PER_PX 0.4
#define MV_FOV_MIN  3.0
#define MV_FOV_MAX  60.0
#define MV_FOV_DEFAULT 25.0

/* What the view shows: the fitted mesh with its current mapping when the
 * result is valid, else the model as loaded (untextured). */
static const struct mesh *mv_mesh(const struct gui *g, int *textured)
{
	const struct session *s = g->s;

	if (s->result.valid && s->result.mesh.nverts == s->model.nverts) {
		*textured = s->texture.pixels != NULL;
		return &s->result.mesh;
	}
	*textured = 0;
	return &s->model;
}

void modelview_scene_changed(struct gui *g)
{
	g->mv.scene_dirty = 1;
	if (g->mv.area)
		gtk_gl_area_queue_render(GTK_GL_AREA(g->mv.area));
}

void modelview_reset(struct gui *g, double azimuth_deg)
{
	g->mv.view.azimuth_deg = azimuth_deg;
	g->mv.view.elevation_deg = 0;
	g->mv.view.fov_deg = MV_FOV_DEFAULT;
	g->mv.scene_dirty = 1;
	if (g->mv.area)
		gtk_gl_area_queue_render(GTK_GL_AREA(g->mv.area));
}

/* The colour ramp of the residual field: blue (0 px), cyan, green, yellow,
 * red (GUI_RESIDUAL_FULL_PX and more), 256 texels wide. */
static int mv_ramp(struct gui *g)
{
	static const float stops[5][3] = { { 0.1f, 0.2f, 0.9f }, { 0.0f, 0.8f, 0.9f },
					   { 0.1f, 0.85f, 0.2f }, { 0.95f, 0.9f, 0.1f },
					   { 0.9f, 0.1f, 0.1f } };
	struct image *im = &g->mv.ramp;

	if (im->pixels)
		return 0;
	if (image_alloc(im, 256, 2, 3))
		return -ENOMEM;
	for (int x = 0; x < 256; x++) {
		double t = x / 255.0 * 4;
		int k = t >= 4 ? 3 : (int)t;
		double f = t - k;
		for (int c = 0; c < 3; c++) {
			uint8_t v = (uint8_t)lround(255 * ((1 - f) * stops[k][c] + f * stops[k + 1][c]));
			im->pixels[3 * x + c] = im->pixels[3 * (256 + x) + c] = v;
		}
	}
	return 0;
}

/* m with each vertex's texture coordinate on the ramp at its residual. */
static int mv_residual_mesh(struct gui *g, const struct mesh *m, struct mesh *out,
			    struct errbuf *eb)
{
	double *field = malloc((size_t)m->nverts * sizeof(double));
	float *uv = malloc((size_t)m->nverts * 2 * sizeof(float));
	int rc;

	if (!field || !uv || mv_ramp(g)) {
		free(field);
		free(uv);
		return errbuf_set(eb, -ENOMEM, "out of memory");
	}
	rc = session_residual_field(g->s, field, eb);
	if (rc) {
		free(field);
		free(uv);
		return rc;
	}
	g->mv.field_max_px = g->mv.field_marks_max_px = 0;
	for (uint32_t v = 0; v < m->nverts; v++) {
		double t = fmin(field[v] / GUI_RESIDUAL_FULL_PX, 1);
		g->mv.field_max_px = fmax(g->mv.field_max_px, field[v]);
		uv[2 * v] = (float)((0.5 + 255 * t) / 256);
		uv[2 * v + 1] = 0.5f;
	}
	for (uint32_t i = 0; i < g->s->st.ncorr; i++)
		if (g->s->st.corr[i].vertex < m->nverts)
			g->mv.field_marks_max_px = fmax(g->mv.field_marks_max_px,
							field[g->s->st.corr[i].vertex]);
	free(field);
	*out = *m;
	out->uv = uv;
	out->corner_uv = NULL;
	return 0;
}

/* Feature points: every correspondence's vertex and the pending picks. */
static int mv_upload(struct gui *g, struct errbuf *eb)
{
	const struct session *s = g->s;
	int textured;
	const struct mesh *m = mv_mesh(g, &textured);
	struct mesh coloured = { 0 };
	int ramp = 0;
	uint32_t n = s->st.ncorr + s->st.npending, k = 0;
	float *pts = n ? malloc((size_t)n * 3 * sizeof(float)) : NULL;
	struct render_scene sc = { 0 };
	int rc;

	if (n && !pts)
		return errbuf_set(eb, -ENOMEM, "out of memory");
	for (uint32_t i = 0; i < s->st.ncorr; i++)
		if (s->st.corr[i].vertex < m->nverts)
			memcpy(&pts[3 * k++], &m->pos[3 * s->st.corr[i].vertex], 3 * sizeof(float));
	for (uint32_t i = 0; i < s->st.npending; i++)
		if (s->st.pending[i] < m->nverts)
			memcpy(&pts[3 * k++], &m->pos[3 * s->st.pending[i]], 3 * sizeof(float));
	sc.mesh = m;
	sc.texture = textured ? &s->texture : NULL;
	sc.points = pts;
	sc.npoints = k;
	sc.texture_unchanged = textured && g->mv.tex_uploaded == g->mv.tex_gen + 1;
	if (g->mv.residual_colours && s->result.valid && m == &s->result.mesh &&
	    !mv_residual_mesh(g, m, &coloured, eb)) {
		ramp = 1;
		sc.mesh = &coloured;
		sc.texture = &g->mv.ramp;
		sc.texture_unchanged = g->mv.ramp_on_gpu;
	}
	rc = render_gl_set_scene(g->mv.gl, &sc, eb);
	if (ramp) {
		g->mv.ramp_on_gpu = rc == 0;
		g->mv.tex_uploaded = 0;
		free(coloured.uv);
	} else {
		g->mv.ramp_on_gpu = 0;
		g->mv.tex_uploaded = rc == 0 && textured ? g->mv.tex_gen + 1 : 0;
	}
	free(pts);
	return rc;
}

static void mv_realize(GtkGLArea *area, gpointer data)
{
	struct gui *g = data;
	struct errbuf eb = { "" };
	GdkGLContext *ctx;
	const char *rs;

	gtk_gl_area_make_current(area);
	if (gtk_gl_area_get_error(area)) {
		gui_banner(g, 1, "3D view: %s", gtk_gl_area_get_error(area)->message);
		return;
	}
	ctx = gtk_gl_area_get_context(area);
	g->mv.gl = render_gl_new(gdk_gl_context_get_use_es(ctx), &eb);
	if (!g->mv.gl) {
		gui_banner(g, 1, "3D view: %s", eb.msg);
		return;
	}
	rs = (const char *)glGetString(GL_RENDERER);
	snprintf(g->mv.gl_renderer, sizeof(g->mv.gl_renderer), "%s", rs ? rs : "?");
	g->mv.scene_dirty = 1;
}

static void mv_unrealize(GtkGLArea *area, gpointer data)
{
	struct gui *g = data;

	gtk_gl_area_make_current(area);
	render_gl_free(g->mv.gl);
	g->mv.gl = NULL;
}

static int mv_size(struct gui *g, int *w, int *h)
{
	int sc = gtk_widget_get_scale_factor(g->mv.area);

	*w = gtk_widget_get_width(g->mv.area) * sc;
	*h = gtk_widget_get_height(g->mv.area) * sc;
	return sc;
}

static gboolean mv_render(GtkGLArea *area, GdkGLContext *ctx, gpointer data)
{
	struct gui *g = data;
	struct errbuf eb = { "" };
	int w, h;

	(void)ctx;
	(void)area;
	if (!g->mv.gl)
		return FALSE;
	if (g->mv.scene_dirty && g->s->model.nverts) {
		gint64 t0 = g_get_monotonic_time();
		if (mv_upload(g, &eb))
			gui_banner(g, 1, "3D view: %s", eb.msg);
		g->mv.scene_dirty = 0;
		latency_part(g, LATENCY_UPLOAD, (double)(g_get_monotonic_time() - t0) / 1000);
	}
	mv_size(g, &w, &h);
	{
		gint64 t0 = g_get_monotonic_time();
		render_gl_draw(g->mv.gl, &g->mv.view, w, h);
		latency_part(g, LATENCY_DRAW_MODEL, (double)(g_get_monotonic_time() - t0) / 1000);
	}
	g->mv.frames++;
	latency_view_drawn(g, 1);
	if (!g->ready_sent && g->tv.frames) {
		g->ready_sent = 1;
		gui_test_event(g, "ready");
	}
	gui_test_event(g, "frame model %u", g->mv.frames);
	return TRUE;
}

int modelview_vertex_to_widget(struct gui *g, uint32_t v, double *wx, double *wy)
{
	struct render_camera cam;
	int textured, w, h, sc;
	const struct mesh *m = mv_mesh(g, &textured);

	if (!g->mv.gl || v >= m->nverts)
		return -EINVAL;
	sc = mv_size(g, &w, &h);
	if (render_gl_camera(g->mv.gl, &g->mv.view, w, h, &cam))
		return -EINVAL;
	if (render_camera_project(&cam, &m->pos[3 * v], w, h, wx, wy))
		return -ERANGE;
	*wx /= sc;
	*wy /= sc;
	return 0;
}

static void mv_pick(struct gui *g, double x, double y)
{
	struct render_camera cam;
	struct errbuf eb = { "" };
	double o[3], d[3];
	uint32_t v;
	int w, h, sc;

	if (!g->mv.gl)
		return;
	sc = mv_size(g, &w, &h);
	if (render_gl_camera(g->mv.gl, &g->mv.view, w, h, &cam))
		return;
	render_camera_ray(&cam, x * sc, y * sc, w, h, o, d);
	if (session_pick_ray(g->s, o, d, &v, NULL)) {
		gtk_label_set_text(GTK_LABEL(g->status), "no vertex under the pointer");
		gui_test_event(g, "pick none");
		return;
	}
	gui_did(g, session_pick_vertex(g->s, v, &eb), &eb, "pick vertex", "pick vertex");
}

static void mv_drag_begin(GtkGestureDrag *gd, double x, double y, gpointer data)
{
	struct gui *g = data;

	(void)gd;
	(void)x;
	(void)y;
	g->mv.drag_az = g->mv.view.azimuth_deg;
	g->mv.drag_el = g->mv.view.elevation_deg;
	g->mv.dragging = 0;
}

static void mv_drag_update(GtkGestureDrag *gd, double dx, double dy, gpointer data)
{
	struct gui *g = data;

	(void)gd;
	if (!g->mv.dragging && hypot(dx, dy) < GUI_DRAG_PX)
		return;
	g->mv.dragging = 1;
	g->mv.view.azimuth_deg = fmod(g->mv.drag_az - dx * MV_ORBIT_DEG_PER_PX, 360);
	g->mv.view.elevation_deg = fmin(fmax(g->mv.drag_el + dy * MV_ORBIT_DEG_PER_PX, -85), 85);
	gtk_gl_area_queue_render(GTK_GL_AREA(g->mv.area));
}

/* A drag that did not move is a click: pick. */
static void mv_drag_end(GtkGestureDrag *gd, double dx, double dy, gpointer data)
{
	struct gui *g = data;
	double x0, y0;

	if (g->mv.dragging || hypot(dx, dy) >= GUI_DRAG_PX) {
		g->mv.dragging = 0;
		gui_test_event(g, "view orbit %.3f %.3f", g->mv.view.azimuth_deg,
			       g->mv.view.elevation_deg);
		return;
	}
	gtk_gesture_drag_get_start_point(gd, &x0, &y0);
	mv_pick(g, x0, y0);
}

static gboolean mv_scroll(GtkEventControllerScroll *sc, double dx, double dy, gpointer data)
{
	struct gui *g = data;

	(void)sc;
	(void)dx;
	g->mv.view.fov_deg = fmin(fmax(g->mv.view.fov_deg * pow(1.1, dy), MV_FOV_MIN), MV_FOV_MAX);
	gtk_gl_area_queue_render(GTK_GL_AREA(g->mv.area));
	gui_test_event(g, "view fov %.4g", g->mv.view.fov_deg);
	return TRUE;
}

GtkWidget *modelview_new(struct gui *g)
{
	GtkWidget *a = gtk_gl_area_new();
	GtkGesture *drag = gtk_gesture_drag_new();
	GtkEventController *scroll =
		gtk_event_controller_scroll_new(GTK_EVENT_CONTROLLER_SCROLL_VERTICAL);

	g->mv.area = a;
	g->mv.view.background[0] = 0.12f;
	g->mv.view.background[1] = 0.13f;
	g->mv.view.background[2] = 0.15f;
	modelview_reset(g, RENDER_AZ_FRONT);
	gtk_gl_area_set_has_depth_buffer(GTK_GL_AREA(a), TRUE);
	gtk_gl_area_set_required_version(GTK_GL_AREA(a), 3, 3);
	gtk_widget_set_hexpand(a, TRUE);
	gtk_widget_set_vexpand(a, TRUE);
	gtk_widget_set_size_request(a, 200, 200);
	g_signal_connect(a, "realize", G_CALLBACK(mv_realize), g);
	g_signal_connect(a, "unrealize", G_CALLBACK(mv_unrealize), g);
	g_signal_connect(a, "render", G_CALLBACK(mv_render), g);

	gtk_gesture_single_set_button(GTK_GESTURE_SINGLE(drag), GDK_BUTTON_PRIMARY);
	g_signal_connect(drag, "drag-begin", G_CALLBACK(mv_drag_begin), g);
	g_signal_connect(drag, "drag-update", G_CALLBACK(mv_drag_update), g);
	g_signal_connect(drag, "drag-end", G_CALLBACK(mv_drag_end), g);
	gtk_widget_add_controller(a, GTK_EVENT_CONTROLLER(drag));
	g_signal_connect(scroll, "scroll", G_CALLBACK(mv_scroll), g);
	gtk_widget_add_controller(a, scroll);
	return a;
}
