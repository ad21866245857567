/* headgen_shape.c - the default head's shape: a smooth blend of ellipsoids placed from the proportions. */
#include <math.h>
#include <string.h>

#include "host/head/headgen_priv.h"

#define CAST_FAR   40.0f	/* cm: beyond any head */
#define CAST_STEP  0.06f	/* cm: thinner than the thinnest feature */

static void prim(struct headgen_layout *L, int op, float k, float cx, float cy, float cz,
		 float rx, float ry, float rz)
{
	struct headgen_prim *p;

	if (L->nprims >= HEADGEN_MAX_PRIMS)
		return;
	p = &L->prims[L->nprims++];
	p->op = op;
	p->k = k;
	p->c[0] = cx;
	p->c[1] = cy;
	p->c[2] = cz;
	p->r[0] = rx;
	p->r[1] = ry;
	p->r[2] = rz;
}

/* A pair mirrored about x = 0. */
static void pair(struct headgen_layout *L, int op, float k, float cx, float cy, float cz,
		 float rx, float ry, float rz)
{
	prim(L, op, k, -cx, cy, cz, rx, ry, rz);
	prim(L, op, k, cx, cy, cz, rx, ry, rz);
}

void headgen_layout_make(const struct headgen_params *p, struct headgen_layout *L)
{
	float W = p->head_width, D = p->head_depth;
	float cry = 7.8f * p->head_height / 22.5f;

	memset(L, 0, sizeof(*L));
	L->eye_y = 3.4f;
	L->crown_y = 14.5f * p->head_height / 22.5f;
	L->chin_y = L->crown_y - p->head_height;
	L->neck_bottom_y = L->chin_y - p->neck_length;
	L->eye_x = p->eye_spacing / 2;
	L->eye_hw = p->eye_width / 2;
	L->eye_z = 8.75f;
	L->lid_up = 0.55f * p->eye_height;
	L->lid_down = 0.45f * p->eye_height;
	L->nasion_y = L->eye_y + 0.3f;
	L->nose_base_y = L->nasion_y - p->nose_length;
	L->nose_hw = p->nose_width / 2;
	L->mouth_y = L->nose_base_y - (L->nose_base_y - L->chin_y) / 3;
	L->mouth_hw = p->mouth_width / 2;
	L->lip_up = 0.42f * p->mouth_height;
	L->lip_down = 0.58f * p->mouth_height;
	L->inner_gap = 0.05f;
	L->brow_y = L->eye_y + 1.6f;
	L->centre[0] = 0;
	L->centre[1] = 2.0f;
	L->centre[2] = -0.8f;
	L->ear_y = L->eye_y - 2.1f;
	L->neck_r[0] = p->neck_radius * 0.95f;
	L->neck_r[1] = p->neck_radius;
	L->neck_top_y = L->ear_y;

	/* cranium: widest above the ears; the occiput blends into the nape */
	prim(L, 0, 1.0f, 0, L->crown_y - cry, -0.4f, W / 2, cry, D / 2 - 0.2f);
	prim(L, 0, 2.5f, 0, L->crown_y - cry - 4.0f, -3.2f, W / 2 - 1.6f, 5.0f, 6.0f);
	prim(L, 0, 3.0f, 0, L->mouth_y + 0.5f, -4.0f, 4.6f, 3.5f, 3.2f);
	/* mid face, cheeks, lower face (mandible), chin, under the chin */
	prim(L, 0, 2.2f, 0, 0.6f, 3.4f, p->face_width / 2 - 0.9f, 5.2f, 6.1f);
	pair(L, 0, 1.6f, 3.4f, L->nose_base_y + 0.2f, 6.9f, 2.2f, 2.3f, 2.0f);
	prim(L, 0, 2.0f, 0, L->chin_y + 3.4f, 2.6f, p->jaw_width / 2, 3.1f, 6.0f);
	prim(L, 0, 1.4f, 0, L->chin_y + 1.5f, 7.0f, p->chin_width / 2 + 0.7f, 1.5f, 1.9f);
	prim(L, 0, 2.5f, 0, L->chin_y + 0.9f, 3.6f, 3.6f, 1.0f, 3.6f);
	/* cheekbones, brow ridge */
	pair(L, 0, 1.6f, p->face_width / 2 - 1.7f, 1.9f, 4.8f, 1.7f, 1.3f, 2.8f);
	pair(L, 0, 1.6f, L->eye_x - 0.2f, L->brow_y - 0.1f, 7.9f, 2.4f, 0.85f, 1.2f);
	/* eye sockets, eyeballs, lids */
	pair(L, 1, 1.0f, L->eye_x, L->eye_y + 0.1f, 9.6f, L->eye_hw + 0.5f, 1.35f, 1.6f);
	pair(L, 0, 0.15f, L->eye_x, L->eye_y, L->eye_z - 1.2f, 1.2f, 1.2f, 1.2f);
	pair(L, 0, 0.2f, L->eye_x, L->eye_y + 0.45f, L->eye_z - 1.0f,
	     L->eye_hw + 0.1f, 0.7f, 1.2f);
	pair(L, 0, 0.2f, L->eye_x, L->eye_y - 0.55f, L->eye_z - 1.05f,
	     L->eye_hw, 0.5f, 1.12f);
	/* nose: bridge, dorsum, tip, wings, columella */
	L->nose_tip_z = 9.3f + p->nose_projection;
	prim(L, 0, 0.8f, 0, L->nasion_y - 0.9f, 8.7f, 0.8f, 1.3f, 0.9f);
	prim(L, 0, 0.6f, 0, (L->nasion_y + L->nose_base_y) / 2 + 0.1f,
	     8.85f + p->nose_projection * 0.4f, 0.6f, p->nose_length * 0.42f, 0.9f);
	prim(L, 0, 0.6f, 0, L->nose_base_y + 0.85f, L->nose_tip_z - 0.8f, 0.85f, 0.75f, 0.8f);
	pair(L, 0, 0.5f, L->nose_hw - 0.65f, L->nose_base_y + 0.5f, 9.7f, 0.65f, 0.6f, 0.8f);
	prim(L, 0, 0.4f, 0, L->nose_base_y + 0.3f, 10.3f, 0.42f, 0.35f, 0.9f);
	/* lips and the line between them */
	L->mouth_z = 9.0f;
	prim(L, 0, 0.9f, 0, L->mouth_y + 0.4f, L->mouth_z, L->mouth_hw - 0.15f, 0.6f,
	     p->lip_fullness * 1.3f);
	prim(L, 0, 0.9f, 0, L->mouth_y - 0.55f, L->mouth_z - 0.15f, L->mouth_hw - 0.4f, 0.62f,
	     p->lip_fullness * 1.3f);
	prim(L, 0, 1.0f, 0, (L->mouth_y + L->nose_base_y) / 2 + 0.25f, L->mouth_z - 0.25f,
	     L->mouth_hw + 0.3f, (L->nose_base_y - L->mouth_y) / 2 + 0.2f, 1.05f);
	prim(L, 1, 0.15f, 0, L->mouth_y, L->mouth_z + 1.2f, L->mouth_hw + 0.05f, 0.06f, 1.3f);
	/* ears: a flattened shell with a bowl */
	L->ear_h = p->ear_size;
	L->ear_y = L->eye_y - 2.1f;
	{
		float o[3] = { 0, L->ear_y, -0.4f }, d[3] = { 1, 0, 0 };

		L->ear_z = -0.4f;
		L->ear_x = headgen_cast(L, o, d) + 0.3f;	/* on the head's side */
		pair(L, 0, 0.5f, L->ear_x, L->ear_y, L->ear_z, 0.8f, L->ear_h / 2, 1.8f);
		pair(L, 1, 0.3f, L->ear_x + 0.75f, L->ear_y + 0.3f, L->ear_z + 0.2f,
		     0.55f, L->ear_h / 2 - 1.1f, 1.1f);
	}
}

static float sd_ellipsoid(const struct headgen_prim *p, const float q[3])
{
	float a[3], b[3], k0, k1;

	for (int i = 0; i < 3; i++) {
		float d = q[i] - p->c[i];

		a[i] = d / p->r[i];
		b[i] = d / (p->r[i] * p->r[i]);
	}
	k0 = sqrtf(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
	k1 = sqrtf(b[0] * b[0] + b[1] * b[1] + b[2] * b[2]);
	if (k1 < 1e-9f)
		return -fminf(p->r[0], fminf(p->r[1], p->r[2]));
	return k0 * (k0 - 1.0f) / k1;
}

static float smin(float a, float b, float k)
{
	float h = fmaxf(k - fabsf(a - b), 0.0f) / k;

	return fminf(a, b) - h * h * k * 0.25f;
}

float headgen_field(const struct headgen_layout *L, const float q[3])
{
	float d = 1e9f;

	for (int i = 0; i < L->nprims; i++) {
		const struct headgen_prim *p = &L->prims[i];
		float e = sd_ellipsoid(p, q);

		d = p->op ? -smin(-d, e, p->k) : smin(d, e, p->k);
	}
	/* neck: an elliptic cylinder from below the mouth downward */
	{
		float x = q[0] / L->neck_r[0], z = (q[2] - L->centre[2]) / L->neck_r[1];
		float rr = sqrtf(x * x + z * z);
		float dn = (rr - 1.0f) * fminf(L->neck_r[0], L->neck_r[1]);

		dn = fmaxf(dn, q[1] - L->neck_top_y);
		d = smin(d, dn, 2.2f);
	}
	return d;
}

float headgen_cast(const struct headgen_layout *L, const float origin[3], const float dir[3])
{
	float t = CAST_FAR, prev = CAST_FAR, lo, hi, q[3], f = 0;

	/* March inward from far away: steps of half the field value (a
	 * distance estimate), never less than CAST_STEP, so that the first
	 * inside sample follows the outermost crossing. */
	for (;;) {
		for (int i = 0; i < 3; i++)
			q[i] = origin[i] + t * dir[i];
		if ((f = headgen_field(L, q)) < 0)
			break;
		prev = t;
		t -= fmaxf(CAST_STEP, fminf(0.5f * f, 2.0f));
		if (t <= 0)
			return 0;
	}
	lo = t;		/* inside */
	hi = prev;	/* outside */
	for (int it = 0; it < 30 && hi - lo > 1e-5f; it++) {
		float mid = 0.5f * (lo + hi);

		for (int i = 0; i < 3; i++)
			q[i] = origin[i] + mid * dir[i];
		if (headgen_field(L, q) < 0)
			lo = mid;
		else
			hi = mid;
	}
	return 0.5f * (lo + hi);
}
