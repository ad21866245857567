/* render.h - draws a textured, lit head with optional overlays, with GL code
 * shared by the headless renderer (EGL surfaceless, render_egl.c) and the
 * GTK4 GtkGLArea GUI.
 *
 * The GL part (render.c) uses only the common subset of OpenGL ES 3.0 and
 * desktop OpenGL 3.3 core (VAOs, VBOs, GLSL 300 es / 330 core chosen at run
 * time), so a GtkGLArea context of either kind can run it. It needs a
 * current context on the calling thread for every render_gl_* call.
 *
 * Views: the camera looks at the centre of the mesh bounds from a direction
 * given by its azimuth around +Y: 0 deg = front (camera on +Z), 45 deg =
 * three-quarter (camera toward the subject's left, +X), 90 deg = profile
 * (camera on +X). +Y is up in every image.
 */
#ifndef HOST_RENDER_H
#define HOST_RENDER_H

#include <stdint.h>

#include "common/errbuf.h"
#include "common/image.h"
#include "host/mesh/mesh.h"

#define RENDER_AZ_FRONT          0.0
#define RENDER_AZ_THREE_QUARTER 45.0
#define RENDER_AZ_PROFILE       90.0

/* Polylines drawn over the model, e.g. the fitted template curves:
 * npoints 3D points (model units) split into strips by starts[]. */
struct render_polylines {
	uint32_t nstrips;
	const uint32_t *starts;		/* nstrips + 1 offsets into pts */
	const float *pts;		/* 3 * starts[nstrips] */
};

/* What one frame shows. Nothing is owned; the pointers must stay valid
 * for the duration of render_gl_set_scene() only (the data is copied). */
struct render_scene {
	const struct mesh *mesh;		/* positions, tris, uv/corner_uv */
	const struct image *texture;		/* NULL: plain grey skin */
	const float *points;			/* 3 * npoints feature points or NULL */
	uint32_t npoints;
	const struct render_polylines *curves;	/* NULL: none */
	/* 1: texture holds the same pixels as at the last render_gl_set_scene
	 * that uploaded one: it is not uploaded again (an interactive edit
	 * moves vertices and texture coordinates, not the image) */
	int texture_unchanged;
};

struct render_view {
	double azimuth_deg;	/* see above */
	double elevation_deg;	/* camera above the horizontal plane */
	double fov_deg;		/* vertical field of view; 0 = 25 deg */
	float background[3];	/* RGB 0..1 */
};

struct render_gl;

/* Compiles the shaders in the current context. es: 1 for an OpenGL ES 3
 * context, 0 for desktop GL 3.3 core. Returns NULL + errno, detail in eb. */
struct render_gl *render_gl_new(int es, struct errbuf *eb);
/* Releases the GL objects (needs the same context current); accepts NULL. */
void render_gl_free(struct render_gl *r);
/* Uploads the scene: un-indexes the triangles with per-corner texture
 * coordinates, computes smooth normals, uploads the texture (downscaled
 * when bigger than the context allows). 0 or negative errno. */
int render_gl_set_scene(struct render_gl *r, const struct render_scene *sc,
			struct errbuf *eb);
/* Draws into the currently bound framebuffer (viewport width x height). */
int render_gl_draw(struct render_gl *r, const struct render_view *v,
		   int width, int height);

/* The camera of a view (render_gl_draw's, for picking and for placing
 * things over the image): eye and unit basis in model units, the vertical
 * half field of view's tangent, width / height, and the column-major
 * model-view-projection matrix. */
struct render_camera {
	float eye[3], right[3], up[3], fwd[3];
	float tan_half_y, aspect;
	float mvp[16];
};

/* The camera render_gl_draw uses for v on a width x height viewport of the
 * uploaded scene. 0, or -EINVAL before a scene or for an empty viewport. */
int render_gl_camera(const struct render_gl *r, const struct render_view *v, int width,
		     int height, struct render_camera *c);
/* The ray (model space; dir not normalised) through viewport point
 * (px, py), pixels from the top-left corner. */
void render_camera_ray(const struct render_camera *c, double px, double py, int width,
		       int height, double origin[3], double dir[3]);
/* Where model point p lands in the viewport (pixels from the top-left).
 * 0, or -ERANGE when p is behind the camera. */
int render_camera_project(const struct render_camera *c, const float p[3], int width,
			  int height, double *px, double *py);

/* The headless renderer: an EGL surfaceless context and an FBO. */
struct render_egl;

/* Opens an offscreen target of width x height. NULL + errno (detail in eb:
 * no EGL display, no surfaceless platform, no GLES 3 context...). */
struct render_egl *render_egl_open(int width, int height, struct errbuf *eb);
void render_egl_close(struct render_egl *e);	/* accepts NULL */
/* The GL renderer living in e's context (owned by e). */
struct render_gl *render_egl_gl(struct render_egl *e);
/* Draws the view and reads it back into img (RGB, top row first; img is
 * allocated here, caller frees with image_free). */
int render_egl_snapshot(struct render_egl *e, const struct render_view *v,
			struct image *img, struct errbuf *eb);

#endif
