/*
 * The algebraic estimator of F in the ultra-local model dy/dt = F + alpha u
 * (controllers/estimator.py, docs/algorithms.md section 4), for the two channels x and y.
 *
 * With N = T / Ts and S = N (N+1) (N+2) / 12, the form that is exact for the sampled plant
 * y_{j+1} = y_j + Ts (F + alpha u_j):
 *
 *     Fhat_k = sum_{j=0..N} (j - N/2) / (Ts S) y_{k-N+j}
 *              - alpha sum_{i=0..N-1} (i+1) (N-i) / (2 S) u_{k-N+i}.
 *
 * Row r of the window (oldest first) holds y_{k-N+r} and u_{k-N+r-1}; its terms are
 * w_y[r] y (term 2r) and w_u[r-1] u (term 2r + 1; weight 0 for r = 0). The sum runs term after
 * term from term 0, as the Python's running sum down the window (numpy's add.accumulate).
 */
#include "internal.h"

size_t estimator_buffer_doubles(int32_t n) {
    size_t rows = (size_t)n + 1;
    return 4 * rows + 4 * rows; /* the ring (rows x 4), the weights (2 channels x 2 rows) */
}

/* w_y[j] = (j - N/2) / (Ts S),   w_u[i] = -alpha (i+1) (N-i) / (2 S). */
static void estimator_weights(int32_t n, double ts, double alpha, double *weights) {
    double s = (double)((int64_t)n * (n + 1) * (n + 2)) / 12.0;
    int32_t r;
    for (r = 0; r <= n; r++) {
        weights[2 * r] = ((double)r - (double)n / 2.0) / (ts * s);
        weights[2 * r + 1] = r == 0 ? 0.0 : -alpha * (double)r * (double)(n - (r - 1)) / (2.0 * s);
    }
}

void estimator_init(Estimator *e, int32_t n, double ts, double alpha_x, double alpha_y,
                    double *buffer) {
    int32_t i;
    double *ring = buffer, *weights = buffer + 4 * (n + 1);
    e->n = n;
    e->rows = n + 1;
    e->count = 0;
    for (i = 0; i < 4; i++) {
        e->row[i] = 0.0;
    }
    for (i = 0; i < 4 * e->rows; i++) {
        ring[i] = 0.0;
    }
    estimator_weights(n, ts, alpha_x, weights);
    estimator_weights(n, ts, alpha_y, weights + 2 * e->rows);
    e->ring = OFFSET(e, ring);
    e->weights = OFFSET(e, weights);
}

/* Whether the window holds N + 1 samples (before that, the estimate is 0). */
int estimator_full(const Estimator *e) { return e->count > e->n; }

/* The running sum of channel c's terms over the window that starts at ring row `start`. */
static double channel_sum(const Estimator *e, int32_t start, int c) {
    const double *ring = AT_CONST(double, e, e->ring);
    const double *w = AT_CONST(double, e, e->weights) + 2 * e->rows * c;
    double sum = 0.0;
    int32_t r;
    for (r = 0; r < e->rows; r++) {
        const double *row = ring + 4 * ((start + r) % e->rows);
        double y_term = w[2 * r] * row[c], u_term = w[2 * r + 1] * row[2 + c];
        sum = r == 0 ? y_term : sum + y_term;
        sum = sum + u_term;
    }
    return sum;
}

/* Take y_k (one per channel) and give Fhat_k. */
void estimator_estimate(Estimator *e, double y_x, double y_y, double *fhat_x, double *fhat_y) {
    double *ring = AT(double, e, e->ring);
    double *row = ring + 4 * (e->count % e->rows);
    int i;
    e->row[0] = y_x;
    e->row[1] = y_y;
    for (i = 0; i < 4; i++) {
        row[i] = e->row[i];
    }
    e->count++;
    if (e->count < e->rows) {
        *fhat_x = 0.0;
        *fhat_y = 0.0;
        return;
    }
    *fhat_x = channel_sum(e, (int32_t)(e->count % e->rows), 0);
    *fhat_y = channel_sum(e, (int32_t)(e->count % e->rows), 1);
}

/* Record u_k (one per channel), applied from step k to k + 1. */
void estimator_apply(Estimator *e, double u_x, double u_y) {
    e->row[2] = u_x;
    e->row[3] = u_y;
}
