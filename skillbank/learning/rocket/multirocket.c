/* MULTIROCKET features of sktime's fitted parameters, bit for bit sktime's _transform
 * (see multirocket.py), and optionally only for the biases that own a wanted feature.
 *
 * Per series (float64, standardised by the caller if asked) and its first difference:
 * MINIROCKET's 84 kernels, C_alpha and the nine shifted C_gamma built as sktime builds them
 * (float32 arrays, each update of C_alpha done in float64 and rounded; on the difference the
 * taps before the centre are shifted one sample less, as sktime's slices do), C = C_alpha +
 * C_gamma[i0] + C_gamma[i1] + C_gamma[i2] summed over the kernel's channels (on the
 * difference every kernel uses the first kernel's channels, as sktime's loop does), over
 * the whole series or without the padding at both ends. Each bias b then gives four
 * features of C in one pass: ppv (count of C > b), the longest stretch between values below
 * b, the mean of C + b over the values above b (in float64, added in order) and the mean of
 * their indices. numba's fastmath turns the divisions into multiplications by a reciprocal
 * (1 / n hoisted, 1 / ppv shared by two), so they are done that way here too.
 *
 * sktime's pass is one branchy loop per bias; here it is branch-free and does 8 kernels at
 * once, one per lane of an AVX2 vector: the kernels of one dilation and one window (every
 * other kernel), whose biases are the same f-th of their own, so each lane does exactly
 * sktime's operations in sktime's order for its kernel. */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#if defined(__AVX2__) && !defined(MULTIROCKET_SCALAR)
#include <immintrin.h>
#define VECTOR 1
#endif

#define LANES 8 /* kernels pooled side by side */

static const int taps[84][3] = { /* itertools.combinations(range(9), 3) */
#define T(a, b, c) {a, b, c},
    T(0,1,2) T(0,1,3) T(0,1,4) T(0,1,5) T(0,1,6) T(0,1,7) T(0,1,8) T(0,2,3) T(0,2,4) T(0,2,5) T(0,2,6) T(0,2,7)
    T(0,2,8) T(0,3,4) T(0,3,5) T(0,3,6) T(0,3,7) T(0,3,8) T(0,4,5) T(0,4,6) T(0,4,7) T(0,4,8) T(0,5,6) T(0,5,7)
    T(0,5,8) T(0,6,7) T(0,6,8) T(0,7,8) T(1,2,3) T(1,2,4) T(1,2,5) T(1,2,6) T(1,2,7) T(1,2,8) T(1,3,4) T(1,3,5)
    T(1,3,6) T(1,3,7) T(1,3,8) T(1,4,5) T(1,4,6) T(1,4,7) T(1,4,8) T(1,5,6) T(1,5,7) T(1,5,8) T(1,6,7) T(1,6,8)
    T(1,7,8) T(2,3,4) T(2,3,5) T(2,3,6) T(2,3,7) T(2,3,8) T(2,4,5) T(2,4,6) T(2,4,7) T(2,4,8) T(2,5,6) T(2,5,7)
    T(2,5,8) T(2,6,7) T(2,6,8) T(2,7,8) T(3,4,5) T(3,4,6) T(3,4,7) T(3,4,8) T(3,5,6) T(3,5,7) T(3,5,8) T(3,6,7)
    T(3,6,8) T(3,7,8) T(4,5,6) T(4,5,7) T(4,5,8) T(4,6,7) T(4,6,8) T(4,7,8) T(5,6,7) T(5,6,8) T(5,7,8) T(6,7,8)
#undef T
};

typedef struct {
    int32_t ppv[LANES], mean_index[LANES], last[LANES], stretch[LANES];
    double mean[LANES];
} pooled;

/* the statistics of each lane's C (c[t * LANES + lane], t < n) for its bias b[lane] */
static void pool(const float *restrict c, int n, const float *b, pooled *out) {
#ifdef VECTOR
    const __m256 bias = _mm256_loadu_ps(b);
    __m256i ppv = _mm256_setzero_si256(), mean_index = ppv, last = ppv, stretch = ppv, t8 = ppv;
    const __m256i one = _mm256_set1_epi32(1);
    __m256d mean_low = _mm256_setzero_pd(), mean_high = mean_low;
    for (int t = 0; t < n; t++) {
        const __m256 v = _mm256_loadu_ps(c + (size_t)t * LANES);
        const __m256 above_f = _mm256_cmp_ps(v, bias, _CMP_GT_OQ);
        const __m256i above = _mm256_castps_si256(above_f),
                      below = _mm256_castps_si256(_mm256_cmp_ps(v, bias, _CMP_LT_OQ));
        ppv = _mm256_sub_epi32(ppv, above); /* a true mask is -1 */
        mean_index = _mm256_add_epi32(mean_index, _mm256_and_si256(above, t8));
        const __m256 added = _mm256_and_ps(_mm256_add_ps(v, bias), above_f); /* + 0.0 where not above: no change */
        mean_low = _mm256_add_pd(mean_low, _mm256_cvtps_pd(_mm256_castps256_ps128(added)));
        mean_high = _mm256_add_pd(mean_high, _mm256_cvtps_pd(_mm256_extractf128_ps(added, 1)));
        stretch = _mm256_max_epi32(stretch, _mm256_and_si256(_mm256_sub_epi32(t8, last), below)); /* gaps are >= 0 */
        last = _mm256_blendv_epi8(last, t8, below);
        t8 = _mm256_add_epi32(t8, one);
    }
    _mm256_storeu_si256((__m256i *)out->ppv, ppv);
    _mm256_storeu_si256((__m256i *)out->mean_index, mean_index);
    _mm256_storeu_si256((__m256i *)out->last, last);
    _mm256_storeu_si256((__m256i *)out->stretch, stretch);
    _mm256_storeu_pd(out->mean, mean_low);
    _mm256_storeu_pd(out->mean + 4, mean_high);
#else
    for (int lane = 0; lane < LANES; lane++) {
        int32_t ppv = 0, mean_index = 0, last = 0, stretch = 0;
        double mean = 0.0;
        for (int t = 0; t < n; t++) {
            const float v = c[(size_t)t * LANES + lane];
            if (v > b[lane]) {
                ppv++;
                mean_index += t;
                mean += v + b[lane];
            } else if (v < b[lane]) {
                stretch = t - last > stretch ? t - last : stretch;
                last = t;
            }
        }
        out->ppv[lane] = ppv, out->mean_index[lane] = mean_index, out->last[lane] = last, out->stretch[lane] = stretch;
        out->mean[lane] = mean;
    }
#endif
    for (int lane = 0; lane < LANES; lane++) {
        const int32_t gap = n - 1 - out->last[lane];
        out->stretch[lane] = gap > out->stretch[lane] ? gap : out->stretch[lane];
    }
}

static double finite(double v) { /* np.nan_to_num of the float32 value */
    float f = (float)v;
    if (isnan(f)) return 0.0;
    if (isinf(f)) return f > 0 ? 3.4028234663852886e38 : -3.4028234663852886e38;
    return f;
}

/* whether any of the four features of biases [0, count) is wanted (their columns are n_features apart) */
static int wanted_any(const uint8_t *wanted, int64_t count, int64_t n_features) {
    for (int64_t f = 0; f < count; f++)
        if (wanted[f] | wanted[f + n_features] | wanted[f + 2 * n_features] | wanted[f + 3 * n_features]) return 1;
    return 0;
}

/* C_alpha (n_channels x length) and C_gamma (9 x n_channels x length) of x at this dilation */
static void shifted(const double *x, int n_channels, int length, int dilation, int difference, float *c_alpha,
                    float *c_gamma) {
    size_t plane = (size_t)n_channels * length;
    memset(c_gamma, 0, sizeof(float) * 9 * plane);
    for (size_t i = 0; i < plane; i++) {
        c_alpha[i] = (float)(-x[i]);
        c_gamma[4 * plane + i] = (float)((x[i] + x[i]) + x[i]);
    }
    for (int c = 0; c < n_channels; c++) {
        const double *xc = x + (size_t)c * length;
        float *ca = c_alpha + (size_t)c * length;
        for (int j = 0; j < 4; j++) { /* sktime: C[:, -end:] += A[:, :end], end = (the series' length) - (4 - j) d */
            int shift = (4 - j) * dilation - difference;
            float *cg = c_gamma + j * plane + (size_t)c * length;
            for (int t = shift; t < length; t++) {
                ca[t] = (float)((double)ca[t] + -xc[t - shift]);
                cg[t] = (float)((xc[t - shift] + xc[t - shift]) + xc[t - shift]);
            }
        }
        for (int j = 5; j < 9; j++) { /* C[:, :-start] += A[:, start:] */
            int shift = (j - 4) * dilation;
            float *cg = c_gamma + j * plane + (size_t)c * length;
            for (int t = 0; t < length - shift; t++) {
                ca[t] = (float)((double)ca[t] + -xc[t + shift]);
                cg[t] = (float)((xc[t + shift] + xc[t + shift]) + xc[t + shift]);
            }
        }
    }
}

/* C of one kernel: summed over its channels as numba's np.sum(axis=0), in order */
static void kernel_c(const float *c_alpha, const float *c_gamma, size_t plane, int length, const int *tap,
                     const int32_t *channels, int n_mine, float *restrict C) {
    for (int m = 0; m < n_mine; m++) {
        size_t c = (size_t)channels[m] * length;
        const float *a = c_alpha + c, *g0 = c_gamma + tap[0] * plane + c, *g1 = c_gamma + tap[1] * plane + c,
                    *g2 = c_gamma + tap[2] * plane + c;
        if (m == 0)
            for (int t = 0; t < length; t++) C[t] = ((a[t] + g0[t]) + g1[t]) + g2[t];
        else
            for (int t = 0; t < length; t++) C[t] += ((a[t] + g0[t]) + g1[t]) + g2[t];
    }
}

/* lanes[t * LANES + l] = rows[l * length + start + t] for t < n: the lanes' C side by side */
static void interleave(const float *rows, int length, int start, int n, float *restrict lanes) {
    int t = 0;
#ifdef VECTOR
    for (; t + 8 <= n; t += 8) { /* an 8 x 8 transpose */
        __m256 r[8], a[8], b[8];
        for (int l = 0; l < 8; l++) r[l] = _mm256_loadu_ps(rows + (size_t)l * length + start + t);
        for (int l = 0; l < 8; l += 2) {
            a[l] = _mm256_unpacklo_ps(r[l], r[l + 1]);
            a[l + 1] = _mm256_unpackhi_ps(r[l], r[l + 1]);
        }
        for (int l = 0; l < 8; l += 4) {
            b[l] = _mm256_shuffle_ps(a[l], a[l + 2], _MM_SHUFFLE(1, 0, 1, 0));
            b[l + 1] = _mm256_shuffle_ps(a[l], a[l + 2], _MM_SHUFFLE(3, 2, 3, 2));
            b[l + 2] = _mm256_shuffle_ps(a[l + 1], a[l + 3], _MM_SHUFFLE(1, 0, 1, 0));
            b[l + 3] = _mm256_shuffle_ps(a[l + 1], a[l + 3], _MM_SHUFFLE(3, 2, 3, 2));
        }
        for (int k = 0; k < 4; k++) {
            _mm256_storeu_ps(lanes + (size_t)(t + k) * 8, _mm256_permute2f128_ps(b[k], b[k + 4], 0x20));
            _mm256_storeu_ps(lanes + (size_t)(t + k + 4) * 8, _mm256_permute2f128_ps(b[k], b[k + 4], 0x31));
        }
    }
#endif
    for (; t < n; t++)
        for (int l = 0; l < LANES; l++) lanes[(size_t)t * LANES + l] = rows[(size_t)l * length + start + t];
}

/* one of the two transforms (the series, or its difference) of one series into row */
static void one_part(const double *x, int n_channels, int length, int difference, const int32_t *n_channels_per_combination,
                     const int32_t *channel_indices, const int32_t *dilations, int n_dilations,
                     const int32_t *n_features_per_dilation, const float *biases, const uint8_t *wanted,
                     int64_t n_features, int64_t offset, float *work, double *row) {
    size_t plane = (size_t)n_channels * length;
    float *c_alpha = work, *c_gamma = c_alpha + plane, *rows = c_gamma + 9 * plane, *lanes = rows + (size_t)LANES * length;
    int64_t feature = 0; /* of the dilation's first kernel */
    int combination = 0, channel = 0;
    for (int di = 0; di < n_dilations; di++) {
        int dilation = dilations[di], n_here = n_features_per_dilation[di];
        int first_channel[84];
        for (int kernel = 0; kernel < 84; kernel++) { /* sktime's loop over the difference stays on combination 0 */
            first_channel[kernel] = channel;
            if (!difference) channel += n_channels_per_combination[combination++];
        }
        if (!wanted_any(wanted + offset + feature, 84 * (int64_t)n_here, n_features)) {
            feature += 84 * (int64_t)n_here;
            continue;
        }
        shifted(x, n_channels, length, dilation, difference, c_alpha, c_gamma);
        for (int parity = 0; parity < 2; parity++) { /* the kernels of one window: every other one */
            int start = (di % 2 + parity) % 2 == 0 ? 0 : 4 * dilation, n = length - 2 * start;
            for (int group = parity; group < 84; group += 2 * LANES) {
                int kernels[LANES], count = 0;
                for (int k = group; k < 84 && count < LANES; k += 2) kernels[count++] = k;
                int needed = 0;
                for (int l = 0; l < count; l++)
                    needed |= wanted_any(wanted + offset + feature + kernels[l] * (int64_t)n_here, n_here, n_features);
                if (!needed) continue;
                for (int l = 0; l < LANES; l++) { /* C of each lane's kernel, a row each; spare lanes 0 */
                    float *row_l = rows + (size_t)l * length;
                    if (l < count) {
                        int kernel = kernels[l], combo = difference ? 0 : di * 84 + kernel;
                        kernel_c(c_alpha, c_gamma, plane, length, taps[kernel], channel_indices + first_channel[kernel],
                                 n_channels_per_combination[combo], row_l);
                    } else {
                        memset(row_l, 0, sizeof(float) * length);
                    }
                }
                interleave(rows, length, start, n, lanes);
                const double per_sample = 1.0 / n;
                for (int f = 0; f < n_here; f++) {
                    float b[LANES];
                    int todo = 0;
                    for (int l = 0; l < LANES; l++) {
                        int64_t bias = feature + kernels[l < count ? l : count - 1] * (int64_t)n_here + f;
                        b[l] = biases[bias];
                        todo |= l < count && wanted_any(wanted + offset + bias, 1, n_features);
                    }
                    if (!todo) continue;
                    pooled p;
                    pool(lanes, n, b, &p);
                    for (int l = 0; l < count; l++) {
                        int64_t column = offset + feature + kernels[l] * (int64_t)n_here + f;
                        double per_positive = 1.0 / (double)p.ppv[l], values[4] = {
                            finite((double)p.ppv[l] * per_sample), finite((double)p.stretch[l]),
                            p.ppv[l] > 0 ? finite(p.mean[l] * per_positive) : 0.0,
                            p.ppv[l] > 0 ? finite((double)p.mean_index[l] * per_positive) : -1.0};
                        for (int k = 0; k < 4; k++)
                            if (wanted[column + k * n_features]) row[column + k * n_features] = values[k];
                    }
                }
            }
        }
        feature += 84 * (int64_t)n_here;
    }
}

/* features of series [first, last) of X (n x n_channels x length) and X1 (its first
   difference) into out (n x width, width = 4 (n_features + n_features1)): float32 values, as
   sktime computes them, stored as doubles. The wanted mask is per column, as out; the
   difference's columns start at width / 2 and its four statistics are n_features apart,
   as in sktime. Index sums are int32: series of at most 65,536 samples (multirocket.py). */
int multirocket_transform(const double *X, const double *X1, int64_t first, int64_t last, int n_channels, int length,
                          const int32_t *n_channels_per_combination, const int32_t *channel_indices,
                          const int32_t *dilations, int n_dilations, const int32_t *n_features_per_dilation,
                          const float *biases, const int32_t *dilations1, int n_dilations1,
                          const int32_t *n_features_per_dilation1, const float *biases1, int64_t n_features,
                          int64_t width, const uint8_t *wanted, double *out) {
    size_t plane = (size_t)n_channels * length;
    float *work = malloc(sizeof(float) * (10 * plane + (size_t)length * 2 * LANES));
    if (!work) return -1;
    for (int64_t series = first; series < last; series++) {
        double *row = out + series * width;
        one_part(X + series * plane, n_channels, length, 0, n_channels_per_combination, channel_indices, dilations,
                 n_dilations, n_features_per_dilation, biases, wanted, n_features, 0, work, row);
        one_part(X1 + series * (int64_t)n_channels * (length - 1), n_channels, length - 1, 1, n_channels_per_combination,
                 channel_indices, dilations1, n_dilations1, n_features_per_dilation1, biases1, wanted, n_features,
                 width / 2, work, row);
    }
    free(work);
    return 0;
}
