/* recent.c - files by kind: opening a file by what it is (texture, model, session), the recent files (GtkRecentManager, File > Open recent) and files dropped onto the window (GtkDropTarget). */
#include <errno.h>
#include <stdio.h>
#include <string.h>
#include <strings.h>

#include <cjson/cJSON.h>

#include "host/gui/gui.h"

static const char *const tex_ext[] = { "png", "jpg", "jpeg", "tif", "tiff", "exr", "ppm", NULL };
static const char *const mod_ext[] = { "obj", "ply", "glb", "gltf", "fbx", "txt", NULL };

static int ext_in(const char *path, const char *const *list)
{
	const char *dot = strrchr(path, '.'), *slash = strrchr(path, '/');

	if (!dot || (slash && dot < slash))
		return 0;
	for (; *list; list++)
		if (!strcasecmp(dot + 1, *list))
			return 1;
	return 0;
}

/* A .json is a session when it says so near its start (session_save). */
static int is_session(const char *path)
{
	char buf[4096];
	size_t n;
	FILE *f = fopen(path, "rb");

	if (!f)
		return 0;
	n = fread(buf, 1, sizeof(buf) - 1, f);
	fclose(f);
	buf[n] = 0;
	return strstr(buf, "\"" SESSION_FORMAT_NAME "\"") != NULL;
}

enum gui_file_kind gui_file_kind(const char *path)
{
	if (ext_in(path, tex_ext))
		return GUI_FILE_TEXTURE;
	if (ext_in(path, mod_ext))
		return GUI_FILE_MODEL;
	if (ext_in(path, (const char *const[]){ "json", NULL }))
		return is_session(path) ? GUI_FILE_SESSION : GUI_FILE_META;
	return GUI_FILE_UNKNOWN;
}

static const char *const kind_names[] = { "unknown", "texture", "model", "session", "meta" };

int gui_open_files(struct gui *g, const char *const *paths, int n)
{
	const char *tex = NULL, *meta = NULL, *model = NULL, *session = NULL;
	int rc = 0;

	for (int i = 0; i < n; i++) {
		switch (gui_file_kind(paths[i])) {
		case GUI_FILE_TEXTURE: tex = paths[i]; break;
		case GUI_FILE_MODEL: model = paths[i]; break;
		case GUI_FILE_SESSION: session = paths[i]; break;
		case GUI_FILE_META: meta = paths[i]; break;
		default:
			gui_banner(g, 1, "%s: not a texture (%s), model (OBJ, PLY, glTF, FBX, thesis "
				   ".txt) or session file", paths[i], "PNG, JPEG, TIFF, EXR, PPM");
			return -EINVAL;
		}
	}
	if (session)
		return gui_open_session(g, session);
	if (meta && !tex) {
		gui_banner(g, 1, "%s: scan metadata goes with its texture: drop both together", meta);
		return -EINVAL;
	}
	if (model)
		rc = gui_open_model(g, model, NULL);
	if (!rc && tex)
		rc = gui_open_texture(g, tex, meta);
	return rc;
}

void recent_add(struct gui *g, const char *path, enum gui_file_kind kind)
{
	GtkRecentManager *rm = gtk_recent_manager_get_default();
	const char *groups[] = { kind_names[kind], NULL };
	GtkRecentData d = { 0 };
	char *uri = g_filename_to_uri(path, NULL, NULL), *abs = NULL;

	if (!uri) {	/* a relative path */
		abs = g_canonicalize_filename(path, NULL);
		uri = g_filename_to_uri(abs, NULL, NULL);
		g_free(abs);
	}
	if (!uri)
		return;
	d.display_name = NULL;
	d.mime_type = (char *)(kind == GUI_FILE_TEXTURE ? "image/*" : kind == GUI_FILE_SESSION
			       ? "application/json" : "model/*");
	d.app_name = (char *)g_get_application_name();
	d.app_exec = (char *)"scanfit-gtk";
	d.groups = (char **)groups;
	gtk_recent_manager_add_full(rm, uri, &d);
	g_free(uri);
	(void)g;
}

/* The application's recent files, newest first: n paths into out (g_free each). */
static int recent_list(char **out, int max)
{
	GList *items = gtk_recent_manager_get_items(gtk_recent_manager_get_default()), *l;
	GtkRecentInfo *sorted[64];
	int n = 0, k = 0;

	for (l = items; l && n < 64; l = l->next) {
		GtkRecentInfo *ri = l->data;
		if (gtk_recent_info_has_application(ri, g_get_application_name()) &&
		    gtk_recent_info_is_local(ri))
			sorted[n++] = ri;
	}
	/* newest first (insertion sort: a handful of items) */
	for (int i = 1; i < n; i++)
		for (int j = i; j > 0 && g_date_time_compare(gtk_recent_info_get_modified(sorted[j]),
							      gtk_recent_info_get_modified(sorted[j - 1])) > 0; j--) {
			GtkRecentInfo *t = sorted[j];
			sorted[j] = sorted[j - 1];
			sorted[j - 1] = t;
		}
	for (int i = 0; i < n && k < max; i++) {
		char *p = g_filename_from_uri(gtk_recent_info_get_uri(sorted[i]), NULL, NULL);
		if (p)
			out[k++] = p;
	}
	g_list_free_full(items, (GDestroyNotify)gtk_recent_info_unref);
	return k;
}

/* File > Open recent follows the manager. */
static void recent_menu_fill(struct gui *g)
{
	char *paths[GUI_RECENT_MAX];
	int n = recent_list(paths, GUI_RECENT_MAX);

	g_menu_remove_all(g->recent_menu);
	for (int i = 0; i < n; i++) {
		char *base = g_path_get_basename(paths[i]), label[256];
		GMenuItem *it;
		snprintf(label, sizeof(label), "_%d %s", (i + 1) % 10, base);
		it = g_menu_item_new(label, NULL);
		g_menu_item_set_action_and_target_value(it, "app.open-recent",
							g_variant_new_string(paths[i]));
		g_menu_append_item(g->recent_menu, it);
		g_object_unref(it);
		g_free(base);
		g_free(paths[i]);
	}
}

static void on_recent_changed(GtkRecentManager *rm, gpointer data)
{
	(void)rm;
	recent_menu_fill(data);
}

static void act_open_recent(GSimpleAction *a, GVariant *p, gpointer data)
{
	const char *path = g_variant_get_string(p, NULL);

	(void)a;
	gui_test_event(data, "open recent %s", path);
	gui_open_files(data, &path, 1);
}

static gboolean on_drop(GtkDropTarget *t, const GValue *v, double x, double y, gpointer data)
{
	struct gui *g = data;
	GSList *files;
	const char *paths[8];
	char *own[8];
	int n = 0;

	(void)t;
	(void)x;
	(void)y;
	if (!G_VALUE_HOLDS(v, GDK_TYPE_FILE_LIST))
		return FALSE;
	files = gdk_file_list_get_files(g_value_get_boxed(v));
	for (GSList *l = files; l && n < 8; l = l->next) {
		char *p = g_file_get_path(l->data);
		if (p) {
			own[n] = p;
			paths[n] = p;
			n++;
		}
	}
	g_slist_free(files);
	if (!n) {
		gui_banner(g, 1, "the dropped files have no local path");
		return FALSE;
	}
	gui_test_event(g, "drop %d", n);
	gui_open_files(g, paths, n);
	for (int i = 0; i < n; i++)
		g_free(own[i]);
	return TRUE;
}

void recent_install(struct gui *g)
{
	static const GActionEntry e[] = {
		{ .name = "open-recent", .activate = act_open_recent, .parameter_type = "s" },
	};
	GtkDropTarget *dt = gtk_drop_target_new(GDK_TYPE_FILE_LIST, GDK_ACTION_COPY);

	g_action_map_add_action_entries(G_ACTION_MAP(g->app), e, G_N_ELEMENTS(e), g);
	g_signal_connect(gtk_recent_manager_get_default(), "changed",
			 G_CALLBACK(on_recent_changed), g);
	recent_menu_fill(g);
	g_signal_connect(dt, "drop", G_CALLBACK(on_drop), g);
	gtk_widget_add_controller(GTK_WIDGET(g->win), GTK_EVENT_CONTROLLER(dt));
}

void recent_dump(struct gui *g, cJSON *o)
{
	cJSON *a = cJSON_AddArrayToObject(o, "recent");
	int n = g_menu_model_get_n_items(G_MENU_MODEL(g->recent_menu));

	/* what the menu shows: its items' targets */
	for (int i = 0; i < n; i++) {
		GVariant *t = g_menu_model_get_item_attribute_value(G_MENU_MODEL(g->recent_menu), i,
								    G_MENU_ATTRIBUTE_TARGET,
								    G_VARIANT_TYPE_STRING);
		if (t) {
			cJSON_AddItemToArray(a, cJSON_CreateString(g_variant_get_string(t, NULL)));
			g_variant_unref(t);
		}
	}
}
