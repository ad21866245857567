/* stitch_blend.c - the stitcher's row resampling kernels: a portable SWAR
 * loop, and a SIMD one that gathers with byte shuffles from 16-byte windows
 * and blends with multiply-adds, 16 output bytes a step: SSSE3 on x86 (when
 * the CPU has it), NEON on arm64 (always there). */
#include "firmware/stitch_blend.h"

#include <errno.h>
#include <stdlib.h>
#include <string.h>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#define STITCH_HAVE_X86 1
#define STITCH_SIMD_NAME "ssse3"
#elif defined(__aarch64__)
#include <arm_neon.h>
#define STITCH_HAVE_NEON 1
#define STITCH_SIMD_NAME "neon"
#endif
#if defined(STITCH_HAVE_X86) || defined(STITCH_HAVE_NEON)
#define STITCH_HAVE_SIMD 1
#endif

/* One 16-byte group of output bytes for the SIMD kernel: two halves of 8
 * output bytes, each gathered from a 16-byte window of the stored row at
 * base[h]. shuf[h] picks, for output byte i, the pair (a, b) into bytes
 * 2i, 2i + 1; wgt[h] holds the signed weights (ONE - w, w) of each pair. */
struct stitch_group {
	int32_t base[2];	/* -1: this group takes the scalar path */
	uint8_t shuf[2][16];
	int8_t wgt[2][16];
};

struct stitch_plan {
	uint32_t cols;
	struct stitch_tap *taps;
	struct stitch_group *groups;	/* NULL: portable kernel */
	uint32_t ngroups;
	uint32_t simd_groups;
};

static inline uint8_t stitch_mix(uint8_t a, uint8_t b, uint32_t w1)
{
	return (uint8_t)((a * (STITCH_WEIGHT_ONE - w1) + b * w1 + STITCH_WEIGHT_ONE / 2) >>
			 STITCH_WEIGHT_BITS);
}

/* Fills a group half for output bytes [k0, k0 + 8); 0 if the sources do not
 * fit one 16-byte window. */
static int stitch_half(const struct stitch_plan *p, uint32_t k0, int32_t *base,
		       uint8_t shuf[16], int8_t wgt[16])
{
	uint32_t lo = UINT32_MAX, hi = 0;

	for (uint32_t i = 0; i < 8; i++) {
		const struct stitch_tap *t = &p->taps[(k0 + i) / 3];
		uint32_t ch = (k0 + i) % 3;
		uint32_t a = t->off0 + ch, b = t->off1 + ch;

		lo = a < lo ? a : lo;
		lo = b < lo ? b : lo;
		hi = a > hi ? a : hi;
		hi = b > hi ? b : hi;
	}
	if (hi - lo >= 16 || lo > INT32_MAX)
		return 0;
	*base = (int32_t)lo;
	for (uint32_t i = 0; i < 8; i++) {
		const struct stitch_tap *t = &p->taps[(k0 + i) / 3];
		uint32_t ch = (k0 + i) % 3;
		uint32_t a = t->off0 + ch - lo, b = t->off1 + ch - lo, w = t->w1;

		/* A weight of ONE does not fit a signed byte: use the same
		 * source twice at ONE / 2 each. */
		if (w == 0)
			b = a, w = STITCH_WEIGHT_ONE / 2;
		else if (w == STITCH_WEIGHT_ONE)
			a = b, w = STITCH_WEIGHT_ONE / 2;
		shuf[2 * i] = (uint8_t)a;
		shuf[2 * i + 1] = (uint8_t)b;
		wgt[2 * i] = (int8_t)(STITCH_WEIGHT_ONE - w);
		wgt[2 * i + 1] = (int8_t)w;
	}
	return 1;
}

/* Whether this CPU runs the SIMD kernel (AArch64 always has NEON). */
static int stitch_cpu_simd(void)
{
#if defined(STITCH_HAVE_X86)
	__builtin_cpu_init();
	return __builtin_cpu_supports("ssse3");
#elif defined(STITCH_HAVE_NEON)
	return 1;
#else
	return 0;
#endif
}

struct stitch_plan *stitch_plan_new(const struct stitch_tap *taps, uint32_t cols, bool portable)
{
	struct stitch_plan *p;

	if (cols == 0) {
		errno = EINVAL;
		return NULL;
	}
	p = calloc(1, sizeof(*p));
	if (!p)
		return NULL;
	p->cols = cols;
	p->taps = malloc((size_t)cols * sizeof(*taps));
	if (!p->taps)
		goto err;
	memcpy(p->taps, taps, (size_t)cols * sizeof(*taps));
	if (portable || !stitch_cpu_simd())
		return p;
	p->ngroups = (uint32_t)((size_t)cols * 3 / 16);
	p->groups = calloc(p->ngroups ? p->ngroups : 1, sizeof(*p->groups));
	if (!p->groups)
		goto err;
	for (uint32_t g = 0; g < p->ngroups; g++) {
		struct stitch_group *gr = &p->groups[g];

		if (stitch_half(p, g * 16, &gr->base[0], gr->shuf[0], gr->wgt[0]) &&
		    stitch_half(p, g * 16 + 8, &gr->base[1], gr->shuf[1], gr->wgt[1])) {
			p->simd_groups++;
		} else {
			gr->base[0] = -1;
		}
	}
	return p;
err:
	stitch_plan_free(p);
	errno = ENOMEM;
	return NULL;
}

void stitch_plan_free(struct stitch_plan *p)
{
	if (!p)
		return;
	free(p->taps);
	free(p->groups);
	free(p);
}

const char *stitch_plan_kernel(const struct stitch_plan *p)
{
#ifdef STITCH_HAVE_SIMD
	if (p->groups)
		return STITCH_SIMD_NAME;
#endif
	return "portable";
}

double stitch_plan_simd_share(const struct stitch_plan *p)
{
	return p->groups ? p->simd_groups * 16.0 / (p->cols * 3.0) : 0.0;
}

/* Output bytes [k0, k1) of one row, byte by byte (the SIMD kernel's rare
 * cases and row tails). */
static void stitch_bytes(const struct stitch_plan *p, const uint8_t *src, uint8_t *dst,
			 uint32_t k0, uint32_t k1)
{
	for (uint32_t k = k0; k < k1; k++) {
		const struct stitch_tap *t = &p->taps[k / 3];
		uint32_t ch = k % 3;

		dst[k] = stitch_mix(src[t->off0 + ch], src[t->off1 + ch], t->w1);
	}
}

/* Blends one RGB pixel, three channels at once in 16-bit lanes of two
 * words; writes 4 bytes (the 4th is overwritten by the next pixel). */
static inline void stitch_pixel4(uint8_t *d, const uint8_t *a, const uint8_t *b, uint32_t w1)
{
	const uint32_t m = 0x00ff00ffu, half = (STITCH_WEIGHT_ONE / 2) * 0x00010001u;
	uint32_t x, y, w0 = STITCH_WEIGHT_ONE - w1, rb, ga;

	memcpy(&x, a, 4);
	memcpy(&y, b, 4);
	rb = (((x & m) * w0 + (y & m) * w1 + half) >> STITCH_WEIGHT_BITS) & m;
	ga = ((((x >> 8) & m) * w0 + ((y >> 8) & m) * w1 + half) << (8 - STITCH_WEIGHT_BITS)) &
		(m << 8);
	x = rb | ga;
	memcpy(d, &x, 4);
}

static void stitch_row_portable(const struct stitch_plan *p, const uint8_t *src, uint8_t *dst)
{
	const struct stitch_tap *t = p->taps;
	uint32_t c;

	for (c = 0; c + 1 < p->cols; c++)
		stitch_pixel4(dst + 3 * c, src + t[c].off0, src + t[c].off1, t[c].w1);
	stitch_bytes(p, src, dst, 3 * c, 3 * c + 3);
}

#ifdef STITCH_HAVE_SIMD
/* SIMD rows are done STITCH_ROW_BLOCK at a time so that each group's
 * shuffles and weights are loaded once per block, not once per row. */
#define STITCH_ROW_BLOCK 2
#endif

#ifdef STITCH_HAVE_X86

__attribute__((target("ssse3")))
static void stitch_rows_ssse3(const struct stitch_plan *p, const uint8_t *src, size_t sstride,
			      uint8_t *dst, size_t dstride, uint32_t nrows)
{
	const __m128i round = _mm_set1_epi16(STITCH_WEIGHT_ONE / 2);
	const struct stitch_group *gr = p->groups;

	for (uint32_t g = 0; g < p->ngroups; g++, gr++) {
		if (gr->base[0] < 0) {
			for (uint32_t r = 0; r < nrows; r++)
				stitch_bytes(p, src + r * sstride, dst + r * dstride, g * 16, g * 16 + 16);
			continue;
		}
		const __m128i m0 = _mm_loadu_si128((const __m128i *)gr->shuf[0]);
		const __m128i m1 = _mm_loadu_si128((const __m128i *)gr->shuf[1]);
		const __m128i w0 = _mm_loadu_si128((const __m128i *)gr->wgt[0]);
		const __m128i w1 = _mm_loadu_si128((const __m128i *)gr->wgt[1]);
		const uint8_t *s = src;
		uint8_t *d = dst + g * 16;

		for (uint32_t r = 0; r < nrows; r++, s += sstride, d += dstride) {
			__m128i s0 = _mm_loadu_si128((const __m128i *)(s + gr->base[0]));
			__m128i s1 = _mm_loadu_si128((const __m128i *)(s + gr->base[1]));
			__m128i r0 = _mm_maddubs_epi16(_mm_shuffle_epi8(s0, m0), w0);
			__m128i r1 = _mm_maddubs_epi16(_mm_shuffle_epi8(s1, m1), w1);

			r0 = _mm_srli_epi16(_mm_add_epi16(r0, round), STITCH_WEIGHT_BITS);
			r1 = _mm_srli_epi16(_mm_add_epi16(r1, round), STITCH_WEIGHT_BITS);
			_mm_storeu_si128((__m128i *)d, _mm_packus_epi16(r0, r1));
		}
	}
	for (uint32_t r = 0; r < nrows; r++)
		stitch_bytes(p, src + r * sstride, dst + r * dstride, p->ngroups * 16, p->cols * 3);
}
#endif

#ifdef STITCH_HAVE_NEON
/* The same plan as the SSSE3 kernel: TBL gathers the (a, b) pairs, widening
 * multiplies and a pairwise add make a * (ONE - w) + b * w (at most
 * 255 * 128, so 16 bits hold it as they do for pmaddubsw), and the rounding
 * shift adds ONE / 2 before shifting by BITS. */
static void stitch_rows_neon(const struct stitch_plan *p, const uint8_t *src, size_t sstride,
			     uint8_t *dst, size_t dstride, uint32_t nrows)
{
	const struct stitch_group *gr = p->groups;

	for (uint32_t g = 0; g < p->ngroups; g++, gr++) {
		if (gr->base[0] < 0) {
			for (uint32_t r = 0; r < nrows; r++)
				stitch_bytes(p, src + r * sstride, dst + r * dstride, g * 16, g * 16 + 16);
			continue;
		}
		const uint8x16_t m0 = vld1q_u8(gr->shuf[0]);
		const uint8x16_t m1 = vld1q_u8(gr->shuf[1]);
		const uint8x16_t w0 = vld1q_u8((const uint8_t *)gr->wgt[0]);
		const uint8x16_t w1 = vld1q_u8((const uint8_t *)gr->wgt[1]);
		const uint8_t *s = src;
		uint8_t *d = dst + g * 16;

		for (uint32_t r = 0; r < nrows; r++, s += sstride, d += dstride) {
			uint8x16_t g0 = vqtbl1q_u8(vld1q_u8(s + gr->base[0]), m0);
			uint8x16_t g1 = vqtbl1q_u8(vld1q_u8(s + gr->base[1]), m1);
			uint16x8_t r0 = vpaddq_u16(vmull_u8(vget_low_u8(g0), vget_low_u8(w0)),
						   vmull_high_u8(g0, w0));
			uint16x8_t r1 = vpaddq_u16(vmull_u8(vget_low_u8(g1), vget_low_u8(w1)),
						   vmull_high_u8(g1, w1));

			r0 = vrshrq_n_u16(r0, STITCH_WEIGHT_BITS);
			r1 = vrshrq_n_u16(r1, STITCH_WEIGHT_BITS);
			vst1q_u8(d, vqmovn_high_u16(vqmovn_u16(r0), r1));
		}
	}
	for (uint32_t r = 0; r < nrows; r++)
		stitch_bytes(p, src + r * sstride, dst + r * dstride, p->ngroups * 16, p->cols * 3);
}
#endif

void stitch_plan_run(const struct stitch_plan *p, const uint8_t *src, size_t src_stride,
		     uint8_t *dst, uint32_t rows)
{
	size_t dstride = (size_t)p->cols * 3;

#ifdef STITCH_HAVE_SIMD
	if (p->groups) {
		for (uint32_t r = 0; r < rows; r += STITCH_ROW_BLOCK)
#ifdef STITCH_HAVE_X86
			stitch_rows_ssse3(p, src + r * src_stride, src_stride, dst + r * dstride, dstride,
					  rows - r < STITCH_ROW_BLOCK ? rows - r : STITCH_ROW_BLOCK);
#else
			stitch_rows_neon(p, src + r * src_stride, src_stride, dst + r * dstride, dstride,
					 rows - r < STITCH_ROW_BLOCK ? rows - r : STITCH_ROW_BLOCK);
#endif
		return;
	}
#endif
	for (uint32_t r = 0; r < rows; r++)
		stitch_row_portable(p, src + r * src_stride, dst + r * dstride);
}
