/* headgen_priv.h - internals shared by the head generator's files (not a public API). */
#ifndef HOST_HEADGEN_PRIV_H
#define HOST_HEADGEN_PRIV_H

#include "host/head/headgen.h"

#define HEADGEN_MAX_PRIMS 48

/* One ellipsoid of the implicit head; op: 0 = smooth union, 1 = smooth
 * subtraction, with blend radius k. */
struct headgen_prim {
	float c[3], r[3], k;
	int op;
};

/* Where the features are, in model coordinates (cm), from the parameters. */
struct headgen_layout {
	float crown_y, chin_y, neck_bottom_y;
	float eye_y, eye_x, eye_z, eye_hw;	/* eye centre height, |x|, depth, half width */
	float lid_up, lid_down;			/* upper/lower lid offsets at the eye centre */
	float nasion_y, nose_base_y, nose_tip_z, nose_hw;
	float mouth_y, mouth_hw, mouth_z, lip_up, lip_down, inner_gap;
	float brow_y, ear_x, ear_y, ear_z, ear_h;
	float centre[3];			/* ray origin: on the neck axis */
	float neck_r[2], neck_top_y;
	int nprims;
	struct headgen_prim prims[HEADGEN_MAX_PRIMS];
};

void headgen_layout_make(const struct headgen_params *p, struct headgen_layout *L);
/* Signed distance-like field: < 0 inside the head. */
float headgen_field(const struct headgen_layout *L, const float q[3]);
/* Outermost surface point along the ray from origin in direction dir
 * (unit); returns the distance from the origin (0 if nothing is hit). */
float headgen_cast(const struct headgen_layout *L, const float origin[3], const float dir[3]);

#define HEADGEN_MAX_ROWS 256
#define HEADGEN_MAX_COLS 1024

/* Generation state (headgen.c). Rows run from the crown (0) down; columns around the
 * head by azimuth phi (0 = toward +Z, positive toward +X). */
struct headgen_gen {
	const struct headgen_params *p;
	struct headgen_layout L;
	int res;
	int nr, nc;
	float th[HEADGEN_MAX_ROWS];		/* base polar angle of each row */
	float phi[HEADGEN_MAX_COLS];
	int r_etop, r_ul, r_ll, r_ebot;	/* eye band rows */
	int r_mtop, r_uo, r_iu, r_mid, r_il, r_lo, r_mbot;
	int r_switch;			/* last ray-from-centre row; neck rows follow */
	float ph_ei, ph_eo, ph_mc;	/* inner/outer eye corner, mouth corner (> 0) */
	float rho_e, rho_m;
	int c_ei[2], c_eo[2], c_mc[2], c_mid;	/* [0] = subject's right (-phi) */
	float *pos;			/* raw grid positions, 3 * nr * nc */
	uint32_t *map;			/* raw -> welded vertex */
};

/* Welded vertex id of grid row/column. */
uint32_t headgen_vertex_at(const struct headgen_gen *g, int row, int col);
/* Landmarks, contour loops and regions of the generated mesh (headgen_annot.c). */
int headgen_annotate(const struct headgen_gen *g, const struct mesh *m, struct annotations *a);

#endif
