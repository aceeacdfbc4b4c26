"""Exact confidence bounds on the probability of a collision, from a campaign's counts.

With k collisions in n independent runs, the one-sided exact (Clopper-Pearson) upper bound
p_U at confidence c is the p at which k or fewer collisions have probability 1 - c:

    P(X <= k | n, p_U) = sum_{j=0..k} C(n, j) p_U^j (1 - p_U)^(n-j) = 1 - c,

equivalently the c quantile of Beta(k + 1, n - k). For k = 0 it is 1 - (1 - c)^(1/n); for
k = n it is 1.

The binomial sum is computed term by term in logarithms (sums of log ratios, log1p), and p_U found
by bisection on [k/n, 1] to the last bits of a double: no normal approximation. (A library for
the Beta quantile was weighed: scipy is a 35 MB dependency, and mpmath's incomplete beta takes
seconds per bound at n = 10^5; this is exact to double precision and takes microseconds. The
tests check it against closed forms and against mpmath.)
"""

from __future__ import annotations

import math

import numpy as np

CONFIDENCE = 0.95


def _log_binomials(k: int, n: int) -> np.ndarray:
    """log C(n, j) for j = 0..k, as sums of log((n - i) / (i + 1)): no cancellation of large
    logarithms (lgamma(n + 1) is about 10^6 at n = 10^5)."""
    i = np.arange(k, dtype=float)
    return np.concatenate([[0.0], np.cumsum(np.log((n - i) / (i + 1.0)))])


def binomial_cdf(k: int, n: int, p: float, log_binomials: np.ndarray | None = None) -> float:
    """P(X <= k) for X ~ Binomial(n, p): the terms C(n, j) p^j (1-p)^(n-j) in logarithms,
    summed relative to the largest (log_binomials: _log_binomials(k, n), when known)."""
    if p <= 0.0:
        return 1.0
    if p >= 1.0:
        return 1.0 if k >= n else 0.0
    j = np.arange(k + 1)
    logs = (_log_binomials(k, n) if log_binomials is None else log_binomials) + j * math.log(p) + (n - j) * math.log1p(-p)
    top = float(np.max(logs))
    return min(1.0, math.exp(top) * math.fsum(np.exp(logs - top)))


def collision_upper_bound(collisions: int, runs: int, confidence: float = CONFIDENCE) -> float:
    """The exact one-sided upper bound on the collision probability at `confidence` (module
    docstring); NaN with no completed run."""
    k, n = collisions, runs
    if n <= 0:
        return math.nan
    if k >= n:
        return 1.0
    if k == 0:
        return -math.expm1(math.log1p(-confidence) / n)  # 1 - (1 - c)^(1/n), without cancellation
    target = 1.0 - confidence
    low, high = k / n, 1.0  # the sum is decreasing in p; at k / n it is above 1 - c for c >= 1/2
    log_binomials = _log_binomials(k, n)
    for _ in range(200):
        middle = 0.5 * (low + high)
        if middle in (low, high):
            break
        if binomial_cdf(k, n, middle, log_binomials) > target:
            low = middle
        else:
            high = middle
    return high


def runs_for_bound(collisions: int, bound: float, confidence: float = CONFIDENCE, cap: int = 10**9) -> int:
    """The fewest completed runs with `collisions` collisions whose bound is below `bound` (cap
    when even cap runs are not enough): where a campaign run until a bound may stop."""
    if not 0.0 < bound <= 1.0:
        raise ValueError(f"bound {bound!r} must be in (0, 1]")
    low, high = max(1, collisions), cap
    if collision_upper_bound(collisions, high, confidence) >= bound:
        return cap
    while low < high:  # the bound decreases as runs grow, for fixed collisions
        middle = (low + high) // 2
        if collision_upper_bound(collisions, middle, confidence) < bound:
            high = middle
        else:
            low = middle + 1
    return low
