"""The fitting pipeline shared by the estimators: start, gauge, solve, judge, report.

1. **Start** from the Hyper fit; when it fails or leaves a direction unobservable (points in one
   plane or on one circle), from a circle fit in the points' plane with the centre in it.
2. **Gauge**: decide the observable centre directions from the information at the start;
   unobservable components are held at the start's value (they are never reported).
3. **Solve** by Gauss–Newton (:mod:`exodesign.cor.solver`), then re-judge observability at the
   solution and solve again if it changed.
4. **Report** a :class:`~exodesign.cor.result.CorFit`: centre with NaN where undetermined,
   the time-series-aware covariance of :mod:`exodesign.cor.covariance` (the white-noise
   ``s² F⁻¹`` kept beside it) restricted to the observable subspace, the fit's quality,
   warnings.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

import numpy as np

from exodesign.cor.algebraic import SphereEstimate, best_plane, circle_in_plane, hyper
from exodesign.cor.covariance import (
    jackknife_covariance,
    loewner_max,
    outlying_block,
    parameter_sd,
    residual_variance,
)
from exodesign.cor.discrepancy import Discrepancy
from exodesign.cor.losses import LINEAR, Loss
from exodesign.cor.observability import (
    AXES,
    Observability,
    centre_observability,
    restricted_covariance,
)
from exodesign.cor.problem import Evaluation, FixedPoints, Layout, PointModel, evaluate
from exodesign.cor.quality import (
    DOUBTFUL_SD,
    UNUSABLE_SD,
    FitQuality,
    repeat_would_narrow,
)
from exodesign.cor.result import CorFit
from exodesign.cor.solver import Solution, solve
from exodesign.exceptions import FitError
from exodesign.typing import FloatArray

MAX_SD = 0.02
"""Default largest SD (m) of a centre direction still reported as observable."""
_INIT_SIGMA = 5e-4
_PLANAR_SDS = 1.5


def information(ev: Evaluation, weights: FloatArray | None = None) -> FloatArray:
    """Fisher information ``Jᵀ W J`` of ``[c, R, κ]`` from an evaluation."""
    J = ev.jac_full if weights is None else (ev.jac_full.T * np.sqrt(weights)).T
    return J.T @ J


def known_radius(F: FloatArray) -> FloatArray:
    """The information with the radius known: its row and column decoupled (unit diagonal)."""
    G = F.copy()
    G[3, :] = 0.0
    G[:, 3] = 0.0
    G[3, 3] = 1.0
    return G


def noise_variance(ev: Evaluation, n_params: int, weights: FloatArray | None = None) -> float:
    """``s² = Σ w e² / (Σ w − p)`` of ``ev``'s residuals (``covariance.residual_variance``)."""
    return residual_variance(ev.e, n_params, weights)


def judge(model: PointModel, centre: FloatArray, radius: float, kappa: FloatArray,
           max_sd: float, fixed_radius: bool = False) -> Observability:
    """The observable centre directions at an estimate (information of the model there).

    The variance factor is at least 1 (residuals smaller than the assumed noise do not make a
    direction more observable); points planar within their noise exclude their normal.
    """
    layout = Layout(np.zeros(3), np.eye(3), model.n_cal)
    ev = evaluate(model, layout, layout.pack(centre, radius, kappa))
    F = information(ev)
    if fixed_radius:
        F = known_radius(F)
    s2 = max(noise_variance(ev, 3 + (not fixed_radius) + model.n_cal), 1.0)
    # With the radius known, a circle's centre is determined off its plane (unless the circle
    # is a great circle, which the information shows); the planar test is for a free radius.
    normal = None if fixed_radius else planar_normal(model, ev.points, math.sqrt(s2))
    return centre_observability(F, s2, max_sd, normal)


def planar_normal(model: PointModel, points: FloatArray, scale: float = 1.0
                  ) -> FloatArray | None:
    """The normal of the points' plane when they are planar within their noise, else ``None``.

    Points whose RMS distance from their best plane is below 1.5 noise SDs along its normal
    (points in one plane, or on one circle, measured with noise) carry no information along
    the normal: what the information matrix shows there is the noise itself. A curved patch
    (a small cap whose depth is well above the noise) is not planar: how well its centre is
    determined is then the information's business.

    Args:
        model: the point model (its variances give the noise SD along the normal).
        points: the points (n, 3), m.
        scale: factor on the model's noise SD (the residual noise scale, at least 1).
    """
    plane, spreads = best_plane(points)
    n = plane.normal
    sd = math.sqrt(float(np.mean(model.variances(np.tile(n, (points.shape[0], 1))))))
    return n if spreads[2] < _PLANAR_SDS * scale * sd else None


def initial_estimate(points: FloatArray, max_sd: float = MAX_SD,
                     judge_model: PointModel | None = None) -> SphereEstimate:
    """A starting sphere: Hyper, or a circle in the points' plane when the sphere is degenerate.

    ``judge_model`` (default: the points with an isotropic 0.5 mm noise) is the noise model the
    degeneracy is judged with.

    Raises:
        FitError: fewer than four points, or the points are (nearly) on a line.
    """
    P = np.asarray(points, dtype=float)
    if P.shape[0] < 4:
        raise FitError(f"need at least 4 points, got {P.shape[0]}")
    try:
        est = hyper(P)
        model = judge_model if judge_model is not None else FixedPoints(P, _INIT_SIGMA)
        obs = judge(model, est.centre, est.radius, np.zeros(model.n_cal), max_sd)
        if obs.full:
            return est
    except FitError:
        pass
    circle, _ = circle_in_plane(P)
    if not (np.all(np.isfinite(circle.centre)) and circle.radius > 0):
        raise FitError("the points lie on a line: no centre of rotation can be determined")
    return circle


def fit_model(model: PointModel, start: SphereEstimate, kappa0: FloatArray | None = None, *,
              loss: Loss = LINEAR, noise: float = 1.0, max_sd: float = MAX_SD,
              fixed_radius: float | None = None, max_iter: int = 60,
              judge_model: PointModel | None = None) -> tuple[Solution, Observability]:
    """Solve the sphere problem from ``start`` in the observable subspace.

    Args:
        model: the point model.
        start: starting centre and radius (its unobservable components become the gauge).
        kappa0: starting calibration parameters (default zeros).
        loss: robust loss.
        noise: SD of normalised residuals the loss scale refers to.
        max_sd: observability threshold, m.
        fixed_radius: hold the radius at this value (m) instead of fitting it.
        max_iter: Gauss–Newton iteration limit.
        judge_model: the noise model observability is judged with (default ``model``; a
            trial's points fitted without weights are judged with their sensor noise).

    Returns:
        The solution and the observability judged at it.
    """
    kappa = np.zeros(model.n_cal) if kappa0 is None else np.asarray(kappa0, dtype=float)
    centre = np.asarray(start.centre, dtype=float)
    radius = float(start.radius if fixed_radius is None else fixed_radius)
    fixed = fixed_radius is not None
    jm = model if judge_model is None else judge_model
    obs = judge(jm, centre, radius, kappa, max_sd, fixed)
    sol: Solution | None = None
    for _ in range(3):
        # All directions observable: any basis will do, and the frame's axes are the cheapest.
        basis = np.eye(3) if obs.full else obs.basis
        layout = Layout(centre.copy(), basis, model.n_cal, fixed_radius)
        sol = solve(model, layout, layout.pack(centre, radius, kappa), loss=loss, noise=noise,
                    max_iter=max_iter)
        centre, radius, kappa = layout.centre(sol.x), layout.radius(sol.x), layout.kappa(sol.x)
        new = judge(jm, centre, radius, kappa, max_sd, fixed)
        same = new.basis.shape[1] == obs.basis.shape[1]
        obs = new
        if same:
            break
    assert sol is not None
    return sol, obs


def assemble(sol: Solution, obs: Observability, *, method: str, is_trial: bool,
             warnings: list[str], cal_names: tuple[str, ...] = (),
             cal_dropped: Mapping[str, str] | None = None, n_iter: int | None = None,
             discrepancy: Discrepancy | None = None,
             centre_covariance: FloatArray | None = None,
             systematic: Mapping[str, FloatArray] | None = None,
             jackknife_residuals: FloatArray | None = None,
             jackknife_footprint: FloatArray | None = None) -> CorFit:
    """The :class:`CorFit` of a solution: NaN for unobservable components, covariance, notes.

    The covariance is :mod:`exodesign.cor.covariance`'s (time-series aware) unless an
    estimator brings its own ``centre_covariance`` (3, 3), m² (the algebraic fits);
    the outer products of the ``systematic`` shifts (name → (3,), m, per one stated SD of an
    error not estimated, "consider" parameters; kept as ``CorFit.systematic``) are added, and
    a significant ``discrepancy`` widens it to the extended model's and adds its shift
    (:mod:`exodesign.cor.discrepancy`). The white-noise covariance is kept as
    ``covariance_fisher``.
    """
    layout = sol.layout
    ev = sol.evaluation
    centre = layout.centre(sol.x)
    radius = layout.radius(sol.x)
    kappa = layout.kappa(sol.x)
    w = sol.weights
    F = information(ev, w)
    fixed_radius = layout.fixed_radius is not None
    s2 = noise_variance(ev, layout.size, w)
    if fixed_radius:
        F = known_radius(F)
    fisher = restricted_covariance(F, obs.basis, s2)
    ev_j = ev if jackknife_residuals is None else dataclasses.replace(ev, e=jackknife_residuals)
    jackknife = jackknife_covariance(ev_j, w, obs.basis, fixed_radius,
                                     footprint=jackknife_footprint)
    residual_dof = int(ev.e.size) - layout.size
    cov = jackknife.centre.copy() if centre_covariance is None else centre_covariance.copy()
    if centre_covariance is None and discrepancy is not None and discrepancy.detected and \
            discrepancy.covariance is not None:
        # A significant discrepancy: the centre as uncertain as with the probes free (and at
        # least as uncertain as without them).
        cov = loewner_max(discrepancy.covariance, jackknife.centre)
    if residual_dof <= 0:
        # Exactly determined (four points for a sphere): the data say nothing about their
        # noise, so the covariance is the assumed noise's, unscaled.
        cov = restricted_covariance(F, obs.basis, 1.0)
    P = obs.basis @ obs.basis.T
    shifts = {name: P @ np.asarray(g, dtype=float) for name, g in (systematic or {}).items()}
    # What repeated trials share (stated tolerances, a migration's form): not averaged down.
    shared = sum((np.outer(g, g) for g in shifts.values()), np.zeros((3, 3)))
    cov = cov + shared
    tr_consider = float(np.trace(shared))
    tr_stated = float(sum(g @ g for name, g in shifts.items() if not name.startswith("migration")))
    if discrepancy is not None and discrepancy.detected:
        cov += P @ np.outer(discrepancy.shift, discrepancy.shift) @ P
    centre_out = centre.copy()
    centre_out[~obs.axes] = np.nan
    for C in (cov, fisher):
        C[~obs.axes, :] = np.nan
        C[:, ~obs.axes] = np.nan
    notes = list(warnings)
    if not obs.full:
        notes.append(f"COR not observable along {obs.describe_null()} (motion in one plane, on "
                     f"one circle or over too small a range): those components are null; the "
                     f"radius is the circle's in the observable subspace")
    if not sol.converged:
        notes.append(f"solver did not converge in {sol.n_iter} iterations")
    if residual_dof <= 0:
        notes.append(f"{ev.e.size} points determine the sphere exactly (zero residual degrees "
                     f"of freedom): the covariance is the assumed noise's, not measured")
    # Residuals above the assumed sensor noise (quality.NOISE_FACTOR) are no warning: the long-run
    # covariance is estimated from the residuals, and the verdict's reason names them.
    with np.errstate(invalid="ignore"):
        sds = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    max_sd = float(np.nanmax(sds)) if np.any(np.isfinite(sds)) else math.nan
    vague = [f"{a} {v * 1e3:.1f} mm" for a, v, ok in zip(AXES, sds, obs.axes, strict=True)
             if ok and math.isfinite(v) and v > DOUBTFUL_SD]
    with np.errstate(invalid="ignore"):
        # What a repeated trial averages down (as exodesign.cor.combine counts it).
        own = np.sqrt(np.clip(np.diag(cov - shared), 0.0, None))[np.isfinite(sds)]
    random_max_sd = float(np.nanmax(own)) if np.any(np.isfinite(own)) else math.nan
    # An SD above the notch pitch is worth a warning when the adjustment cannot act on it, or
    # when a repeat would narrow it (the verdict's doubt); a shoulder migration's share, which
    # every human fit carries and a repeat shares, is named in the verdict's reason instead.
    if vague and (max_sd > UNUSABLE_SD or repeat_would_narrow(max_sd, random_max_sd)):
        limit = "the adjustment cannot act on it" if max_sd > UNUSABLE_SD else \
            f"more than the {DOUBTFUL_SD * 1e3:.0f} mm an adjustment notch moves"
        notes.append(f"COR SD {', '.join(vague)}: {limit}; repeat the trial or use a wider "
                     f"motion")
    tr_f = float(np.nansum(np.diag(fisher)))
    outlier = None
    if is_trial and jackknife.block_scores is not None:
        outlier = outlying_block(jackknife.block_scores, obs.basis.shape[1])
    quality = FitQuality(
        lag1=jackknife.lag1, correlation_time=jackknife.correlation_time,
        effective_samples=jackknife.effective_samples, n_blocks=jackknife.n_blocks,
        hotelling_scale=jackknife.scale,
        block_scatter=float(np.sqrt(np.mean(np.sum(jackknife.block_centres**2, axis=1))))
        if jackknife.block_centres.size else 0.0,
        # What the residuals make of the SDs: declared tolerances are not the residuals' doing.
        sd_inflation=math.sqrt(max(float(np.nansum(np.diag(cov))) - tr_consider, 0.0) / tr_f)
        if tr_f > 0 else math.nan,
        tolerance_sd=math.sqrt(tr_stated),
        discrepancy_shift=float(np.linalg.norm(discrepancy.shift)) if discrepancy else 0.0,
        discrepancy_significant=bool(discrepancy is not None and discrepancy.significant),
        discrepancy_detected=bool(discrepancy is not None and discrepancy.detected),
        noise_scale=math.sqrt(s2), max_sd=max_sd, random_max_sd=random_max_sd,
        fully_observable=bool(obs.full),
        converged=bool(sol.converged), residual_dof=residual_dof,
        outlying_block=-1 if outlier is None else outlier.block,
        pivot_quantiles=() if jackknife.pivot_quantiles is None
        else tuple(float(x) for x in jackknife.pivot_quantiles))
    # Radius and calibration SDs: the same block jackknife, one parameter at a time, with the
    # Student factor of its degrees of freedom (exodesign.cor.covariance.parameter_sd).
    k = obs.basis.shape[1]
    radius_sd = math.nan
    if obs.full and not fixed_radius:
        radius_sd = parameter_sd(jackknife, k)
    cal_sd: dict[str, float] = {}
    for j, name in enumerate(cal_names):
        cal_sd[name] = parameter_sd(jackknife, k + (not fixed_radius) + j)
    names = ("cx", "cy", "cz", "radius", *cal_names)
    return CorFit(
        centre=centre_out, radius=radius, covariance=cov, residuals=ev.d.copy(),
        n_points=int(ev.d.size), method=method, warnings=tuple(notes), points=ev.points.copy(),
        observable=obs.axes.copy(), observable_basis=obs.basis.copy(), radius_sd=radius_sd,
        calibration={n: float(v) for n, v in zip(cal_names, kappa, strict=True)},
        calibration_sd=cal_sd, calibration_dropped=dict(cal_dropped or {}), information=F,
        parameter_names=names, noise_scale=math.sqrt(s2), n_iter=sol.n_iter if n_iter is None
        else n_iter, converged=sol.converged, is_trial=is_trial, gauge_centre=centre.copy(),
        covariance_fisher=fisher, quality=quality, systematic=shifts)
