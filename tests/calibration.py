"""Calibration checks of a reported covariance on Monte-Carlo trials (issue 20).

``eᵀ C⁻¹ e`` of a right covariance is not χ²(3) when it rests on few time blocks: the reported
covariance is the block jackknife times the Hotelling factor, so ``q · scale`` is Hotelling's
``T²(3, K − 1)``, and ``(ν − 2) / (3 ν) T²`` is ``F(3, ν − 2)`` with ``ν = K − 1``. Each trial's
probability integral transform under that reference is uniform when the covariance is right,
whatever its ``K``; the mean over ``N`` trials has SD ``1 / √(12 N)``. :data:`PIT_HALF_WIDTH`
(3.29 SD) holds a right covariance with probability 0.999.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.special import fdtr

from exodesign.cor.covariance import hotelling_scale

CHI2 = 7.815  # chi-squared, 3 degrees of freedom, 95 %
COVERAGE_BAND = (0.89, 0.985)
"""Coverage of the 95 % ellipsoid a right covariance gives 200 trials with probability > 0.999."""
PIT_Z = 3.29


def reference_pit(q: np.ndarray, blocks: np.ndarray) -> float:
    """Mean of each trial's ``P(T² ≤ q · scale)``: 0.5 for a right covariance."""
    nu = np.asarray(blocks, dtype=float) - 1.0
    scale = np.array([hotelling_scale(3, int(v)) for v in nu])
    return float(np.mean(fdtr(3, nu - 2, (nu - 2) / (3 * nu) * np.asarray(q) * scale)))


def pit_band(n: int) -> tuple[float, float]:
    """The 99.9 % band of :func:`reference_pit` over ``n`` trials."""
    half = PIT_Z / math.sqrt(12 * n)
    return 0.5 - half, 0.5 + half


def assert_calibrated(q: np.ndarray, blocks: np.ndarray | None = None, low: float = 0.5,
                      high: float = 2.0) -> None:
    """Coverage in its band; with the block counts, the scale in its band and ``low``× and
    ``high``× the covariance rejected (without them, the covariance ``low``× only)."""
    q = np.asarray(q, dtype=float)
    coverage = float(np.mean(q <= CHI2))
    assert COVERAGE_BAND[0] <= coverage <= COVERAGE_BAND[1], coverage
    if blocks is None:
        assert np.mean(q / low <= CHI2) < COVERAGE_BAND[0]
        return
    lo, hi = pit_band(q.size)
    pit = reference_pit(q, blocks)
    assert lo <= pit <= hi, pit
    assert not lo <= reference_pit(q / low, blocks) <= hi
    assert not lo <= reference_pit(q / high, blocks) <= hi
