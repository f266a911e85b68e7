/* MINIROCKET features of sktime's fitted parameters, the same float32 arithmetic in the
 * same order as sktime's _transform_multi (so the same bits), without its temporary arrays,
 * and optionally only for the wanted features. See minirocket.py. */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

static int count_above(const float *restrict C, float bias, int start, int stop) {
    int positive = 0;
    for (int t = start; t < stop; t++) positive += C[t] > bias;
    return positive;
}

/* the same for four biases in one pass over C: each value is loaded once, not four times */
static void count_above_4(const float *restrict C, const float *restrict bias, int start, int stop, int *restrict positive) {
    int p0 = 0, p1 = 0, p2 = 0, p3 = 0;
    const float b0 = bias[0], b1 = bias[1], b2 = bias[2], b3 = bias[3];
    for (int t = start; t < stop; t++) {
        const float v = C[t];
        p0 += v > b0; p1 += v > b1; p2 += v > b2; p3 += v > b3;
    }
    positive[0] = p0; positive[1] = p1; positive[2] = p2; positive[3] = p3;
}

/* as sktime: the count over the length in float64, rounded to float32 */
static double proportion(int positive, int n) { return (float)((double)positive / n); }

/* C (+)= alpha + gamma0 + gamma1 + gamma2, added left to right as sktime does */
static void add_kernel(float *restrict C, const float *restrict alpha, const float *restrict gamma0,
                       const float *restrict gamma1, const float *restrict gamma2, int start, int stop, int first) {
    if (first)
        for (int t = start; t < stop; t++) C[t] = alpha[t] + gamma0[t] + gamma1[t] + gamma2[t];
    else
        for (int t = start; t < stop; t++) C[t] += alpha[t] + gamma0[t] + gamma1[t] + gamma2[t];
}

/* features of series [first, last) of X (n x n_channels x length) into out: float32 values, as
   sktime computes them, stored as doubles for the float64 maths after, feature f of series s at
   out[s * series_stride + f * feature_stride]: (n_features, 1) for a row per series, (1, n)
   for a row per feature (the layout the fit's ridge maths reads) */
int minirocket_transform(const float *X, int64_t first, int64_t last, int n_channels, int length,
                         const int32_t *n_channels_per_combination, const int32_t *channel_indices,
                         const int32_t *dilations, int n_dilations, const int32_t *n_features_per_dilation,
                         const float *biases, const uint8_t *wanted, int64_t n_features, int64_t series_stride,
                         int64_t feature_stride, double *out) {
    int taps[84][3], k = 0;  /* the 84 kernels: 3 of the 9 taps, in itertools.combinations order */
    for (int i = 0; i < 9; i++)
        for (int j = i + 1; j < 9; j++)
            for (int l = j + 1; l < 9; l++) { taps[k][0] = i; taps[k][1] = j; taps[k][2] = l; k++; }
    size_t plane = (size_t)n_channels * length;
    float *work = malloc(sizeof(float) * (12 * plane + length));
    if (!work) return -1;
    float *A = work, *G = A + plane, *c_alpha = G + plane, *c_gamma = c_alpha + plane, *C = c_gamma + 9 * plane;
    for (int64_t series = first; series < last; series++) {
        const float *x = X + series * plane;
        double *row = out + series * series_stride;
        for (size_t i = 0; i < plane; i++) { A[i] = -x[i]; G[i] = x[i] + x[i] + x[i]; }
        int64_t feature = 0;
        int combination = 0, channel = 0;
        for (int di = 0; di < n_dilations; di++) {
            int dilation = dilations[di], padding = 4 * dilation, n_here = n_features_per_dilation[di];
            /* shifted copies G_j(t) = G(t + (j - 4) d) and their A counterparts summed into c_alpha,
               in sktime's order: A, then the taps before (4d .. d), then after (d .. 4d) */
            memcpy(c_alpha, A, sizeof(float) * plane);
            memset(c_gamma, 0, sizeof(float) * 9 * plane);
            memcpy(c_gamma + 4 * plane, G, sizeof(float) * plane);
            for (int j = 0; j < 4; j++) {
                int shift = (4 - j) * dilation;
                for (int c = 0; c < n_channels; c++) {
                    float *ca = c_alpha + c * length, *cg = c_gamma + j * plane + c * length;
                    const float *a = A + c * length, *g = G + c * length;
                    for (int t = shift; t < length; t++) { ca[t] += a[t - shift]; cg[t] = g[t - shift]; }
                }
            }
            for (int j = 5; j < 9; j++) {
                int shift = (j - 4) * dilation;
                for (int c = 0; c < n_channels; c++) {
                    float *ca = c_alpha + c * length, *cg = c_gamma + j * plane + c * length;
                    const float *a = A + c * length, *g = G + c * length;
                    for (int t = 0; t < length - shift; t++) { ca[t] += a[t + shift]; cg[t] = g[t + shift]; }
                }
            }
            for (int kernel = 0; kernel < 84; kernel++) {
                int n_mine = n_channels_per_combination[combination], needed = 0;
                for (int f = 0; f < n_here; f++) needed |= wanted[feature + f];
                if (needed) {
                    /* every other kernel leaves out the padding at both ends */
                    int start = ((di % 2 + kernel) % 2 == 0) ? 0 : padding;
                    int stop = length - start;
                    for (int m = 0; m < n_mine; m++) {
                        int c = channel_indices[channel + m];
                        add_kernel(C, c_alpha + c * length, c_gamma + taps[kernel][0] * plane + c * length,
                                   c_gamma + taps[kernel][1] * plane + c * length,
                                   c_gamma + taps[kernel][2] * plane + c * length, start, stop, m == 0);
                    }
                    int f = 0, positive[4];
                    for (; f + 4 <= n_here; f += 4) {
                        if (!(wanted[feature + f] | wanted[feature + f + 1] | wanted[feature + f + 2] | wanted[feature + f + 3]))
                            continue;
                        count_above_4(C, biases + feature + f, start, stop, positive);
                        for (int k = 0; k < 4; k++)
                            if (wanted[feature + f + k])
                                row[(feature + f + k) * feature_stride] = proportion(positive[k], stop - start);
                    }
                    for (; f < n_here; f++)
                        if (wanted[feature + f])
                            row[(feature + f) * feature_stride] =
                                proportion(count_above(C, biases[feature + f], start, stop), stop - start);
                }
                feature += n_here;
                combination++;
                channel += n_mine;
            }
        }
    }
    free(work);
    return 0;
}
