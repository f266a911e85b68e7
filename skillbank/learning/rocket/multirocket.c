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
 * sktime's pass is one branchy loop per bias; here it is branch-free and does 16 kernels
 * (AVX-512) or 8 (AVX2) at once, one per lane of a vector: the kernels of one dilation and
 * one window (every other kernel), whose biases are the same f-th of their own, so each lane
 * does exactly sktime's operations in sktime's order for its kernel. The series goes by in
 * blocks of BLOCK samples, each pooled statistic carried from one block to the next, so
 * C_alpha, C_gamma and the kernels' C of a block stay in the L1 cache (the whole series'
 * C_gamma, 9 x channels x samples, did not). */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#if defined(__AVX2__) && !defined(MULTIROCKET_SCALAR)
#include <immintrin.h>
#define VECTOR 1
#if defined(__AVX512F__) && defined(__AVX512DQ__) && !defined(MULTIROCKET_AVX2)
#define WIDE 1 /* AVX-512: 16 kernels a vector, the comparisons as masks */
#endif
#endif

#ifdef WIDE
#define LANES 16 /* kernels pooled side by side */
#else
#define LANES 8
#endif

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

#define BLOCK 128 /* samples at a time: a block's C_alpha, C_gamma, rows and lanes stay in L1 */

/* one bias of a group of kernels: its value per lane, whether it is wanted, and the running
 * statistics of each lane's C (sktime's loop variables), carried from block to block */
typedef struct {
    float bias[LANES];
    int todo;
    int32_t ppv[LANES], mean_index[LANES], last[LANES], stretch[LANES];
    double mean[LANES];
} pooled;

/* the kernels pooled together: of one dilation and one window (every other kernel) */
typedef struct {
    int kernels[LANES], count, start, needed;
} group;

/* sktime's loop over samples j = first .. first + n - 1 of each lane's C (c[(j - first) * LANES + lane])
 * for its bias, continued from the statistics in p */
static void pool(const float *restrict c, int n, int first, pooled *p) {
#if defined(WIDE)
    /* the longest stretch is the most of j - last over every j, not only the j below b: between
     * two values below b, j - last grows up to the later one's gap, and after the last one up
     * to the gap at the end, which is what sktime adds after its loop */
    const __m512 bias = _mm512_loadu_ps(p->bias);
    __m512i ppv = _mm512_loadu_si512(p->ppv), mean_index = _mm512_loadu_si512(p->mean_index),
            last = _mm512_loadu_si512(p->last), stretch = _mm512_loadu_si512(p->stretch), j16 = _mm512_set1_epi32(first);
    const __m512i one = _mm512_set1_epi32(1);
    __m512d mean_low = _mm512_loadu_pd(p->mean), mean_high = _mm512_loadu_pd(p->mean + 8);
    for (int t = 0; t < n; t++) {
        const __m512 v = _mm512_loadu_ps(c + (size_t)t * LANES);
        const __mmask16 above = _mm512_cmp_ps_mask(v, bias, _CMP_GT_OQ), below = _mm512_cmp_ps_mask(v, bias, _CMP_LT_OQ);
        ppv = _mm512_mask_add_epi32(ppv, above, ppv, one);
        mean_index = _mm512_mask_add_epi32(mean_index, above, mean_index, j16);
        const __m512 added = _mm512_add_ps(v, bias); /* in float32, then added in float64 where above */
        mean_low = _mm512_mask_add_pd(mean_low, (__mmask8)above, mean_low, _mm512_cvtps_pd(_mm512_castps512_ps256(added)));
        mean_high = _mm512_mask_add_pd(mean_high, (__mmask8)(above >> 8), mean_high,
                                       _mm512_cvtps_pd(_mm512_extractf32x8_ps(added, 1)));
        stretch = _mm512_max_epi32(stretch, _mm512_sub_epi32(j16, last));
        last = _mm512_mask_mov_epi32(last, below, j16);
        j16 = _mm512_add_epi32(j16, one);
    }
    _mm512_storeu_si512(p->ppv, ppv);
    _mm512_storeu_si512(p->mean_index, mean_index);
    _mm512_storeu_si512(p->last, last);
    _mm512_storeu_si512(p->stretch, stretch);
    _mm512_storeu_pd(p->mean, mean_low);
    _mm512_storeu_pd(p->mean + 8, mean_high);
#elif defined(VECTOR)
    const __m256 bias = _mm256_loadu_ps(p->bias);
    __m256i ppv = _mm256_loadu_si256((const __m256i *)p->ppv), mean_index = _mm256_loadu_si256((const __m256i *)p->mean_index),
            last = _mm256_loadu_si256((const __m256i *)p->last), stretch = _mm256_loadu_si256((const __m256i *)p->stretch),
            j8 = _mm256_set1_epi32(first);
    const __m256i one = _mm256_set1_epi32(1);
    __m256d mean_low = _mm256_loadu_pd(p->mean), mean_high = _mm256_loadu_pd(p->mean + 4);
    for (int t = 0; t < n; t++) {
        const __m256 v = _mm256_loadu_ps(c + (size_t)t * LANES);
        const __m256 above_f = _mm256_cmp_ps(v, bias, _CMP_GT_OQ);
        const __m256i above = _mm256_castps_si256(above_f),
                      below = _mm256_castps_si256(_mm256_cmp_ps(v, bias, _CMP_LT_OQ));
        ppv = _mm256_sub_epi32(ppv, above); /* a true mask is -1 */
        mean_index = _mm256_add_epi32(mean_index, _mm256_and_si256(above, j8));
        const __m256 added = _mm256_and_ps(_mm256_add_ps(v, bias), above_f); /* + 0.0 where not above: no change */
        mean_low = _mm256_add_pd(mean_low, _mm256_cvtps_pd(_mm256_castps256_ps128(added)));
        mean_high = _mm256_add_pd(mean_high, _mm256_cvtps_pd(_mm256_extractf128_ps(added, 1)));
        stretch = _mm256_max_epi32(stretch, _mm256_sub_epi32(j8, last)); /* as above */
        last = _mm256_blendv_epi8(last, j8, below);
        j8 = _mm256_add_epi32(j8, one);
    }
    _mm256_storeu_si256((__m256i *)p->ppv, ppv);
    _mm256_storeu_si256((__m256i *)p->mean_index, mean_index);
    _mm256_storeu_si256((__m256i *)p->last, last);
    _mm256_storeu_si256((__m256i *)p->stretch, stretch);
    _mm256_storeu_pd(p->mean, mean_low);
    _mm256_storeu_pd(p->mean + 4, mean_high);
#else
    for (int lane = 0; lane < LANES; lane++) {
        const float b = p->bias[lane];
        for (int t = 0; t < n; t++) {
            const float v = c[(size_t)t * LANES + lane];
            const int j = first + t;
            if (v > b) {
                p->ppv[lane]++;
                p->mean_index[lane] += j;
                p->mean[lane] += v + b;
            } else if (v < b) {
                p->stretch[lane] = j - p->last[lane] > p->stretch[lane] ? j - p->last[lane] : p->stretch[lane];
                p->last[lane] = j;
            }
        }
    }
#endif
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

/* C_alpha (n_channels x BLOCK) and C_gamma (9 x n_channels x BLOCK) of x at this dilation, for
 * samples [b0, b1) of each channel; every value updated in sktime's order (the taps before, then after) */
static void shifted(const double *x, int n_channels, int length, int dilation, int difference, int b0, int b1,
                    float *c_alpha, float *c_gamma) {
    const size_t plane = (size_t)n_channels * BLOCK;
    for (int c = 0; c < n_channels; c++) {
        const double *xc = x + (size_t)c * length;
        float *ca = c_alpha + (size_t)c * BLOCK - b0, *g4 = c_gamma + 4 * plane + (size_t)c * BLOCK - b0;
        for (int t = b0; t < b1; t++) {
            ca[t] = (float)(-xc[t]);
            g4[t] = (float)((xc[t] + xc[t]) + xc[t]);
        }
        for (int j = 0; j < 9; j++) { /* sktime: C[:, -end:] += A[:, :end] before the centre, C[:, :-start] += A[:, start:] after */
            if (j == 4) continue;
            const int shift = j < 4 ? -((4 - j) * dilation - difference) : (j - 4) * dilation; /* sample t reads t + shift */
            const int lo = b0 > -shift ? b0 : -shift, hi = b1 < length - shift ? b1 : length - shift;
            float *cg = c_gamma + j * plane + (size_t)c * BLOCK - b0;
            for (int t = b0; t < b1; t++) cg[t] = 0.0f;
            for (int t = lo; t < hi; t++) {
                ca[t] = (float)((double)ca[t] + -xc[t + shift]);
                cg[t] = (float)((xc[t + shift] + xc[t + shift]) + xc[t + shift]);
            }
        }
    }
}

/* C of one kernel over n samples of the block: summed over its channels as numba's np.sum(axis=0), in order */
static void kernel_c(const float *c_alpha, const float *c_gamma, const int *tap, const int32_t *channels, int n_mine,
                     int n_channels, int from, int n, float *restrict C) {
    const size_t plane = (size_t)n_channels * BLOCK;
    for (int m = 0; m < n_mine; m++) {
        size_t c = (size_t)channels[m] * BLOCK + from;
        const float *a = c_alpha + c, *g0 = c_gamma + tap[0] * plane + c, *g1 = c_gamma + tap[1] * plane + c,
                    *g2 = c_gamma + tap[2] * plane + c;
        if (m == 0)
            for (int t = 0; t < n; t++) C[t] = ((a[t] + g0[t]) + g1[t]) + g2[t];
        else
            for (int t = 0; t < n; t++) C[t] += ((a[t] + g0[t]) + g1[t]) + g2[t];
    }
}

/* lanes[t * LANES + l] = rows[l * BLOCK + t] for t < n: the lanes' C side by side */
static void interleave(const float *rows, int n, float *restrict lanes) {
    int t = 0;
#ifdef VECTOR
    for (; t + 8 <= n; t += 8) /* 8 x 8 transposes, one per 8 lanes */
        for (int l0 = 0; l0 < LANES; l0 += 8) {
            __m256 r[8], a[8], b[8];
            for (int l = 0; l < 8; l++) r[l] = _mm256_loadu_ps(rows + (size_t)(l0 + l) * BLOCK + t);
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
                _mm256_storeu_ps(lanes + (size_t)(t + k) * LANES + l0, _mm256_permute2f128_ps(b[k], b[k + 4], 0x20));
                _mm256_storeu_ps(lanes + (size_t)(t + k + 4) * LANES + l0, _mm256_permute2f128_ps(b[k], b[k + 4], 0x31));
            }
        }
#endif
    for (; t < n; t++)
        for (int l = 0; l < LANES; l++) lanes[(size_t)t * LANES + l] = rows[(size_t)l * BLOCK + t];
}

/* what one part's layout says about one dilation */
typedef struct {
    const int32_t *n_channels_per_combination, *channel_indices, *dilations, *n_features_per_dilation;
    const float *biases;
    int n_dilations, difference;
    int64_t offset; /* of the part's first column */
} part;

/* the groups of a dilation (window by window, LANES kernels a group) and their pooled
 * biases, zeroed; returns how many groups */
static int groups_of(const part *pt, int di, int64_t feature, const uint8_t *wanted, int64_t n_features,
                     group *groups, pooled *pools) {
    const int dilation = pt->dilations[di], n_here = pt->n_features_per_dilation[di];
    int n_groups = 0;
    for (int parity = 0; parity < 2; parity++)
        for (int first = parity; first < 84; first += 2 * LANES) {
            group *g = groups + n_groups;
            g->count = 0, g->needed = 0;
            g->start = (di % 2 + parity) % 2 == 0 ? 0 : 4 * dilation; /* every other kernel leaves out the padding */
            for (int k = first; k < 84 && g->count < LANES; k += 2) g->kernels[g->count++] = k;
            for (int f = 0; f < n_here; f++) {
                pooled *p = pools + (size_t)n_groups * n_here + f;
                memset(p, 0, sizeof(*p));
                for (int l = 0; l < LANES; l++) { /* spare lanes repeat the last kernel's bias, on a C of 0 */
                    int64_t bias = feature + g->kernels[l < g->count ? l : g->count - 1] * (int64_t)n_here + f;
                    p->bias[l] = pt->biases[bias];
                    p->todo |= l < g->count && wanted_any(wanted + pt->offset + bias, 1, n_features);
                }
                g->needed |= p->todo;
            }
            n_groups++;
        }
    return n_groups;
}

/* the four features of each lane of a pooled bias, over its n samples, into the wanted columns of row */
static void finish(const group *g, const pooled *p, int n, int64_t column0, int n_here, const uint8_t *wanted,
                   int64_t n_features, double *row) {
    const double per_sample = 1.0 / n; /* numba's fastmath: a multiplication by the reciprocal */
    for (int l = 0; l < g->count; l++) {
        const int32_t gap = n - 1 - p->last[l], stretch = gap > p->stretch[l] ? gap : p->stretch[l];
        const int64_t column = column0 + g->kernels[l] * (int64_t)n_here;
        const double per_positive = 1.0 / (double)p->ppv[l], values[4] = {
            finite((double)p->ppv[l] * per_sample), finite((double)stretch),
            p->ppv[l] > 0 ? finite(p->mean[l] * per_positive) : 0.0,
            p->ppv[l] > 0 ? finite((double)p->mean_index[l] * per_positive) : -1.0};
        for (int k = 0; k < 4; k++)
            if (wanted[column + k * n_features]) row[column + k * n_features] = values[k];
    }
}

/* one dilation of one part of one series: block by block, each group's C then its biases pooled */
static void one_dilation(const double *x, int n_channels, int length, const part *pt, int di, const int *first_channel,
                         int64_t feature, const uint8_t *wanted, int64_t n_features, float *work, group *groups,
                         pooled *pools, double *row) {
    const size_t plane = (size_t)n_channels * BLOCK;
    float *c_alpha = work, *c_gamma = c_alpha + plane, *rows = c_gamma + 9 * plane, *lanes = rows + (size_t)LANES * BLOCK;
    const int n_here = pt->n_features_per_dilation[di];
    const int n_groups = groups_of(pt, di, feature, wanted, n_features, groups, pools);
    for (int b0 = 0; b0 < length; b0 += BLOCK) {
        const int b1 = b0 + BLOCK < length ? b0 + BLOCK : length;
        shifted(x, n_channels, length, pt->dilations[di], pt->difference, b0, b1, c_alpha, c_gamma);
        for (int gi = 0; gi < n_groups; gi++) {
            const group *g = groups + gi;
            const int s0 = b0 > g->start ? b0 : g->start, s1 = b1 < length - g->start ? b1 : length - g->start;
            if (!g->needed || s0 >= s1) continue;
            for (int l = 0; l < LANES; l++) { /* C of each lane's kernel, a row each; spare lanes 0 */
                float *row_l = rows + (size_t)l * BLOCK;
                if (l < g->count) {
                    const int kernel = g->kernels[l], combo = pt->difference ? 0 : di * 84 + kernel;
                    kernel_c(c_alpha, c_gamma, taps[kernel], pt->channel_indices + first_channel[kernel],
                             pt->n_channels_per_combination[combo], n_channels, s0 - b0, s1 - s0, row_l);
                } else {
                    memset(row_l, 0, sizeof(float) * (s1 - s0));
                }
            }
            interleave(rows, s1 - s0, lanes);
            for (int f = 0; f < n_here; f++) {
                pooled *p = pools + (size_t)gi * n_here + f;
                if (p->todo) pool(lanes, s1 - s0, s0 - g->start, p);
            }
        }
    }
    for (int gi = 0; gi < n_groups; gi++)
        for (int f = 0; f < n_here; f++) {
            const pooled *p = pools + (size_t)gi * n_here + f;
            if (p->todo)
                finish(groups + gi, p, length - 2 * groups[gi].start, pt->offset + feature + f, n_here, wanted,
                       n_features, row);
        }
}

/* one of the two transforms (the series, or its difference) of one series into row */
static void one_part(const double *x, int n_channels, int length, const part *pt, const uint8_t *wanted,
                     int64_t n_features, float *work, group *groups, pooled *pools, double *row) {
    int64_t feature = 0; /* of the dilation's first kernel */
    int combination = 0, channel = 0;
    for (int di = 0; di < pt->n_dilations; di++) {
        const int n_here = pt->n_features_per_dilation[di];
        int first_channel[84];
        for (int kernel = 0; kernel < 84; kernel++) { /* sktime's loop over the difference stays on combination 0 */
            first_channel[kernel] = channel;
            if (!pt->difference) channel += pt->n_channels_per_combination[combination++];
        }
        if (wanted_any(wanted + pt->offset + feature, 84 * (int64_t)n_here, n_features))
            one_dilation(x, n_channels, length, pt, di, first_channel, feature, wanted, n_features, work, groups, pools,
                         row);
        feature += 84 * (int64_t)n_here;
    }
}

static int most_per_dilation(const int32_t *n_features_per_dilation, int n_dilations) {
    int most = 1;
    for (int di = 0; di < n_dilations; di++) most = n_features_per_dilation[di] > most ? n_features_per_dilation[di] : most;
    return most;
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
    const part series = {n_channels_per_combination, channel_indices, dilations, n_features_per_dilation, biases,
                         n_dilations, 0, 0},
               difference = {n_channels_per_combination, channel_indices, dilations1, n_features_per_dilation1,
                             biases1, n_dilations1, 1, width / 2};
    const int most = most_per_dilation(n_features_per_dilation, n_dilations) >
                             most_per_dilation(n_features_per_dilation1, n_dilations1)
                         ? most_per_dilation(n_features_per_dilation, n_dilations)
                         : most_per_dilation(n_features_per_dilation1, n_dilations1);
    const int max_groups = 2 * ((42 + LANES - 1) / LANES);
    float *work = malloc(sizeof(float) * ((size_t)10 * n_channels * BLOCK + (size_t)2 * LANES * BLOCK));
    group *groups = malloc(sizeof(group) * max_groups);
    pooled *pools = malloc(sizeof(pooled) * max_groups * (size_t)most);
    if (!work || !groups || !pools) {
        free(work), free(groups), free(pools);
        return -1;
    }
    for (int64_t s = first; s < last; s++) {
        double *row = out + s * width;
        one_part(X + s * (int64_t)n_channels * length, n_channels, length, &series, wanted, n_features, work, groups,
                 pools, row);
        one_part(X1 + s * (int64_t)n_channels * (length - 1), n_channels, length - 1, &difference, wanted, n_features,
                 work, groups, pools, row);
    }
    free(work), free(groups), free(pools);
    return 0;
}
