"""How sure an accommodated fraction is: a Wilson score interval on the (weighted) sample.

A fraction of a sample of people estimates the fraction of the population they were drawn
from. With few people it is uncertain: 12 of 12 accommodated is "100 %" but consistent with
about 76 %. :func:`wilson_interval` gives the 95 % Wilson score interval, which stays inside
[0, 1] and behaves at 0 and 1 (unlike the normal approximation); with weights it uses Kish's
effective sample size ``(sum w)^2 / sum w^2``. It covers sampling only, not the model's errors;
for a redesign fitted to the same people it is optimistic (the ranges were chosen for them).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

Z95 = 1.959963984540054
"""The standard normal quantile of 0.975."""
SMALL_POPULATION = 100
"""Below this effective number of subjects a study warns that its fractions are uncertain."""


def effective_n(weight: npt.ArrayLike) -> float:
    """Kish's effective sample size of weights (the count when all weights are equal)."""
    w = np.asarray(weight, dtype=float)
    s2 = float(np.sum(w * w))
    return float(np.sum(w)) ** 2 / s2 if s2 > 0 else 0.0


def wilson_interval(mask: npt.ArrayLike, weight: npt.ArrayLike, z: float = Z95
                    ) -> tuple[float, float]:
    """The Wilson score interval ``(low, high)`` of the weighted fraction where ``mask`` holds.

    ``(0, 1)`` for an empty sample.
    """
    m = np.asarray(mask, dtype=bool)
    w = np.asarray(weight, dtype=float)
    n = effective_n(w)
    total = float(w.sum())
    if n <= 0 or total <= 0:
        return 0.0, 1.0
    p = float(w[m].sum()) / total
    z2 = z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    low = 0.0 if p == 0.0 else max(0.0, centre - half)      # exact ends, not rounding's
    high = 1.0 if p == 1.0 else min(1.0, centre + half)
    return low, high
