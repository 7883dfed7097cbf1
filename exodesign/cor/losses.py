"""Robust losses for outliers: Huber, soft-L1 and Cauchy, applied by iterative reweighting.

With normalised residuals ``e_i`` and a scale ``f`` (in units of the noise SD), the robust
cost is ``½ Σ f² ρ(e_i² / f²)``; Gauss–Newton on ``sqrt(w_i) e_i`` with the weights
``w_i = ρ'(e_i² / f²)`` held fixed per iteration (IRLS) minimises it.

    linear:   ρ(z) = z                     (ordinary least squares)
    huber:    ρ(z) = z (z ≤ 1), 2√z − 1     (quadratic core, linear tails)
    soft_l1:  ρ(z) = 2 (√(1 + z) − 1)       (smooth Huber)
    cauchy:   ρ(z) = ln(1 + z)              (redescending: outliers lose nearly all weight)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from exodesign.exceptions import FitError
from exodesign.typing import FloatArray

LOSSES = ("linear", "huber", "soft_l1", "cauchy")
DEFAULT_SCALE = 2.5
"""Default loss scale ``f``, in noise SDs: residuals beyond it are down-weighted."""


@dataclass(frozen=True)
class Loss:
    """A robust loss ``ρ`` with its scale ``f`` (noise SDs).

    Attributes:
        name: one of :data:`LOSSES`.
        scale: residual size (in units of the normalised residual) where down-weighting starts.
    """

    name: str = "soft_l1"
    scale: float = DEFAULT_SCALE

    def __post_init__(self) -> None:
        if self.name not in LOSSES:
            raise FitError(f"unknown loss {self.name!r}; losses are {', '.join(LOSSES)}")
        if not (np.isfinite(self.scale) and self.scale > 0):
            raise FitError(f"loss scale must be a positive number, got {self.scale!r}")

    def rho(self, z: FloatArray) -> FloatArray:
        """``ρ(z)`` for ``z = e² / f²`` (n,)."""
        if self.name == "linear":
            return z
        if self.name == "huber":
            return np.where(z <= 1.0, z, 2.0 * np.sqrt(z) - 1.0)
        if self.name == "soft_l1":
            return 2.0 * (np.sqrt(1.0 + z) - 1.0)
        return np.log1p(z)

    def weight(self, z: FloatArray) -> FloatArray:
        """IRLS weights ``ρ'(z)`` (n,)."""
        if self.name == "linear":
            return np.ones_like(z)
        if self.name == "huber":
            return np.where(z <= 1.0, 1.0, 1.0 / np.sqrt(np.maximum(z, 1.0)))
        if self.name == "soft_l1":
            return 1.0 / np.sqrt(1.0 + z)
        return 1.0 / (1.0 + z)

    def cost(self, e: FloatArray, noise: float = 1.0) -> float:
        """The robust cost ``½ Σ f² ρ(e² / f²)`` with ``f = scale · noise``."""
        f = self.scale * noise
        return 0.5 * f * f * float(np.sum(self.rho((e / f) ** 2)))

    def weights(self, e: FloatArray, noise: float = 1.0) -> FloatArray:
        """IRLS weights of residuals ``e`` (n,) with ``f = scale · noise``."""
        f = self.scale * noise
        return self.weight((e / f) ** 2)


LINEAR = Loss("linear")


def robust_noise(e: FloatArray) -> float:
    """A robust SD of normalised residuals: 1.4826 × median absolute deviation from 0."""
    return float(1.4826 * np.median(np.abs(e))) if e.size else 1.0
