/* gui_actions.c - the application's actions, their accelerators, the menu bar and the file choosers (GtkFileChooserNative). */
#include <string.h>

#include "host/gui/gui.h"
#include "host/render/export.h"

enum chooser_kind { CHOOSE_TEXTURE, CHOOSE_MODEL, CHOOSE_SESSION, CHOOSE_SAVE, CHOOSE_EXPORT };

struct chooser {
	struct gui *g;
	enum chooser_kind kind;
};

static void chooser_response(GtkNativeDialog *d, int response, gpointer data)
{
	struct chooser *c = data;
	GFile *f;
	char *path;

	if (response == GTK_RESPONSE_ACCEPT &&
	    (f = gtk_file_chooser_get_file(GTK_FILE_CHOOSER(d)))) {
		path = g_file_get_path(f);
		g_object_unref(f);
		if (path) {
			switch (c->kind) {
			case CHOOSE_TEXTURE: gui_open_texture(c->g, path, NULL); break;
			case CHOOSE_MODEL: gui_open_model(c->g, path, NULL); break;
			case CHOOSE_SESSION: gui_open_session(c->g, path); break;
			case CHOOSE_SAVE: gui_save(c->g, path); break;
			case CHOOSE_EXPORT: gui_export(c->g, path); break;
			}
			g_free(path);
		} else {
			gui_banner(c->g, 1, "the chosen file has no local path");
		}
	}
	g_object_unref(d);
	g_free(c);
}

static void chooser_filter(GtkFileChooser *fc, const char *name, const char *const *pats)
{
	GtkFileFilter *f = gtk_file_filter_new();

	gtk_file_filter_set_name(f, name);
	for (; *pats; pats++)
		gtk_file_filter_add_pattern(f, *pats);
	gtk_file_chooser_add_filter(fc, f);
	g_object_unref(f);
}

static void chooser_open(struct gui *g, enum chooser_kind kind)
{
	static const char *const tex[] = { "*.png", "*.jpg", "*.jpeg", "*.tif", "*.tiff", "*.exr",
					   "*.ppm", NULL };
	static const char *const mod[] = { "*.obj", "*.ply", "*.glb", "*.gltf", "*.fbx", "*.txt",
					   NULL };
	static const char *const ses[] = { "*.json", NULL };
	static const char *const exp[] = { "*.glb", "*.obj", "*.ply", "*.txt", NULL };
	static const char *const any[] = { "*", NULL };
	static const char *const titles[] = { "Open texture", "Open model", "Open session",
					      "Save session", "Export model" };
	int save = kind == CHOOSE_SAVE || kind == CHOOSE_EXPORT;
	struct chooser *c = g_new0(struct chooser, 1);
	GtkFileChooserNative *d = gtk_file_chooser_native_new(
		titles[kind], g->win,
		save ? GTK_FILE_CHOOSER_ACTION_SAVE : GTK_FILE_CHOOSER_ACTION_OPEN,
		save ? (kind == CHOOSE_EXPORT ? "_Export" : "_Save") : "_Open", "_Cancel");

	c->g = g;
	c->kind = kind;
	gtk_native_dialog_set_modal(GTK_NATIVE_DIALOG(d), TRUE);
	if (kind == CHOOSE_TEXTURE)
		chooser_filter(GTK_FILE_CHOOSER(d), "Textures", tex);
	else if (kind == CHOOSE_MODEL)
		chooser_filter(GTK_FILE_CHOOSER(d), "Models", mod);
	else if (kind == CHOOSE_EXPORT)
		chooser_filter(GTK_FILE_CHOOSER(d), "glTF binary, OBJ, PLY, thesis text", exp);
	else
		chooser_filter(GTK_FILE_CHOOSER(d), "Sessions", ses);
	chooser_filter(GTK_FILE_CHOOSER(d), "All files", any);
	if (kind == CHOOSE_SAVE)
		gtk_file_chooser_set_current_name(GTK_FILE_CHOOSER(d), "session.json");
	else if (kind == CHOOSE_EXPORT)
		gtk_file_chooser_set_current_name(GTK_FILE_CHOOSER(d), "head.glb");
	g_signal_connect(d, "response", G_CALLBACK(chooser_response), c);
	gtk_native_dialog_show(GTK_NATIVE_DIALOG(d));
	gui_test_event(g, "chooser %s", titles[kind]);
}

#define ACTION(name) \
	static void act_##name(GSimpleAction *a, GVariant *p, gpointer data)

ACTION(open_texture) { (void)a; (void)p; chooser_open(data, CHOOSE_TEXTURE); }
ACTION(open_model) { (void)a; (void)p; chooser_open(data, CHOOSE_MODEL); }
ACTION(open_session) { (void)a; (void)p; chooser_open(data, CHOOSE_SESSION); }
ACTION(save_as) { (void)a; (void)p; chooser_open(data, CHOOSE_SAVE); }
ACTION(export) { (void)a; (void)p; chooser_open(data, CHOOSE_EXPORT); }
ACTION(undo) { (void)a; (void)p; gui_undo(data); }
ACTION(redo) { (void)a; (void)p; gui_redo(data); }
ACTION(fit) { (void)a; (void)p; gui_fit(data); }
ACTION(delete) { (void)a; (void)p; texview_delete_selected(data); }

ACTION(builtin_model)
{
	(void)a;
	(void)p;
	gui_open_model(data, NULL, NULL);
}

ACTION(save)
{
	struct gui *g = data;

	(void)a;
	(void)p;
	if (*g->session_path)
		gui_save(g, NULL);
	else
		chooser_open(g, CHOOSE_SAVE);
}

ACTION(dump_state)
{
	struct gui *g = data;
	struct errbuf eb = { "" };

	(void)a;
	(void)p;
	if (!g->state_path || !*g->state_path) {
		gui_banner(g, 1, "state dump: set SCANFIT_GTK_STATE=FILE to say where it goes");
		return;
	}
	if (gui_state_dump(g, g->state_path, &eb))
		gui_banner(g, 1, "state dump: %s", eb.msg);
	else
		gui_test_event(g, "state %s", g->state_path);
}

/* Closing asks first when the session has unsaved changes (gui_app.c). */
ACTION(quit)
{
	struct gui *g = data;

	(void)a;
	(void)p;
	gtk_window_close(g->win);
}

void gui_actions_install(struct gui *g)
{
	static const GActionEntry entries[] = {
		{ .name = "open-texture", .activate = act_open_texture },
		{ .name = "open-model", .activate = act_open_model },
		{ .name = "builtin-model", .activate = act_builtin_model },
		{ .name = "open-session", .activate = act_open_session },
		{ .name = "save", .activate = act_save },
		{ .name = "save-as", .activate = act_save_as },
		{ .name = "export", .activate = act_export },
		{ .name = "undo", .activate = act_undo },
		{ .name = "redo", .activate = act_redo },
		{ .name = "fit", .activate = act_fit },
		{ .name = "delete", .activate = act_delete },
		{ .name = "dump-state", .activate = act_dump_state },
		{ .name = "quit", .activate = act_quit },
	};
	static const struct { const char *action, *accel[3]; } accels[] = {
		{ "app.open-texture", { "<Control>o", NULL } },
		{ "app.open-model", { "<Control>m", NULL } },
		{ "app.open-session", { "<Control><Shift>o", NULL } },
		{ "app.save", { "<Control>s", NULL } },
		{ "app.save-as", { "<Control><Shift>s", NULL } },
		{ "app.export", { "<Control>e", NULL } },
		{ "app.undo", { "<Control>z", NULL } },
		{ "app.redo", { "<Control><Shift>z", "<Control>y", NULL } },
		{ "app.fit", { "<Control>f", NULL } },
		{ "app.dump-state", { "<Control><Alt>d", NULL } },
		{ "app.quit", { "<Control>q", NULL } },
	};

	g_action_map_add_action_entries(G_ACTION_MAP(g->app), entries, G_N_ELEMENTS(entries), g);
	for (size_t i = 0; i < G_N_ELEMENTS(accels); i++)
		gtk_application_set_accels_for_action(g->app, accels[i].action, accels[i].accel);
	{
		GMenuModel *mb;
		g->recent_menu = g_menu_new();
		mb = gui_menubar_model(G_MENU_MODEL(g->recent_menu));
		gtk_application_set_menubar(g->app, mb);
		g_object_unref(mb);
	}
}

GMenuModel *gui_menubar_model(GMenuModel *recent)
{
	GMenu *bar = g_menu_new(), *file = g_menu_new(), *edit = g_menu_new(), *sec;

	sec = g_menu_new();
	g_menu_append(sec, "Open _texture…", "app.open-texture");
	g_menu_append(sec, "Open _model…", "app.open-model");
	g_menu_append(sec, "_Built-in head", "app.builtin-model");
	g_menu_append(sec, "Open _session…", "app.open-session");
	if (recent)
		g_menu_append_submenu(sec, "Open _recent", recent);
	g_menu_append_section(file, NULL, G_MENU_MODEL(sec));
	g_object_unref(sec);
	sec = g_menu_new();
	g_menu_append(sec, "_Save", "app.save");
	g_menu_append(sec, "Save _as…", "app.save-as");
	g_menu_append(sec, "_Export model…", "app.export");
	g_menu_append_section(file, NULL, G_MENU_MODEL(sec));
	g_object_unref(sec);
	g_menu_append(file, "_Quit", "app.quit");
	g_menu_append(edit, "_Undo", "app.undo");
	g_menu_append(edit, "_Redo", "app.redo");
	g_menu_append(edit, "_Delete point", "app.delete");
	g_menu_append(edit, "_Fit", "app.fit");
	sec = g_menu_new();
	g_menu_append(sec, "_Keyboard shortcuts", "win.show-help-overlay");
	g_menu_append_submenu(bar, "_Help", G_MENU_MODEL(sec));
	g_menu_prepend_submenu(bar, "_Edit", G_MENU_MODEL(edit));
	g_menu_prepend_submenu(bar, "_File", G_MENU_MODEL(file));
	g_object_unref(sec);
	g_object_unref(file);
	g_object_unref(edit);
	return G_MENU_MODEL(bar);
}
