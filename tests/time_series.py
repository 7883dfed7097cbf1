"""Time-correlated test errors made by the tests themselves (not by ``exodesign.simulate``)."""

from __future__ import annotations

import math

import numpy as np


def ar1(rng: np.random.Generator, n: int, rho: float, sd: float) -> np.ndarray:
    """A stationary AR(1) series (n,) with lag-1 correlation ``rho`` and SD ``sd``."""
    x = np.empty(n)
    x[0] = sd * rng.standard_normal()
    k = math.sqrt(1 - rho**2) * sd
    for i in range(1, n):
        x[i] = rho * x[i - 1] + k * rng.standard_normal()
    return x
