"""Repeated trials: one COR from several fits, with a check that they agree.

A single trial's uncertainty rests on its own residuals; a second trial is the independent
check. :func:`combine_fits` takes fits of the same arm at the same setting (same frame) and
returns the inverse-covariance weighted mean

    ĉ = (Σ C_i⁻¹)⁻¹ Σ C_i⁻¹ c_i,        C = (Σ C_i⁻¹)⁻¹,

with the consistency statistic ``Q = Σ (c_i − ĉ)ᵀ C_i⁻¹ (c_i − ĉ)`` (χ² with ``3 (m − 1)``
degrees of freedom when the covariances are right). When ``Q`` exceeds its 95 % quantile the
trials disagree by more than their covariances allow: ``C`` is scaled by the Birge ratio
``Q / (3 (m − 1))`` and a warning says so.

What a repeat cannot average down is left out of ``C_i`` above and added back whole: the
systematic part of each fit (``CorFit.systematic``: a stated sensor zero or timing tolerance,
the same device in every trial) shifts every trial's centre together. With ``A_i = C C_i⁻¹``
the combined shift per stated SD is ``g = Σ A_i g_i`` and ``C + Σ g gᵀ`` is reported.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
from scipy.special import chdtri

from exodesign.cor.result import CorFit
from exodesign.exceptions import FitError
from exodesign.typing import FloatArray

LEVEL = 0.95
"""Level of the consistency test."""


def combine_fits(fits: Sequence[CorFit]) -> CorFit:
    """One COR from fits of repeated trials (same arm, same setting, same frame).

    The fits cannot say which arm or setting they were measured at: the caller makes sure they
    are the same (``exodesign fit --repeat`` checks both, and that no file is counted twice).

    Returns:
        A :class:`CorFit` with method ``combined`` (``n_points`` summed, radius the weighted
        mean, residuals and points concatenated); its ``warnings`` carry each trial's and the
        consistency test's.

    Raises:
        FitError: fewer than two fits, or a fit with an undetermined component.
    """
    if len(fits) < 2:
        raise FitError(f"combining needs at least two fits, got {len(fits)}")
    for j, f in enumerate(fits):
        if not f.fully_observable or not np.all(np.isfinite(f.covariance)):
            raise FitError(f"fit {j + 1} does not determine all three COR components: it "
                           f"cannot be combined")
    infos = [np.linalg.pinv(_random_part(f), hermitian=True) for f in fits]
    info = sum(infos, np.zeros((3, 3)))
    cov = np.linalg.pinv(info, hermitian=True)
    pairs = list(zip(infos, fits, strict=True))
    weights = [cov @ info_i for info_i in infos]   # A_i: they sum to the identity
    centre = sum((a @ f.centre for a, f in zip(weights, fits, strict=True)), np.zeros(3))
    q = float(sum((f.centre - centre) @ info_i @ (f.centre - centre) for info_i, f in pairs))
    dof = 3 * (len(fits) - 1)
    notes = [f"trial {j + 1}: {w}" for j, f in enumerate(fits) for w in f.warnings]
    if q > float(chdtri(dof, 1.0 - LEVEL)):
        ratio = q / dof
        cov = cov * ratio
        notes.append(f"the {len(fits)} trials disagree by more than their uncertainty allows "
                     f"(chi-squared {q:.1f} on {dof} degrees of freedom): the covariance is "
                     f"scaled by {ratio:.2f}; check the setting and the cuff between trials")
    names = sorted({name for f in fits for name in f.systematic})
    systematic = {name: sum((a @ f.systematic.get(name, np.zeros(3))
                             for a, f in zip(weights, fits, strict=True)), np.zeros(3))
                  for name in names}
    for g in systematic.values():
        cov = cov + np.outer(g, g)
    radii = np.array([f.radius for f in fits])
    sds = np.array([f.radius_sd for f in fits])
    if np.all(np.isfinite(sds) & (sds > 0)):
        w = 1.0 / sds**2
        radius, radius_sd = float(np.sum(w * radii) / np.sum(w)), float(1 / math.sqrt(np.sum(w)))
    else:  # a radius without an SD: no weights to speak of
        radius, radius_sd = float(np.mean(radii)), math.nan
    first = fits[0]
    return dataclasses.replace(
        first, centre=centre, radius=radius, covariance=0.5 * (cov + cov.T),
        residuals=np.concatenate([f.residuals for f in fits]),
        points=np.vstack([f.points for f in fits]),
        n_points=int(sum(f.n_points for f in fits)), method="combined",
        warnings=tuple(notes), radius_sd=radius_sd,
        calibration={}, calibration_sd={}, calibration_dropped={},
        information=sum((f.information for f in fits), np.zeros_like(first.information))
        if all(f.information.shape == first.information.shape for f in fits)
        else first.information,
        noise_scale=math.nan, n_iter=0, observable=np.ones(3, dtype=bool),
        observable_basis=np.eye(3), covariance_fisher=None, quality=None,
        gauge_centre=centre.copy(), is_trial=all(f.is_trial for f in fits),
        converged=all(f.converged for f in fits), systematic=systematic)


def _random_part(fit: CorFit) -> FloatArray:
    """The part (3, 3), m², of a fit's covariance that a repeated trial averages down."""
    shared = sum((np.outer(g, g) for g in fit.systematic.values()), np.zeros((3, 3)))
    return fit.covariance - shared
