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


def dead_band(x: np.ndarray, width: float) -> np.ndarray:
    """What a sensor behind a dead band of full ``width`` reads as ``x`` (n,) moves.

    The tests' own play operator (the simulator and the fit each have theirs,
    ``exodesign.simulate.errors.play_operator`` and ``exodesign.cor.selfcal.play``): starts at
    ``x[0]``, then stays put until the input is ``width / 2`` away and follows it from there.
    """
    out = np.empty(len(x))
    y = float(x[0])
    for i, v in enumerate(np.asarray(x, dtype=float)):
        if v - y > width / 2:
            y = v - width / 2
        elif y - v > width / 2:
            y = v + width / 2
        out[i] = y
    return out
