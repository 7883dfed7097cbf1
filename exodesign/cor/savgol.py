"""Savitzky–Golay smoothing of one channel, without importing :mod:`scipy.signal`.

:func:`exodesign.cor.selfcal.slide_velocity` smooths the slide path by a local polynomial
before differentiating it. ``scipy.signal.savgol_filter`` does that, but importing
:mod:`scipy.signal` loads :mod:`scipy.stats` and costs about as much as NumPy and SciPy's
optimiser together, which would double the start-up of ``exodesign fit TRIAL.csv``
(benchmarks/bench_startup.py). This module computes the same smoothing from
:func:`scipy.linalg.lstsq` and :func:`scipy.ndimage.convolve1d` (both cheap to import), in the
same order of floating-point operations, so the result equals SciPy's bit for bit (tests
compare them, ``tests/test_savgol.py``):

* interior samples: the convolution of the path with the least-squares weights that evaluate
  the degree-``order`` polynomial through ``window`` samples at the window's centre;
* the first and last ``window // 2`` samples: the degree-``order`` polynomial fitted to the
  first (last) ``window`` samples (its Vandermonde columns scaled to unit norm), evaluated
  there by Horner's rule (SciPy's ``mode="interp"``).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import lstsq
from scipy.ndimage import convolve1d

from exodesign.typing import FloatArray


def savgol_weights(window: int, order: int) -> FloatArray:
    """Convolution weights (window,) of the local degree-``order`` fit at an odd window's centre."""
    half = window // 2
    offsets = np.flip(np.arange(-half, window - half, dtype=np.float64))
    powers = np.reshape(np.arange(order + 1, dtype=np.float64), (-1, 1))
    vander = offsets ** powers                            # (order + 1, window)
    target = np.zeros(order + 1, dtype=np.float64)
    target[0] = 1.0                                       # the polynomial's value, not a slope
    cond = np.finfo(np.float64).eps * max(vander.shape)
    return np.asarray(lstsq(vander, target, cond=cond)[0])


def _edge_fit(values: FloatArray, order: int, at: FloatArray) -> FloatArray:
    """The degree-``order`` least-squares polynomial through ``values`` (at 0, 1, ...) at ``at``."""
    u = np.arange(0, values.shape[0], dtype=np.float64)
    powers = np.flip(np.arange(order + 1, dtype=np.float64))
    lhs = u[:, None] ** powers[None, :]
    scale = np.sqrt(np.sum(lhs * lhs, axis=0))
    lhs /= scale
    cond = values.shape[0] * np.finfo(np.float64).eps
    coef = np.asarray(lstsq(lhs, np.reshape(values, (-1, 1)), cond=cond)[0])
    coef = (coef.T / scale).T
    x = np.reshape(at, (-1, 1))
    out = np.zeros_like(x)
    for j in range(coef.shape[0]):
        out = out * x + coef[j, ...]
    return np.reshape(out / 1.0, (-1,))


def savgol_smooth(path: FloatArray, window: int, order: int) -> FloatArray:
    """``path`` (n,) smoothed by the local degree-``order`` fit over an odd ``window`` samples.

    Args:
        path: the samples (n,), n >= ``window``.
        window: odd number of samples of each local fit.
        order: the polynomial degree, below ``window``.

    Returns:
        The smoothed samples (n,), equal to ``scipy.signal.savgol_filter(path, window, order)``.
    """
    x = np.asarray(path, dtype=np.float64)
    n = x.shape[0]
    if window % 2 != 1 or not order < window <= n:
        raise ValueError(f"savgol_smooth needs an odd window in ({order}, {n}], got {window}")
    y = convolve1d(x, savgol_weights(window, order), axis=-1, mode="constant")
    half = window // 2
    y[:half] = _edge_fit(x[:window], order, np.arange(0, half, dtype=np.float64))
    y[n - half:] = _edge_fit(x[n - window:], order,
                             np.arange(window - half, window, dtype=np.float64))
    return y
