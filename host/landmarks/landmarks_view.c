/* landmarks_view.c - crop and virtual-camera views of a texture for the face detector (landmarks_view.h). */
#include "host/landmarks/landmarks_view.h"

#include <math.h>

#define DEG (M_PI / 180.0)

bool landmarks_view_proxy(const struct landmarks_view *v, double u, double w, double *angle_deg,
			  double *z_mm, double *r_mm)
{
	/* camera at distance D on the yaw direction; the proxy an elliptic
	 * cylinder, front radius b (toward the camera), side radius a */
	double f = v->n * (v->dist_mm - v->proxy_mm) / v->side_mm;	/* focal, px */
	double du = (u - v->n / 2.0) / f, dz = -(w - v->n / 2.0) / f;
	double D = v->dist_mm, b = v->proxy_mm, a = v->proxy_side_mm > 0 ? v->proxy_side_mm : b;
	/* in the camera's horizontal frame: camera at (0, D), ray (du, -1):
	 * (t du / a)^2 + ((D - t) / b)^2 = 1 */
	double qa = du * du / (a * a) + 1 / (b * b), qb = -2 * D / (b * b);
	double qc = D * D / (b * b) - 1, disc = qb * qb - 4 * qa * qc, t, x, y;

	if (disc < 0)
		return false;
	t = (-qb - sqrt(disc)) / (2 * qa);	/* the near side */
	x = t * du;
	y = D - t;
	*angle_deg = v->yaw_deg + atan2(x, y) / DEG;
	*z_mm = v->height_mm + t * dz;
	if (r_mm)
		*r_mm = hypot(x, y);
	return true;
}

bool landmarks_view_map(const struct landmarks_view *v, double u, double w, double out[2])
{
	const struct scan_meta *m = v->meta;
	double ang, z, r, R, H, h;

	if (v->kind == LANDMARKS_VIEW_PHOTO) {
		out[0] = v->cx + (u / v->n - 0.5) * v->side;
		out[1] = v->cy + (w / v->n - 0.5) * v->side;
		return true;
	}
	if (!landmarks_view_proxy(v, u, w, &ang, &z, &r))
		return false;
	R = m->camera.radius_mm;
	H = m->camera.height_mm;
	h = R > r && H > 0 ? H + (z - H) * R / (R - r) : z;
	/* angle in [-180, 180) around the front, then the texture's columns */
	ang = fmod(ang + 180.0, 360.0);
	ang = (ang < 0 ? ang + 360.0 : ang) - 180.0;
	out[0] = (ang - m->start_deg) / m->deg_per_column;
	out[1] = (m->row0_height_mm - h) / m->mm_per_row;
	return true;
}

double landmarks_view_wrap_x(const struct landmarks_view *v, const struct image *img, double x)
{
	if (v->kind == LANDMARKS_VIEW_SCAN && v->meta->range_deg >= 359.0) {
		x = fmod(x, img->width);
		if (x < 0)
			x += img->width;
	}
	return x;
}

static float texel(const struct image *img, bool wraps, int x, int y, int c)
{
	if (wraps)
		x = ((x % img->width) + img->width) % img->width;
	if (x < 0 || y < 0 || x >= img->width || y >= img->height)
		return 0.0f;
	const uint8_t *p = img->pixels + ((size_t)y * img->width + x) * img->channels;
	return p[img->channels >= 3 ? c : 0] / 255.0f;
}

void landmarks_view_render(const struct landmarks_view *v, const struct image *img, float *rgb)
{
	bool wraps = v->kind == LANDMARKS_VIEW_SCAN && v->meta->range_deg >= 359.0;

	for (int j = 0; j < v->n; j++)
		for (int i = 0; i < v->n; i++) {
			float *o = rgb + ((size_t)j * v->n + i) * 3;
			double t[2];

			if (!landmarks_view_map(v, i + 0.5, j + 0.5, t)) {
				o[0] = o[1] = o[2] = 0.0f;
				continue;
			}
			/* pixel (x, y) is centred at x + 0.5 */
			double fx = t[0] - 0.5, fy = t[1] - 0.5;
			int x0 = (int)floor(fx), y0 = (int)floor(fy);
			float ax = (float)(fx - x0), ay = (float)(fy - y0);

			for (int c = 0; c < 3; c++)
				o[c] = (1 - ay) * ((1 - ax) * texel(img, wraps, x0, y0, c) +
						   ax * texel(img, wraps, x0 + 1, y0, c)) +
				       ay * ((1 - ax) * texel(img, wraps, x0, y0 + 1, c) +
					     ax * texel(img, wraps, x0 + 1, y0 + 1, c));
		}
}
