/* station_panel.c - the "From a station" part of the side panel: the stations found, their status, scan, download with progress and cancel, and the downloaded scan opened in the session. The link work runs in station_worker.c's thread. */
#include <errno.h>
#include <stdio.h>
#include <string.h>

#include <cjson/cJSON.h>

#include "host/gui/gui.h"

static const char waiting_text[] =
	"Waiting for the operator to press the scan button at the station";

static void station_sensitive(struct gui *g)
{
	struct gui_station *st = &g->station;
	bool busy = station_worker_busy(st->worker);
	bool any = gtk_drop_down_get_selected(GTK_DROP_DOWN(st->list)) < (guint)st->n &&
		   st->ok[gtk_drop_down_get_selected(GTK_DROP_DOWN(st->list))];

	gtk_widget_set_sensitive(st->refresh, !busy);
	gtk_widget_set_sensitive(st->list, !busy);
	gtk_widget_set_sensitive(st->scan, !busy && any);
	gtk_widget_set_sensitive(st->download, !busy && any);
	gtk_widget_set_sensitive(st->cancel, busy);
}

static void station_say(struct gui *g, const char *text)
{
	gtk_label_set_text(GTK_LABEL(g->station.status), text);
	g_strlcpy(g->station.last_text, text, sizeof(g->station.last_text));
}

static void station_on_event(const struct station_event *ev, void *ctx)
{
	struct gui *g = ctx;
	struct gui_station *st = &g->station;
	char buf[700];

	if (g->closing)
		return;	/* the window and its panel are gone; the job is being cancelled */
	switch (ev->kind) {
	case STATION_EV_FOUND:
		if (st->n < GUI_STATIONS_MAX) {
			st->where[st->n] = ev->where;
			st->ok[st->n] = ev->found_ok;
			g_strlcpy(st->text[st->n], ev->text, sizeof(st->text[0]));
			st->n++;
			gtk_string_list_append(st->names, ev->name);
		}
		gui_test_event(g, "station found %d %s", st->n, ev->text);
		break;
	case STATION_EV_STATUS:
		station_say(g, ev->text);
		gui_test_event(g, "station status %s", ev->text);
		break;
	case STATION_EV_WAITING:
		st->waiting = 1;
		if (ev->seconds > 0)
			snprintf(buf, sizeof(buf), "%s (%d s left)…", waiting_text, ev->seconds);
		else
			snprintf(buf, sizeof(buf), "%s…", waiting_text);
		station_say(g, buf);
		gtk_label_set_text(GTK_LABEL(g->status), buf);
		gui_test_event(g, "station waiting %d", ev->seconds);
		break;
	case STATION_EV_PROGRESS:
		st->waiting = 0;
		snprintf(st->op, sizeof(st->op), "%s", ev->op);
		st->done = ev->done;
		st->total = ev->total;
		gtk_progress_bar_set_fraction(GTK_PROGRESS_BAR(st->progress),
					      ev->total ? (double)ev->done / (double)ev->total : 0);
		if (!strcmp(ev->op, "download"))
			snprintf(buf, sizeof(buf), "download: %.1f of %.1f MB%s%s", ev->done / 1e6,
				 ev->total / 1e6, ev->text[0] ? "; " : "", ev->text);
		else
			snprintf(buf, sizeof(buf), "%s: %llu of %llu", ev->op,
				 (unsigned long long)ev->done, (unsigned long long)ev->total);
		gtk_progress_bar_set_text(GTK_PROGRESS_BAR(st->progress), buf);
		gui_test_event(g, "station progress %s %llu %llu", ev->op,
			       (unsigned long long)ev->done, (unsigned long long)ev->total);
		break;
	case STATION_EV_SCANNED:
		st->waiting = 0;
		snprintf(buf, sizeof(buf), "scan %s stored at the station; downloading", ev->scan_id);
		station_say(g, buf);
		gui_test_event(g, "station scanned %s", ev->scan_id);
		break;
	case STATION_EV_DOWNLOADED:
		g_strlcpy(st->last_path, ev->path, sizeof(st->last_path));
		gui_test_event(g, "station downloaded %s", ev->path);
		/* the verified texture with its metadata, into the session */
		gui_open_texture(g, ev->path, ev->meta);
		break;
	case STATION_EV_DONE:
		st->waiting = 0;
		st->last_rc = ev->rc;
		station_say(g, ev->text);
		if (st->job == STATION_JOB_LIST) {
			gtk_drop_down_set_selected(GTK_DROP_DOWN(st->list), 0);
			if (st->n)
				station_say(g, st->text[0]);
			gui_test_event(g, "station listed %d", st->n);
		} else {
			gtk_progress_bar_set_text(GTK_PROGRESS_BAR(st->progress),
						  ev->rc == -ECANCELED ? "cancelled" :
						  ev->rc ? "failed" : "done");
			if (ev->rc && ev->rc != -ECANCELED)
				gui_banner(g, 1, "%s", ev->text);
			gtk_label_set_text(GTK_LABEL(g->status), ev->text);
		}
		gui_test_event(g, "station done %d %s", ev->rc, ev->text);
		break;
	}
	station_sensitive(g);
}

static void station_start(struct gui *g, enum station_job_kind kind)
{
	struct gui_station *st = &g->station;
	struct station_job job = { .kind = kind, .range_deg = 360 };
	guint sel = gtk_drop_down_get_selected(GTK_DROP_DOWN(st->list));
	int rc;

	if (kind == STATION_JOB_LIST) {
		for (int i = 0; i < st->nports; i++)
			job.ports[i] = st->ports[i];
		job.nports = st->nports;
		st->n = 0;
		gtk_string_list_splice(st->names, 0,
				       g_list_model_get_n_items(G_LIST_MODEL(st->names)), NULL);
		station_say(g, "looking for stations…");
	} else {
		if (sel >= (guint)st->n)
			return;
		job.where = st->where[sel];
		snprintf(job.scan_dir, sizeof(job.scan_dir), "%s", st->scan_dir);
		station_say(g, kind == STATION_JOB_SCAN ? "asking the station to scan…"
			    : "asking the station for its newest scan…");
		gtk_progress_bar_set_fraction(GTK_PROGRESS_BAR(st->progress), 0);
		gtk_progress_bar_set_text(GTK_PROGRESS_BAR(st->progress), "");
		st->done = st->total = 0;
		st->op[0] = 0;
	}
	st->job = kind;
	rc = station_worker_start(st->worker, &job);
	if (rc) {
		gui_banner(g, 1, "station: cannot start the job: %s", strerror(-rc));
		return;
	}
	gui_test_event(g, "station start %s", kind == STATION_JOB_LIST ? "list" :
		       kind == STATION_JOB_SCAN ? "scan" : "download");
	station_sensitive(g);
}

static void on_refresh(GtkButton *b, gpointer data)
{
	(void)b;
	station_start(data, STATION_JOB_LIST);
}

static void on_scan(GtkButton *b, gpointer data)
{
	(void)b;
	station_start(data, STATION_JOB_SCAN);
}

static void on_download(GtkButton *b, gpointer data)
{
	(void)b;
	station_start(data, STATION_JOB_DOWNLOAD);
}

static void on_cancel(GtkButton *b, gpointer data)
{
	struct gui *g = data;

	(void)b;
	station_worker_cancel(g->station.worker);
	station_say(g, "cancelling…");
	gui_test_event(g, "station cancel");
}

/* The selected station's status line under the list. */
static void on_selected(GObject *o, GParamSpec *ps, gpointer data)
{
	struct gui *g = data;
	guint sel = gtk_drop_down_get_selected(GTK_DROP_DOWN(g->station.list));

	(void)o;
	(void)ps;
	if (sel < (guint)g->station.n && !station_worker_busy(g->station.worker))
		station_say(g, g->station.text[sel]);
	station_sensitive(g);
}

/* List entries as one ellipsized line: a long port path must not widen the panel. */
static void item_setup(GtkSignalListItemFactory *f, GtkListItem *item, gpointer data)
{
	GtkWidget *l = gtk_label_new("");

	(void)f;
	(void)data;
	gtk_label_set_xalign(GTK_LABEL(l), 0);
	gtk_label_set_ellipsize(GTK_LABEL(l), PANGO_ELLIPSIZE_MIDDLE);
	gtk_label_set_width_chars(GTK_LABEL(l), 12);
	gtk_label_set_max_width_chars(GTK_LABEL(l), 24);
	gtk_list_item_set_child(item, l);
}

static void item_bind(GtkSignalListItemFactory *f, GtkListItem *item, gpointer data)
{
	GtkStringObject *so = gtk_list_item_get_item(item);

	(void)f;
	(void)data;
	gtk_label_set_text(GTK_LABEL(gtk_list_item_get_child(item)),
			   so ? gtk_string_object_get_string(so) : "");
}

static GtkListItemFactory *station_item_factory(void)
{
	GtkListItemFactory *f = gtk_signal_list_item_factory_new();

	g_signal_connect(f, "setup", G_CALLBACK(item_setup), NULL);
	g_signal_connect(f, "bind", G_CALLBACK(item_bind), NULL);
	return f;
}

GtkWidget *station_panel_new(struct gui *g)
{
	struct gui_station *st = &g->station;
	GtkWidget *box = gtk_box_new(GTK_ORIENTATION_VERTICAL, 4), *row, *l;
	char *m;

	st->worker = station_worker_new(station_on_event, g);
	l = gtk_label_new(NULL);
	m = g_markup_printf_escaped("<b>%s</b>", "From a station");
	gtk_label_set_markup(GTK_LABEL(l), m);
	g_free(m);
	gtk_label_set_xalign(GTK_LABEL(l), 0);
	gtk_widget_set_margin_top(l, 8);
	gtk_box_append(GTK_BOX(box), l);

	row = gtk_box_new(GTK_ORIENTATION_HORIZONTAL, 4);
	st->names = gtk_string_list_new(NULL);
	st->list = gtk_drop_down_new(G_LIST_MODEL(st->names), NULL);
	gtk_drop_down_set_factory(GTK_DROP_DOWN(st->list), station_item_factory());
	gtk_widget_set_tooltip_text(st->list, "stations on USB and the serial ports named with "
				    "--port or $" STATION_PORT_ENV);
	gtk_widget_set_hexpand(st->list, TRUE);
	g_signal_connect(st->list, "notify::selected", G_CALLBACK(on_selected), g);
	st->refresh = gtk_button_new_from_icon_name("view-refresh-symbolic");
	gtk_widget_set_tooltip_text(st->refresh, "look for stations again");
	gtk_box_append(GTK_BOX(row), st->list);
	gtk_box_append(GTK_BOX(row), st->refresh);
	gtk_box_append(GTK_BOX(box), row);

	st->status = gtk_label_new("");
	gtk_label_set_xalign(GTK_LABEL(st->status), 0);
	gtk_label_set_wrap(GTK_LABEL(st->status), TRUE);
	gtk_label_set_selectable(GTK_LABEL(st->status), TRUE);
	gtk_widget_set_focusable(st->status, FALSE);
	gtk_box_append(GTK_BOX(box), st->status);

	row = gtk_box_new(GTK_ORIENTATION_HORIZONTAL, 4);
	st->scan = gtk_button_new_with_label("Scan");
	gtk_widget_set_tooltip_text(st->scan, "start a scan, then download it and open it here; "
				    "a station that needs the operator's confirmation waits for its "
				    "scan button");
	st->download = gtk_button_new_with_label("Download newest");
	g_signal_connect(st->refresh, "clicked", G_CALLBACK(on_refresh), g);
	g_signal_connect(st->scan, "clicked", G_CALLBACK(on_scan), g);
	g_signal_connect(st->download, "clicked", G_CALLBACK(on_download), g);
	gtk_box_append(GTK_BOX(row), st->scan);
	gtk_box_append(GTK_BOX(row), st->download);
	gtk_box_append(GTK_BOX(box), row);

	row = gtk_box_new(GTK_ORIENTATION_HORIZONTAL, 4);
	st->progress = gtk_progress_bar_new();
	gtk_progress_bar_set_show_text(GTK_PROGRESS_BAR(st->progress), TRUE);
	gtk_progress_bar_set_text(GTK_PROGRESS_BAR(st->progress), "");
	gtk_widget_set_hexpand(st->progress, TRUE);
	gtk_widget_set_valign(st->progress, GTK_ALIGN_CENTER);
	st->cancel = gtk_button_new_with_label("Cancel");
	g_signal_connect(st->cancel, "clicked", G_CALLBACK(on_cancel), g);
	gtk_box_append(GTK_BOX(row), st->progress);
	gtk_box_append(GTK_BOX(row), st->cancel);
	gtk_box_append(GTK_BOX(box), row);

	st->box = box;
	station_sensitive(g);
	return box;
}

void station_panel_refresh(struct gui *g)
{
	station_start(g, STATION_JOB_LIST);
}

void station_panel_free(struct gui *g)
{
	station_worker_free(g->station.worker);
	g->station.worker = NULL;
}

GtkWidget *station_panel_widget(struct gui *g, const char *name)
{
	struct gui_station *st = &g->station;

	if (!strcmp(name, "station-list")) return st->list;
	if (!strcmp(name, "station-refresh")) return st->refresh;
	if (!strcmp(name, "station-scan")) return st->scan;
	if (!strcmp(name, "station-download")) return st->download;
	if (!strcmp(name, "station-cancel")) return st->cancel;
	return NULL;
}

void station_panel_dump(struct gui *g, struct cJSON *o)
{
	struct gui_station *st = &g->station;
	cJSON *a = cJSON_AddObjectToObject(o, "station"), *list;
	guint sel = gtk_drop_down_get_selected(GTK_DROP_DOWN(st->list));

	list = cJSON_AddArrayToObject(a, "stations");
	for (int i = 0; i < st->n; i++) {
		cJSON *e = cJSON_CreateObject();

		cJSON_AddStringToObject(e, "name", gtk_string_list_get_string(st->names, (guint)i));
		cJSON_AddStringToObject(e, "text", st->text[i]);
		cJSON_AddStringToObject(e, "port", st->where[i].port);
		cJSON_AddNumberToObject(e, "busnum", st->where[i].busnum);
		cJSON_AddNumberToObject(e, "devnum", st->where[i].devnum);
		cJSON_AddBoolToObject(e, "answered", st->ok[i]);
		cJSON_AddItemToArray(list, e);
	}
	cJSON_AddNumberToObject(a, "selected", sel < (guint)st->n ? (double)sel : -1);
	cJSON_AddBoolToObject(a, "busy", station_worker_busy(st->worker));
	cJSON_AddBoolToObject(a, "waiting_operator", st->waiting);
	cJSON_AddStringToObject(a, "status", st->last_text);
	cJSON_AddStringToObject(a, "op", st->op);
	cJSON_AddNumberToObject(a, "done", (double)st->done);
	cJSON_AddNumberToObject(a, "total", (double)st->total);
	cJSON_AddNumberToObject(a, "last_rc", st->last_rc);
	cJSON_AddStringToObject(a, "last_download", st->last_path);
	cJSON_AddStringToObject(a, "scan_dir", st->scan_dir);
}
