"""Which self-calibration terms a trial keeps: observability, screening, significance.

The sensor-space fit (:func:`exodesign.cor.sensor_ml.fit_ml`) tries the candidate terms of
:mod:`exodesign.cor.selfcal` in three steps: drop those the motion cannot tell apart from the
COR, the radius and each other (:func:`observable_params`, judged at the plain fit), drop
those a first Gauss–Newton step shows to be clearly insignificant (:func:`screen`), and after
the joint fit eliminate the insignificant ones backwards (:func:`significant`), judged against
the SD the fit reports for them and what the considered terms could move them by. Late terms
(the slide lag) are
tried one at a time on top of the rest (:func:`forward_step`).
"""

from __future__ import annotations

import math

import numpy as np

from exodesign.cor.algebraic import SphereEstimate
from exodesign.cor.covariance import block_jackknife, correlation_time, parameter_sd
from exodesign.cor.engine import fit_model, information, known_radius, noise_variance
from exodesign.cor.extended import extended_evaluation
from exodesign.cor.losses import Loss
from exodesign.cor.observability import Observability
from exodesign.cor.problem import Layout, evaluate
from exodesign.cor.reading_model import ReadingModel
from exodesign.cor.selfcal import CalParam, decide
from exodesign.cor.solver import Solution
from exodesign.typing import FloatArray

LATE_KINDS = ("lag",)
"""Calibration kinds tried after the others are settled (:func:`forward_step`)."""


SCREEN_MARGIN = 0.5
"""Share of its significance threshold below which :func:`_screen` drops a term unfitted."""


def screen(model: ReadingModel, params: tuple[CalParam, ...], sol: Solution,
            fixed_radius: float | None, z_min: float, dropped: dict[str, str]
            ) -> tuple[CalParam, ...]:
    """Drop, before any fit with them, the terms that are clearly not significant.

    One Gauss–Newton step of ``model`` with ``params`` appended, from the solution ``sol``
    (of ``model`` alone), estimates them to first order; a term whose estimate is below
    :data:`SCREEN_MARGIN` of its threshold against its white-noise SD goes. The full test
    (:func:`significant`) judges against the larger of the white-noise and jackknife SDs, so
    such a term could not pass it; screening spares the fits (angle terms go through the
    chain at every step) that would only find that out.
    """
    ev, ext = extended_evaluation(sol, model.with_params((*model.params, *params)), len(params))
    J = ev.jac(ext) * np.sqrt(sol.weights)[:, None]
    H = J.T @ J
    Hinv = np.linalg.pinv(0.5 * (H + H.T), rcond=1e-13, hermitian=True)
    step = -Hinv @ (J.T @ (np.sqrt(sol.weights) * ev.e))
    s2 = max(noise_variance(ev, ext.size, sol.weights), 1.0)
    m = len(params)
    sd = np.sqrt(s2 * np.maximum(np.diag(Hinv)[-m:], 0.0))
    z = np.abs(step[-m:]) / np.where(sd > 0, sd, np.inf)
    keep = []
    for j, p in enumerate(params):
        limit = SCREEN_MARGIN * z_min * p.z_factor
        if z[j] < limit:
            dropped[p.name] = f"not significant (|estimate| < {limit:g} SD at a first step)"
        else:
            keep.append(p)
    return tuple(keep)


def forward_step(model: ReadingModel, sol: Solution, obs: Observability,
                  late: tuple[CalParam, ...], *, loss: Loss, noise: float, max_sd: float,
                  fixed_radius: float | None, z_min: float, dropped: dict[str, str],
                  considered: Considered = ()) -> tuple[Solution, Observability, ReadingModel]:
    """Try each of the ``late`` terms on top of the selected model, one at a time.

    A term is kept when it passes :func:`significant` in the model with it; terms kept before
    that then fail (they stood in for it) are dropped. Tried jointly with the others from the
    start instead, a term that is nearly confounded with them on the motion (the slide lag
    with the slide backlash; on a one-way spiral, with a rotation of the COR) inflates their
    SDs and pushes out terms the data do determine. ``considered``: as :func:`significant`'s.
    """
    for p in late:
        params = (*model.params, p)
        extended = model.with_params(params)
        kappa0 = np.concatenate([sol.layout.kappa(sol.x), [0.0]])
        sol_ext, obs_ext = fit_model(extended, sphere_of(sol), kappa0, loss=loss, noise=noise,
                                     max_sd=max_sd, fixed_radius=fixed_radius)
        why: dict[str, str] = {}
        keep, kappa = significant(sol_ext, params, fixed_radius, z_min, why,
                                  considered_columns(sol_ext, extended, considered))
        if len(params) - 1 not in keep:
            dropped[p.name] = why[p.name]
            continue
        # The term stands: terms that only stood in for it (a slide backlash or a migration
        # mimicking a lag) now fail their test and go.
        for name, reason in why.items():
            dropped[name] = f"{reason}, once {p.name} is modelled"
        sol, obs, model = sol_ext, obs_ext, extended
        if len(keep) < len(params):
            model = extended.with_params(tuple(params[j] for j in keep))
            sol, obs = fit_model(model, sphere_of(sol_ext), kappa, loss=loss, noise=noise,
                                 max_sd=max_sd, fixed_radius=fixed_radius)
    return sol, obs, model


def _info(sol: Solution, fixed_radius: float | None) -> FloatArray:
    F = information(sol.evaluation, sol.weights)
    return F if fixed_radius is None else known_radius(F)


def observable_params(base: ReadingModel, params: tuple[CalParam, ...], sol: Solution,
                       fixed_radius: float | None, dropped: dict[str, str]
                       ) -> tuple[CalParam, ...]:
    """Drop the candidates the motion cannot tell apart, judged at the plain fit (κ = 0).

    First each candidate on its own (with the COR and radius only): one that is confounded or
    too uncertain even alone is dropped before any joint test, so that it cannot push out a
    parameter that is observable (a slide ``l_init`` error that the motion does not determine,
    jointly with the slide backlash, used to make the COR migration look confounded and switch
    it off). Then the rest jointly, one at a time (:func:`decide`).
    """
    s2 = judged_variance(sol)
    centre, radius = sol.layout.centre(sol.x), sol.layout.radius(sol.x)
    if len(params) > 1:
        F = _plain_information(base, params, centre, radius, sol, fixed_radius)
        alone = []
        for j, p in enumerate(params):
            idx = [0, 1, 2, 3, 4 + j]
            verdict = decide(F[np.ix_(idx, idx)], None, (p,), s2)
            if verdict is None:
                alone.append(p)
            else:
                dropped[p.name] = verdict[1].reason
        params = tuple(alone)
    while params:
        F = _plain_information(base, params, centre, radius, sol, fixed_radius)
        verdict = decide(F, None, params, s2)
        if verdict is None:
            break
        j, why = verdict
        dropped[params[j].name] = why.reason
        params = params[:j] + params[j + 1:]
    return params


def _plain_information(base: ReadingModel, params: tuple[CalParam, ...], centre: FloatArray,
                       radius: float, sol: Solution, fixed_radius: float | None) -> FloatArray:
    """Information of ``[c, R, κ]`` at the sphere ``(centre, radius)`` and ``κ = 0``."""
    model = base.with_params(params)
    layout = Layout(np.zeros(3), np.eye(3), model.n_cal)
    ev = evaluate(model, layout, layout.pack(centre, radius, np.zeros(model.n_cal)))
    F = information(ev, sol.weights)
    return F if fixed_radius is None else known_radius(F)


Considered = tuple[tuple[CalParam, float], ...]
"""Terms the fit takes into its covariance without estimating them, with prior SDs (SI)."""


def considered_columns(sol: Solution, model: ReadingModel, considered: Considered
                       ) -> FloatArray | None:
    """``σ_j ∂e/∂κ_j`` (n, m) of the ``considered`` terms at ``sol`` (``model``'s solution).

    Weighted as the information is; ``None`` when nothing is considered.
    """
    if not considered:
        return None
    terms = tuple(p for p, _ in considered)
    ev, _ = extended_evaluation(sol, model.with_params(model.params + terms), len(terms))
    cols = ev.jac_full[:, -len(terms):] * np.array([sd for _, sd in considered])
    return cols if sol.weights is None else cols * np.sqrt(sol.weights)[:, None]


def significant(sol: Solution, params: tuple[CalParam, ...], fixed_radius: float | None,
                z_min: float, dropped: dict[str, str],
                considered: FloatArray | None = None) -> tuple[list[int], FloatArray]:
    """Backward elimination of insignificant parameters on the linearised full fit.

    ``considered`` (:func:`considered_columns`): the columns of the terms the fit takes into
    its covariance unestimated (a human shoulder's departure from the nominal migration). What
    they could move an estimate by, ``X = F⁻¹ Jᵀ J_c σ`` (first order), is added to the SD it is
    tested against: those terms are the same in every block, so the block jackknife cannot see
    them, and a slide lag that only stands in for a migration the nominal does not describe is
    not a lag.

    Returns the indices kept and their estimates conditioned on the dropped ones being zero.
    """
    F = _info(sol, fixed_radius)
    base, inflation, factor2 = _significance_parts(sol, params)
    cross = None
    if considered is not None:
        J = sol.evaluation.jac_full
        if sol.weights is not None:
            J = J * np.sqrt(sol.weights)[:, None]
        cross = J.T @ considered
        if fixed_radius is not None:
            cross[3] = 0.0
    kappa = sol.layout.kappa(sol.x).copy()
    keep = list(range(len(params)))
    while keep:
        idx = [0, 1, 2, 3] + [4 + j for j in keep]
        Fk = F[np.ix_(idx, idx)]
        cov = np.linalg.pinv(Fk, rcond=1e-13, hermitian=True)
        spread = inflation[keep]
        if cross is not None:
            # Considered variance over the white-noise one: cvar_j / (base · cov_jj).
            X = cov[4:] @ cross[idx]
            white = base * np.diag(cov)[4:]
            spread = spread + np.divide(np.sum(X * X, axis=1), white,
                                        out=np.zeros(len(keep)), where=white > 0)
        s2 = base * np.maximum(spread, factor2[keep]) / factor2[keep]
        verdict = decide(Fk, kappa[keep], tuple(params[j] for j in keep), s2, z_min)
        if verdict is None:
            break
        i, why = verdict
        dropped[params[keep[i]].name] = why.reason
        col = 4 + i
        if cov[col, col] > 0:
            shift = cov[4:, col] / cov[col, col] * kappa[keep[i]]
            kappa[keep] -= shift
        del keep[i]
    return keep, kappa[keep]


def _significance_parts(sol: Solution, params: tuple[CalParam, ...]
                        ) -> tuple[float, FloatArray, FloatArray]:
    """What a term's significance is judged against: ``max(s², 1)``, ``ρ_j``, ``f_j²`` (m,).

    A term is kept only if it stands out by ``z_min`` SDs against the SD the fit reports for
    it (the block jackknife with its Student factor,
    :func:`~exodesign.cor.covariance.parameter_sd`, valid for time-correlated residuals;
    ``ρ_j`` is its variance over the white-noise one) and by ``z_min · f_j`` against its
    white-noise SD (``f_j`` its ``z_factor``). Under correlated sensor noise a white-noise test
    keeps spurious backlash and migration terms that follow slow sensor drift; the reported SD
    does not. :func:`significant` tests ``|κ_j| ≥ z_min · f_j · SD_j`` with
    ``SD_j² = max(s², 1) · max(ρ_j, f_j²) / f_j² / info_j``.
    """
    base = max(noise_variance(sol.evaluation, sol.layout.size, sol.weights), 1.0)
    m = len(params)
    jackknife = block_jackknife(sol.evaluation.jac(sol.layout), sol.evaluation.e, sol.weights,
                             sol.layout.k)
    first = jackknife.parameters.shape[0] - m
    reported = np.array([parameter_sd(jackknife, first + j) ** 2 for j in range(m)])
    white = np.diag(jackknife.fisher)[-m:]
    inflation = np.divide(reported, white, out=np.ones(m), where=white > 0)
    return base, inflation, np.array([p.z_factor for p in params]) ** 2


def judged_variance(sol: Solution) -> float:
    """Variance factor the observability screen judges with: ``max(s², 1) · √τ``.

    ``τ`` is the residuals' integrated autocorrelation time (:mod:`exodesign.cor.covariance`):
    time-correlated residuals carry fewer independent samples, so a term must be determined
    more tightly to count as observable. Its significance is judged against its block-jackknife
    SD (:func:`significant`).
    """
    s2 = max(noise_variance(sol.evaluation, sol.layout.size, sol.weights), 1.0)
    tau, _ = correlation_time(sol.weights * sol.evaluation.e)
    return s2 * math.sqrt(tau)


def sphere_of(sol: Solution) -> SphereEstimate:
    """The sphere (centre, radius) of a solution."""
    return SphereEstimate(sol.layout.centre(sol.x), sol.layout.radius(sol.x))
