/* params.c - the side panel's sliders bound to the session's parameter overrides: the model's scale (width, height, depth) and every template parameter of the loaded model.
 *
 * A slider dragged with the pointer re-maps at every step the way a dragged
 * point does (each step replaces the last in the session, gui_live), and
 * its release is one undo step; a key or wheel step is one session change
 * at once. Reset sliders removes every override in one step.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include <cjson/cJSON.h>

#include "host/fit/deform.h"
#include "host/fit/template.h"
#include "host/gui/gui.h"

static const char *slider_label(const struct gui_slider *sl)
{
	return strcmp(sl->target, SESSION_SCALE_TARGET) ? "template parameter" : "model scale";
}

/* The change line's label: the session's undo label for the operation. */
static const char *slider_change(const struct gui_slider *sl)
{
	return strcmp(sl->target, SESSION_SCALE_TARGET) ? "set template parameter"
							 : "set model scale";
}

/* The override, or the rest value when none is set. */
static double slider_state(const struct gui *g, const struct gui_slider *sl, int *set)
{
	const struct session_state *st = &g->s->st;

	for (uint32_t i = 0; i < st->ntparams; i++)
		if (!strcmp(st->tparams[i].curve, sl->target) && !strcmp(st->tparams[i].name, sl->name)) {
			if (set)
				*set = 1;
			return st->tparams[i].value;
		}
	if (set)
		*set = 0;
	return sl->rest;
}

/* One step of the slider into the session, replacing the drag's last. */
static int slider_set(struct gui *g, struct gui_slider *sl, double v, struct errbuf *eb)
{
	int rc;

	if (sl->live)
		session_undo(g->s, NULL);
	rc = session_set_tparam(g->s, sl->target, sl->name, v, eb);
	sl->live = !rc;
	return rc;
}

static void on_slider_changed(GtkRange *r, gpointer data)
{
	struct gui_slider *sl = data;
	struct gui *g = sl->g;
	struct errbuf eb = { "" };
	double v = gtk_range_get_value(r);
	char what[96];
	int rc;

	/* a range being disposed (the window closing, the sliders rebuilt)
	 * lets go of its adjustment: not the user's doing */
	if (g->params.updating || gtk_widget_in_destruction(GTK_WIDGET(r)))
		return;
	if (g->params.pressed == (int)(sl - g->params.sl)) {
		latency_edit(g, LATENCY_LIVE);
		if (slider_set(g, sl, v, &eb))
			gui_banner(g, 1, "%s %s.%s: %s", slider_label(sl), sl->target, sl->name, eb.msg);
		gui_live(g);
		return;
	}
	/* a key or wheel step: one change at once */
	latency_edit(g, LATENCY_COMMIT);
	rc = slider_set(g, sl, v, &eb);
	sl->live = 0;
	snprintf(what, sizeof(what), "%s %s.%s", slider_label(sl), sl->target, sl->name);
	if (rc)
		params_update(g);
	gui_did(g, rc, &eb, what, slider_change(sl));
}

/* After the release has gone through the range's own handlers. */
static gboolean slider_release_idle(gpointer data)
{
	struct gui_slider *sl = data;
	struct gui *g = sl->g;

	if (g->params.pressed != (int)(sl - g->params.sl))
		return G_SOURCE_REMOVE;
	g->params.pressed = -1;
	if (!sl->live)
		return G_SOURCE_REMOVE;	/* pressed without moving it */
	latency_edit(g, LATENCY_COMMIT);
	sl->live = 0;
	gui_did(g, 0, NULL, slider_label(sl), slider_change(sl));
	return G_SOURCE_REMOVE;
}

/* The pointer button on a slider: capture phase, before the range's own
 * gestures (which claim the press); nothing is consumed. */
static gboolean on_slider_event(GtkEventControllerLegacy *c, GdkEvent *ev, gpointer data)
{
	struct gui_slider *sl = data;
	struct gui *g = sl->g;
	GdkEventType t = gdk_event_get_event_type(ev);

	(void)c;
	if (t == GDK_BUTTON_PRESS && g->params.pressed < 0) {
		g->params.pressed = (int)(sl - g->params.sl);
		sl->live = 0;
	} else if (t == GDK_BUTTON_RELEASE && g->params.pressed == (int)(sl - g->params.sl)) {
		g_idle_add(slider_release_idle, sl);
	}
	return FALSE;
}

static struct gui_slider *slider_add(struct gui *g, GtkWidget *grid, int row, const char *label,
				     const char *target, const char *name, double rest,
				     double lo, double hi, const char *prefix)
{
	struct gui_params *p = &g->params;
	struct gui_slider *sl;
	GtkWidget *l;
	GtkEventController *ec;

	if (p->n == GUI_SLIDERS_MAX)
		return NULL;
	sl = &p->sl[p->n++];
	memset(sl, 0, sizeof(*sl));
	sl->g = g;
	snprintf(sl->target, sizeof(sl->target), "%s", target);
	snprintf(sl->name, sizeof(sl->name), "%s", name);
	snprintf(sl->test_name, sizeof(sl->test_name), "%s%s%s%s", prefix,
		 strcmp(target, SESSION_SCALE_TARGET) ? target : "",
		 strcmp(target, SESSION_SCALE_TARGET) ? "." : "", name);
	sl->rest = rest;
	sl->lo = lo;
	sl->hi = hi;
	sl->scale = gtk_scale_new_with_range(GTK_ORIENTATION_HORIZONTAL, lo, hi, (hi - lo) / 100);
	gtk_scale_set_digits(GTK_SCALE(sl->scale), 3);
	gtk_scale_set_draw_value(GTK_SCALE(sl->scale), TRUE);
	gtk_scale_set_value_pos(GTK_SCALE(sl->scale), GTK_POS_RIGHT);
	gtk_widget_set_hexpand(sl->scale, TRUE);
	gtk_range_set_value(GTK_RANGE(sl->scale), rest);
	{
		char tip[160];
		snprintf(tip, sizeof(tip), "%s.%s in [%g, %g]; rest %.3f", target, name, lo, hi, rest);
		gtk_widget_set_tooltip_text(sl->scale, tip);
	}
	g_signal_connect(sl->scale, "value-changed", G_CALLBACK(on_slider_changed), sl);
	ec = gtk_event_controller_legacy_new();
	gtk_event_controller_set_propagation_phase(ec, GTK_PHASE_CAPTURE);
	g_signal_connect(ec, "event", G_CALLBACK(on_slider_event), sl);
	gtk_widget_add_controller(sl->scale, ec);
	l = gtk_label_new(label);
	gtk_label_set_xalign(GTK_LABEL(l), 0);
	gtk_grid_attach(GTK_GRID(grid), l, 0, row, 1, 1);
	gtk_grid_attach(GTK_GRID(grid), sl->scale, 1, row, 1, 1);
	return sl;
}

/* Removes every override: one session call, one undo step. */
static void on_reset(GtkButton *b, gpointer data)
{
	struct gui *g = data;
	struct errbuf eb = { "" };

	(void)b;
	gui_did(g, session_reset_tparams(g->s, &eb), &eb, "reset sliders", "reset parameters");
}

GtkWidget *params_new(struct gui *g)
{
	struct gui_params *p = &g->params;
	GtkWidget *grid, *exp;

	p->pressed = -1;
	p->box = gtk_box_new(GTK_ORIENTATION_VERTICAL, 2);
	grid = gtk_grid_new();
	gtk_grid_set_column_spacing(GTK_GRID(grid), 6);
	for (int k = 0; k < SESSION_SCALE_AXES; k++)
		slider_add(g, grid, k, session_scale_name(k), SESSION_SCALE_TARGET,
			   session_scale_name(k), 1, SESSION_SCALE_MIN, SESSION_SCALE_MAX, "scale-");
	p->nscale = p->n;
	gtk_box_append(GTK_BOX(p->box), grid);
	exp = gtk_expander_new("Template parameters");
	gtk_expander_set_expanded(GTK_EXPANDER(exp), TRUE);
	p->tbox = gtk_box_new(GTK_ORIENTATION_VERTICAL, 0);
	gtk_expander_set_child(GTK_EXPANDER(exp), p->tbox);
	gtk_box_append(GTK_BOX(p->box), exp);
	p->reset = gtk_button_new_with_label("Reset sliders");
	gtk_widget_set_tooltip_text(p->reset, "remove the overrides: the fit chooses again");
	g_signal_connect(p->reset, "clicked", G_CALLBACK(on_reset), g);
	gtk_box_append(GTK_BOX(p->box), p->reset);
	return p->box;
}

/* One grid of sliders per template of the model: the organ's half-width
 * factor, each curve's w_rel and h_rel, shown at their rest values (the
 * templates fitted to the model as loaded) until overridden. */
void params_model_changed(struct gui *g)
{
	static const enum template_organ organs[] = { TEMPLATE_MOUTH, TEMPLATE_EYE_RIGHT,
						      TEMPLATE_EYE_LEFT };
	struct gui_params *p = &g->params;
	const struct session *s = g->s;
	GtkWidget *child;
	int row = 0;

	if (!p->tbox)
		return;
	for (int i = p->nscale; i < p->n; i++)
		g_signal_handlers_disconnect_by_data(p->sl[i].scale, &p->sl[i]);
	while ((child = gtk_widget_get_first_child(p->tbox)))
		gtk_box_remove(GTK_BOX(p->tbox), child);
	p->n = p->nscale;
	p->pressed = -1;
	for (size_t i = 0; s->has_annot && i < sizeof(organs) / sizeof(organs[0]); i++) {
		struct template_organ_params tp;
		struct errbuf eb = { "" };
		const char *on = template_organ_name(organs[i]);
		GtkWidget *grid;

		template_init(&tp, organs[i], organs[i] == TEMPLATE_MOUTH && s->annot.mouth_closed);
		if (template_fit_organ(&tp, &s->model, &s->annot, &eb) ||
		    template_param_check(on, "l_scale", 1, &s->annot, &eb))
			continue;	/* the model has no such template */
		grid = gtk_grid_new();
		gtk_grid_set_column_spacing(GTK_GRID(grid), 6);
		gtk_box_append(GTK_BOX(p->tbox), gtk_label_new(on));
		row = 0;
		slider_add(g, grid, row++, "L ×", on, "l_scale", 1, DEFORM_BOUND_LMIN,
			   DEFORM_BOUND_LMAX, "param-");
		for (uint32_t j = 0; j < tp.ncurves; j++) {
			const char *cn = annot_curve_name(tp.curves[j].id);
			const char *shortn = strncmp(cn, on, strlen(on)) ? cn : cn + strlen(on) + 1;
			char l[48];
			snprintf(l, sizeof(l), "%s w", shortn);
			slider_add(g, grid, row++, l, cn, "w_rel", tp.curves[j].w_rel,
				   -TEMPLATE_REL_MAX, TEMPLATE_REL_MAX, "param-");
			snprintf(l, sizeof(l), "%s h", shortn);
			slider_add(g, grid, row++, l, cn, "h_rel", tp.curves[j].h_rel,
				   -TEMPLATE_REL_MAX, TEMPLATE_REL_MAX, "param-");
		}
		gtk_box_append(GTK_BOX(p->tbox), grid);
	}
	params_update(g);
}

void params_update(struct gui *g)
{
	struct gui_params *p = &g->params;
	int any = 0;

	p->updating = 1;
	for (int i = 0; i < p->n; i++) {
		int set;
		double v = slider_state(g, &p->sl[i], &set);
		any |= set;
		if (i != p->pressed)
			gtk_range_set_value(GTK_RANGE(p->sl[i].scale), v);
	}
	p->updating = 0;
	if (p->reset)
		gtk_widget_set_sensitive(p->reset, any);
}

GtkWidget *params_widget(struct gui *g, const char *name)
{
	if (!strcmp(name, "params-reset"))
		return g->params.reset;
	for (int i = 0; i < g->params.n; i++)
		if (!strcmp(name, g->params.sl[i].test_name))
			return g->params.sl[i].scale;
	return NULL;
}

void params_dump(struct gui *g, cJSON *o)
{
	cJSON *a = cJSON_AddArrayToObject(o, "params");

	for (int i = 0; i < g->params.n; i++) {
		const struct gui_slider *sl = &g->params.sl[i];
		cJSON *x = cJSON_CreateObject();
		int set;
		slider_state(g, sl, &set);
		cJSON_AddStringToObject(x, "name", sl->test_name);
		cJSON_AddNumberToObject(x, "value", gtk_range_get_value(GTK_RANGE(sl->scale)));
		cJSON_AddBoolToObject(x, "override", set);
		cJSON_AddNumberToObject(x, "rest", sl->rest);
		cJSON_AddNumberToObject(x, "min", sl->lo);
		cJSON_AddNumberToObject(x, "max", sl->hi);
		cJSON_AddItemToArray(a, x);
	}
}
