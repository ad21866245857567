/* render.c - the GL drawing of a textured, lit head (GLES 3.0 / GL 3.3 core subset). */
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

/* The GTK4 GUI builds this file with -DRENDER_USE_EPOXY (GtkGLArea's GL
 * loader); the headless build links libGLESv2 directly. */
#ifdef RENDER_USE_EPOXY
#include <epoxy/gl.h>
#else
#include <GLES3/gl3.h>
#endif

#include "host/render/render.h"

#ifndef GL_PROGRAM_POINT_SIZE
#define GL_PROGRAM_POINT_SIZE 0x8642
#endif

#define RENDER_DEFAULT_FOV  25.0
#define RENDER_POINT_PX     7.0f

struct render_gl {
	int es;
	GLuint prog_mesh, prog_flat;
	GLuint vao_mesh, vbo_mesh;	/* interleaved pos3 normal3 uv2 */
	GLuint vao_pts, vbo_pts;
	GLuint vao_lines, vbo_lines;	/* GL_LINES pairs */
	GLuint tex;
	int has_tex;
	GLsizei nmesh, npts, nlines;
	float center[3], radius;
	GLint u_mvp, u_model_light, u_tex, u_has_tex;
	GLint uf_mvp, uf_color, uf_psize;
};

static const char *vs_mesh =
	"in vec3 a_pos;\n"
	"in vec3 a_nrm;\n"
	"in vec2 a_uv;\n"
	"uniform mat4 u_mvp;\n"
	"out vec3 v_nrm;\n"
	"out vec2 v_uv;\n"
	"void main() {\n"
	"  v_nrm = a_nrm;\n"
	"  v_uv = vec2(a_uv.x, 1.0 - a_uv.y);\n" /* image rows are top first */
	"  gl_Position = u_mvp * vec4(a_pos, 1.0);\n"
	"}\n";

static const char *fs_mesh =
	"in vec3 v_nrm;\n"
	"in vec2 v_uv;\n"
	"uniform vec3 u_light;\n"
	"uniform sampler2D u_tex;\n"
	"uniform int u_has_tex;\n"
	"out vec4 o_color;\n"
	"void main() {\n"
	"  float len = length(v_nrm);\n"
	"  float d = len > 1e-6 ? abs(dot(v_nrm / len, u_light)) : 1.0;\n"
	"  float l = 0.35 + 0.65 * d;\n"
	"  vec3 base = u_has_tex != 0 ? texture(u_tex, v_uv).rgb : vec3(0.80, 0.72, 0.66);\n"
	"  o_color = vec4(base * l, 1.0);\n"
	"}\n";

static const char *vs_flat =
	"in vec3 a_pos;\n"
	"uniform mat4 u_mvp;\n"
	"uniform float u_psize;\n"
	"void main() {\n"
	"  gl_Position = u_mvp * vec4(a_pos, 1.0);\n"
	"  gl_Position.z -= 0.002 * gl_Position.w;\n" /* stay in front of the skin */
	"  gl_PointSize = u_psize;\n"
	"}\n";

static const char *fs_flat =
	"uniform vec3 u_color;\n"
	"out vec4 o_color;\n"
	"void main() { o_color = vec4(u_color, 1.0); }\n";

static GLuint render_compile(int es, GLenum type, const char *src, struct errbuf *eb)
{
	const char *hdr = es ? "#version 300 es\nprecision highp float;\n"
			     : "#version 330 core\n";
	const char *parts[2] = { hdr, src };
	GLuint sh = glCreateShader(type);
	GLint ok = 0;

	glShaderSource(sh, 2, parts, NULL);
	glCompileShader(sh);
	glGetShaderiv(sh, GL_COMPILE_STATUS, &ok);
	if (!ok) {
		char log[400] = "";
		glGetShaderInfoLog(sh, sizeof(log), NULL, log);
		errbuf_set(eb, -EINVAL, "render: shader compile failed: %s", log);
		glDeleteShader(sh);
		return 0;
	}
	return sh;
}

static GLuint render_link(int es, const char *vs, const char *fs, struct errbuf *eb)
{
	GLuint v = render_compile(es, GL_VERTEX_SHADER, vs, eb), f, p;
	GLint ok = 0;

	if (!v)
		return 0;
	f = render_compile(es, GL_FRAGMENT_SHADER, fs, eb);
	if (!f) {
		glDeleteShader(v);
		return 0;
	}
	p = glCreateProgram();
	glAttachShader(p, v);
	glAttachShader(p, f);
	glBindAttribLocation(p, 0, "a_pos");
	glBindAttribLocation(p, 1, "a_nrm");
	glBindAttribLocation(p, 2, "a_uv");
	glLinkProgram(p);
	glDeleteShader(v);
	glDeleteShader(f);
	glGetProgramiv(p, GL_LINK_STATUS, &ok);
	if (!ok) {
		char log[400] = "";
		glGetProgramInfoLog(p, sizeof(log), NULL, log);
		errbuf_set(eb, -EINVAL, "render: program link failed: %s", log);
		glDeleteProgram(p);
		return 0;
	}
	return p;
}

struct render_gl *render_gl_new(int es, struct errbuf *eb)
{
	struct render_gl *r = calloc(1, sizeof(*r));

	if (!r) {
		errno = ENOMEM;
		return NULL;
	}
	r->es = es;
	r->prog_mesh = render_link(es, vs_mesh, fs_mesh, eb);
	r->prog_flat = r->prog_mesh ? render_link(es, vs_flat, fs_flat, eb) : 0;
	if (!r->prog_flat) {
		render_gl_free(r);
		errno = EINVAL;
		return NULL;
	}
	r->u_mvp = glGetUniformLocation(r->prog_mesh, "u_mvp");
	r->u_model_light = glGetUniformLocation(r->prog_mesh, "u_light");
	r->u_tex = glGetUniformLocation(r->prog_mesh, "u_tex");
	r->u_has_tex = glGetUniformLocation(r->prog_mesh, "u_has_tex");
	r->uf_mvp = glGetUniformLocation(r->prog_flat, "u_mvp");
	r->uf_color = glGetUniformLocation(r->prog_flat, "u_color");
	r->uf_psize = glGetUniformLocation(r->prog_flat, "u_psize");
	glGenVertexArrays(1, &r->vao_mesh);
	glGenVertexArrays(1, &r->vao_pts);
	glGenVertexArrays(1, &r->vao_lines);
	glGenBuffers(1, &r->vbo_mesh);
	glGenBuffers(1, &r->vbo_pts);
	glGenBuffers(1, &r->vbo_lines);
	glGenTextures(1, &r->tex);
	return r;
}

void render_gl_free(struct render_gl *r)
{
	if (!r)
		return;
	if (r->prog_mesh)
		glDeleteProgram(r->prog_mesh);
	if (r->prog_flat)
		glDeleteProgram(r->prog_flat);
	if (r->vao_mesh) {
		GLuint vaos[3] = { r->vao_mesh, r->vao_pts, r->vao_lines };
		GLuint vbos[3] = { r->vbo_mesh, r->vbo_pts, r->vbo_lines };
		glDeleteVertexArrays(3, vaos);
		glDeleteBuffers(3, vbos);
		glDeleteTextures(1, &r->tex);
	}
	free(r);
}

/* Smooth per-vertex normals: area-weighted sum of face normals. */
static float *render_normals(const struct mesh *m)
{
	float *n = calloc((size_t)m->nverts * 3, sizeof(float));

	if (!n)
		return NULL;
	for (uint32_t t = 0; t < m->ntris; t++) {
		const uint32_t *tr = &m->tris[3 * t];
		const float *a = &m->pos[3 * tr[0]], *b = &m->pos[3 * tr[1]], *c = &m->pos[3 * tr[2]];
		float e1[3] = { b[0] - a[0], b[1] - a[1], b[2] - a[2] };
		float e2[3] = { c[0] - a[0], c[1] - a[1], c[2] - a[2] };
		float fn[3] = { e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2],
				e1[0] * e2[1] - e1[1] * e2[0] };
		for (int k = 0; k < 3; k++)
			for (int j = 0; j < 3; j++)
				n[3 * tr[k] + j] += fn[j];
	}
	for (uint32_t v = 0; v < m->nverts; v++) {
		float *p = &n[3 * v], l = sqrtf(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]);
		if (l > 0) {
			p[0] /= l;
			p[1] /= l;
			p[2] /= l;
		}
	}
	return n;
}

/* Box-downscales src by an integer factor so both sides fit max_dim. */
static int render_fit_texture(const struct image *src, int max_dim, struct image *dst)
{
	int f = 1;

	while (src->width / f > max_dim || src->height / f > max_dim)
		f++;
	if (image_alloc(dst, src->width / f, src->height / f, 3))
		return -ENOMEM;
	for (int y = 0; y < dst->height; y++)
		for (int x = 0; x < dst->width; x++)
			for (int c = 0; c < 3; c++) {
				unsigned s = 0;
				for (int j = 0; j < f; j++)
					for (int i = 0; i < f; i++) {
						const uint8_t *p = src->pixels +
							(((size_t)(y * f + j) * src->width) + x * f + i) *
							src->channels;
						s += p[src->channels >= 3 ? c : 0];
					}
				dst->pixels[((size_t)y * dst->width + x) * 3 + c] =
					(uint8_t)(s / (unsigned)(f * f));
			}
	return 0;
}

static int render_upload_texture(struct render_gl *r, const struct image *tex)
{
	GLint max_dim = 4096;
	struct image fit = { 0 };
	int rc;

	r->has_tex = 0;
	if (!tex || !tex->pixels || tex->width <= 0 || tex->height <= 0)
		return 0;
	glGetIntegerv(GL_MAX_TEXTURE_SIZE, &max_dim);
	rc = render_fit_texture(tex, max_dim, &fit);
	if (rc)
		return rc;
	glBindTexture(GL_TEXTURE_2D, r->tex);
	glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
	glTexImage2D(GL_TEXTURE_2D, 0, GL_RGB8, fit.width, fit.height, 0, GL_RGB,
		     GL_UNSIGNED_BYTE, fit.pixels);
	glGenerateMipmap(GL_TEXTURE_2D);
	glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR_MIPMAP_LINEAR);
	glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
	glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_REPEAT);
	glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
	image_free(&fit);
	r->has_tex = 1;
	return 0;
}

static void render_upload_overlay(struct render_gl *r, const struct render_scene *sc)
{
	r->npts = 0;
	r->nlines = 0;
	if (sc->points && sc->npoints) {
		glBindVertexArray(r->vao_pts);
		glBindBuffer(GL_ARRAY_BUFFER, r->vbo_pts);
		glBufferData(GL_ARRAY_BUFFER, (GLsizeiptr)sc->npoints * 3 * sizeof(float),
			     sc->points, GL_STATIC_DRAW);
		glEnableVertexAttribArray(0);
		glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 0, NULL);
		r->npts = (GLsizei)sc->npoints;
	}
	if (sc->curves && sc->curves->nstrips) {
		const struct render_polylines *c = sc->curves;
		size_t nseg = 0, k = 0;
		float *seg;

		for (uint32_t s = 0; s < c->nstrips; s++)
			if (c->starts[s + 1] > c->starts[s] + 1)
				nseg += c->starts[s + 1] - c->starts[s] - 1;
		seg = nseg ? malloc(nseg * 6 * sizeof(float)) : NULL;
		if (!seg)
			return;
		for (uint32_t s = 0; s < c->nstrips; s++)
			for (uint32_t i = c->starts[s]; i + 1 < c->starts[s + 1]; i++) {
				memcpy(&seg[6 * k], &c->pts[3 * i], 6 * sizeof(float));
				k++;
			}
		glBindVertexArray(r->vao_lines);
		glBindBuffer(GL_ARRAY_BUFFER, r->vbo_lines);
		glBufferData(GL_ARRAY_BUFFER, (GLsizeiptr)(nseg * 6 * sizeof(float)), seg,
			     GL_STATIC_DRAW);
		glEnableVertexAttribArray(0);
		glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 0, NULL);
		r->nlines = (GLsizei)(nseg * 2);
		free(seg);
	}
	glBindVertexArray(0);
}

int render_gl_set_scene(struct render_gl *r, const struct render_scene *sc,
			struct errbuf *eb)
{
	const struct mesh *m = sc->mesh;
	float *nrm, *buf, mn[3], mx[3];
	size_t n;
	int rc;

	if (!m || !m->nverts || !m->ntris)
		return errbuf_set(eb, -EINVAL, "render: empty mesh");
	n = (size_t)m->ntris * 3;
	nrm = render_normals(m);
	buf = malloc(n * 8 * sizeof(float));
	if (!nrm || !buf) {
		free(nrm);
		free(buf);
		return errbuf_set(eb, -ENOMEM, "render: out of memory for %zu corners", n);
	}
	for (size_t i = 0; i < n; i++) {
		uint32_t v = m->tris[i];
		float *o = &buf[8 * i];
		memcpy(o, &m->pos[3 * v], 3 * sizeof(float));
		memcpy(o + 3, &nrm[3 * v], 3 * sizeof(float));
		if (m->corner_uv) {
			o[6] = m->corner_uv[2 * i];
			o[7] = m->corner_uv[2 * i + 1];
		} else if (m->uv) {
			o[6] = m->uv[2 * v];
			o[7] = m->uv[2 * v + 1];
		} else {
			o[6] = o[7] = 0;
		}
	}
	free(nrm);
	glBindVertexArray(r->vao_mesh);
	glBindBuffer(GL_ARRAY_BUFFER, r->vbo_mesh);
	glBufferData(GL_ARRAY_BUFFER, (GLsizeiptr)(n * 8 * sizeof(float)), buf, GL_STATIC_DRAW);
	free(buf);
	for (int a = 0; a < 3; a++)
		glEnableVertexAttribArray(a);
	glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 8 * sizeof(float), (void *)0);
	glVertexAttribPointer(1, 3, GL_FLOAT, GL_FALSE, 8 * sizeof(float),
			      (void *)(3 * sizeof(float)));
	glVertexAttribPointer(2, 2, GL_FLOAT, GL_FALSE, 8 * sizeof(float),
			      (void *)(6 * sizeof(float)));
	glBindVertexArray(0);
	r->nmesh = (GLsizei)n;

	mesh_bounds(m, mn, mx);
	for (int k = 0; k < 3; k++)
		r->center[k] = 0.5f * (mn[k] + mx[k]);
	r->radius = 0;	/* bounding sphere about the box centre */
	for (uint32_t v = 0; v < m->nverts; v++) {
		const float *p = &m->pos[3 * v];
		float dx = p[0] - r->center[0], dy = p[1] - r->center[1], dz = p[2] - r->center[2];
		float d2 = dx * dx + dy * dy + dz * dz;
		if (d2 > r->radius)
			r->radius = d2;
	}
	r->radius = sqrtf(r->radius);
	if (!(r->radius > 0))
		r->radius = 1;
	rc = sc->texture && sc->texture_unchanged && r->has_tex ? 0
	     : render_upload_texture(r, sc->texture);
	if (rc)
		return errbuf_set(eb, rc, "render: cannot upload the texture");
	render_upload_overlay(r, sc);
	return glGetError() == GL_NO_ERROR ? 0
		: errbuf_set(eb, -EIO, "render: GL error while uploading the scene");
}

/* Column-major 4x4 helpers. */
static void mat_mul(float o[16], const float a[16], const float b[16])
{
	float t[16];

	for (int c = 0; c < 4; c++)
		for (int rr = 0; rr < 4; rr++) {
			float s = 0;
			for (int k = 0; k < 4; k++)
				s += a[k * 4 + rr] * b[c * 4 + k];
			t[c * 4 + rr] = s;
		}
	memcpy(o, t, sizeof(t));
}

/* View matrix of a camera at eye looking at ctr with +Y up. */
static void mat_look_at(float o[16], const float eye[3], const float ctr[3])
{
	float f[3] = { ctr[0] - eye[0], ctr[1] - eye[1], ctr[2] - eye[2] };
	float up[3] = { 0, 1, 0 }, s[3], u[3], l;

	l = sqrtf(f[0] * f[0] + f[1] * f[1] + f[2] * f[2]);
	for (int k = 0; k < 3; k++)
		f[k] /= l;
	s[0] = f[1] * up[2] - f[2] * up[1];
	s[1] = f[2] * up[0] - f[0] * up[2];
	s[2] = f[0] * up[1] - f[1] * up[0];
	l = sqrtf(s[0] * s[0] + s[1] * s[1] + s[2] * s[2]);
	for (int k = 0; k < 3; k++)
		s[k] /= l;
	u[0] = s[1] * f[2] - s[2] * f[1];
	u[1] = s[2] * f[0] - s[0] * f[2];
	u[2] = s[0] * f[1] - s[1] * f[0];
	memset(o, 0, 16 * sizeof(float));
	for (int k = 0; k < 3; k++) {
		o[k * 4 + 0] = s[k];
		o[k * 4 + 1] = u[k];
		o[k * 4 + 2] = -f[k];
	}
	o[12] = -(s[0] * eye[0] + s[1] * eye[1] + s[2] * eye[2]);
	o[13] = -(u[0] * eye[0] + u[1] * eye[1] + u[2] * eye[2]);
	o[14] = f[0] * eye[0] + f[1] * eye[1] + f[2] * eye[2];
	o[15] = 1;
}

static void mat_perspective(float o[16], float fovy, float aspect, float zn, float zf)
{
	float t = 1.0f / tanf(fovy / 2);

	memset(o, 0, 16 * sizeof(float));
	o[0] = t / aspect;
	o[5] = t;
	o[10] = (zf + zn) / (zn - zf);
	o[11] = -1;
	o[14] = 2 * zf * zn / (zn - zf);
}

int render_gl_camera(const struct render_gl *r, const struct render_view *v, int width,
		     int height, struct render_camera *c)
{
	double fov = (v->fov_deg > 0 ? v->fov_deg : RENDER_DEFAULT_FOV) * M_PI / 180;
	double az = v->azimuth_deg * M_PI / 180, el = v->elevation_deg * M_PI / 180;
	float aspect = (float)width / (float)(height > 0 ? height : 1);
	/* far enough that the bounding sphere fits the narrower field of view */
	double half = fov / 2;
	if (aspect < 1)
		half = atan(tan(half) * aspect);
	double dist = r->radius / sin(half) * 1.02;
	float dir[3] = { (float)(sin(az) * cos(el)), (float)sin(el), (float)(cos(az) * cos(el)) };
	float view[16], proj[16];

	if (!r->nmesh || width <= 0 || height <= 0)
		return -EINVAL;
	for (int k = 0; k < 3; k++)
		c->eye[k] = r->center[k] + (float)dist * dir[k];
	mat_look_at(view, c->eye, r->center);
	for (int k = 0; k < 3; k++) {
		c->right[k] = view[k * 4 + 0];
		c->up[k] = view[k * 4 + 1];
		c->fwd[k] = -view[k * 4 + 2];
	}
	c->tan_half_y = (float)tan(fov / 2);
	c->aspect = aspect;
	mat_perspective(proj, (float)fov, aspect, (float)(dist - r->radius * 1.5),
			(float)(dist + r->radius * 1.5));
	if (proj[14] != proj[14] || dist - r->radius * 1.5 <= 0)
		mat_perspective(proj, (float)fov, aspect, (float)(dist * 0.01),
				(float)(dist + r->radius * 1.5));
	mat_mul(c->mvp, proj, view);
	return 0;
}

void render_camera_ray(const struct render_camera *c, double px, double py, int width,
		       int height, double origin[3], double dir[3])
{
	double nx = 2 * px / width - 1, ny = 1 - 2 * py / height;

	for (int k = 0; k < 3; k++) {
		origin[k] = c->eye[k];
		dir[k] = c->fwd[k] + nx * c->tan_half_y * c->aspect * c->right[k] +
			 ny * c->tan_half_y * c->up[k];
	}
}

int render_camera_project(const struct render_camera *c, const float p[3], int width,
			  int height, double *px, double *py)
{
	double q[4];

	for (int rr = 0; rr < 4; rr++)
		q[rr] = c->mvp[rr] * p[0] + c->mvp[4 + rr] * p[1] + c->mvp[8 + rr] * p[2] +
			c->mvp[12 + rr];
	if (!(q[3] > 0))
		return -ERANGE;
	*px = (q[0] / q[3] + 1) * 0.5 * width;
	*py = (1 - q[1] / q[3]) * 0.5 * height;
	return 0;
}

int render_gl_draw(struct render_gl *r, const struct render_view *v, int width, int height)
{
	double az = v->azimuth_deg * M_PI / 180;
	struct render_camera cam;
	float dir[3], *mvp = cam.mvp;

	if (render_gl_camera(r, v, width, height, &cam)) {
		/* no scene yet: the background alone */
		glViewport(0, 0, width, height);
		glClearColor(v->background[0], v->background[1], v->background[2], 1);
		glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
		return 0;
	}
	for (int k = 0; k < 3; k++)
		dir[k] = cam.eye[k] - r->center[k];
	{
		float dl = sqrtf(dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]);
		for (int k = 0; k < 3; k++)
			dir[k] /= dl;
	}
	/* light from the camera side, a little above and to the camera's left */
	float light[3] = { dir[0] - 0.3f * (float)cos(az), dir[1] + 0.4f,
			   dir[2] + 0.3f * (float)sin(az) };
	float ll = sqrtf(light[0] * light[0] + light[1] * light[1] + light[2] * light[2]);

	for (int k = 0; k < 3; k++)
		light[k] /= ll;

	glViewport(0, 0, width, height);
	glClearColor(v->background[0], v->background[1], v->background[2], 1);
	glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
	glEnable(GL_DEPTH_TEST);
	glDepthFunc(GL_LEQUAL);
	glDisable(GL_CULL_FACE);	/* open meshes show their inside too */

	glUseProgram(r->prog_mesh);
	glUniformMatrix4fv(r->u_mvp, 1, GL_FALSE, mvp);
	glUniform3fv(r->u_model_light, 1, light);
	glUniform1i(r->u_has_tex, r->has_tex);
	glUniform1i(r->u_tex, 0);
	glActiveTexture(GL_TEXTURE0);
	glBindTexture(GL_TEXTURE_2D, r->tex);
	glBindVertexArray(r->vao_mesh);
	glDrawArrays(GL_TRIANGLES, 0, r->nmesh);

	if (r->npts || r->nlines) {
		glUseProgram(r->prog_flat);
		glUniformMatrix4fv(r->uf_mvp, 1, GL_FALSE, mvp);
		if (!r->es)
			glEnable(GL_PROGRAM_POINT_SIZE);
		if (r->nlines) {
			glUniform3f(r->uf_color, 0.1f, 0.9f, 0.2f);
			glUniform1f(r->uf_psize, 1);
			glBindVertexArray(r->vao_lines);
			glDrawArrays(GL_LINES, 0, r->nlines);
		}
		if (r->npts) {
			glUniform3f(r->uf_color, 1.0f, 0.15f, 0.1f);
			glUniform1f(r->uf_psize, RENDER_POINT_PX);
			glBindVertexArray(r->vao_pts);
			glDrawArrays(GL_POINTS, 0, r->npts);
		}
	}
	glBindVertexArray(0);
	glUseProgram(0);
	return glGetError() == GL_NO_ERROR ? 0 : -EIO;
}
