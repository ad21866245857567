/* gui_app.c - scanfit-gtk's main: options, the window, and the session operations every view goes through. */
#include <errno.h>
#include <getopt.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "common/version.h"
#include "host/gui/gui.h"
#include "host/render/export.h"

static const char gui_usage[] =
	"SYNOPSIS\n"
	"    scanfit-gtk [--model M [--annotations A]] [--texture T [--meta F]]\n"
	"                [--session S] [--port PATH]... [--scan-dir DIR] [--test-stdio]\n\n"
	"    The fitting application: mark feature points on the scan's texture and\n"
	"    on the model, watch the texture mapping follow, fit, save the session.\n"
	"    -m, --model M        model file (OBJ, PLY, glTF, FBX, thesis .txt); default:\n"
	"                         the built-in generic head\n"
	"    -a, --annotations A  annotation file for the model\n"
	"    -t, --texture T      texture image (PNG, JPEG, TIFF, EXR, PPM)\n"
	"        --meta F         scan metadata JSON; default: found beside T as\n"
	"                         'scanfit fit' does (T.json, scan.json)\n"
	"    -s, --session S      open a saved session (scanfit fit --out writes one)\n"
	"    -p, --port PATH      a station's serial port for \"From a station\" (repeat\n"
	"                         for several; default $SCANFIT_PORT); stations on\n"
	"                         USB are found by themselves\n"
	"        --scan-dir DIR   where scans downloaded from a station are written\n"
	"                         (ID.ppm + ID.json, private to the user); default\n"
	"                         $XDG_DATA_HOME/scanfit/scans\n"
	"        --test-stdio     test hook: commands on stdin, one event line per\n"
	"                         window, frame and session change on stdout\n"
	"                         (host/gui/TESTING.md)\n"
	"    -h, --help           this text\n"
	"        --version        show the version and exit\n\n"
	"TEXTURE VIEW\n"
	"    left click: add a point to the open segmented line; right click: add\n"
	"    the last point and end the line; drag a point: move it (its\n"
	"    correspondence follows); drag elsewhere or middle drag: pan; wheel or\n"
	"    + and -: zoom about the pointer; 1: 100 %; 0: fit; Delete: remove the\n"
	"    selected point.\n"
	"AUTOMATIC LANDMARKS\n"
	"    Suggest landmarks finds the face's 68 landmarks (MediaPipe) without\n"
	"    blocking the window and shows them as green diamonds: click one, then\n"
	"    Return accepts it as a correspondence and Delete rejects it; drag one\n"
	"    to move it; Accept all makes the rest correspondences (one undo step).\n"
	"SIDE PANEL\n"
	"    the model's scale (width, height, depth) and every template parameter\n"
	"    as sliders (parameter overrides; the mapping follows while dragging,\n"
	"    each release is one undo step; Reset sliders removes them); the\n"
	"    residuals per organ in texture px and in mm (the marks' distance to\n"
	"    their rays); Colour the model by residual (blue 0 to red 10 px: what\n"
	"    the feature patches still correct there).\n"
	"FROM A STATION\n"
	"    the stations found and their state; Scan starts a scan (a station that\n"
	"    needs the operator's confirmation waits for its scan button, and the\n"
	"    panel says so), downloads it with its metadata and opens it; Download\n"
	"    newest fetches the station's newest stored scan; Cancel aborts the scan\n"
	"    or stops the download (its verified part is kept to resume).\n"
	"3D VIEW\n"
	"    click: pick the vertex under the pointer; drag: orbit; wheel: zoom.\n"
	"KEYS\n"
	"    Ctrl+? this list in a window; File > Open recent; files dropped onto\n"
	"    the window open by what they are (a texture with its metadata .json).\n"
	"    Ctrl+O texture, Ctrl+M model, Ctrl+Shift+O session, Ctrl+S save,\n"
	"    Ctrl+Shift+S save as, Ctrl+E export the fitted model (.glb, .obj, .ply,\n"
	"    .txt), Ctrl+Z undo, Ctrl+Shift+Z redo, Ctrl+F fit,\n"
	"    Ctrl+Alt+D write the state dump to $SCANFIT_GTK_STATE, Ctrl+Q quit (asks\n"
	"    first when the session has unsaved changes).\n"
	"ENVIRONMENT\n"
	"    SCANFIT_GTK_STATE=FILE  where Ctrl+Alt+D writes the session JSON and the\n"
	"                            view state\n";

struct gui_opts {
	const char *model, *annot, *texture, *meta, *session, *scan_dir;
	const char *ports[STATION_WORKER_PORTS_MAX];
	int nports;
};

static struct gui_opts gopts;

void gui_banner(struct gui *g, int error, const char *fmt, ...)
{
	char msg[1024] = "";
	va_list ap;

	if (!g->banner)
		return;
	if (fmt) {
		va_start(ap, fmt);
		vsnprintf(msg, sizeof(msg), fmt, ap);
		va_end(ap);
	}
	gtk_label_set_text(GTK_LABEL(g->banner), msg);
	gtk_widget_set_visible(g->banner, *msg != 0);
	if (error)
		gtk_widget_add_css_class(g->banner, "error");
	else
		gtk_widget_remove_css_class(g->banner, "error");
	if (error && *msg)
		gui_test_event(g, "error %s", msg);
}

/* The mapping follows every edit: re-solved from the last fit (or, before
 * one, mapped by the scan's metric cylinder or the marks). A state that
 * cannot be mapped yet (too few marks) keeps the last result stale. */
static void gui_remap(struct gui *g)
{
	struct errbuf eb = { "" };
	struct session *s = g->s;

	if (!s->texture.pixels || !s->model.nverts)
		return;
	if (!s->has_meta && s->st.ncorr < SESSION_MIN_CORR)
		return;
	{
		gint64 t0 = g_get_monotonic_time();
		int rc = session_remap(s, &eb);
		double ms = (double)(g_get_monotonic_time() - t0) / 1000;

		if (rc) {
			gtk_label_set_text(GTK_LABEL(g->status), eb.msg);
			return;
		}
		latency_part(g, LATENCY_REMAP, ms);
		g->remap_last_ms = ms;
		if (ms > g->remap_max_ms)
			g->remap_max_ms = ms;
		g->remaps++;
	}
}

void gui_live(struct gui *g)
{
	gui_remap(g);
	modelview_scene_changed(g);
	gtk_widget_queue_draw(g->tv.area);
}

static void gui_changed_remap(struct gui *g, const char *label, int remap)
{
	latency_edit(g, LATENCY_COMMIT);	/* no-op when the edit's handler marked it first */
	g->changes++;
	g->dirty = 1;
	if (remap)
		gui_remap(g);
	modelview_scene_changed(g);
	gtk_widget_queue_draw(g->tv.area);
	panel_update(g);
	gui_banner(g, 0, NULL);
	gui_test_event(g, "change %u %s", g->changes, label ? label : "");
}

void gui_changed(struct gui *g, const char *label)
{
	gui_changed_remap(g, label, 1);
}

int gui_did(struct gui *g, int rc, const struct errbuf *eb, const char *what, const char *label)
{
	if (rc) {
		gui_banner(g, 1, "%s: %s", what, eb && *eb->msg ? eb->msg : strerror(-rc));
		return rc;
	}
	gui_changed(g, label ? label : what);
	return 0;
}

static void gui_title(struct gui *g)
{
	char t[SESSION_PATH_MAX + 64];
	const char *name = *g->session_path ? g->session_path
			 : *g->s->texture_path ? g->s->texture_path : "no texture";
	const char *base = strrchr(name, '/');

	snprintf(t, sizeof(t), "%s%s — %s", g->dirty ? "*" : "", base ? base + 1 : name,
		 GUI_APP_NAME);
	gtk_window_set_title(g->win, t);
}

/* Inputs reset the views; they are not undoable edits of the state. A
 * session file's result is shown as saved (remap 0), not re-solved. */
static void gui_inputs_changed(struct gui *g, const char *what, int remap)
{
	texview_texture_changed(g);
	g->mv.tex_gen++;	/* the 3D view uploads the texture again */
	modelview_reset(g, RENDER_AZ_FRONT);
	params_model_changed(g);
	suggest_clear(g);
	gui_changed_remap(g, what, remap);
	gui_title(g);
}

int gui_open_model(struct gui *g, const char *model, const char *annot)
{
	struct errbuf eb = { "" };
	int rc = session_load_model(g->s, model, annot, &eb);

	if (rc) {
		gui_banner(g, 1, "model %s: %s", model ? model : "(built-in)", eb.msg);
		return rc;
	}
	if (model && *model)
		recent_add(g, model, GUI_FILE_MODEL);
	gui_inputs_changed(g, "open model", 1);
	return 0;
}

int gui_open_texture(struct gui *g, const char *texture, const char *meta)
{
	struct errbuf eb = { "" };
	int rc = session_load_texture(g->s, texture, meta, &eb);

	if (rc) {
		gui_banner(g, 1, "%s", eb.msg);
		return rc;
	}
	recent_add(g, texture, GUI_FILE_TEXTURE);
	gui_inputs_changed(g, "open texture", 1);
	return 0;
}

int gui_open_session(struct gui *g, const char *path)
{
	struct errbuf eb = { "" };
	struct session *n = session_new();
	int rc;

	if (!n) {
		gui_banner(g, 1, "%s: out of memory", path);
		return -ENOMEM;
	}
	/* into a fresh session, so that a bad file leaves the open one intact */
	rc = session_load(n, path, &eb);
	if (rc) {
		session_free(n);
		gui_banner(g, 1, "%s", eb.msg);
		return rc;
	}
	session_free(g->s);
	g->s = n;
	snprintf(g->session_path, sizeof(g->session_path), "%s", path);
	recent_add(g, path, GUI_FILE_SESSION);
	gui_inputs_changed(g, "open session", 0);
	g->dirty = 0;
	gui_title(g);
	return 0;
}

int gui_save(struct gui *g, const char *path)
{
	struct errbuf eb = { "" };
	int rc;

	if (!path || !*path)
		path = g->session_path;
	if (!*path)
		return -ENOENT;
	rc = session_save(g->s, path, &eb);
	if (rc) {
		gui_banner(g, 1, "save: %s", eb.msg);
		return rc;
	}
	if (path != g->session_path)
		snprintf(g->session_path, sizeof(g->session_path), "%s", path);
	g->dirty = 0;
	gui_title(g);
	gtk_label_set_text(GTK_LABEL(g->status), "saved");
	gui_test_event(g, "saved %s", g->session_path);
	return 0;
}

int gui_export(struct gui *g, const char *path)
{
	struct errbuf eb = { "" };
	int rc;

	if (!g->s->result.valid && (rc = session_fit(g->s, &eb))) {
		gui_banner(g, 1, "export: the session is not fitted and cannot be: %s", eb.msg);
		return rc;
	}
	rc = export_mesh(path, &g->s->result.mesh, &g->s->texture, &eb);
	if (rc) {
		gui_banner(g, 1, "export %s: %s", path, eb.msg);
		return rc;
	}
	gtk_label_set_text(GTK_LABEL(g->status), "exported");
	gui_test_event(g, "exported %s", path);
	return 0;
}

/* The unsaved-changes prompt: Save, Close without saving, or Cancel. */
static void gui_close_response(GtkDialog *d, int response, gpointer data)
{
	struct gui *g = data;

	gtk_window_destroy(GTK_WINDOW(d));
	gui_test_event(g, "prompt %s", response == GTK_RESPONSE_ACCEPT ? "save"
		       : response == GTK_RESPONSE_REJECT ? "discard" : "cancel");
	if (response == GTK_RESPONSE_REJECT) {
		g->dirty = 0;
		gtk_window_destroy(g->win);
	} else if (response == GTK_RESPONSE_ACCEPT) {
		if (!*g->session_path) {
			g_action_group_activate_action(G_ACTION_GROUP(g->app), "save-as", NULL);
			return;
		}
		if (!gui_save(g, NULL))
			gtk_window_destroy(g->win);
	}
}

static gboolean gui_close_request(GtkWindow *w, gpointer data)
{
	struct gui *g = data;
	GtkWidget *d;

	(void)w;
	if (!g->dirty)
		return FALSE;
	d = gtk_message_dialog_new(g->win, GTK_DIALOG_MODAL | GTK_DIALOG_DESTROY_WITH_PARENT,
				   GTK_MESSAGE_QUESTION, GTK_BUTTONS_NONE,
				   "Save the changes to the session before closing?");
	gtk_message_dialog_format_secondary_text(GTK_MESSAGE_DIALOG(d),
		"%u changes since it was opened or saved are lost otherwise.", g->changes);
	gtk_window_set_title(GTK_WINDOW(d), "Unsaved changes");
	gtk_dialog_add_buttons(GTK_DIALOG(d), "Close _without saving", GTK_RESPONSE_REJECT,
			       "_Cancel", GTK_RESPONSE_CANCEL, "_Save", GTK_RESPONSE_ACCEPT, NULL);
	gtk_dialog_set_default_response(GTK_DIALOG(d), GTK_RESPONSE_ACCEPT);
	g_signal_connect(d, "response", G_CALLBACK(gui_close_response), g);
	gtk_window_present(GTK_WINDOW(d));
	gui_test_event(g, "prompt unsaved");
	return TRUE;
}

void gui_undo(struct gui *g)
{
	const char *label = NULL;

	if (session_undo(g->s, &label)) {
		gtk_label_set_text(GTK_LABEL(g->status), "nothing to undo");
		return;
	}
	g->tv.sel_line = -1;
	gui_changed(g, "undo");
	gtk_label_set_text(GTK_LABEL(g->status), label ? label : "undone");
}

void gui_redo(struct gui *g)
{
	const char *label = NULL;

	if (session_redo(g->s, &label)) {
		gtk_label_set_text(GTK_LABEL(g->status), "nothing to redo");
		return;
	}
	g->tv.sel_line = -1;
	gui_changed(g, "redo");
	gtk_label_set_text(GTK_LABEL(g->status), label ? label : "redone");
}

void gui_fit(struct gui *g)
{
	struct errbuf eb = { "" };
	int rc = session_fit(g->s, &eb);

	if (rc) {
		gui_banner(g, 1, "cannot fit: %s", eb.msg);
		gui_test_event(g, "fit %d", rc);
		return;
	}
	g->dirty = 1;
	modelview_scene_changed(g);
	gtk_widget_queue_draw(g->tv.area);
	panel_update(g);
	gui_banner(g, 0, NULL);
	gtk_label_set_text(GTK_LABEL(g->status), g->s->result.method);
	gui_title(g);
	gui_test_event(g, "fit 0");
}

/* Events of worker jobs still arriving (a station list, the landmark
 * finder) must not touch the destroyed widgets. */
static void gui_destroyed(GtkWidget *w, gpointer data)
{
	struct gui *g = data;

	(void)w;
	g->closing = 1;
}

/* The stations to ask and where their scans go (options, environment). */
static void gui_station_setup(struct gui *g)
{
	struct gui_station *st = &g->station;
	const char *env = getenv(STATION_PORT_ENV);

	for (int i = 0; i < gopts.nports; i++)
		st->ports[st->nports++] = gopts.ports[i];
	if (!gopts.nports && env && *env)
		st->ports[st->nports++] = env;
	if (gopts.scan_dir)
		snprintf(st->scan_dir, sizeof(st->scan_dir), "%s", gopts.scan_dir);
	else
		snprintf(st->scan_dir, sizeof(st->scan_dir), "%s/scanfit/scans", g_get_user_data_dir());
}

static const char gui_css[] =
	".error { background: #b00020; color: white; padding: 4px; }\n"
	".banner { padding: 4px; }\n"
	".mono { font-family: monospace; }\n";

static void gui_activate(GtkApplication *app, gpointer data)
{
	struct gui *g = data;
	GtkWidget *win, *root, *paned, *views, *side, *scroll;
	GtkCssProvider *css;

	if (g->win) {
		gtk_window_present(g->win);
		return;
	}
	win = gtk_application_window_new(app);
	g->win = GTK_WINDOW(win);
	gtk_window_set_default_size(g->win, 1200, 760);
	gtk_application_window_set_show_menubar(GTK_APPLICATION_WINDOW(win), TRUE);

	css = gtk_css_provider_new();
	gtk_css_provider_load_from_data(css, gui_css, -1);
	gtk_style_context_add_provider_for_display(gdk_display_get_default(),
						   GTK_STYLE_PROVIDER(css),
						   GTK_STYLE_PROVIDER_PRIORITY_APPLICATION);
	g_object_unref(css);

	root = gtk_box_new(GTK_ORIENTATION_VERTICAL, 0);
	g->banner = gtk_label_new("");
	gtk_label_set_wrap(GTK_LABEL(g->banner), TRUE);
	gtk_widget_add_css_class(g->banner, "banner");
	gtk_widget_set_visible(g->banner, FALSE);
	gtk_box_append(GTK_BOX(root), g->banner);

	paned = gtk_paned_new(GTK_ORIENTATION_HORIZONTAL);
	views = gtk_paned_new(GTK_ORIENTATION_HORIZONTAL);
	gtk_paned_set_start_child(GTK_PANED(views), texview_new(g));
	gtk_paned_set_end_child(GTK_PANED(views), modelview_new(g));
	gtk_paned_set_position(GTK_PANED(views), 520);
	gtk_paned_set_start_child(GTK_PANED(paned), views);
	side = panel_new(g);
	scroll = g->side_scroll = gtk_scrolled_window_new();
	gtk_scrolled_window_set_child(GTK_SCROLLED_WINDOW(scroll), side);
	gtk_scrolled_window_set_policy(GTK_SCROLLED_WINDOW(scroll), GTK_POLICY_NEVER,
				       GTK_POLICY_AUTOMATIC);
	gtk_widget_set_size_request(scroll, 280, -1);
	gtk_paned_set_end_child(GTK_PANED(paned), scroll);
	gtk_paned_set_resize_end_child(GTK_PANED(paned), FALSE);
	gtk_paned_set_shrink_end_child(GTK_PANED(paned), FALSE);
	gtk_widget_set_vexpand(paned, TRUE);
	gtk_box_append(GTK_BOX(root), paned);

	g->status = gtk_label_new("");
	gtk_label_set_xalign(GTK_LABEL(g->status), 0);
	gtk_label_set_ellipsize(GTK_LABEL(g->status), PANGO_ELLIPSIZE_END);
	gtk_box_append(GTK_BOX(root), g->status);
	gtk_window_set_child(g->win, root);

	g_signal_connect(win, "close-request", G_CALLBACK(gui_close_request), g);
	g_signal_connect(win, "destroy", G_CALLBACK(gui_destroyed), g);
	gui_station_setup(g);
	gui_actions_install(g);
	shortcuts_install(g);
	recent_install(g);
	gui_test_start(g);

	/* the inputs named on the command line; a bad one is shown, not fatal */
	if (gopts.session) {
		gui_open_session(g, gopts.session);
	} else {
		gui_open_model(g, gopts.model, gopts.annot);
		if (gopts.texture)
			gui_open_texture(g, gopts.texture, gopts.meta);
		g->dirty = 0;
	}
	gui_title(g);
	gtk_window_present(g->win);
	latency_start(g);
	station_panel_refresh(g);
}

static int gui_parse(int argc, char **argv, struct gui *g)
{
	static const struct option opts[] = {
		{ "model", required_argument, NULL, 'm' },
		{ "annotations", required_argument, NULL, 'a' },
		{ "texture", required_argument, NULL, 't' },
		{ "meta", required_argument, NULL, 'M' },
		{ "session", required_argument, NULL, 's' },
		{ "port", required_argument, NULL, 'p' },
		{ "scan-dir", required_argument, NULL, 'D' },
		{ "test-stdio", no_argument, NULL, 'T' },
		{ "help", no_argument, NULL, 'h' },
		{ "version", no_argument, NULL, 'V' },
		{ 0 }
	};
	int c;

	while ((c = getopt_long(argc, argv, "m:a:t:s:p:h", opts, NULL)) != -1) {
		switch (c) {
		case 'm': gopts.model = optarg; break;
		case 'a': gopts.annot = optarg; break;
		case 't': gopts.texture = optarg; break;
		case 'M': gopts.meta = optarg; break;
		case 's': gopts.session = optarg; break;
		case 'p':
			if (gopts.nports == STATION_WORKER_PORTS_MAX) {
				fprintf(stderr, "scanfit-gtk: at most %d --port\n", STATION_WORKER_PORTS_MAX);
				return 2;
			}
			gopts.ports[gopts.nports++] = optarg;
			break;
		case 'D': gopts.scan_dir = optarg; break;
		case 'T': g->test_io = 1; break;
		case 'h': fputs(gui_usage, stdout); return 1;
		case 'V': printf("scanfit-gtk %s\n", HOST_VERSION); return 1;
		default:
			fprintf(stderr, "scanfit-gtk: bad option; see scanfit-gtk --help\n");
			return 2;
		}
	}
	if (optind < argc) {
		fprintf(stderr, "scanfit-gtk: unexpected argument '%s'; see scanfit-gtk --help\n",
			argv[optind]);
		return 2;
	}
	if (gopts.session && (gopts.model || gopts.texture)) {
		fprintf(stderr, "scanfit-gtk: --session names its own model and texture; give "
			"either --session or --model/--texture\n");
		return 2;
	}
	if (gopts.annot && !gopts.model) {
		fprintf(stderr, "scanfit-gtk: --annotations needs --model\n");
		return 2;
	}
	if (gopts.meta && !gopts.texture) {
		fprintf(stderr, "scanfit-gtk: --meta needs --texture\n");
		return 2;
	}
	return 0;
}

int main(int argc, char **argv)
{
	static struct gui g;
	int rc = gui_parse(argc, argv, &g);
	char *args[] = { argv[0], NULL };

	if (rc)
		return rc == 1 ? 0 : rc;
	g.state_path = getenv("SCANFIT_GTK_STATE");
	g.tv.sel_line = -1;
	g.tv.drag_line = -1;
	g.s = session_new();
	if (!g.s) {
		fprintf(stderr, "scanfit-gtk: out of memory\n");
		return 1;
	}
	/* one window per process; files come from our own options */
	g.app = gtk_application_new(GUI_APP_ID, G_APPLICATION_NON_UNIQUE);
	g_signal_connect(g.app, "activate", G_CALLBACK(gui_activate), &g);
	rc = g_application_run(G_APPLICATION(g.app), 1, args);
	station_panel_free(&g);	/* a scan still running is aborted */
	g_object_unref(g.app);
	if (g.test_in)
		g_io_channel_unref(g.test_in);
	if (g.tv.surface)
		cairo_surface_destroy(g.tv.surface);
	session_free(g.s);
	image_free(&g.mv.ramp);
	latency_free(&g);
	return rc;
}
