/* emu_scene.c - lens model, calibration cylinders, slit rendering with
 * exposure and footprint integration, and the analytic expected texture. */
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "board/emu/emu_scene_priv.h"

/* Calibration gratings: cycles per revolution and periods in height (mm),
 * low enough that 512 columns and 240 rows sample them far above Nyquist. */
#define TGT_STRIPE_CYCLES	6
#define TGT_STRIPE_CYCLES2	11
#define TGT_STRIPE_PERIOD_MM	70.0
#define TGT_CHECK_CYCLES	8
#define TGT_CHECK_PERIOD_MM	90.0
#define TGT_CHECK_SHARPNESS	2.5

void emu_optics_ray(const struct emu_optics *o, double theta_deg, double u, double v,
		    double org[3], double dir[3])
{
	double th = theta_deg * M_PI / 180, c = cos(th), s = sin(th);
	double p = o->pixel_pitch_um * 1e-3;
	double xs = (u - o->width / 2.0) * p, ys = (o->height / 2.0 - v) * p;
	double f[3] = { -c, -s, 0 }, r[3] = { -s, c, 0 };
	double n;

	org[0] = o->radius_mm * c;
	org[1] = o->radius_mm * s;
	org[2] = o->height_mm;
	for (int i = 0; i < 3; i++)
		dir[i] = o->focal_mm * f[i] + xs * r[i];
	dir[2] += ys;
	n = sqrt(dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2]);
	for (int i = 0; i < 3; i++)
		dir[i] /= n;
}

struct emu_subject *emu_subject_target_new(enum emu_target kind, double radius_mm,
					   double z0_mm, double z1_mm)
{
	struct emu_subject *s;

	if (!(radius_mm > 0) || !(z1_mm > z0_mm)) {
		errno = EINVAL;
		return NULL;
	}
	s = calloc(1, sizeof(*s));
	if (!s)
		return NULL;
	s->kind = SUBJ_TARGET;
	s->target = kind;
	s->radius = radius_mm;
	s->z0 = z0_mm;
	s->z1 = z1_mm;
	return s;
}

void emu_subject_free(struct emu_subject *s)
{
	if (!s)
		return;
	emu_mesh_subject_free(s->mesh);
	free(s);
}

static double soft_square(double x)
{
	return tanh(TGT_CHECK_SHARPNESS * x) / tanh(TGT_CHECK_SHARPNESS);
}

bool emu_target_color(const struct emu_subject *s, double phi_deg, double z, float rgb[3])
{
	double phi = phi_deg * M_PI / 180;

	if (s->kind != SUBJ_TARGET)
		return false;
	if (s->target >= EMU_TARGET_GREY)
		return emu_target_calib_color(s, phi_deg, z, rgb);
	if (s->target == EMU_TARGET_STRIPES) {
		double hz = 2 * M_PI * z / TGT_STRIPE_PERIOD_MM;
		rgb[0] = (float)(0.5 + 0.35 * cos(TGT_STRIPE_CYCLES * phi));
		rgb[1] = (float)(0.5 + 0.35 * cos(hz));
		rgb[2] = (float)(0.5 + 0.3 * cos(TGT_STRIPE_CYCLES2 * phi + hz));
	} else {
		double v = soft_square(sin(TGT_CHECK_CYCLES * phi)) *
			   soft_square(sin(2 * M_PI * z / TGT_CHECK_PERIOD_MM));
		rgb[0] = (float)(0.5 + 0.4 * v);
		rgb[1] = (float)(0.5 + 0.35 * v);
		rgb[2] = (float)(0.45 + 0.3 * v);
	}
	return true;
}

static bool target_shade(const struct emu_subject *s, const double o[3], const double d[3],
			 float rgb[3])
{
	/* |o_xy + t d_xy|^2 = r^2, nearest positive root */
	double a = d[0] * d[0] + d[1] * d[1];
	double b = 2 * (o[0] * d[0] + o[1] * d[1]);
	double c = o[0] * o[0] + o[1] * o[1] - s->radius * s->radius;
	double disc = b * b - 4 * a * c, t, z;

	if (a < 1e-12 || disc < 0)
		return false;
	t = (-b - sqrt(disc)) / (2 * a);
	if (t <= 0)
		return false;
	z = o[2] + t * d[2];
	if (z < s->z0 || z > s->z1)
		return false;
	double x = o[0] + t * d[0], y = o[1] + t * d[1];
	return emu_target_color(s, atan2(y, x) * 180 / M_PI, z, rgb);
}

bool emu_subject_shade(const struct emu_subject *s, const double org[3], const double dir[3],
		       float rgb[3])
{
	rgb[0] = rgb[1] = rgb[2] = 0;
	if (s->kind == SUBJ_TARGET)
		return target_shade(s, org, dir, rgb);
	return emu_mesh_shade(s->mesh, org, dir, rgb);
}

bool emu_subject_hit(const struct emu_subject *s, const double org[3], const double dir[3],
		     double *t)
{
	return s->kind == SUBJ_MESH && emu_mesh_hit(s->mesh, org, dir, t);
}

uint8_t emu_encode(float v)
{
	float x = v * 255.0f + 0.5f;

	return x <= 0 ? 0 : x >= 255 ? 255 : (uint8_t)x;
}

/* Mean colour of pixel (col, row) over its footprint and the given angles. */
static void pixel_mean(const struct emu_subject *s, const struct emu_optics *o,
		       const struct emu_render_opts *r, double u0, double u1, unsigned row,
		       const double *angles, unsigned nang, float out[3])
{
	unsigned ns = r->n_sub ? r->n_sub : 1;
	unsigned nu = (unsigned)lround((u1 - u0)) * ns;
	double acc[3] = { 0, 0, 0 };
	unsigned n = 0;

	if (nu == 0)
		nu = ns;
	for (unsigned k = 0; k < nang; k++)
		for (unsigned j = 0; j < ns; j++)
			for (unsigned i = 0; i < nu; i++) {
				double org[3], dir[3];
				float c[3];
				double u = u0 + (u1 - u0) * (i + 0.5) / nu;
				double v = row + (j + 0.5) / ns;

				emu_optics_ray(o, angles[k], u, v, org, dir);
				emu_subject_shade(s, org, dir, c);
				for (int q = 0; q < 3; q++)
					acc[q] += c[q];
				n++;
			}
	for (int q = 0; q < 3; q++)
		out[q] = (float)(acc[q] / n);
}

#define MAX_TIME_SAMPLES 16

/* Colour of the light and vignetting (calibration knobs; off by default). */
static void light(const struct emu_render_opts *r, const struct emu_optics *o, unsigned y,
		  float c[3])
{
	double d = o->height > 1 ? (y + 0.5 - o->height / 2.0) / (o->height / 2.0) : 0;
	double g = 1 - r->vignette * d * d;
	bool white = r->illum[0] == 0 && r->illum[1] == 0 && r->illum[2] == 0;

	for (int q = 0; q < 3; q++)
		c[q] = (float)(c[q] * g * (white ? 1.0 : r->illum[q]));
}

void emu_render_slit(const struct emu_subject *s, const struct emu_optics *o,
		     const struct emu_render_opts *r, uint8_t *rgb,
		     double (*angle_at)(void *ctx, int64_t t), void *ctx, int64_t t0, int64_t t1)
{
	unsigned nt = r->n_time ? r->n_time : 1;
	double ang[MAX_TIME_SAMPLES];

	if (nt > MAX_TIME_SAMPLES)
		nt = MAX_TIME_SAMPLES;
	for (unsigned k = 0; k < nt; k++)
		ang[k] = angle_at(ctx, t0 + (int64_t)((t1 - t0) * ((k + 0.5) / nt)));
	for (unsigned x = r->slit_x; x < r->slit_x + r->slit_width && x < o->width; x++)
		for (unsigned y = 0; y < o->height; y++) {
			float c[3];
			uint8_t *p = rgb + ((size_t)y * o->width + x) * 3;

			pixel_mean(s, o, r, x, x + 1, y, ang, nt, c);
			light(r, o, y, c);
			for (int q = 0; q < 3; q++)
				p[q] = emu_encode(c[q]);
		}
}

int emu_expected_texture(const struct emu_subject *s, const struct emu_optics *o,
			 const struct emu_render_opts *r, unsigned columns, double start_deg,
			 double deg_per_column, double blur_deg, struct image *img)
{
	unsigned nt = r->n_time ? r->n_time : 1;
	int rc = image_alloc(img, (int)columns, (int)o->height, 3);

	if (rc)
		return rc;
	if (nt > MAX_TIME_SAMPLES)
		nt = MAX_TIME_SAMPLES;
	for (unsigned c = 0; c < columns; c++) {
		double mid = start_deg + (c + 0.5) * deg_per_column, ang[MAX_TIME_SAMPLES];

		for (unsigned k = 0; k < nt; k++)
			ang[k] = mid + blur_deg * ((k + 0.5) / nt - 0.5);
		for (unsigned y = 0; y < o->height; y++) {
			float col[3];
			uint8_t *p = img->pixels + ((size_t)y * columns + c) * 3;

			pixel_mean(s, o, r, r->slit_x, r->slit_x + r->slit_width, y, ang, nt, col);
			for (int q = 0; q < 3; q++)
				p[q] = emu_encode(col[q]);
		}
	}
	return 0;
}
