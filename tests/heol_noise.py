"""The RMS tracking error that measurement noise causes in the HEOL loop, from its impulse response.

With p = 0 the loop is linear per axis in the flat outputs. With e the true error, n the
measurement noise and m = e + n the measured error:

    e_{k+1} = e_k + Ts Dnu_k,     Dnu_k = -(Fhat_k + K m_k),
    Fhat_k  = sum_j w_y[j] m_{k-N+j} + sum_i w_u[i] Dnu_{k-N+i}     (0 until the window is full),

so for white noise of standard deviation sigma the error's variance per axis is sigma^2 sum_k h_k^2,
h the response of e to a unit impulse of n, and the RMS of |p - p_ref| over both axes is
sqrt(2) sigma ||h||.
"""

from __future__ import annotations

import math

import numpy as np

from controllers.estimator import estimator_weights


def impulse_response(gain_per_s: float, window_s: float, ts: float, n_steps: int = 3000) -> np.ndarray:
    n = round(window_s / ts)
    w_y, w_u = estimator_weights(n, ts, alpha=1.0)
    start = n + 5  # the impulse after the window is full
    m = np.zeros(start + n_steps)
    e = np.zeros(start + n_steps + 1)
    dnu = np.zeros(start + n_steps)
    noise = np.zeros(start + n_steps)
    noise[start] = 1.0
    for k in range(start + n_steps):
        m[k] = e[k] + noise[k]
        fhat = w_y @ m[k - n:k + 1] + w_u @ dnu[k - n:k] if k >= n else 0.0
        dnu[k] = -(fhat + gain_per_s * m[k])
        e[k + 1] = e[k] + ts * dnu[k]
    return e[start:]


def predicted_rms_error(gain_per_s: float, window_s: float, ts: float, noise_std_m: float) -> float:
    h = impulse_response(gain_per_s, window_s, ts)
    return math.sqrt(2.0) * noise_std_m * float(np.linalg.norm(h))
