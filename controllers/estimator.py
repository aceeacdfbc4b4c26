"""The algebraic estimator of F in the ultra-local model dy/dt = F + alpha u (docs/algorithms.md section 4)."""

from __future__ import annotations

import numpy as np

_multiply, _accumulate = np.multiply, np.add.accumulate  # looked up once: they run every step


def estimator_weights(n: int, ts: float, alpha: float) -> tuple[np.ndarray, np.ndarray]:
    """The FIR weights (on y_{k-N..k}, on u_{k-N..k-1}) of Fhat_k, oldest sample first:

        w_y[j] = (j - N/2) / (Ts S),   w_u[i] = -alpha (i+1) (N-i) / (2 S),   S = N (N+1) (N+2) / 12.
    """
    s = n * (n + 1) * (n + 2) / 12.0
    j = np.arange(n + 1)
    i = np.arange(n)
    return (j - n / 2.0) / (ts * s), -alpha * (i + 1) * (n - i) / (2.0 * s)


class AlgebraicEstimator:
    """Estimate F from the last N + 1 samples of y and the N inputs applied between them,
    for several independent channels (the x and y axes) at once.

    The paper's continuous form, window [t - T, t] with sigma = 0 the OLDEST sample,

        Fhat(t) = -(6/T^3) int_0^T [(T - 2 sigma) y(t-T+sigma) + alpha sigma (T - sigma) u(t-T+sigma)] dsigma,

    is replaced by the form that is exact for the sampled plant y_{j+1} = y_j + Ts (F + alpha u_j)
    with ANY input sequence (N = T / Ts, S = N (N+1) (N+2) / 12):

        Fhat_k = sum_{j=0..N} (j - N/2) / (Ts S) y_{k-N+j}  -  alpha sum_{i=0..N-1} (i+1) (N-i) / (2 S) u_{k-N+i}.

    The first sum is the least-squares slope of y over the window; the input weights sum to one.
    Both are FIR filters: the weights are computed once and the samples sit in a ring buffer.
    The sum runs in one defined order, term after term from the oldest sample, each sample's y
    term before its u term (w_y[0] y_{k-N}, 0 u_{k-N-1}, w_y[1] y_{k-N+1}, w_u[0] u_{k-N}, ...),
    for every channel at once (a running sum down the window), so that the C model of the
    controllers (controllers/c/estimator.c) gives the same bits; a BLAS dot product has no
    defined order. Until the window is full the estimate is held at 0.
    """

    def __init__(self, window_s: float, ts: float, alpha=1.0, channels: int = 1):
        """alpha: one value for every channel, or one per channel."""
        n = round(window_s / ts)
        if n < 2:
            raise ValueError(f"estimator window {window_s} s must span at least 2 steps of {ts} s")
        self.n, self.channels = n, channels
        alphas = [alpha] * channels if isinstance(alpha, (int, float)) else list(alpha)
        # Row r of the window holds [y_{k-N+r} (each channel), u_{k-N+r-1} (each channel)]:
        # the oldest row's input is outside the window and gets weight 0. Seen as terms, row r
        # is term 2r (the y of each channel) and term 2r + 1 (the u of each channel).
        rows = n + 1
        weights = np.zeros((rows, 2, channels))
        for c in range(channels):
            w_y, w_u = estimator_weights(n, ts, alphas[c])
            weights[:, 0, c] = w_y
            weights[1:, 1, c] = w_u
        self._weights = weights.reshape(2 * rows, channels)
        # the rows, oldest first, in a buffer of twice the window that is written once per
        # step and moved back to its start when full: the window is always one contiguous slice
        self._rows = np.zeros((2 * rows, 2 * channels))
        self._terms = self._rows.reshape(4 * rows, channels)  # the same memory, term after term
        self._end = 0  # the buffer's row after the newest
        self._products = np.empty((2 * rows, channels))
        self._sums = np.empty((2 * rows, channels))
        self._row = [0.0] * (2 * channels)
        self._count = 0

    @property
    def full(self) -> bool:
        """Whether the window holds N + 1 samples (before that, estimate returns 0)."""
        return self._count > self.n

    def estimate(self, y_k) -> list[float]:
        """Take the samples y_k (one per channel) and return Fhat_k (one per channel)."""
        rows = self.n + 1
        end = self._end
        if end == 2 * rows:
            self._rows[:rows - 1] = self._rows[rows + 1:]
            end = rows - 1
        self._row[: self.channels] = y_k
        self._rows[end] = self._row
        self._end = end = end + 1
        self._count += 1
        if self._count < rows:
            return [0.0] * self.channels
        products, sums = self._products, self._sums
        _multiply(self._weights, self._terms[2 * (end - rows):2 * end], products)
        _accumulate(products, 0, None, sums)  # the running sum down the window
        return sums[-1].tolist()

    def apply(self, u_k) -> None:
        """Record the inputs u_k (one per channel) applied from step k to k + 1."""
        self._row[self.channels:] = u_k
