/* ROCKET features of sktime's fitted kernels, bit for bit sktime's _apply_kernels (see
 * rocket.py), and optionally only for the kernels that own a wanted feature.
 *
 * sktime's kernel is compiled by numba with fastmath, so the sum of a kernel at one
 * position is not the written loop but what LLVM made of it on x86-64 with FMA and AVX2:
 *   sum = bias, then for each tap j (and each of its channels k, in order) inside the series
 *   sum = fma(x, w, sum); except for one channel and 8 or more taps, where taps 0..7 are a
 *   vector of 8 lanes, lane l = fma(x_l, w_l, l == 0 ? bias : 0), reduced as
 *   ((l0 + l4) + (l2 + l6)) + ((l1 + l5) + (l3 + l7)), then the taps from 8 on fma'd in turn.
 * Taps outside the series are skipped there; here the series is padded with zeros, and
 * fma(0, w, s) is s, so every position is the same straight sequence of operations and 8
 * (AVX2) or 16 (AVX-512) positions go in one vector, each lane its own position, so the
 * order per position is unchanged. ppv = count(sum > 0) / n (in float64, then float32), max = max(sum). */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <math.h>

#if defined(__AVX2__) && defined(__FMA__) && !defined(ROCKET_SCALAR)
#include <immintrin.h>
#define VECTOR 1
#if defined(__AVX512F__)
typedef __m512 vec; /* 16 positions, one per lane */
#define W 16
#define LOAD _mm512_loadu_ps
#define SET1 _mm512_set1_ps
#define FMADD _mm512_fmadd_ps
#define MUL _mm512_mul_ps
#define ADD _mm512_add_ps
#define MAX _mm512_max_ps
/* how many of the first n lanes are > 0, and v with the lanes from n on at -inf */
static inline int count_positive(vec v, int n) {
    return __builtin_popcount(_mm512_cmp_ps_mask(v, _mm512_setzero_ps(), _CMP_GT_OQ) & ((1u << n) - 1));
}
static inline vec first_lanes(vec v, int n) { return _mm512_mask_blend_ps((__mmask16)((1u << n) - 1), SET1(-INFINITY), v); }
#else
typedef __m256 vec; /* 8 positions, one per lane */
#define W 8
#define LOAD _mm256_loadu_ps
#define SET1 _mm256_set1_ps
#define FMADD _mm256_fmadd_ps
#define MUL _mm256_mul_ps
#define ADD _mm256_add_ps
#define MAX _mm256_max_ps
static inline int count_positive(vec v, int n) {
    return __builtin_popcount(_mm256_movemask_ps(_mm256_cmp_ps(v, _mm256_setzero_ps(), _CMP_GT_OQ)) & ((1u << n) - 1));
}
static inline vec first_lanes(vec v, int n) {
    __m256 inside = _mm256_castsi256_ps(_mm256_cmpgt_epi32(_mm256_set1_epi32(n), _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7)));
    return _mm256_blendv_ps(SET1(-INFINITY), v, inside);
}
#endif
#define U (32 / W) /* vectors per step: the weights broadcast once for 32 positions */
#endif

#define BLOCK 32 /* positions per step */

static inline float madd(float x, float w, float s) {
#ifdef __FP_FAST_FMAF
    return fmaf(x, w, s);
#else
    return x * w + s; /* no FMA: LLVM could not contract either */
#endif
}

/* the sum at one position; x[c] points at the position's first tap in channel c's padded copy */
static inline float kernel_sum(const float *const *x, const float *w, int len, int dilation, int nci, float bias) {
    float s;
    if (nci == 1 && len >= 8) {
        const float *x0 = x[0];
        float l[8];
        for (int k = 0; k < 8; k++) l[k] = k ? x0[k * dilation] * w[k] : madd(x0[0], w[0], bias);
        s = ((l[0] + l[4]) + (l[2] + l[6])) + ((l[1] + l[5]) + (l[3] + l[7]));
        for (int j = 8; j < len; j++) s = madd(x0[j * dilation], w[j], s);
    } else {
        s = bias;
        for (int j = 0; j < len; j++)
            for (int k = 0; k < nci; k++) s = madd(x[k][j * dilation], w[k * len + j], s);
    }
    return s;
}

#ifdef VECTOR
/* the sums at W U consecutive positions, one per lane, into s[0..U) */
static inline void kernel_sums(const float *const *x, int offset, const float *w, int len, int dilation, int nci,
                               vec bias, vec *s) {
    if (nci == 1 && len >= 8) {
        const float *x0 = x[0] + offset;
        for (int u = 0; u < U; u++) {
            const float *xu = x0 + W * u;
            vec l[8];
            l[0] = FMADD(LOAD(xu), SET1(w[0]), bias);
            for (int k = 1; k < 8; k++) l[k] = MUL(LOAD(xu + k * dilation), SET1(w[k]));
            s[u] = ADD(ADD(ADD(l[0], l[4]), ADD(l[2], l[6])), ADD(ADD(l[1], l[5]), ADD(l[3], l[7])));
        }
        for (int j = 8; j < len; j++) {
            const vec wj = SET1(w[j]);
            for (int u = 0; u < U; u++) s[u] = FMADD(LOAD(x0 + j * dilation + W * u), wj, s[u]);
        }
    } else {
        for (int u = 0; u < U; u++) s[u] = bias;
        for (int j = 0; j < len; j++)
            for (int k = 0; k < nci; k++) {
                const float *xk = x[k] + offset + j * dilation;
                const vec wkj = SET1(w[k * len + j]);
                for (int u = 0; u < U; u++) s[u] = FMADD(LOAD(xk + W * u), wkj, s[u]);
            }
    }
}
#endif

/* ppv and max of one kernel over its n_out positions */
static void one_kernel(const float *const *x, const float *w, int len, int dilation, int nci, float bias, int n_out,
                       int *ppv, float *max) {
    int positive = 0;
    float top = -INFINITY;
#ifdef VECTOR
    /* the last step's lanes past n_out read the padding (BLOCK) and are left out */
    vec top_lanes = SET1(-INFINITY);
    for (int t = 0; t < n_out; t += W * U) {
        vec s[U];
        kernel_sums(x, t, w, len, dilation, nci, SET1(bias), s);
        for (int u = 0; u < U; u++) {
            int inside = n_out - (t + W * u);
            if (inside <= 0) break;
            if (inside < W) s[u] = first_lanes(s[u], inside);
            positive += count_positive(s[u], inside < W ? inside : W);
            top_lanes = MAX(top_lanes, s[u]);
        }
    }
    float lanes[W];
    memcpy(lanes, &top_lanes, sizeof lanes);
    for (int k = 0; k < W; k++) top = lanes[k] > top ? lanes[k] : top;
#else
    for (int t = 0; t < n_out; t++) {
        const float *xt[16];
        for (int k = 0; k < nci; k++) xt[k] = x[k] + t;
        float s = kernel_sum(xt, w, len, dilation, nci, bias);
        positive += s > 0;
        top = s > top ? s : top;
    }
#endif
    *ppv = positive;
    *max = top;
}

/* features of series [first, last) of X (n x n_channels x length) into out (n x 2 n_kernels):
   float32 values, as sktime computes them, stored as doubles for the float64 maths after.
   Kernels of up to 15 taps on up to 7 channels: sktime's are 7, 9 or 11 taps, and rocket.py
   leaves kernels on 8 or more channels to sktime (it sums those channels in vector lanes). */
int rocket_transform(const float *X, int64_t first, int64_t last, int n_channels, int length, const float *weights,
                     const int32_t *lengths, const float *biases, const int32_t *dilations, const int32_t *paddings,
                     const int32_t *n_channel_indices, const int32_t *channel_indices, int64_t n_kernels,
                     const uint8_t *wanted, double *out) {
    int pad = 0;
    for (int64_t k = 0; k < n_kernels; k++) pad = paddings[k] > pad ? paddings[k] : pad;
    /* each channel: pad zeros, the series, pad zeros and a block's overrun */
    size_t stride = (size_t)pad + length + pad + BLOCK;
    float *padded = calloc((size_t)n_channels * stride, sizeof(float));
    if (!padded) return -1;
    for (int64_t series = first; series < last; series++) {
        const float *x = X + series * (int64_t)n_channels * length;
        double *row = out + series * 2 * n_kernels;
        for (int c = 0; c < n_channels; c++) memcpy(padded + c * stride + pad, x + (size_t)c * length, sizeof(float) * length);
        int64_t a1 = 0, a2 = 0; /* offsets into weights and channel_indices */
        for (int64_t k = 0; k < n_kernels; k++) {
            int len = lengths[k], nci = n_channel_indices[k], d = dilations[k], p = paddings[k];
            if (wanted[2 * k] | wanted[2 * k + 1]) {
                const float *xs[16];
                for (int m = 0; m < nci; m++) xs[m] = padded + channel_indices[a2 + m] * stride + pad - p;
                int n_out = length + 2 * p - (len - 1) * d, ppv;
                float top;
                one_kernel(xs, weights + a1, len, d, nci, biases[k], n_out, &ppv, &top);
                if (wanted[2 * k]) row[2 * k] = (float)((double)ppv / n_out);
                if (wanted[2 * k + 1]) row[2 * k + 1] = top;
            }
            a1 += (int64_t)nci * len;
            a2 += nci;
        }
    }
    free(padded);
    return 0;
}
