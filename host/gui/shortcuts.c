/* shortcuts.c - the keyboard shortcuts window (Ctrl+?, GtkShortcutsWindow), listing every accelerator of the application and the views' own keys. */
#include <string.h>

#include <cjson/cJSON.h>

#include "host/gui/gui.h"

#define SC(accel, title) \
	"<child><object class='GtkShortcutsShortcut'><property name='accelerator'>" accel \
	"</property><property name='title'>" title "</property></object></child>"
#define GROUP(title, items) \
	"<child><object class='GtkShortcutsGroup'><property name='title'>" title "</property>" \
	items "</object></child>"

static const char shortcuts_ui[] =
	"<interface><object class='GtkShortcutsWindow' id='shortcuts'>"
	"<property name='modal'>1</property>"
	"<child><object class='GtkShortcutsSection'><property name='section-name'>main</property>"
	"<property name='max-height'>12</property>"
	GROUP("Files",
	      SC("&lt;Control&gt;o", "Open a texture")
	      SC("&lt;Control&gt;m", "Open a model")
	      SC("&lt;Control&gt;&lt;Shift&gt;o", "Open a session")
	      SC("&lt;Control&gt;s", "Save the session")
	      SC("&lt;Control&gt;&lt;Shift&gt;s", "Save the session as")
	      SC("&lt;Control&gt;e", "Export the fitted model")
	      SC("&lt;Control&gt;q", "Quit (asks first when changed)"))
	GROUP("Editing",
	      SC("&lt;Control&gt;z", "Undo")
	      SC("&lt;Control&gt;&lt;Shift&gt;z &lt;Control&gt;y", "Redo")
	      SC("&lt;Control&gt;f", "Fit the checked stages")
	      SC("Delete", "Remove the selected point, or reject the selected suggestion")
	      SC("Return", "Accept the selected suggestion"))
	GROUP("Texture view",
	      SC("plus minus", "Zoom in, out about the pointer")
	      SC("1", "Zoom to 100 %")
	      SC("0", "Fit the texture to the view")
	      SC("Left Right Up Down", "Pan"))
	GROUP("General",
	      SC("&lt;Control&gt;question", "This window")
	      SC("&lt;Control&gt;&lt;Alt&gt;d", "Write the state dump to $SCANFIT_GTK_STATE"))
	"</object></child></object></interface>";

static void on_map(GtkWidget *w, gpointer data)
{
	(void)w;
	gui_test_event(data, "shortcuts shown");
}

static void on_unmap(GtkWidget *w, gpointer data)
{
	(void)w;
	gui_test_event(data, "shortcuts hidden");
}

void shortcuts_install(struct gui *g)
{
	GtkBuilder *b = gtk_builder_new_from_string(shortcuts_ui, -1);
	GObject *sw = gtk_builder_get_object(b, "shortcuts");
	static const char *const accel[] = { "<Control>question", NULL };

	g->shortcuts = GTK_WIDGET(sw);
	g_signal_connect(sw, "map", G_CALLBACK(on_map), g);
	g_signal_connect(sw, "unmap", G_CALLBACK(on_unmap), g);
	/* the window takes it and adds win.show-help-overlay */
	gtk_application_window_set_help_overlay(GTK_APPLICATION_WINDOW(g->win),
						GTK_SHORTCUTS_WINDOW(sw));
	gtk_application_set_accels_for_action(g->app, "win.show-help-overlay", accel);
	g_object_unref(b);
}

static void collect(GtkWidget *w, cJSON *a)
{
	if (GTK_IS_SHORTCUTS_SHORTCUT(w)) {
		char *acc = NULL;
		g_object_get(w, "accelerator", &acc, NULL);
		if (acc)
			cJSON_AddItemToArray(a, cJSON_CreateString(acc));
		g_free(acc);
	}
	for (GtkWidget *c = gtk_widget_get_first_child(w); c; c = gtk_widget_get_next_sibling(c))
		collect(c, a);
}

/* "shortcuts": { "listed": [the window's accelerators], "app": { action:
 * [its accelerators] } }: the test checks that every one is listed. */
void shortcuts_dump(struct gui *g, cJSON *o)
{
	cJSON *s = cJSON_AddObjectToObject(o, "shortcuts"), *app;
	char **actions;

	if (g->shortcuts)
		collect(g->shortcuts, cJSON_AddArrayToObject(s, "listed"));
	cJSON_AddBoolToObject(s, "visible", g->shortcuts && gtk_widget_get_visible(g->shortcuts));
	app = cJSON_AddObjectToObject(s, "app");
	actions = gtk_application_list_action_descriptions(g->app);
	for (char **a = actions; a && *a; a++) {
		char **acc = gtk_application_get_accels_for_action(g->app, *a);
		cJSON *l = cJSON_AddArrayToObject(app, *a);
		for (char **k = acc; k && *k; k++)
			cJSON_AddItemToArray(l, cJSON_CreateString(*k));
		g_strfreev(acc);
	}
	g_strfreev(actions);
}
