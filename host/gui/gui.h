/* gui.h - scanfit-gtk, the GTK4 fitting application: the state its parts share.
 *
 * One window: the texture view (texview.c, GtkDrawingArea + cairo), the 3D
 * view (modelview.c, GtkGLArea running host/render/render.c), the side panel
 * (panel.c). Every user action is one session_* call (host/session/session.h)
 * made by gui_do(), which reports errors in the window's banner and, on
 * success, calls gui_changed(): the mapping is re-solved (session_remap),
 * both views redraw and the panel follows the state. Everything runs on the
 * GTK main loop; the session is never touched from another thread.
 */
#ifndef HOST_GUI_H
#define HOST_GUI_H

#include <gtk/gtk.h>

#include "common/errbuf.h"
#include "host/render/render.h"
#include "host/session/session.h"
#include "host/gui/station_worker.h"
#include "host/station/station_client.h"

#ifndef GUI_APP_ID	/* defined once, in host/gui/gui.mk (GUI_ID) */
#error "GUI_APP_ID comes from host/gui/gui.mk"
#endif
#define GUI_APP_NAME   "ScanFit"
#define GUI_DRAG_PX    4.0	/* a press that moves less is a click */
#define GUI_HIT_PX     7.0	/* how near a texture point a press grabs it */
#define GUI_ZOOM_MIN   0.05
#define GUI_ZOOM_MAX   64.0
#define GUI_ZOOM_STEP  1.25

/* The texture view: window = (texture - origin) * zoom. */
struct gui_texview {
	GtkWidget *area;
	cairo_surface_t *surface;	/* the texture as cairo RGB24, or NULL */
	double zoom, ox, oy;		/* origin: texture pixel at the widget's (0, 0) */
	int fitted;			/* zoom follows the widget size ("fit") */
	double mx, my;			/* pointer (widget px), mx < 0: outside */
	int sel_line, sel_index;	/* selected point, sel_line < 0: none */
	/* a drag in progress: a point (drag_line >= 0) or the view (pan) */
	int drag_line, drag_index, dragging;
	double drag_x0, drag_y0;	/* where the press was (widget px) */
	double drag_ox, drag_oy;	/* the view's origin then (pan) */
	double drag_px0, drag_py0;	/* the dragged point's position then */
	double drag_tx, drag_ty;	/* where the dragged point is now */
	int drag_button;
	int live_moved;			/* the drag has moved the point in the session */
	unsigned frames;
};

/* The 3D view. */
struct gui_modelview {
	GtkWidget *area;
	struct render_gl *gl;
	int scene_dirty;
	unsigned tex_gen;		/* counts texture (re)loads */
	unsigned tex_uploaded;		/* tex_gen + 1 of the texture on the GPU, 0: none */
	struct render_view view;
	double drag_az, drag_el;
	int dragging;
	unsigned frames;
	char gl_renderer[128];
	int residual_colours;		/* vertices coloured by the residual field */
	int ramp_on_gpu;		/* the colour ramp is the uploaded texture */
	struct image ramp;		/* residual 0 .. GUI_RESIDUAL_FULL_PX */
	double field_max_px, field_marks_max_px;	/* of the last coloured upload */
};
#define GUI_RESIDUAL_FULL_PX 10.0	/* residual drawn in the ramp's last colour */

/* A slider bound to one parameter override (session_set_tparam): the
 * model's scale or a template parameter. */
struct gui;
struct gui_slider {
	struct gui *g;
	GtkWidget *scale;
	char target[SESSION_NAME_MAX], name[SESSION_NAME_MAX];
	char test_name[2 * SESSION_NAME_MAX + 8];	/* "scale-height", "param-mouth.l_scale" */
	double rest, lo, hi;		/* shown when not overridden; the range */
	int live;			/* a drag's step is in the session (one undo step) */
};
#define GUI_SLIDERS_MAX 40
/* Automatic landmarks shown as suggestions (suggest.c). */
#define GUI_SUGGEST_MAX 68
struct gui_suggestion {
	int landmark;			/* 0..67, Multi-PIE order */
	uint32_t vertex;		/* the model's vertex of that landmark */
	double x, y;			/* texture px (the finder's, or moved by the user) */
};
struct gui_suggest {
	GtkWidget *box, *find, *accept_all, *status;
	struct gui_suggestion pt[GUI_SUGGEST_MAX];
	int n, sel;			/* sel: selected suggestion, -1 none */
	int drag;			/* the suggestion being dragged, -1 */
	double drag_x0, drag_y0;	/* its position at the press */
	int running;
	unsigned gen;			/* counts input changes: a job for older ones is dropped */
	double confidence;
};

struct gui_params {
	GtkWidget *box, *tbox, *reset;
	struct gui_slider sl[GUI_SLIDERS_MAX];
	int n, nscale;
	int pressed;			/* the slider a pointer button holds, -1 */
	int updating;
};

struct gui_panel {
	GtkWidget *box;
	GtkWidget *assoc_pairwise, *assoc_sides, *associate;
	GtkWidget *stage[SESSION_STAGES];
	GtkWidget *fit, *undo, *redo;
	GtkWidget *preset[3];		/* 3D view: front, three-quarter, profile */
	GtkWidget *counts, *residuals, *method, *colour_residual;
	int updating;			/* set while the panel follows the state */
};

/* Edit -> frame latency (latency.c), and where it went. */
enum latency_part {
	LATENCY_REMAP,		/* session_remap */
	LATENCY_UPLOAD,		/* the 3D view's scene to the GPU */
	LATENCY_DRAW_MODEL,	/* the 3D view's draw */
	LATENCY_DRAW_TEXTURE,	/* the texture view's draw */
	LATENCY_COMPOSE,	/* both views drawn -> after-paint (GSK renders the window) */
	LATENCY_PARTS
};
enum latency_kind {
	LATENCY_LIVE,		/* a step of an edit in progress (a point being dragged) */
	LATENCY_COMMIT,		/* an edit's end: one session change (undo step) */
};
struct gui_latency {
	enum latency_kind kind;	/* of the edit at t0 */
	gint64 t0;		/* the first edit not yet on screen (µs, monotonic); 0 none */
	int tv_drawn, mv_drawn;	/* each view has drawn since t0 */
	gint64 t_drawn;		/* when the second of them had */
	double cur[LATENCY_PARTS];	/* the parts of the edit in progress, ms */
	double *ms;		/* the samples, ms: total then the parts, per edit */
	unsigned n, cap;
	gulong after_paint;
};

#define GUI_STATIONS_MAX 32

/* The "From a station" panel (station_panel.c); its jobs run in worker. */
struct gui_station {
	GtkWidget *box, *list, *status, *refresh, *scan, *download, *progress, *cancel;
	GtkStringList *names;		/* where each station found is ("serial PATH") */
	struct station_worker *worker;
	struct station_where where[GUI_STATIONS_MAX];
	bool ok[GUI_STATIONS_MAX];	/* it answered when listed */
	char text[GUI_STATIONS_MAX][512];	/* its status line then */
	int n;
	const char *ports[STATION_WORKER_PORTS_MAX];	/* --port, $SCANFIT_PORT */
	int nports;
	char scan_dir[STATION_WORKER_PATH_MAX];		/* where downloads go */
	enum station_job_kind job;	/* the running or last job */
	int waiting;			/* the station waits for the operator */
	char op[16];
	uint64_t done, total;		/* the last progress */
	int last_rc;
	char last_text[512];
	char last_path[STATION_WORKER_FILE_MAX];	/* the last verified download */
};

struct gui {
	GtkApplication *app;
	GtkWindow *win;
	GtkWidget *banner, *status;
	GtkWidget *side_scroll;		/* the side panel's scrolled window */
	GtkWidget *shortcuts;		/* the keyboard shortcuts window (Ctrl+?) */
	GMenu *recent_menu;		/* File > Open recent (recent.c) */
	char where_pending[80];		/* a "where" answered after the panel scrolled */
	gulong where_handler;
	char snapshot_pending[SESSION_PATH_MAX];	/* a snapshot taken after the next frame */
	gulong snapshot_handler;
	struct session *s;
	char session_path[SESSION_PATH_MAX];
	int dirty;			/* changed since opened / saved */
	unsigned changes;		/* session changes since start */
	struct gui_texview tv;
	struct gui_modelview mv;
	struct gui_panel panel;
	struct gui_params params;
	struct gui_suggest suggest;
	struct gui_station station;
	struct gui_latency lat;
	const char *state_path;		/* $SCANFIT_GTK_STATE: Ctrl+Alt+D writes here */
	int test_io;			/* --test-stdio: commands in, events out */
	int closing;			/* the window is being destroyed: its widgets are gone */
	int ready_sent;
	unsigned remaps;		/* session_remap calls that succeeded */
	double remap_last_ms, remap_max_ms;
	GIOChannel *test_in;
};

/* gui_app.c */
/* Runs session operation rc's aftermath: on success gui_changed(label),
 * else the banner shows "what: eb". Returns rc. */
int gui_did(struct gui *g, int rc, const struct errbuf *eb, const char *what,
	    const char *label);
/* The state changed (one session call): re-map, redraw, follow in the panel. */
void gui_changed(struct gui *g, const char *label);
/* A step of an edit in progress (a point being dragged): re-map and redraw
 * only; the edit's end calls gui_did. */
void gui_live(struct gui *g);
/* Shows a message in the banner (error = 1: styled as an error); NULL clears. */
void gui_banner(struct gui *g, int error, const char *fmt, ...)
	__attribute__((format(printf, 3, 4)));
/* Loads the inputs: model (NULL: built-in), texture (NULL: keep), session. */
int gui_open_model(struct gui *g, const char *model, const char *annot);
int gui_open_texture(struct gui *g, const char *texture, const char *meta);
int gui_open_session(struct gui *g, const char *path);
int gui_save(struct gui *g, const char *path);
/* Writes the fitted model with its texture (format by extension, export.h);
 * fits first when the result is stale, as scanfit export does. */
int gui_export(struct gui *g, const char *path);
void gui_undo(struct gui *g);
void gui_redo(struct gui *g);
void gui_fit(struct gui *g);

struct cJSON;
/* gui_actions.c: menus, accelerators and file choosers. */
void gui_actions_install(struct gui *g);
GMenuModel *gui_menubar_model(GMenuModel *recent);

/* shortcuts.c: the keyboard shortcuts window (Ctrl+?) */
void shortcuts_install(struct gui *g);
void shortcuts_dump(struct gui *g, struct cJSON *o);

/* recent.c: files by kind, recent files, files dropped onto the window */
#define GUI_RECENT_MAX 10
enum gui_file_kind { GUI_FILE_UNKNOWN = 0, GUI_FILE_TEXTURE, GUI_FILE_MODEL, GUI_FILE_SESSION,
		     GUI_FILE_META };
/* By extension; a .json is a session when it says so, else scan metadata. */
enum gui_file_kind gui_file_kind(const char *path);
/* Opens what paths are: a session; or a model and/or a texture with its
 * metadata. Errors in the banner. */
int gui_open_files(struct gui *g, const char *const *paths, int n);
void recent_add(struct gui *g, const char *path, enum gui_file_kind kind);
void recent_install(struct gui *g);	/* the action, the menu, the drop target */
void recent_dump(struct gui *g, struct cJSON *o);	/* "recent": [paths as in the menu] */

/* texview.c */
GtkWidget *texview_new(struct gui *g);
void texview_texture_changed(struct gui *g);	/* the texture image was (re)loaded */
void texview_zoom_at(struct gui *g, double factor, double wx, double wy);
void texview_zoom_fit(struct gui *g);
void texview_zoom_set(struct gui *g, double zoom, double wx, double wy);
void texview_to_widget(const struct gui *g, double tx, double ty, double *wx, double *wy);
void texview_from_widget(const struct gui *g, double wx, double wy, double *tx, double *ty);
void texview_delete_selected(struct gui *g);

/* modelview.c */
GtkWidget *modelview_new(struct gui *g);
void modelview_scene_changed(struct gui *g);	/* mesh, mapping or points changed */
void modelview_reset(struct gui *g, double azimuth_deg);
/* Widget coordinates of model vertex v in the 3D view; -ERANGE if behind,
 * -EINVAL before the first frame. */
int modelview_vertex_to_widget(struct gui *g, uint32_t v, double *wx, double *wy);

/* panel.c */
GtkWidget *panel_new(struct gui *g);
void panel_update(struct gui *g);
/* A panel control by its test name ("fit", "undo", "redo", "associate",
 * "assoc-pairwise", "assoc-sides", "stage-NAME", "view-front",
 * "view-three-quarter", "view-profile"), or NULL. */
GtkWidget *panel_widget(struct gui *g, const char *name);

struct cJSON;
/* params.c: model scale and template parameter sliders */
GtkWidget *params_new(struct gui *g);
void params_model_changed(struct gui *g);	/* rebuilds the template sliders */
void params_update(struct gui *g);		/* the sliders follow the state */
GtkWidget *params_widget(struct gui *g, const char *name);	/* by test name, or NULL */
void params_dump(struct gui *g, struct cJSON *o);	/* "params": [...] */

/* suggest.c: automatic landmarks as suggestions */
GtkWidget *suggest_panel_new(struct gui *g);
void suggest_start(struct gui *g);		/* runs the finder in a worker thread */
void suggest_clear(struct gui *g);		/* the inputs changed */
void suggest_update(struct gui *g);		/* the state changed */
int suggest_hit(const struct gui *g, double wx, double wy);	/* index under the pointer, -1 */
void suggest_select(struct gui *g, int i);
void suggest_move(struct gui *g, int i, double x, double y);	/* texture px */
int suggest_accept(struct gui *g, int i);	/* one session_corr_add */
void suggest_reject(struct gui *g, int i);
void suggest_draw(struct gui *g, cairo_t *cr);
GtkWidget *suggest_widget(struct gui *g, const char *name);	/* "suggest-find", "suggest-accept-all" */
void suggest_dump(struct gui *g, struct cJSON *o);	/* "suggestions": {...} */

/* station_panel.c */
GtkWidget *station_panel_new(struct gui *g);
/* Looks for stations again (in the worker; the list fills as they answer). */
void station_panel_refresh(struct gui *g);
/* Cancels a running job and waits for its thread (after the main loop). */
void station_panel_free(struct gui *g);
/* "station-list", "station-refresh", "station-scan", "station-download",
 * "station-cancel", or NULL. */
GtkWidget *station_panel_widget(struct gui *g, const char *name);
/* Adds "station": {...} (stations, busy, progress, last download) to o. */
struct cJSON;
void station_panel_dump(struct gui *g, struct cJSON *o);

/* latency.c: edit -> new frame, measured on the window's frame clock */
void latency_start(struct gui *g);		/* once the window is realised */
void latency_edit(struct gui *g, enum latency_kind kind);	/* at the start of an edit's handler */
void latency_view_drawn(struct gui *g, int model_view);	/* at the end of a view's draw */
void latency_part(struct gui *g, enum latency_part part, double ms);	/* time spent in a part */
void latency_reset(struct gui *g);
/* Samples so far of edits of kind (-1: all): count, p50, p95 (nearest
 * rank) and max in ms of the total (col 0) or of part col - 1. */
int latency_stats(struct gui *g, int kind, int col, unsigned *n, double *p50, double *p95,
		  double *max);
void latency_free(struct gui *g);

/* gui_test.c: the test hook and the state dump. */
/* Writes the session JSON + view state to path (atomically). 0 or -errno. */
int gui_state_dump(struct gui *g, const char *path, struct errbuf *eb);
void gui_test_start(struct gui *g);
/* One event line on stdout with --test-stdio ("frame model 3"). */
void gui_test_event(struct gui *g, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
/* Widget point -> window (X11 surface) coordinates, for xdotool. */
void gui_widget_to_window(struct gui *g, GtkWidget *w, double x, double y, double *X, double *Y);

#endif
