/* render_egl.c - headless rendering: EGL surfaceless context, an FBO, readback. */
#include <errno.h>
#include <stdlib.h>
#include <string.h>

#include <EGL/egl.h>
#include <EGL/eglext.h>
#include <GLES3/gl3.h>

#include "host/render/render.h"

#ifndef EGL_PLATFORM_SURFACELESS_MESA
#define EGL_PLATFORM_SURFACELESS_MESA 0x31DD
#endif

#define RENDER_EGL_MAX_DIM 8192
#define RENDER_EGL_SAMPLES 4

struct render_egl {
	EGLDisplay dpy;
	EGLContext ctx;
	int width, height;
	GLuint fbo_ms, rb_color_ms, rb_depth_ms;	/* multisampled target */
	GLuint fbo, rb_color;				/* resolved target */
	struct render_gl *gl;
};

static EGLDisplay render_egl_display(void)
{
	PFNEGLGETPLATFORMDISPLAYEXTPROC get_ext;
	const char *ext = eglQueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS);

	if (!ext || !strstr(ext, "EGL_MESA_platform_surfaceless"))
		return EGL_NO_DISPLAY;
	get_ext = (PFNEGLGETPLATFORMDISPLAYEXTPROC)eglGetProcAddress("eglGetPlatformDisplayEXT");
	if (!get_ext)
		return EGL_NO_DISPLAY;
	return get_ext(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, NULL);
}

struct render_egl *render_egl_open(int width, int height, struct errbuf *eb)
{
	static const EGLint cfg_attr[] = {
		EGL_SURFACE_TYPE, EGL_PBUFFER_BIT,
		EGL_RENDERABLE_TYPE, EGL_OPENGL_ES3_BIT,
		EGL_NONE
	};
	static const EGLint ctx_attr[] = { EGL_CONTEXT_MAJOR_VERSION, 3, EGL_NONE };
	struct render_egl *e;
	EGLConfig cfg = NULL;
	EGLint ncfg = 0;
	GLint max_samples = 0;
	int samples;

	if (width <= 0 || height <= 0 || width > RENDER_EGL_MAX_DIM || height > RENDER_EGL_MAX_DIM) {
		errbuf_set(eb, -EINVAL, "render: image size %dx%d out of range 1..%d", width,
			   height, RENDER_EGL_MAX_DIM);
		errno = EINVAL;
		return NULL;
	}
	e = calloc(1, sizeof(*e));
	if (!e) {
		errno = ENOMEM;
		return NULL;
	}
	e->width = width;
	e->height = height;
	e->dpy = render_egl_display();
	if (e->dpy == EGL_NO_DISPLAY) {
		errbuf_set(eb, -ENODEV, "render: no EGL surfaceless display "
			   "(EGL_MESA_platform_surfaceless missing; install libegl-mesa0)");
		goto err;
	}
	if (!eglInitialize(e->dpy, NULL, NULL)) {
		errbuf_set(eb, -ENODEV, "render: eglInitialize failed (0x%x)", eglGetError());
		e->dpy = EGL_NO_DISPLAY;
		goto err;
	}
	if (!eglBindAPI(EGL_OPENGL_ES_API)) {
		errbuf_set(eb, -ENODEV, "render: EGL has no OpenGL ES");
		goto err;
	}
	if (!eglChooseConfig(e->dpy, cfg_attr, &cfg, 1, &ncfg) || ncfg < 1)
		cfg = NULL;	/* EGL_KHR_no_config_context: fine on Mesa */
	e->ctx = eglCreateContext(e->dpy, cfg, EGL_NO_CONTEXT, ctx_attr);
	if (e->ctx == EGL_NO_CONTEXT) {
		errbuf_set(eb, -ENODEV, "render: cannot create an OpenGL ES 3 context (0x%x)",
			   eglGetError());
		goto err;
	}
	if (!eglMakeCurrent(e->dpy, EGL_NO_SURFACE, EGL_NO_SURFACE, e->ctx)) {
		errbuf_set(eb, -ENODEV, "render: surfaceless eglMakeCurrent failed (0x%x)",
			   eglGetError());
		goto err;
	}

	glGetIntegerv(GL_MAX_SAMPLES, &max_samples);
	samples = max_samples < RENDER_EGL_SAMPLES ? max_samples : RENDER_EGL_SAMPLES;
	glGenRenderbuffers(1, &e->rb_color_ms);
	glBindRenderbuffer(GL_RENDERBUFFER, e->rb_color_ms);
	glRenderbufferStorageMultisample(GL_RENDERBUFFER, samples, GL_RGBA8, width, height);
	glGenRenderbuffers(1, &e->rb_depth_ms);
	glBindRenderbuffer(GL_RENDERBUFFER, e->rb_depth_ms);
	glRenderbufferStorageMultisample(GL_RENDERBUFFER, samples, GL_DEPTH_COMPONENT24,
					 width, height);
	glGenFramebuffers(1, &e->fbo_ms);
	glBindFramebuffer(GL_FRAMEBUFFER, e->fbo_ms);
	glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER,
				  e->rb_color_ms);
	glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER,
				  e->rb_depth_ms);
	if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE) {
		errbuf_set(eb, -EIO, "render: multisampled framebuffer incomplete");
		goto err;
	}
	glGenRenderbuffers(1, &e->rb_color);
	glBindRenderbuffer(GL_RENDERBUFFER, e->rb_color);
	glRenderbufferStorage(GL_RENDERBUFFER, GL_RGBA8, width, height);
	glGenFramebuffers(1, &e->fbo);
	glBindFramebuffer(GL_FRAMEBUFFER, e->fbo);
	glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER,
				  e->rb_color);
	if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE) {
		errbuf_set(eb, -EIO, "render: framebuffer incomplete");
		goto err;
	}
	e->gl = render_gl_new(1, eb);
	if (!e->gl)
		goto err;
	return e;
err:
	render_egl_close(e);
	errno = ENODEV;
	return NULL;
}

void render_egl_close(struct render_egl *e)
{
	if (!e)
		return;
	if (e->ctx != EGL_NO_CONTEXT && e->ctx) {
		render_gl_free(e->gl);
		if (e->fbo)
			glDeleteFramebuffers(1, &e->fbo);
		if (e->fbo_ms)
			glDeleteFramebuffers(1, &e->fbo_ms);
		GLuint rbs[3] = { e->rb_color, e->rb_color_ms, e->rb_depth_ms };
		glDeleteRenderbuffers(3, rbs);
		eglMakeCurrent(e->dpy, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
		eglDestroyContext(e->dpy, e->ctx);
	}
	/* The display is not terminated: EGL hands out the same display on
	 * every open, and terminating unloads Mesa's driver, whose few
	 * still-allocated blocks then show up as leaks in unknown modules. */
	eglReleaseThread();
	free(e);
}

struct render_gl *render_egl_gl(struct render_egl *e)
{
	return e->gl;
}

int render_egl_snapshot(struct render_egl *e, const struct render_view *v,
			struct image *img, struct errbuf *eb)
{
	uint8_t *rgba;
	int rc;

	glBindFramebuffer(GL_FRAMEBUFFER, e->fbo_ms);
	rc = render_gl_draw(e->gl, v, e->width, e->height);
	if (rc)
		return errbuf_set(eb, rc, "render: GL error while drawing");
	glBindFramebuffer(GL_READ_FRAMEBUFFER, e->fbo_ms);
	glBindFramebuffer(GL_DRAW_FRAMEBUFFER, e->fbo);
	glBlitFramebuffer(0, 0, e->width, e->height, 0, 0, e->width, e->height,
			  GL_COLOR_BUFFER_BIT, GL_NEAREST);
	glBindFramebuffer(GL_FRAMEBUFFER, e->fbo);
	rgba = malloc((size_t)e->width * e->height * 4);
	if (!rgba)
		return errbuf_set(eb, -ENOMEM, "render: out of memory for readback");
	glPixelStorei(GL_PACK_ALIGNMENT, 1);
	glReadPixels(0, 0, e->width, e->height, GL_RGBA, GL_UNSIGNED_BYTE, rgba);
	if (glGetError() != GL_NO_ERROR) {
		free(rgba);
		return errbuf_set(eb, -EIO, "render: glReadPixels failed");
	}
	rc = image_alloc(img, e->width, e->height, 3);
	if (rc) {
		free(rgba);
		return errbuf_set(eb, rc, "render: out of memory for the image");
	}
	/* GL rows are bottom first; images are top first */
	for (int y = 0; y < e->height; y++) {
		const uint8_t *s = rgba + (size_t)(e->height - 1 - y) * e->width * 4;
		uint8_t *d = img->pixels + (size_t)y * e->width * 3;
		for (int x = 0; x < e->width; x++) {
			d[3 * x] = s[4 * x];
			d[3 * x + 1] = s[4 * x + 1];
			d[3 * x + 2] = s[4 * x + 2];
		}
	}
	free(rgba);
	return 0;
}
