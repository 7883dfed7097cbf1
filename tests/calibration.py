"""Calibration checks of a reported covariance on Monte-Carlo trials (issue 20).

``eᵀ C⁻¹ e`` of a right covariance is not χ²(3) when it rests on few time blocks. Each fit
carries the reference a right block-jackknife covariance of its own design gives it: the
percentiles of ``eᵀ C⁻¹ e`` simulated under the residuals' own correlation
(``FitQuality.pivot_quantiles``, :func:`exodesign.cor.covariance.simulated_scale`). Each trial's
probability integral transform under that reference is uniform when the covariance is right,
whatever its blocks; the mean over ``N`` trials has SD ``1 / √(12 N)``. :data:`PIT_HALF_WIDTH`
(3.29 SD) holds a right covariance with probability 0.999.
"""

from __future__ import annotations

import math

import numpy as np

from exodesign.cor.covariance import PIVOT_PROBABILITIES

CHI2 = 7.815  # chi-squared, 3 degrees of freedom, 95 %
COVERAGE_BAND = (0.89, 0.985)
"""Coverage of the 95 % ellipsoid a right covariance gives 200 trials with probability > 0.999."""
PIT_Z = 3.29


def reference_pit(q: np.ndarray, pivots: np.ndarray) -> float:
    """Mean of each trial's ``P(eᵀC⁻¹e ≤ q)`` under its own reference: 0.5 when right.

    ``pivots`` (N, 99): each fit's percentiles; below the first the transform rises linearly
    from 0, above the last it is 0.995 (the middle of what is left).
    """
    probs = np.concatenate([[0.0], PIVOT_PROBABILITIES])
    pit = [float(np.interp(x, np.concatenate([[0.0], ref]), probs, right=0.995))
           for x, ref in zip(np.asarray(q, dtype=float), np.asarray(pivots, dtype=float),
                             strict=True)]
    return float(np.mean(pit))


def pit_band(n: int) -> tuple[float, float]:
    """The 99.9 % band of :func:`reference_pit` over ``n`` trials."""
    half = PIT_Z / math.sqrt(12 * n)
    return 0.5 - half, 0.5 + half


def assert_calibrated(q: np.ndarray, pivots: np.ndarray | None = None, low: float = 0.5,
                      high: float = 2.0) -> None:
    """Coverage in its band; with the fits' references, the scale in its band and ``low``×
    and ``high``× the covariance rejected (without them, the covariance ``low``× only)."""
    q = np.asarray(q, dtype=float)
    coverage = float(np.mean(q <= CHI2))
    assert COVERAGE_BAND[0] <= coverage <= COVERAGE_BAND[1], coverage
    if pivots is None:
        assert np.mean(q / low <= CHI2) < COVERAGE_BAND[0]
        return
    lo, hi = pit_band(q.size)
    pit = reference_pit(q, pivots)
    assert lo <= pit <= hi, pit
    assert not lo <= reference_pit(q / low, pivots) <= hi
    assert not lo <= reference_pit(q / high, pivots) <= hi
