/* emu_scene_priv.h - the subject variants behind struct emu_subject. */
#ifndef BOARD_EMU_EMU_SCENE_PRIV_H
#define BOARD_EMU_EMU_SCENE_PRIV_H

#include "board/emu/emu_scene.h"

struct emu_mesh_subject;

struct emu_subject {
	enum { SUBJ_TARGET, SUBJ_MESH } kind;
	enum emu_target target;
	double radius, z0, z1;			/* target cylinder */
	struct emu_mesh_subject *mesh;		/* SUBJ_MESH */
};

/* emu_targets_calib.c: colour of the grey/uniform/front targets; false
 * for other kinds. emu_target_marker: light taken by the front marker. */
bool emu_target_calib_color(const struct emu_subject *s, double phi_deg, double z_mm,
			    float rgb[3]);
double emu_target_marker(double phi_deg);

/* emu_subject_mesh.c */
bool emu_mesh_shade(const struct emu_mesh_subject *m, const double org[3], const double dir[3],
		    float rgb[3]);
bool emu_mesh_hit(const struct emu_mesh_subject *m, const double o[3], const double d[3],
		  double *t);
void emu_mesh_subject_free(struct emu_mesh_subject *m);

#endif
