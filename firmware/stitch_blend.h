/* stitch_blend.h - the stitcher's inner loop: resampling stored slit rows
 * into texture rows through per-column taps, precomputed once per scan into
 * a plan (portable C; SSSE3 shuffles on x86 when the CPU has them, NEON on
 * arm64).
 * Internal to stitch.c; not thread-aware (a plan is read-only once built). */
#ifndef FIRMWARE_STITCH_BLEND_H
#define FIRMWARE_STITCH_BLEND_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

/* Interpolation weights are fixed-point with this many fraction bits; both
 * kernels compute (a * (ONE - w) + b * w + ONE / 2) >> BITS per byte, so
 * they give identical output. */
#define STITCH_WEIGHT_BITS  7
#define STITCH_WEIGHT_ONE   (1u << STITCH_WEIGHT_BITS)
/* Readable bytes every stored row must have after its last pixel (the
 * kernels load up to 16 bytes at a pixel). */
#define STITCH_ROW_PAD      16

/* What one output column reads: byte offsets of the two bracketing samples
 * in a stored row and the weight of the second (0..STITCH_WEIGHT_ONE). */
struct stitch_tap {
	uint32_t off0, off1;
	uint32_t w1;
};

struct stitch_plan;

/* Builds the plan for `cols` output columns (copies taps). portable forces
 * the portable kernel. Returns NULL with errno ENOMEM or EINVAL (cols 0). */
struct stitch_plan *stitch_plan_new(const struct stitch_tap *taps, uint32_t cols, bool portable);
void stitch_plan_free(struct stitch_plan *p);	/* accepts NULL */
/* Resamples `rows` rows: row r of src (stride src_stride, STITCH_ROW_PAD
 * readable bytes after the used part) into row r of dst (cols * 3 bytes,
 * rows packed). */
void stitch_plan_run(const struct stitch_plan *p, const uint8_t *src, size_t src_stride,
		     uint8_t *dst, uint32_t rows);
/* The kernel the plan runs: "ssse3" (x86), "neon" (arm64) or "portable"; and
 * the share of output bytes done by the SIMD path. */
const char *stitch_plan_kernel(const struct stitch_plan *p);
double stitch_plan_simd_share(const struct stitch_plan *p);

#endif
