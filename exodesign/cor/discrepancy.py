"""Model discrepancy: errors the fit does not estimate, and what they do to the COR.

Errors that are the same in every part of the motion (joint play that always acts the same way
on a spiral, an angle dead band) bias the COR without making the time blocks disagree, so the
block jackknife (:mod:`exodesign.cor.covariance`) cannot see them. The fit therefore refits with
the error terms it did not keep (angle backlash of ``phi`` and ``theta``, the slide backlash and
the ``l_init`` error where they were dropped), to first order (one Gauss–Newton step of the
extended model from the solution), and compares: the shift ``Δc`` of the centre is tested
against its own covariance ``V_ext − V`` (a Hausman test; under the fitted model
``Δcᵀ (V_ext − V)⁺ Δc ~ χ²(r)``, ``r`` the rank of ``V_ext − V``). When the shift is
significant at 90 %, the model does not describe the data: the centre's covariance is then
the block jackknife of the extended model (the probes free, evaluated at the solution: how
far the centre could move if they were estimated, as the time blocks see it) and ``Δc Δcᵀ`` is
added to it (the centre could be anywhere between the two fits); a warning says by how much
the COR moved. On the paper's 3D mock-up (joint play the spiral biases the same way in every
block) the 95 % ellipsoid holds the truth in 95.0 % of trials with this (79.5 % when only the
shift was added and joint play was not yet tried by default); under white noise the test
fires in 8.5 % of the one-way spirals, under its nominal 10 %, and the coverage is 93.5 %
(``benchmarks/results/cor_coverage.md``, report seeds).

Errors no trial can determine (a theta zero offset rotates every point and the COR with them)
are handled as "consider" parameters in :mod:`exodesign.cor.extended`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from scipy.special import chdtri

from exodesign.cor.covariance import (
    correlation_time,
    hotelling_scale,
    jackknife_covariance,
    residual_variance,
)
from exodesign.cor.extended import extended_evaluation
from exodesign.cor.selfcal import CalParam, candidates, decide
from exodesign.cor.solver import Solution
from exodesign.typing import FloatArray

PROBES = ("backlash_phi", "backlash_theta", "backlash_dl", "l_init_error")
"""Error terms the discrepancy test adds when the fit did not keep them."""
LEVEL = 0.9
"""Significance level of the shift test."""


class Discrepancy(NamedTuple):
    """The result of the discrepancy test.

    Attributes:
        shift: centre shift ``Δc`` (3,), m, when the extended model is fitted.
        statistic: ``Δcᵀ (V_ext − V)⁺ Δc`` (dimensionless).
        threshold: its ``χ²`` quantile at :data:`LEVEL`.
        probes: the error terms added.
        covariance: the reported covariance (3, 3), m², of the centre with the probes free
            (block jackknife of the extended model, :func:`~exodesign.cor.covariance.
            jackknife_covariance`); ``None`` when the shift is not significant.
    """

    shift: FloatArray
    statistic: float
    threshold: float
    probes: tuple[str, ...]
    covariance: FloatArray | None = None
    practical: float = 0.0

    @property
    def detected(self) -> bool:
        """Whether the shift is statistically significant (the covariance then widens)."""
        return bool(self.statistic > self.threshold)

    @property
    def significant(self) -> bool:
        """Whether the model misses an error that moves the COR by enough to matter.

        Statistically significant *and* at least :attr:`practical` (m): a shift that cannot
        change a recommendation is left to the covariance, not to the verdict.
        """
        return self.detected and float(np.linalg.norm(self.shift)) >= self.practical


def probe_terms(kept: tuple[CalParam, ...]) -> tuple[CalParam, ...]:
    """The probe terms not already in the model."""
    names = {p.name for p in kept}
    return tuple(p for p in candidates(PROBES) if p.name not in names)


def _screen_probes(J: FloatArray, n_fitted: int, probes: tuple[CalParam, ...], s2: float,
                   fixed_radius: bool) -> list[int]:
    """The probes (indices) the motion can tell apart, screened as the fit screens its terms.

    The information of the extended model ``JᵀJ`` (columns ``[c (3), R, κ, probes]``, the
    kept terms ``κ`` profiled out) is judged by :func:`~exodesign.cor.selfcal.decide` without
    estimates: a probe confounded with the COR, the radius, the kept terms or another probe,
    or too uncertain on this motion, is dropped, one at a time, as the fit's own candidates
    are (:func:`exodesign.cor.selection.observable_params`). An unscreened confounded probe makes
    the one-step shift meaningless (4 mm on a white-noise trial whose ``l_init`` error the fit
    had dropped as confounded).

    Args:
        J: Jacobian (n, n_fitted + m) of the extended model, the probes last.
        n_fitted: columns of the fitted model (``[c, R, κ]``; no radius when fixed).
        probes: the m probes.
        s2: the variance factor the fit's own observability screen uses.
        fixed_radius: whether the radius is held (no radius column).
    """
    F = J.T @ J
    first = n_fitted
    if fixed_radius:  # decide's layout has a radius row: a decoupled one
        F = np.insert(np.insert(F, 3, 0.0, axis=0), 3, 0.0, axis=1)
        F[3, 3] = 1.0
        first += 1
    kept = list(range(4, first))
    keep = list(range(len(probes)))
    while keep:
        idx = list(range(4)) + [first + j for j in keep]
        A = F[np.ix_(idx, idx)]
        if kept:
            B = F[np.ix_(idx, kept)]
            A = A - B @ np.linalg.pinv(F[np.ix_(kept, kept)], rcond=1e-13, hermitian=True) @ B.T
        verdict = decide(A, None, tuple(probes[j] for j in keep), s2)
        if verdict is None:
            break
        del keep[verdict[0]]
    return keep


def hausman_shift(sol: Solution, extended_model: object, probes: tuple[CalParam, ...],
                  inflation: float = 1.0, n_blocks: int | None = None,
                  practical: float = 0.0) -> Discrepancy | None:
    """Refit ``extended_model`` (the fitted model plus ``probes``) from ``sol`` and test.

    The probes are first screened for observability and confounding as the fit's own terms
    are (:func:`_screen_probes`). The refit is one Gauss–Newton step from the solution (the
    first-order shift). The shift's covariance is ``inflation · s² (F_ext⁻¹ − F⁻¹)`` (the
    white-noise covariances of the two nested fits, inflated as the reported covariance is:
    ``inflation`` is the block jackknife's variance over the white-noise one), and the
    ``χ²`` threshold carries the Hotelling factor of the ``K − 1`` block degrees of freedom.

    Args:
        sol: the fit's solution (its layout gives the centre basis).
        extended_model: the point model with ``probes`` appended to the calibration.
        probes: the appended terms.
        inflation: long-run over white-noise variance of the centre (≥ 1).
        n_blocks: the jackknife's blocks (``None``: no Hotelling factor).
        practical: the least shift, m, that could change a recommendation: a shift below it
            is not :attr:`Discrepancy.significant` however large its statistic.

    Returns:
        The test, or ``None`` when there is nothing to test (no probe left after screening, no
        centre direction, or the extended fit did not give finite numbers).
    """
    lay = sol.layout
    k = lay.k
    if k == 0 or not probes:
        return None
    ev, ext = extended_evaluation(sol, extended_model, len(probes))
    J = ev.jac(ext)
    if not (np.all(np.isfinite(J)) and np.all(np.isfinite(ev.e))):
        return None
    e0 = sol.evaluation.e
    s2 = residual_variance(e0, lay.size)  # unweighted, as the unweighted steps below
    # The one τ: of the weighted residuals, as every other consumer (the test runs on least
    # squares only, where the weights are 1).
    tau, _ = correlation_time(sol.weights * e0)
    p = lay.size
    keep = _screen_probes(J, p, probes, max(s2, 1.0) * math.sqrt(tau),
                          lay.fixed_radius is not None) if k == 3 else list(range(len(probes)))
    if not keep:
        return None
    J = J[:, list(range(p)) + [p + j for j in keep]]
    probes = tuple(probes[j] for j in keep)
    # One Gauss-Newton step of the extended model from the solution: the first-order shift
    # (the fitted model's own gradient is zero there, so the step is the probes' doing).
    H = J.T @ J
    Hinv = np.linalg.pinv(0.5 * (H + H.T), rcond=1e-14, hermitian=True)
    step = -Hinv @ (J.T @ ev.e)
    J0 = sol.evaluation.jac(lay)
    H0 = J0.T @ J0
    H0inv = np.linalg.pinv(0.5 * (H0 + H0.T), rcond=1e-14, hermitian=True)
    Dv = max(inflation, 1.0) * s2 * (Hinv[:k, :k] - H0inv[:k, :k])
    Dv = 0.5 * (Dv + Dv.T)
    dz = step[:k]
    stat = float(dz @ np.linalg.pinv(Dv, rcond=1e-8, hermitian=True) @ dz)
    # The shift lives in the span of what the probes can move: its rank, not k, is the
    # statistic's number of degrees of freedom.
    rank = max(int(np.linalg.matrix_rank(Dv, rtol=1e-8, hermitian=True)), 1)
    threshold = float(chdtri(rank, 1.0 - LEVEL))
    if n_blocks is not None:
        threshold *= hotelling_scale(rank, n_blocks - 1, LEVEL)
    shift = lay.B @ dz
    cov = None
    if stat > threshold:
        ext_model = extended_model.with_params(  # type: ignore[attr-defined]
            (*extended_model.params[: lay.n_cal], *probes))  # type: ignore[attr-defined]
        ev2, _ = extended_evaluation(sol, ext_model, len(probes))
        cov = jackknife_covariance(ev2, sol.weights, lay.B, lay.fixed_radius is not None).centre
    return Discrepancy(shift, stat, threshold, tuple(p.name for p in probes), cov, practical)
