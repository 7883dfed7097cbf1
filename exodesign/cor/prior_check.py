"""Whether a human shoulder migrates within the literature's spread: a prior predictive check.

The default fit of a human shoulder holds the literature's nominal migration and takes the
person's departure from it into the covariance with prior SDs from the literature's ranges
(:func:`~exodesign.cor.migration.migration_considered`). What it cannot see is a person outside
those ranges: the earlier mock-up's linear shoulder (0.28 mm/deg superior, no medial part) is
about two prior SDs off on two axes, and its COR lay 30 mm from the fit's with an SD of 12 mm.

Part of a departure is observable: what the fitted parameters cannot absorb of the considered
terms' columns, their footprint ``Z`` (:func:`~exodesign.cor.extended.without_footprint`). The
migration rates' departure as the footprint shows it is

    d̂ = (Z_rᵀ Z_r)⁻¹ Z_rᵀ e,

``e`` the residuals and ``Z_r`` the rates' footprint. Under the priors ``d̂ = B κ + noise``
with ``B = (Z_rᵀ Z_r)⁻¹ Z_rᵀ Z`` over every considered term (the forms move the rates' estimate
too), so its predictive covariance is ``V = B diag(σ²) Bᵀ`` plus the noise's
``τ s² (Z_rᵀ Z_r)⁻¹`` (``s²`` and ``τ`` the variance factor and correlation time of the
residuals less every considered footprint; under 1 % of ``V`` on a 50° spiral).
``T = d̂ᵀ V⁻¹ d̂`` is about ``χ²(m)`` for a person drawn from the priors (smaller for the
literature's uniform ranges, whose tails are lighter). Its maximum-likelihood scale ``T / m``
is the factor by which this trial says the prior is too narrow; :func:`migration_prior_check`
returns ``λ = max(1, T / m)`` and the fit multiplies the migration's consider covariance by
it: never narrower than the literature, wider when the trial contradicts it (empirical Bayes
on the prior's scale; ``docs/cor.md``, "A shoulder that moves").
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from exodesign.cor.covariance import correlation_time
from exodesign.cor.extended import Absorbed, footprint, less_footprint
from exodesign.typing import FloatArray

UNLIKE_LEVEL_CHI2_3 = 7.815
"""``χ²(3)`` at 95 %: above it the verdict names the migration as unlike the literature's."""


class PriorCheck(NamedTuple):
    """The check of a trial's migration against the literature's spread.

    Attributes:
        statistic: ``T = d̂ᵀ V⁻¹ d̂`` (dimensionless; about ``χ²(m)`` within the priors).
        dof: ``m``, the rates checked.
        scale: ``λ = max(1, T / m)``, the factor on the migration's consider covariance.
        departure_sd: each rate's departure ``d̂_j / √V_jj`` in predictive SDs (m,).
    """

    statistic: float
    dof: int
    scale: float
    departure_sd: FloatArray

    @property
    def unlike(self) -> bool:
        """Whether the trial contradicts the literature's spread at 95 % (three rates)."""
        return self.dof == 3 and self.statistic > UNLIKE_LEVEL_CHI2_3


def migration_prior_check(columns: Absorbed, sds: FloatArray, rates: npt.NDArray[np.bool_],
                          residuals: FloatArray, n_params: int) -> PriorCheck | None:
    """The prior predictive check of the migration rates' departure (module docstring).

    Args:
        columns: the extended model's :func:`~exodesign.cor.extended.absorbed` at the fit,
            its extra terms the considered ones.
        sds: their prior SDs (m,), SI.
        rates: which of them are the migration rates held at the nominal (m,).
        residuals: the fit's normalised residuals (n,).
        n_params: the fitted parameters (for the residual variance's degrees of freedom).

    Returns:
        The check, or ``None`` when no rate is considered or the footprint is degenerate.
    """
    if not np.any(rates):
        return None
    Z = footprint(columns)
    Zr = Z[:, rates]
    A = Zr.T @ Zr
    if not np.all(np.isfinite(A)) or np.linalg.matrix_rank(A, hermitian=True) < Zr.shape[1]:
        return None
    G = np.linalg.inv(A)
    e = np.asarray(residuals, dtype=float)
    d = G @ (Zr.T @ e)
    B = G @ (Zr.T @ (Z * np.asarray(sds, dtype=float)))
    # The noise: the residuals less every considered term's footprint.
    noise = less_footprint(e, Z)
    s2 = max(float(noise @ noise) / max(e.size - n_params - Z.shape[1], 1), 1.0)
    tau, _ = correlation_time(noise)
    V = B @ B.T + tau * s2 * G
    V = 0.5 * (V + V.T)
    stat = float(d @ np.linalg.solve(V, d))
    if not math.isfinite(stat):
        return None
    m = int(np.sum(rates))
    return PriorCheck(stat, m, max(1.0, stat / m), d / np.sqrt(np.diag(V)))
