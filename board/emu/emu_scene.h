/* emu_scene.h - what the emulated camera sees: the lens and sensor model
 * on the arm, the virtual subjects (calibration cylinders with analytic
 * appearance, any textured mesh, the default head), rendering of the slit
 * columns of a frame integrated over the exposure and the pixel footprint,
 * and the analytic texture a perfect station would stitch (for tests).
 *
 * World: millimetres, z up, the arm's axis is the z axis, angle 0 along +x,
 * positive angles counter-clockwise seen from above (scanmeta.h). The
 * camera sits at radius_mm from the axis and height_mm above the floor,
 * looks horizontally at the axis; image x points along the arm's positive
 * direction of motion (the tangent (-sin, cos, 0)), image rows top down.
 * Reentrant once built (subjects are read-only after creation).
 */
#ifndef BOARD_EMU_EMU_SCENE_H
#define BOARD_EMU_EMU_SCENE_H

#include <stdbool.h>
#include <stdint.h>

#include "common/errbuf.h"
#include "common/image.h"

struct emu_optics {
	double focal_mm;
	double pixel_pitch_um;
	unsigned width, height;		/* sensor pixels (= frame size) */
	double height_mm;		/* optical centre above the floor */
	double radius_mm;		/* optical centre from the axis */
};

/* Ray through sensor point (u, v) in pixels (pixel i spans [i, i+1)) with
 * the arm at angle theta_deg: origin and unit direction. */
void emu_optics_ray(const struct emu_optics *o, double theta_deg, double u, double v,
		    double org[3], double dir[3]);

/* grey, uniform, front: the calibration targets of emu_targets_calib.c */
enum emu_target { EMU_TARGET_STRIPES, EMU_TARGET_CHECKER, EMU_TARGET_GREY, EMU_TARGET_UNIFORM,
		  EMU_TARGET_FRONT };

struct emu_subject;

/* Calibration cylinder on the axis: radius_mm, from z0 to z1 (mm). */
struct emu_subject *emu_subject_target_new(enum emu_target kind, double radius_mm,
					   double z0_mm, double z1_mm);
/* A textured mesh (OBJ with UVs, or anything host/mesh_io loads) with its
 * texture image, scaled to real size by its unit_mm (cm if unknown), +Y
 * up turned to z up, the face (+Z) toward angle 0, centred on the axis
 * with its middle at centre_z_mm. NULL + errno, words in eb. */
struct emu_subject *emu_subject_mesh_new(const char *mesh_path, const char *texture_path,
					 double centre_z_mm, struct errbuf *eb);
/* The default subject: a generated head (host/headgen, proportions other
 * than the host's default) with the portrait at portrait_path projected
 * onto its face. NULL + errno (ENOSYS if headgen is not built in). */
struct emu_subject *emu_subject_head_new(const char *portrait_path, double centre_z_mm,
					 struct errbuf *eb);
void emu_subject_free(struct emu_subject *s);

/* Colour (linear 0..1 RGB) seen along a ray; background is black.
 * Returns true if the subject was hit. */
bool emu_subject_shade(const struct emu_subject *s, const double org[3], const double dir[3],
		       float rgb[3]);

/* Distance along the unit ray to the nearest surface of a mesh subject
 * (what the camera sees there; for visibility tests). False if nothing is
 * hit or s is not a mesh subject. */
bool emu_subject_hit(const struct emu_subject *s, const double org[3], const double dir[3],
		     double *t);

/* Analytic surface colour of a calibration cylinder at angle phi (deg) and
 * absolute height z (mm; not relative to z0, so the pattern does not depend
 * on where the cylinder ends); false for other subjects. */
bool emu_target_color(const struct emu_subject *s, double phi_deg, double z_mm, float rgb[3]);

/* Supersampling of one pixel: n_sub x n_sub points of its footprint, n_time
 * instants of the exposure. */
struct emu_render_opts {
	unsigned slit_x, slit_width;	/* columns rendered; others stay black */
	unsigned n_sub, n_time;
	double illum[3];		/* light colour per channel; 0,0,0: white (1,1,1) */
	double vignette;		/* fraction of light lost at the top/bottom rows
					 * (quadratic in the row's distance from centre) */
};

/* Renders the slit columns of a frame (RGB24, width x height of o) seen
 * while the arm moved: angle_at(ctx, t) for t in [t0, t1]. */
void emu_render_slit(const struct emu_subject *s, const struct emu_optics *o,
		     const struct emu_render_opts *r, uint8_t *rgb,
		     double (*angle_at)(void *ctx, int64_t t), void *ctx, int64_t t0, int64_t t1);

/* The texture a perfect station stitches: column c centred at arm angle
 * start_deg + (c + 0.5) * deg_per_column, every column the slit's mean
 * (footprint of all slit columns) averaged over an exposure during which
 * the arm turns by blur_deg, rows = sensor rows. img is allocated (RGB). */
int emu_expected_texture(const struct emu_subject *s, const struct emu_optics *o,
			 const struct emu_render_opts *r, unsigned columns, double start_deg,
			 double deg_per_column, double blur_deg, struct image *img);

/* sRGB-ish encoding used for every rendered and expected value. */
uint8_t emu_encode(float v);

#endif
