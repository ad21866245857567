/* panel.c - the side panel: association mode, fit stages and the fit, undo/redo, model scale and template sliders (params.c), the per-organ residuals in px and mm. */
#include <stdio.h>
#include <string.h>

#include "host/gui/gui.h"
#include "host/session/undo.h"

static void on_assoc(GtkCheckButton *b, gpointer data)
{
	struct gui *g = data;
	struct errbuf eb = { "" };
	enum session_assoc m = GTK_WIDGET(b) == g->panel.assoc_sides ? SESSION_ASSOC_SIDES
								     : SESSION_ASSOC_PAIRWISE;

	if (g->panel.updating || !gtk_check_button_get_active(b) || g->s->st.assoc == m)
		return;
	gui_did(g, session_set_assoc_mode(g->s, m, &eb), &eb, "association mode",
		"association mode");
}

static void on_associate(GtkButton *b, gpointer data)
{
	struct gui *g = data;
	struct errbuf eb = { "" };

	(void)b;
	gui_did(g, session_associate(g->s, &eb), &eb, "associate", "associate");
}

static void on_stage(GtkCheckButton *b, gpointer data)
{
	struct gui *g = data;
	struct errbuf eb = { "" };
	uint32_t mask = 0;
	int rc;

	(void)b;
	if (g->panel.updating)
		return;
	for (int k = 0; k < SESSION_STAGES; k++)
		if (gtk_check_button_get_active(GTK_CHECK_BUTTON(g->panel.stage[k])))
			mask |= 1u << k;
	rc = session_set_stages(g->s, mask, g->s->st.stages.huber_mm, &eb);
	if (rc)
		panel_update(g);	/* the box goes back to the state */
	gui_did(g, rc, &eb, "fit stages", "fit stages");
}

static void on_fit(GtkButton *b, gpointer data)
{
	(void)b;
	gui_fit(data);
}

static void on_undo(GtkButton *b, gpointer data)
{
	(void)b;
	gui_undo(data);
}

static void on_redo(GtkButton *b, gpointer data)
{
	(void)b;
	gui_redo(data);
}

static void on_view(GtkButton *b, gpointer data)
{
	struct gui *g = data;
	const char *name = gtk_button_get_label(b);

	modelview_reset(g, !strcmp(name, "Profile") ? RENDER_AZ_PROFILE
			   : !strcmp(name, "¾") ? RENDER_AZ_THREE_QUARTER : RENDER_AZ_FRONT);
	gui_test_event(g, "view preset %s", name);
}

static void on_colour_residual(GtkCheckButton *b, gpointer data)
{
	struct gui *g = data;

	if (g->panel.updating)
		return;
	/* a view setting, not an edit of the session */
	g->mv.residual_colours = gtk_check_button_get_active(b);
	modelview_scene_changed(g);
	gui_test_event(g, "view residual-colours %d", g->mv.residual_colours);
}

static GtkWidget *panel_heading(const char *text)
{
	GtkWidget *l = gtk_label_new(NULL);
	char *m = g_markup_printf_escaped("<b>%s</b>", text);

	gtk_label_set_markup(GTK_LABEL(l), m);
	g_free(m);
	gtk_label_set_xalign(GTK_LABEL(l), 0);
	gtk_widget_set_margin_top(l, 8);
	return l;
}

static GtkWidget *panel_text(void)
{
	GtkWidget *l = gtk_label_new("");

	gtk_label_set_xalign(GTK_LABEL(l), 0);
	gtk_label_set_wrap(GTK_LABEL(l), TRUE);
	gtk_label_set_selectable(GTK_LABEL(l), TRUE);
	gtk_widget_set_focusable(l, FALSE);
	return l;
}

GtkWidget *panel_new(struct gui *g)
{
	struct gui_panel *p = &g->panel;
	GtkWidget *box = gtk_box_new(GTK_ORIENTATION_VERTICAL, 4), *row;
	static const char *const stage_help[SESSION_STAGES] = {
		"turn, move and scale the head onto the marks' rays",
		"fit the built-in head's proportions",
		"pull the marked vertices onto their rays, the mesh following smoothly",
		"fit the mouth and eye curves (Equation 2)",
	};

	p->box = box;
	gtk_widget_set_margin_start(box, 8);
	gtk_widget_set_margin_end(box, 8);
	gtk_widget_set_margin_top(box, 4);
	gtk_box_append(GTK_BOX(box), station_panel_new(g));

	gtk_box_append(GTK_BOX(box), panel_heading("Association"));
	p->assoc_pairwise = gtk_check_button_new_with_label("Pairwise (a point, then its vertex)");
	p->assoc_sides = gtk_check_button_new_with_label("All on one side, then the other");
	gtk_check_button_set_group(GTK_CHECK_BUTTON(p->assoc_sides),
				   GTK_CHECK_BUTTON(p->assoc_pairwise));
	g_signal_connect(p->assoc_pairwise, "toggled", G_CALLBACK(on_assoc), g);
	g_signal_connect(p->assoc_sides, "toggled", G_CALLBACK(on_assoc), g);
	gtk_box_append(GTK_BOX(box), p->assoc_pairwise);
	gtk_box_append(GTK_BOX(box), p->assoc_sides);
	p->associate = gtk_button_new_with_label("Associate in order");
	gtk_widget_set_tooltip_text(p->associate, "pair the picked vertices with the unpaired "
				    "texture points, both in the order they were marked");
	g_signal_connect(p->associate, "clicked", G_CALLBACK(on_associate), g);
	gtk_box_append(GTK_BOX(box), p->associate);
	p->counts = panel_text();
	gtk_box_append(GTK_BOX(box), p->counts);

	gtk_box_append(GTK_BOX(box), panel_heading("Automatic landmarks"));
	gtk_box_append(GTK_BOX(box), suggest_panel_new(g));

	gtk_box_append(GTK_BOX(box), panel_heading("Fit"));
	for (int k = 0; k < SESSION_STAGES; k++) {
		const char *name = session_stage_name((enum session_stage)k);
		p->stage[k] = gtk_check_button_new_with_label(name);
		gtk_widget_set_tooltip_text(p->stage[k], stage_help[k]);
		g_signal_connect(p->stage[k], "toggled", G_CALLBACK(on_stage), g);
		gtk_box_append(GTK_BOX(box), p->stage[k]);
	}
	p->fit = gtk_button_new_with_mnemonic("_Fit the checked stages");
	g_signal_connect(p->fit, "clicked", G_CALLBACK(on_fit), g);
	gtk_box_append(GTK_BOX(box), p->fit);

	row = gtk_box_new(GTK_ORIENTATION_HORIZONTAL, 4);
	p->undo = gtk_button_new_with_label("Undo");
	p->redo = gtk_button_new_with_label("Redo");
	g_signal_connect(p->undo, "clicked", G_CALLBACK(on_undo), g);
	g_signal_connect(p->redo, "clicked", G_CALLBACK(on_redo), g);
	gtk_box_append(GTK_BOX(row), p->undo);
	gtk_box_append(GTK_BOX(row), p->redo);
	gtk_widget_set_margin_top(row, 6);
	gtk_box_append(GTK_BOX(box), row);

	gtk_box_append(GTK_BOX(box), panel_heading("Model scale and templates"));
	gtk_box_append(GTK_BOX(box), params_new(g));

	gtk_box_append(GTK_BOX(box), panel_heading("3D view"));
	row = gtk_box_new(GTK_ORIENTATION_HORIZONTAL, 4);
	{
		static const char *const presets[] = { "Front", "¾", "Profile" };
		for (int i = 0; i < 3; i++) {
			GtkWidget *b = gtk_button_new_with_label(presets[i]);
			p->preset[i] = b;
			g_signal_connect(b, "clicked", G_CALLBACK(on_view), g);
			gtk_box_append(GTK_BOX(row), b);
		}
	}
	gtk_box_append(GTK_BOX(box), row);

	p->colour_residual = gtk_check_button_new_with_label("Colour the model by residual");
	gtk_widget_set_tooltip_text(p->colour_residual, "blue: the fitted model explains the "
				    "texture there; red: the feature patches move it 10 px or more");
	g_signal_connect(p->colour_residual, "toggled", G_CALLBACK(on_colour_residual), g);
	gtk_box_append(GTK_BOX(box), p->colour_residual);

	gtk_box_append(GTK_BOX(box), panel_heading("Residuals (px, mm)"));
	p->residuals = panel_text();
	gtk_widget_add_css_class(p->residuals, "mono");
	gtk_box_append(GTK_BOX(box), p->residuals);
	p->method = panel_text();
	gtk_box_append(GTK_BOX(box), p->method);
	return box;
}

/* The residual group of a result row's name; "overall": RESIDUAL_GROUPS. */
static int panel_group_index(const char *name)
{
	if (!strcmp(name, "overall"))
		return RESIDUAL_GROUPS;
	for (int g = 0; g < RESIDUAL_GROUPS; g++)
		if (!strcmp(name, residual_group_name((enum residual_group)g)))
			return g;
	return -1;
}

/* The panel follows the state (after every change, undo and redo). */
void panel_update(struct gui *g)
{
	struct gui_panel *p = &g->panel;
	const struct session *s = g->s;
	const struct session_result *r = &s->result;
	uint32_t mask = s->st.stages.mask ? s->st.stages.mask : SESSION_STAGES_DEFAULT;
	uint32_t unpaired = 0;
	char buf[2048];
	size_t n = 0;
	const char *u, *rd;

	if (!p->box)
		return;
	p->updating = 1;
	gtk_check_button_set_active(GTK_CHECK_BUTTON(s->st.assoc == SESSION_ASSOC_SIDES
						     ? p->assoc_sides : p->assoc_pairwise), TRUE);
	gtk_widget_set_sensitive(p->associate, s->st.assoc == SESSION_ASSOC_SIDES);
	for (int k = 0; k < SESSION_STAGES; k++)
		gtk_check_button_set_active(GTK_CHECK_BUTTON(p->stage[k]), (mask >> k) & 1);
	p->updating = 0;

	for (uint32_t l = 0; l < s->st.nlines; l++)
		for (uint32_t i = 0; i < s->st.lines[l].n; i++)
			unpaired += !s->st.lines[l].pts[i].corr;
	snprintf(buf, sizeof(buf), "%u correspondences; %u texture points and %u vertices "
		 "waiting for their other side", s->st.ncorr, unpaired, s->st.npending);
	gtk_label_set_text(GTK_LABEL(p->counts), buf);

	u = undo_peek(s->undo);
	rd = undo_peek_redo(s->undo);
	snprintf(buf, sizeof(buf), "Undo %s", u ? u : "");
	gtk_button_set_label(GTK_BUTTON(p->undo), u ? buf : "Undo");
	gtk_widget_set_sensitive(p->undo, u != NULL);
	snprintf(buf, sizeof(buf), "Redo %s", rd ? rd : "");
	gtk_button_set_label(GTK_BUTTON(p->redo), rd ? buf : "Redo");
	gtk_widget_set_sensitive(p->redo, rd != NULL);
	params_update(g);
	suggest_update(g);

	if (!r->valid || !r->nres) {
		gtk_label_set_text(GTK_LABEL(p->residuals), r->valid ? "no feature residuals"
				   : "not fitted yet");
		gtk_label_set_text(GTK_LABEL(p->method), "");
		return;
	}
	{
		struct session_organ_mm mm[RESIDUAL_GROUPS + 1];
		struct errbuf eb = { "" };
		int have_mm = !session_residuals_mm(s, mm, &eb);

		n += (size_t)snprintf(buf + n, sizeof(buf) - n, "%-9s %2s %6s %6s %6s %5s\n",
				      "organ", "n", "px bef", "px", "px max", "mm");
		for (uint32_t i = 0; i < r->nres && n < sizeof(buf); i++) {
			int gi = panel_group_index(r->res[i].name);
			char mmtxt[16] = "-";
			if (have_mm && gi >= 0 && mm[gi].n)
				snprintf(mmtxt, sizeof(mmtxt), "%.2f", mm[gi].rms_mm);
			n += (size_t)snprintf(buf + n, sizeof(buf) - n,
					      "%-9s %2u %6.2f %6.2f %6.2f %5s\n", r->res[i].name,
					      r->res[i].n, r->res[i].rms_before, r->res[i].rms_after,
					      r->res[i].max_after, mmtxt);
		}
	}
	for (int k = 0; k < SESSION_STAGES && n < sizeof(buf); k++)
		if (r->stage[k].ran)
			n += (size_t)snprintf(buf + n, sizeof(buf) - n, "%s: %.2f px, rays %.1f mm\n",
					      session_stage_name((enum session_stage)k),
					      r->stage[k].rms_px, r->stage[k].ray_median_mm);
	gtk_label_set_text(GTK_LABEL(p->residuals), buf);
	snprintf(buf, sizeof(buf), "%s; patches correct %.2f px mean, %.2f px max", r->method,
		 r->patch_mean_px, r->patch_max_px);
	gtk_label_set_text(GTK_LABEL(p->method), buf);
}

GtkWidget *panel_widget(struct gui *g, const char *name)
{
	struct gui_panel *p = &g->panel;

	if (!strcmp(name, "fit")) return p->fit;
	if (!strcmp(name, "undo")) return p->undo;
	if (!strcmp(name, "redo")) return p->redo;
	if (!strcmp(name, "associate")) return p->associate;
	if (!strcmp(name, "assoc-pairwise")) return p->assoc_pairwise;
	if (!strcmp(name, "assoc-sides")) return p->assoc_sides;
	if (!strcmp(name, "view-front")) return p->preset[0];
	if (!strcmp(name, "view-three-quarter")) return p->preset[1];
	if (!strcmp(name, "view-profile")) return p->preset[2];
	if (!strcmp(name, "colour-residual")) return p->colour_residual;
	if (params_widget(g, name)) return params_widget(g, name);
	if (suggest_widget(g, name)) return suggest_widget(g, name);
	for (int k = 0; k < SESSION_STAGES; k++)
		if (!strncmp(name, "stage-", 6) &&
		    !strcmp(name + 6, session_stage_name((enum session_stage)k)))
			return p->stage[k];
	return station_panel_widget(g, name);
}
