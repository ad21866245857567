/* session.h - one fitting session: model + texture + correspondences + templates, and every user operation on it.
 *
 * The CLI, the tests and the GTK4 GUI share this core: everything a user
 * does is one session_* call, and every mutating call can be undone
 * (session_undo / session_redo; the history lives in the session).
 *
 * State split:
 * - the inputs, loaded once: model mesh + annotations, texture image,
 *   scan metadata (optional: without it the texture is a plain photo);
 * - the small user state (struct session_state), what undo snapshots:
 *   correspondences (model vertex <-> texture pixel), the segmented lines
 *   marked on the texture, the model vertices picked but not yet
 *   associated, template parameter overrides, the association mode;
 * - the results (struct session_result), derived by session_fit() /
 *   session_remap(): the deformed mesh with its texture coordinates and
 *   the residual report. Any change of the user state marks them stale.
 *
 * Texture points are in pixels (x right, y down, common/image.h).
 * Correspondence ids are stable (never reused within a session) so that
 * the GUI can keep references across undo/redo.
 *
 * Association modes (METHOD.md): SESSION_ASSOC_SIDES: mark all points on one
 * side, then all on the other in the same order, then session_associate();
 * SESSION_ASSOC_PAIRWISE: each model pick is paired at once with the oldest
 * unpaired texture point (or each texture point with the oldest pending
 * pick), in whichever order they are given.
 *
 * Not thread-safe: one thread (the GUI's main loop) owns a session.
 */
#ifndef HOST_SESSION_H
#define HOST_SESSION_H

#include <stddef.h>
#include <stdint.h>

#include "common/errbuf.h"
#include "common/image.h"
#include "common/scanmeta.h"
#include "host/head/annot.h"
#include "host/mesh/mesh.h"
#include "host/geom/project.h"
#include "host/fit/residual.h"

#define SESSION_PATH_MAX      1024
#define SESSION_MAX_CORR      4096	/* correspondences per session */
#define SESSION_MAX_LINES     512
#define SESSION_MAX_LINE_PTS  1024
#define SESSION_MAX_TPARAMS   256
#define SESSION_NAME_MAX      32
#define SESSION_MIN_CORR      3		/* fewest correspondences a fit accepts */
#define SESSION_NO_CORR       0		/* "no correspondence" id */

enum session_assoc { SESSION_ASSOC_PAIRWISE = 0, SESSION_ASSOC_SIDES };

/* The fit's stages, in the order they run (session_fit):
 * place     yaw, axis, height and width/height/depth scale to the marks' rays
 *           (host/fit/fit_place.h; a photo: its camera by DLT);
 * shape     the head's shape space (host/fit/fit_shape.h);
 * deform    free-form deformation of the whole mesh onto the rays
 *           (host/fit/freeform.h);
 * templates the Equation 2 mouth and eye curves (host/fit/template.h).
 * The texture mapping from the improved model's own projection, with the
 * Delaunay feature patches carrying what remains, always follows. */
enum session_stage {
	SESSION_STAGE_PLACE = 0, SESSION_STAGE_SHAPE, SESSION_STAGE_DEFORM,
	SESSION_STAGE_TEMPLATES, SESSION_STAGES
};
#define SESSION_STAGES_ALL ((1u << SESSION_STAGES) - 1)
/* What runs unless the user chooses: every stage but shape, whose landmark
 * modes lowered the pixel residual but raised the 3D landmark error on the
 * truth subjects (make bench-fit); it stays available (--stages all). */
#define SESSION_STAGES_DEFAULT SESSION_STAGES_ALL

/* Which stages run, and their parameters (part of the undoable state). */
struct session_stages {
	uint32_t mask;			/* bit (1 << enum session_stage); 0: default */
	double huber_mm;		/* robust loss threshold; 0: FIT_HUBER_MM */
};

struct session_corr {
	uint32_t id;		/* > 0, stable */
	uint32_t vertex;	/* model vertex id */
	double x, y;		/* texture pixel */
};

struct session_point {
	double x, y;
	uint32_t corr;		/* id of the correspondence it makes, or 0 */
};

/* A segmented line on the texture: the order of its points is the order in
 * which they are associated with model picks. */
struct session_line {
	uint32_t n;
	struct session_point *pts;	/* owned */
	int finished;			/* ended by session_line_finish() */
};

/* A user override of one template parameter, e.g. curve "mouth_upper1"
 * (annot_curve_name()), name "w". */
struct session_tparam {
	char curve[SESSION_NAME_MAX];
	char name[SESSION_NAME_MAX];
	double value;
};

struct session_state {
	uint32_t ncorr;
	struct session_corr *corr;	/* owned, in creation order */
	uint32_t nlines;
	struct session_line *lines;	/* owned */
	uint32_t npending;
	uint32_t *pending;		/* picked model vertices not yet paired */
	uint32_t ntparams;
	struct session_tparam *tparams;
	uint32_t next_id;
	enum session_assoc assoc;
	struct session_stages stages;
};

/* Residuals (pixels) between where the model's feature vertices land on the
 * texture and the marked points. */
struct session_residual {
	char name[SESSION_NAME_MAX];	/* "mouth", "eye_right", ... "overall" */
	uint32_t n;
	double rms_before, rms_after;	/* before / after template fitting */
	double max_after;
};

#define SESSION_MAX_RESIDUALS 16
#define SESSION_CHANGE_MAX    256

/* What one stage did: the marked vertices' distances to their rays (mm),
 * the residual (px) after it, overall and per organ, and what it changed,
 * for people. */
struct session_stage_report {
	int ran;
	double ray_median_mm, ray_max_mm;
	double rms_px;
	double organ_rms_px[RESIDUAL_GROUPS];	/* by enum residual_group */
	uint32_t organ_n[RESIDUAL_GROUPS];	/* 0: no mark of that organ */
	uint32_t nsuspect;		/* marks farther than 3 Huber thresholds */
	char change[SESSION_CHANGE_MAX];
};

struct session_result {
	int valid;			/* 0: stale or never fitted */
	struct mesh mesh;		/* deformed model with uv (owned) */
	uint32_t nres;
	struct session_residual res[SESSION_MAX_RESIDUALS];	/* last is "overall" */
	int metric;			/* 1: cylinder from scan metadata */
	uint32_t nmapped;		/* vertices mapped through the feature patches */
	char method[128];		/* how the mapping was made, for people */
	struct session_stage_report stage[SESSION_STAGES];
	double ray_median_mm_before, ray_max_mm_before;	/* the unfitted model */
	/* what the Delaunay patches still correct at the marks (px): the
	 * method's feedback number, small when the model fits */
	double patch_mean_px, patch_max_px;
	struct project proj;		/* the fitted projection (pose) */
};

struct undo;
struct session_fitcache;

struct session {
	char model_path[SESSION_PATH_MAX];	/* "" = the built-in generic head */
	char annot_path[SESSION_PATH_MAX];	/* "" = beside the model / built in */
	char texture_path[SESSION_PATH_MAX];
	char meta_path[SESSION_PATH_MAX];	/* "" = no scan metadata */
	struct mesh model;
	struct annotations annot;
	int has_annot;
	struct image texture;
	struct scan_meta meta;
	int has_meta;
	struct session_state st;
	struct session_result result;
	struct undo *undo;
	struct session_fitcache *cache;	/* factored deformation etc. (owned) */
};

/* Constructors / inputs ------------------------------------------------- */

/* An empty session with an undo history. NULL + errno. */
struct session *session_new(void);
void session_free(struct session *s);	/* accepts NULL */

/* Loads the model (NULL or "" = the built-in generic head) with its
 * annotations (annot_path NULL = found beside the model). Resets the user
 * state and history. 0 or negative errno, detail in eb. */
int session_load_model(struct session *s, const char *model_path,
		       const char *annot_path, struct errbuf *eb);
/* Loads the texture and, when meta_path is given, the scan metadata (checked
 * against the texture size). meta_path NULL: looks for T with its extension
 * replaced by .json, then T.json, then scan.json in T's directory. */
int session_load_texture(struct session *s, const char *texture_path,
			 const char *meta_path, struct errbuf *eb);

/* Correspondences ------------------------------------------------------- */

int session_corr_add(struct session *s, uint32_t vertex, double x, double y,
		     uint32_t *id, struct errbuf *eb);
int session_corr_move(struct session *s, uint32_t id, double x, double y,
		      struct errbuf *eb);
int session_corr_set_vertex(struct session *s, uint32_t id, uint32_t vertex,
			    struct errbuf *eb);
/* Deletes the correspondence and the line point that made it. */
int session_corr_delete(struct session *s, uint32_t id, struct errbuf *eb);
/* Index in st.corr of id, or -1. */
int session_corr_find(const struct session *s, uint32_t id);
/* Replaces all correspondences at once (one undo step); lines are cleared. */
int session_corr_set_all(struct session *s, const struct session_corr *c, uint32_t n,
			 struct errbuf *eb);

/* Segmented lines on the texture ----------------------------------------- */

/* Adds a point to the open line (a new line if none is open). In pairwise
 * mode it is paired at once with the oldest pending pick. *line / *index
 * (may be NULL) receive where it went. */
int session_line_add_point(struct session *s, double x, double y, uint32_t *line,
			   uint32_t *index, struct errbuf *eb);
/* Adds the last point and ends the line (the right click of METHOD.md). */
int session_line_finish(struct session *s, double x, double y, struct errbuf *eb);
/* Drags a point; its correspondence moves with it. */
int session_line_move_point(struct session *s, uint32_t line, uint32_t index,
			    double x, double y, struct errbuf *eb);
/* Removes a point and its correspondence; an emptied line is removed. */
int session_line_delete_point(struct session *s, uint32_t line, uint32_t index,
			      struct errbuf *eb);

/* Model side and association ------------------------------------------- */

/* Marks a model vertex as the next feature point. */
int session_pick_vertex(struct session *s, uint32_t vertex, struct errbuf *eb);
/* Drops the newest pending pick. */
int session_pick_undo_last(struct session *s, struct errbuf *eb);
int session_set_assoc_mode(struct session *s, enum session_assoc mode,
			   struct errbuf *eb);
/* Sides mode: pairs the pending picks in order with the unpaired line points
 * in order; the counts must match (else -EINVAL saying both counts). */
int session_associate(struct session *s, struct errbuf *eb);

/* The vertex a click picks: the ray (model space) is intersected with the
 * current (deformed if fitted) mesh; the nearest hit triangle's vertex
 * nearest to the hit point. Returns 0, -ENOENT (the ray misses). Does not
 * change the session. t (may be NULL): distance along dir to the hit. */
int session_pick_ray(const struct session *s, const double origin[3],
		     const double dir[3], uint32_t *vertex, double *t);

/* Templates and fitting -------------------------------------------------- */

/* Chooses the stages session_fit runs (mask of 1 << enum session_stage; 0
 * is refused) and the Huber threshold (mm; 0 = default, else 0.1..50). One
 * undo step. */
int session_set_stages(struct session *s, uint32_t mask, double huber_mm, struct errbuf *eb);
/* "place", "shape", "deform", "templates"; NULL out of range. */
const char *session_stage_name(enum session_stage st);
/* Parses a comma-separated list of stage names ("all" = every stage) into a
 * mask. Returns 0 or -EINVAL naming the unknown word. */
int session_stages_parse(const char *list, uint32_t *mask, struct errbuf *eb);

/* The model's own scale, kept among the parameter overrides as target
 * SESSION_SCALE_TARGET with parameter "width", "height" or "depth" (model
 * axes x, y, z): a factor in [SESSION_SCALE_MIN, SESSION_SCALE_MAX] applied
 * after placement and shape (so session_remap follows it), about the
 * centroid of the marked vertices; the free-form deformation and the
 * templates then work on the scaled model. Unset: 1. */
#define SESSION_SCALE_TARGET "model"
#define SESSION_SCALE_MIN    0.8
#define SESSION_SCALE_MAX    1.25
#define SESSION_SCALE_AXES   3
/* "width", "height", "depth"; NULL out of range. */
const char *session_scale_name(int axis);
/* The factor along axis (1 when not set). */
double session_scale(const struct session *s, int axis);
/* Checks one override as session_set_tparam does: the model's scale
 * (SESSION_SCALE_TARGET) or a template parameter (template_param_check). */
int session_param_check(const struct session *s, const char *target, const char *name,
			double value, struct errbuf *eb);

/* Sets (or with isnan(value) removes) one template parameter override, or
 * the model's scale (target SESSION_SCALE_TARGET). One undo step. */
int session_set_tparam(struct session *s, const char *curve, const char *name,
		       double value, struct errbuf *eb);
/* Removes every parameter override (the templates' and the model's scale)
 * in one undo step; -ENOENT when none is set. */
int session_reset_tparams(struct session *s, struct errbuf *eb);
/* Fits the templates to the correspondences, deforms the model, maps the
 * texture and fills s->result. Needs >= SESSION_MIN_CORR correspondences
 * that are not collinear on the texture, or scan metadata (then the metric
 * cylinder alone maps the model). */
int session_fit(struct session *s, struct errbuf *eb);
/* Re-solves after any edit (a mark moved, added or deleted, a template
 * parameter set), keeping only the last fit's placement and shape: the
 * free-form deformation is re-solved on them (back-substituted from its
 * factorisation when the marked vertex set is unchanged), the templates are
 * re-fitted to the current marks with the current overrides on that mesh,
 * and the texture re-mapped. So the result reflects the current state, as
 * session_fit would with placement and shape frozen: with the marks and
 * overrides of the last fit it is exactly session_fit's result. The
 * templates' regions and weights are measured once per placement and shape
 * (on the placed and shaped model, whose template change is added to the
 * free-form result), which keeps this the GUI's per-edit path (make
 * bench-fit-time: re-solve <= 16 ms on the ICT head). Without a previous
 * fit it is session_fit. */
int session_remap(struct session *s, struct errbuf *eb);

/* Where the metric cylinder of the scan metadata puts the model's 68
 * landmarks (texture pixels); known[i] says whether landmark i exists.
 * Returns the number known, or -EINVAL without metadata. */
int session_predict_landmarks(const struct session *s, double px[][2], int *known,
			      struct errbuf *eb);

/* Per-organ residuals of the current result (s->result, valid): the
 * marked vertices' distances to their marks' rays in mm (RMS and median),
 * with the pixel figures of s->result.res, by enum residual_group; the
 * last row (index RESIDUAL_GROUPS) is every mark. n == 0: no mark there. */
struct session_organ_mm {
	uint32_t n;
	double rms_mm, median_mm, max_mm;
};
int session_residuals_mm(const struct session *s,
			 struct session_organ_mm out[RESIDUAL_GROUPS + 1], struct errbuf *eb);
/* The residual field of the current result: per vertex, how far (texture
 * px) the final mapping is from the fitted model's own projection, i.e.
 * what the feature patches correct there (0 where the model explains the
 * texture). field: result.mesh.nverts doubles. */
int session_residual_field(const struct session *s, double *field, struct errbuf *eb);

/* Adds n correspondences at once (one undo step), e.g. accepted automatic
 * landmarks; each is checked like session_corr_add, and none is added when
 * one is refused. ids (may be NULL) receive their ids. */
int session_corr_add_many(struct session *s, const struct session_corr *c, uint32_t n,
			  uint32_t *ids, struct errbuf *eb);

/* Checks the correspondences: count, finite, vertex ids in range, texture
 * points inside the image, not all collinear. */
int session_check_corr(const struct session *s, struct errbuf *eb);

/* Undo / redo -------------------------------------------------------------- */

/* Return 0, or -ENOENT when there is nothing to undo/redo; *label (may be
 * NULL) names the operation reverted/repeated (valid until the next call). */
int session_undo(struct session *s, const char **label);
int session_redo(struct session *s, const char **label);

/* Persistence (session_json.c) ------------------------------------------- */

#define SESSION_FORMAT_NAME    "scanfit-session"
#define SESSION_FORMAT_VERSION 1
#define SESSION_MAX_FILE       (256u * 1024 * 1024)

/* Saves atomically (temp file + rename) as versioned JSON. */
int session_save(const struct session *s, const char *path, struct errbuf *eb);
/* Serialises to a malloc'ed JSON string (caller frees). */
int session_to_json(const struct session *s, char **out, struct errbuf *eb);
/* Adds one stage's figures (ray_median_mm, ray_max_mm, rms_px,
 * suspect_marks, organs_px {organ: rms}, change) to the JSON object o: the
 * one layout of a stage in session files and in `scanfit fit --json`. */
struct cJSON;
void session_stage_to_json(struct cJSON *o, const struct session_stage_report *r);
/* Loads a session file: reloads the model, annotations, texture and
 * metadata it names, then the user state and results. Relative paths are
 * taken relative to the session file's directory. */
int session_load(struct session *s, const char *path, struct errbuf *eb);
/* Parses the user state and results from JSON text into s, whose inputs
 * must already be loaded (the fuzz target and tests use this directly).
 * name is used in messages. On error s->st is left unchanged. */
int session_state_from_json(struct session *s, const char *json, size_t len,
			    const char *name, struct errbuf *eb);

/* Correspondence files (session_corr.c) ---------------------------------
 * JSON: either a list or an object with a "correspondences" list; each item
 * is {"vertex": V, "x": X, "y": Y} (a model vertex id) or
 * {"landmark": L, "x": X, "y": Y} (a 68-point landmark id, mapped through
 * the model's annotations). X, Y in texture pixels. */
int session_corr_parse(const struct session *s, const char *json, size_t len,
		       const char *name, struct session_corr **out, uint32_t *n,
		       struct errbuf *eb);
int session_corr_load(struct session *s, const char *path, struct errbuf *eb);

/* Internals shared by session*.c (not for the GUI) ---------------------- */
void session_state_free(struct session_state *st);
int session_state_copy(struct session_state *dst, const struct session_state *src);
int session_state_pack(const struct session_state *st, void **blob, size_t *len);
int session_state_unpack(struct session_state *st, const void *blob, size_t len);
void session_result_clear(struct session_result *r);
void session_fitcache_free(struct session_fitcache *fc);	/* accepts NULL */

#endif
