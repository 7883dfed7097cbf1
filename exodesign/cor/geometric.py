"""Fits of measured points: geometric least squares, and the algebraic fits as results.

Geometric least squares minimises ``Σ (|p_i − c| − R)²``: maximum likelihood for isotropic,
equal point noise (with point covariances ``S_i`` the same code gives the gradient-weighted fit).
The algebraic fits (:mod:`exodesign.cor.algebraic`) are reported with their own covariance: a
jackknife over contiguous time blocks of the algebraic estimator itself (each block left out
in turn, the fit redone), scaled for the few blocks as in :mod:`exodesign.cor.covariance`, plus
the jackknife estimate of its bias (which catches bias that shrinks with the number of samples;
Kasa's small-arc noise bias does not, and it is not covered: see
``benchmarks/results/cor_coverage.md``), so every method returns the same
:class:`~exodesign.cor.result.CorFit`.
"""

from __future__ import annotations

import numpy as np

from exodesign.cor.algebraic import SphereEstimate, circle_in_plane, hyper, kasa
from exodesign.cor.covariance import (
    block_edges,
    choose_blocks,
    correlation_time,
    hotelling_scale,
)
from exodesign.cor.engine import MAX_SD, assemble, fit_model, initial_estimate, judge
from exodesign.cor.losses import LINEAR, Loss, robust_noise
from exodesign.cor.problem import FixedPoints, Layout, PointModel, evaluate
from exodesign.cor.result import CorFit
from exodesign.cor.solver import Solution
from exodesign.exceptions import FitError
from exodesign.typing import FloatArray

POINT_SIGMA = 5e-4
"""Assumed isotropic point noise SD, m, for observability decisions on bare points."""


def fit_geometric(points: FloatArray, *, cov: FloatArray | None = None, loss: Loss = LINEAR,
                  sigma: float = POINT_SIGMA, max_sd: float = MAX_SD, method: str = "geometric",
                  is_trial: bool = False, fixed_radius: float | None = None,
                  judge_model: PointModel | None = None) -> CorFit:
    """Geometric (or gradient-weighted, with ``cov``) least-squares sphere fit of points.

    Args:
        points: (n, 3) points, m.
        cov: point covariances (3, 3) or (n, 3, 3), m²; ``None`` = isotropic ``sigma``.
        loss: robust loss (least squares by default).
        sigma: isotropic noise SD, m (scales the information; the estimate does not use it).
        max_sd: observability threshold, m.
        method: the name reported.
        is_trial: the points came from a trial (adds ``misalignment_mm`` to the JSON).
        fixed_radius: hold the radius at this value, m.
        judge_model: the noise model observability is judged with (a trial's sensor noise);
            default: the points' own (``cov`` or ``sigma``).
    """
    model = FixedPoints(np.asarray(points, dtype=float), sigma, cov)
    start = initial_estimate(model.P, max_sd, judge_model)
    sol, obs = fit_model(model, start, max_sd=max_sd, fixed_radius=fixed_radius,
                         judge_model=judge_model)
    if loss.name != "linear":
        noise = max(robust_noise(sol.evaluation.e), 1e-12)
        start = SphereEstimate(sol.layout.centre(sol.x), sol.layout.radius(sol.x))
        sol, obs = fit_model(model, start, loss=loss, noise=noise, max_sd=max_sd,
                             fixed_radius=fixed_radius, judge_model=judge_model)
    return assemble(sol, obs, method=method, is_trial=is_trial, warnings=[])


def fit_algebraic(points: FloatArray, kind: str, *, sigma: float = POINT_SIGMA,
                  max_sd: float = MAX_SD, is_trial: bool = False,
                  judge_model: PointModel | None = None) -> CorFit:
    """Kasa or Hyper fit of points, reported as a :class:`CorFit` (no iteration).

    In a degenerate motion (points in one plane or on one circle) the same algebraic fit is
    done as a circle in the points' plane, and the out-of-plane component is null. The
    degeneracy is judged with ``judge_model`` (a trial's sensor noise) when given, else with
    isotropic point noise ``sigma``; the covariance is reported for isotropic point noise.
    """
    P = np.asarray(points, dtype=float)
    algo = kasa if kind == "kasa" else hyper
    model = FixedPoints(P, sigma)
    jm = model if judge_model is None else judge_model
    try:
        est = algo(P)
        obs = judge(jm, est.centre, est.radius, np.zeros(0), max_sd)
    except FitError:
        obs = None
    if obs is None or not obs.full:
        est, _ = circle_in_plane(P, kind)
        obs = judge(jm, est.centre, est.radius, np.zeros(0), max_sd)
    if not (np.all(np.isfinite(est.centre)) and np.isfinite(est.radius)):
        raise FitError(f"{kind} fit: no finite sphere fits the points")
    layout = Layout(est.centre.copy(), obs.basis, 0)
    x = layout.pack(est.centre, est.radius, np.zeros(0))
    ev = evaluate(model, layout, x)
    sol = Solution(x, layout, ev, np.ones(P.shape[0]), 0.5 * float(ev.e @ ev.e), 0, True)
    notes: list[str] = []
    own = algebraic_covariance(P, algo, est, ev.e) if obs.full else None
    if own is None:
        notes.append(f"{kind} fit: no covariance of its own for this motion; the reported one "
                     f"is the geometric model's at the {kind} estimate, which ignores the "
                     f"algebraic fit's bias")
    return assemble(sol, obs, method=kind, is_trial=is_trial, warnings=notes,
                    centre_covariance=own)


REFIT_MAX_BLOCKS = 24
"""Most blocks of an algebraic fit's own jackknife: each block is a full refit (the sensor-space
fit's jackknife is a linear step per block and takes up to ``MAX_BLOCKS``)."""


def algebraic_covariance(P: FloatArray, algo: object, est: SphereEstimate, e: FloatArray
                         ) -> FloatArray | None:
    """Block-jackknife covariance (3, 3), m², of an algebraic centre, its bias included.

    ``C = scale · (K−1)/K Σ (c_(k) − c̄)(c_(k) − c̄)ᵀ + b bᵀ`` with ``c_(k)`` the fit without
    block ``k``, ``b = (K − 1)(c̄ − ĉ)`` the jackknife bias and ``scale`` the Hotelling factor.
    ``None`` when a leave-one-block-out fit fails.
    """
    n = P.shape[0]
    tau, _ = correlation_time(e)
    K = min(choose_blocks(n, tau, 3), REFIT_MAX_BLOCKS)
    if n - n // K < 4:
        return None
    edges = block_edges(n, K)
    cs = np.empty((K, 3))
    keep = np.ones(n, dtype=bool)
    for b in range(K):
        keep[:] = True
        keep[edges[b]:edges[b + 1]] = False
        try:
            cs[b] = algo(P[keep]).centre  # type: ignore[operator]
        except FitError:
            return None
    if not np.all(np.isfinite(cs)):
        return None
    mean = cs.mean(axis=0)
    d = cs - mean
    bias = (K - 1) * (mean - est.centre)
    C = hotelling_scale(3, K - 1) * (K - 1) / K * (d.T @ d) + np.outer(bias, bias)
    return 0.5 * (C + C.T)
