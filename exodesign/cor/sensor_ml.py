"""Maximum likelihood in sensor space: the noise is in ``phi``, ``theta`` and ``d_l``.

A reading ``r_i = (phi_i, theta_i, d_l,i)`` with noise covariance ``Σ = diag(σ_φ², σ_θ², σ_d²)``
gives a contact point ``p_i = p(r_i)`` whose covariance ``S_i = J_i Σ J_iᵀ`` (``J_i = ∂p/∂r``
from the device chain) is anisotropic and different per point: the slide noise acts along the
link, the angle noise across it, scaled by the link length. The Sampson residual
``(|p_i − c| − R) / sqrt(n_iᵀ S_i n_i)`` (:mod:`exodesign.cor.problem`) is, to first order, the
Mahalanobis distance of the readings to the nearest readings on the sphere, so its least-squares
minimiser is the maximum-likelihood estimate, which attains the KCR bound
(:mod:`exodesign.cor.bounds`) to first order. Self-calibration parameters
(:mod:`exodesign.cor.selfcal`) are estimated jointly and kept only where observable and
significant.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from exodesign.cor.algebraic import SphereEstimate
from exodesign.cor.covariance import block_jackknife
from exodesign.cor.discrepancy import hausman_shift, probe_terms
from exodesign.cor.engine import MAX_SD, assemble, fit_model, initial_estimate, judge
from exodesign.cor.extended import (
    absorbed,
    consider_shifts,
    consider_variance,
    without_footprint,
)
from exodesign.cor.losses import LINEAR, Loss, robust_noise
from exodesign.cor.migration import (
    HELD_AT_NOMINAL,
    migration_considered,
    migration_unsupported,
    nominal_shift,
)
from exodesign.cor.observability import Observability
from exodesign.cor.options import DEFAULT_LAG_FORM, LAG_FORMS
from exodesign.cor.prior_check import migration_prior_check
from exodesign.cor.problem import FixedPoints
from exodesign.cor.quality import ACTIONABLE_SHIFT, UNSEEN_LAG_PROBE
from exodesign.cor.reading_model import (
    DEFAULT_SIGMA_DEG,
    DEFAULT_SIGMA_MM,
    ReadingModel,
    sensor_sigma,
)
from exodesign.cor.result import CorFit
from exodesign.cor.selection import (
    LATE_KINDS,
    Considered,
    considered_columns,
    forward_step,
    observable_params,
    screen,
    significant,
    sphere_of,
)
from exodesign.cor.selfcal import CATALOGUE, MIGRATION, Z_MIN, candidates, slide_acceleration
from exodesign.cor.solver import Solution, solve
from exodesign.device import Device, Side
from exodesign.exceptions import FitError
from exodesign.typing import FloatArray

__all__ = ["DEFAULT_SIGMA_DEG", "DEFAULT_SIGMA_MM", "ReadingModel", "fit_ml", "sensor_sigma"]

_PATH_ROUNDS = 4
_PATH_ITER = 4
_PATH_TOL = 1e-5
_NOMINAL_ROUNDS = 4
"""Rounds of re-measuring the elevation the nominal migration is taken out with."""
_LAG_FORM_ROUNDS = 4
"""Most refits a ``delay`` or ``either`` lag form re-estimates its correction in (it changes
the estimated lag by far less than its SD after the first)."""
_LAG_FORM_TOL = 1e-8
"""Change of the second-order coefficient, s² (0.01 ms²), below which the correction is final."""
JACKKNIFE_SEES_CONSIDERED = False
"""Whether the block jackknife reads the residuals as they are, with the part of them the
considered migration terms would explain (``True``), or with that part taken out (``False``,
the default; :func:`~exodesign.cor.extended.without_footprint`; least-squares fits only, a
robust loss keeps its residuals), so that the consider covariance alone carries those terms.
Reading it counts the person's departure from the nominal migration twice, in the jackknife
and in the considered terms (the independent ±40° rhythm: error/SD scale 0.88 and 36 % of the
fits refused on the tuning draws); with the plane dependence considered in the nominal's own
form (``PLANE_AMPLITUDE_PRIOR_MM_PER_DEG`` in :mod:`exodesign.cor.migration`) the considered
terms cover the mock-up's moving shoulder without the jackknife's help:
``benchmarks/results/cor_ablations.md`` §3, where the ablation sets it to ``True``. What the
random errors put along the removed directions is added back in expectation
(:func:`~exodesign.cor.covariance.block_jackknife`'s ``footprint``). A stated
tolerance (``zero_sd``, ``lag_sd``) keeps its part in the jackknife's residuals: its
first-order shift alone does not cover a lag's effect on a one-way spiral
(``tests/test_cor_significance.py``)."""


def _fit_ml(device: Device, side: Side, readings: FloatArray, *, l_init: float | None = None,
            sigma: FloatArray | None = None, calibrate: str | tuple[str, ...] | None = "auto",
            loss: Loss = LINEAR, max_sd: float = MAX_SD, z_min: float = Z_MIN,
            method: str = "ml", start: SphereEstimate | None = None,
            fixed_radius: float | None = None,
            fixed_calibration: dict[str, float] | None = None,
            zero_sd: float = 0.0, time: FloatArray | None = None, lag_sd: float = 0.0,
            human: bool = False, migration: str = "nominal",
            curvature_sd: float = 0.0) -> CorFit:
    """Maximum-likelihood COR from readings, with self-calibration where the data allow it.

    :func:`fit_ml` calls it, and adds the slide lag's form.

    Args:
        device: the device (its chain turns readings into points).
        side: the arm.
        readings: (n, 3) ``phi, theta, d_l``, rad, rad, m.
        l_init: initial interface length, m (``None`` = the device's).
        sigma: reading noise SDs (3,), rad, rad, m (default :func:`sensor_sigma`); only their
            ratios matter for the estimate, the scale is re-estimated from the residuals.
        calibrate: calibration candidates: ``"auto"`` (all), ``"none"``, or names.
        loss: robust loss (least squares by default).
        max_sd: observability threshold for centre directions, m.
        z_min: significance a calibration parameter needs.
        method: the name reported in the result.
        start: starting sphere (default: :func:`~exodesign.cor.engine.initial_estimate`).
        fixed_radius: hold the radius at this value, m.
        fixed_calibration: apply these calibration values (name → SI) and do not estimate any.
        zero_sd: SD (rad) of the angle sensors' zeros; the bias of the offsets not estimated
            enters the covariance (:func:`~exodesign.cor.extended.consider_shifts`).
        time: sample times (n,) s, increasing (the slide lag needs them; ``None``: not tried).
        lag_sd: SD (s) of the slide's lag behind the arm where the fit does not estimate it
            (a one-way motion cannot tell a lag from the COR): its first-order effect enters
            the covariance, as ``zero_sd`` does (needs ``time``).
        human: whether a human shoulder turned the interface (its COR migrates): the
            migration's undetermined rate or form then enters the covariance
            (:func:`~exodesign.cor.migration.migration_considered`); ``False`` (the default of
            this low-level function; :func:`~exodesign.cor.fit_trial` takes the trial's
            statement, human when it states none) for a rigid mock-up.
        migration: for a human shoulder, ``"nominal"`` (the literature's middle migration
            taken out of the points, the person's departure from it in the covariance) or
            ``"fit"`` (a linear rate estimated where the motion determines one;
            :class:`~exodesign.cor.options.TrialFitOptions`).
        curvature_sd: SD (s²) of a slide lag's second-order coefficient about what the
            readings were corrected by (``lag_dl_curvature``, considered; :func:`fit_ml`).

    Returns:
        The fit (centre in the arm's KCF).
    """
    sig = sensor_sigma() if sigma is None else np.asarray(sigma, dtype=float)
    r = np.asarray(readings, dtype=float)
    t = None if time is None else np.asarray(time, dtype=float).reshape(-1)
    if t is not None and (t.size != r.shape[0] or not np.all(np.isfinite(t))
                          or np.any(np.diff(t) <= 0)):
        raise FitError(f"time must be {r.shape[0]} finite, strictly increasing sample times (s)")
    notes: list[str] = []
    if fixed_calibration:
        params = candidates(tuple(fixed_calibration))
        if any(p.kind == "migration" for p in params):
            raise FitError("fixed_calibration: a COR migration cannot be held fixed (it is not "
                           "a reading correction); fit it, or leave it out")
        kap = np.array([fixed_calibration[p.name] for p in params])
        r = ReadingModel(device, side, r, l_init, sig, params, time=t).corrected(kap)
    base = ReadingModel(device, side, r, l_init, sig, time=t)
    if start is None:
        # Geometric least squares first: a robust start for the weighted problem.
        geo, _ = fit_model(FixedPoints(base.p0), initial_estimate(base.p0, max_sd, base),
                           max_sd=max_sd, fixed_radius=fixed_radius, judge_model=base)
        begin = SphereEstimate(geo.layout.centre(geo.x), geo.layout.radius(geo.x))
    else:
        begin = start
    sol, obs = fit_model(base, begin, fixed_radius=fixed_radius, max_sd=max_sd)
    noise = 1.0
    if loss.name != "linear":
        noise = max(robust_noise(sol.evaluation.e), 1e-12)
        sol, obs = fit_model(base, sphere_of(sol), loss=loss, noise=noise, max_sd=max_sd,
                             fixed_radius=fixed_radius)
    dropped: dict[str, str] = {}
    raw = base
    # A human shoulder: the literature's middle migration is taken out of the points, and the
    # person's departure from it enters the covariance (migration_considered), not the fit:
    # with one contact point a rate fitted to the sphere's curvature takes up the form's error
    # and moves the COR by centimetres (docs/cor.md, "A shoulder that moves").
    use_nominal = (human and migration == "nominal" and obs.full and not fixed_calibration
                   and calibrate != "none")
    if use_nominal:
        # Warm-started rounds in the plain fit's gauge (the points move by millimetres, the
        # observable directions do not change); observability is judged once, at the end.
        for _ in range(_NOMINAL_ROUNDS):
            centre = sphere_of(sol).centre
            base = raw.shifted(nominal_shift(raw.p0, centre, side))
            sol = solve(base, sol.layout, sol.x, loss=loss, noise=noise, max_iter=_PATH_ITER)
            if float(np.linalg.norm(sphere_of(sol).centre - centre)) < _PATH_TOL:
                break
        sol, obs = fit_model(base, sphere_of(sol), fixed_radius=fixed_radius, max_sd=max_sd,
                             loss=loss, noise=noise)
    sol_base, obs_base, begin_base = sol, obs, sphere_of(sol)
    base = base.with_params((), base.predicted_slide(begin_base.centre, begin_base.radius),
                            migration_centre=begin_base.centre)
    params = () if fixed_calibration else candidates(calibrate)
    model = base
    if params:
        live = []
        no_migration = migration_unsupported(base.migration_g, obs_base.full)
        for p in params:
            if p.kind == "migration" and no_migration:
                dropped[p.name] = no_migration
            elif p.kind == "migration" and use_nominal:
                dropped[p.name] = HELD_AT_NOMINAL
            elif p.kind == "lag" and t is None:
                dropped[p.name] = "no sample times"
            elif np.any(base.with_params((p,)).dP0):
                live.append(p)
            else:
                dropped[p.name] = "no motion of that sensor in this trial"
        params = tuple(live)
    # A human shoulder's departure from the nominal: what a term is tested against includes it.
    held: Considered = tuple((CATALOGUE[name], sd) for name, sd in migration_considered(
        np.zeros(3), dropped, obs_base.full)) if use_nominal else ()
    late = tuple(p for p in params if p.kind in LATE_KINDS)
    params = tuple(p for p in params if p.kind not in LATE_KINDS)
    if params:
        params = observable_params(base, params, sol, fixed_radius, dropped)
    if params:
        params = screen(base, params, sol, fixed_radius, z_min, dropped)
    if params:
        full = base.with_params(params)
        sol, obs = fit_model(full, sphere_of(sol), np.zeros(len(params)), loss=loss, noise=noise,
                             max_sd=max_sd, fixed_radius=fixed_radius)
        keep, kappa = significant(sol, params, fixed_radius, z_min, dropped,
                                  considered_columns(sol, full, held))
        runaway = any(v.startswith("implausibly") for v in dropped.values())
        if not keep:
            sol, obs = sol_base, obs_base
        else:
            model = full if len(keep) == len(params) else full.with_params(
                tuple(params[j] for j in keep))
            if len(keep) < len(params):
                sol, obs = fit_model(model, begin_base if runaway else sphere_of(sol),
                                     kappa * (not runaway), loss=loss, noise=noise,
                                     max_sd=max_sd, fixed_radius=fixed_radius)
            if any(p.name == "backlash_dl" or p.kind == "migration" for p in model.params):
                sol, obs, model = _refine_regressors(model, sol, obs, loss, noise, max_sd,
                                                     fixed_radius)
    if late:
        # Screened alone first (with the COR and the radius, at the plain fit): on a one-way
        # spiral the slide lag is too uncertain, and the extra fit is skipped.
        late = observable_params(base, late, sol_base, fixed_radius, dropped)
    if late:
        late = screen(model, late, sol, fixed_radius, z_min, dropped)
    if late:
        sol, obs, model = forward_step(model, sol, obs, late, loss=loss, noise=noise,
                                        max_sd=max_sd, fixed_radius=fixed_radius, z_min=z_min,
                                        dropped=dropped, considered=held)
    disc = None
    # Only where the whole COR is determined: on a circle or a plane the probes are nearly
    # confounded with the missing direction and their one-step shift means nothing.
    if not fixed_calibration and loss.name == "linear" and obs.full:
        probes = probe_terms(model.params)
        jack = block_jackknife(sol.evaluation.jac(sol.layout), sol.evaluation.e, sol.weights,
                               sol.layout.k)
        k = sol.layout.k
        white = float(np.trace(jack.fisher[:k, :k]))
        inflation = float(np.trace(jack.parameters[:k, :k])) / white if white > 0 else 1.0
        disc = hausman_shift(sol, model.with_params(model.params + probes), probes,
                             inflation=inflation, n_blocks=jack.n_blocks,
                             practical=ACTIONABLE_SHIFT)
        if disc is not None and disc.significant:
            notes.append(f"the COR moves by {np.linalg.norm(disc.shift) * 1e3:.2f} mm when "
                         f"{', '.join(disc.probes)} are modelled too: errors the model does "
                         f"not describe; the covariance includes that shift")
    consider = [(p, zero_sd) for p in candidates(("phi_offset", "theta_offset"))
                if zero_sd > 0 and p not in model.params]
    kept_rate = np.zeros(3)
    for j, p in enumerate(model.params):
        if p.kind == "migration":
            kept_rate[p.axis] = sol.layout.kappa(sol.x)[j]
    migration_terms = migration_considered(kept_rate, dropped, obs.full,
                                           about_nominal=use_nominal) \
        if human and not fixed_calibration and calibrate != "none" and obs.full else []
    consider += [(CATALOGUE[name], sd) for name, sd in migration_terms]
    if lag_sd > 0:
        if t is None:
            raise FitError("a slide lag tolerance needs the trial's sample times")
        consider += [(p, lag_sd) for p in candidates(("lag_dl",)) if p not in model.params]
    if curvature_sd > 0:
        consider.append((CATALOGUE["lag_dl_curvature"], curvature_sd))
    systematic: dict[str, FloatArray] = {}
    e_jack = footprint = None
    check = None
    extra_var = None
    if consider and sol.layout.k:
        terms = tuple(p for p, _ in consider)
        extended = model.with_params(model.params + terms)
        columns = absorbed(sol, extended, len(terms))
        sds = np.array([sd for _, sd in consider])
        moving = np.array([p.kind == "migration" for p in terms])
        if moving.any() and not JACKKNIFE_SEES_CONSIDERED and loss.name == "linear":
            e_jack, footprint = without_footprint(sol, columns, moving)
        check = migration_prior_check(columns, sds, np.array(
            [p.name in MIGRATION for p in terms]), sol.evaluation.e, sol.layout.size) \
            if use_nominal else None
        if check is not None:
            # Where the trial says the literature's spread is too narrow for this person.
            sds = np.where(moving, sds * math.sqrt(check.scale), sds)
        systematic = consider_shifts(sol, extended, terms, sds, columns)
        # The fitted terms' own SDs hold what the considered ones could move them by.
        extra_var = consider_variance(columns, sds)
    fit = assemble(sol, obs, method=method, is_trial=True, warnings=notes,
                   systematic=systematic,
                   cal_names=tuple(p.name for p in model.params), cal_dropped=dropped,
                   discrepancy=disc, jackknife_residuals=e_jack,
                   jackknife_footprint=footprint)
    if extra_var is not None:
        fit = _with_considered_sds(fit, sol, extra_var)
    if t is not None and lag_sd == 0 and "lag_dl" in dropped and sol.layout.k:
        fit = _unseen_lag(fit, sol, model)
    if fit.quality is None or not systematic:
        return fit
    # The tolerances that did enter (not the zeros or the lag the fit estimated itself).
    names = set(systematic)
    migration_sd = math.sqrt(sum(float(g @ g) for name, g in fit.systematic.items()
                                 if name.startswith("migration")))
    return dataclasses.replace(fit, quality=dataclasses.replace(
        fit.quality, zero_sd=zero_sd if names & {"phi_offset", "theta_offset"} else 0.0,
        lag_sd=lag_sd if "lag_dl" in names else 0.0, migration_sd=migration_sd,
        migration_fitted=bool(np.any(kept_rate)),
        migration_scale=1.0 if check is None else check.scale,
        migration_unlike=check is not None and check.unlike))


def fit_ml(device: Device, side: Side, readings: FloatArray, *, time: FloatArray | None = None,
           lag_sd: float = 0.0, lag_form: str = DEFAULT_LAG_FORM, **kwargs: Any) -> CorFit:
    """Maximum-likelihood COR from readings (:func:`_fit_ml`, whose arguments it takes).

    ``lag_form`` says what a slide lag is (:data:`~exodesign.cor.options.LAG_FORMS`). The lag
    term ``true = reading + λ v`` is exact for a ``"first-order"`` lag (a compliant cuff, an
    RC filter). A pure ``"delay"`` (a skewed channel, ``reading(t) = true(t − λ)``) has a
    second-order part ``(λ² / 2) a`` (``a`` the slide's acceleration). ``"either"`` (the
    default) is one of the two, equally likely: the second-order coefficient ``μ`` is 0 or
    ``λ²`` (a mix, a filter and a skew, lies between). For those two forms the slide
    readings are corrected by ``μ``'s expected value and its SD about it is considered
    (``lag_dl_curvature``, :func:`~exodesign.cor.extended.consider_shifts`): with the lag
    estimated ``λ̂``, ``μ = λ̂²`` (``delay``; nothing left to consider) or ``λ̂² / 2 ± λ̂² / 2``
    (``either``), the correction re-estimated from the refit's ``λ̂``
    (:data:`_LAG_FORM_ROUNDS`); with the lag not estimated but stated (``lag_sd`` ``s``,
    ``λ ~ N(0, s²)``, so ``E λ² = s²``, ``E λ⁴ = 3 s⁴``), ``s² ± √2 s²`` (``delay``) or
    ``s² / 2 ± √1.25 s²`` (``either``). Neither lag seen nor stated: no correction.
    """
    if lag_form not in LAG_FORMS:
        raise FitError(f"lag_form must be one of {', '.join(LAG_FORMS)}, got {lag_form!r}")
    fit = _fit_ml(device, side, readings, time=time, lag_sd=lag_sd, **kwargs)
    if lag_form == "first-order" or time is None:
        return _with_lag_form(fit, lag_form if time is not None else None, 0.0)
    r = np.asarray(readings, dtype=float)
    t = np.asarray(time, dtype=float)
    half_acceleration = None
    applied = 0.0
    for round_ in range(_LAG_FORM_ROUNDS):
        prior = _curvature_prior(fit, lag_sd, lag_form == "either", first=round_ == 0)
        if prior is None or (round_ and abs(prior[0] - applied) < _LAG_FORM_TOL):
            break  # nothing (more) to correct: no lag seen or stated, or the refit's is final
        mean, sd = prior
        if half_acceleration is None:
            half_acceleration = 0.5 * slide_acceleration(r[:, 2], t)
        corrected = r.copy()
        corrected[:, 2] += mean * half_acceleration
        fit = _fit_ml(device, side, corrected, time=t, lag_sd=lag_sd, curvature_sd=sd,
                      **kwargs)
        applied = mean
    return _with_lag_form(fit, lag_form, applied)


def _curvature_prior(fit: CorFit, lag_sd: float, either: bool, first: bool
                     ) -> tuple[float, float] | None:
    """(mean, SD), s², of the slide lag's second-order coefficient for :func:`fit_ml`.

    From the lag ``fit`` estimated, else (on the ``first`` round only) from the stated
    ``lag_sd``; ``None`` when there is neither (or the corrected readings no longer show the
    lag: the fit on them is kept).
    """
    if "lag_dl" in fit.calibration:
        l2 = fit.calibration["lag_dl"] ** 2
        return (0.5 * l2, 0.5 * l2) if either else (l2, 0.0)
    if lag_sd > 0 and first:
        s2 = lag_sd**2
        return (0.5 * s2, math.sqrt(1.25) * s2) if either else (s2, math.sqrt(2.0) * s2)
    return None


def _with_lag_form(fit: CorFit, form: str | None, curvature: float) -> CorFit:
    """``fit`` with its quality saying the lag form and the correction applied, s²."""
    if fit.quality is None:
        return fit
    return dataclasses.replace(fit, quality=dataclasses.replace(
        fit.quality, lag_form=form, lag_curvature=curvature))


def _with_considered_sds(fit: CorFit, sol: Solution, extra_var: FloatArray) -> CorFit:
    """``fit`` with its radius and calibration SDs widened as its centre's covariance is.

    ``extra_var``: the considered terms' share of each of the layout's parameters' variance,
    SI² (:func:`~exodesign.cor.extended.consider_variance`).
    """
    lay = sol.layout
    first = lay.k + (lay.fixed_radius is None)
    cal_sd = {name: math.sqrt(sd**2 + float(extra_var[first + j]))
              for j, (name, sd) in enumerate(fit.calibration_sd.items())}
    radius_sd = fit.radius_sd
    if lay.fixed_radius is None and math.isfinite(radius_sd):
        radius_sd = math.sqrt(radius_sd**2 + float(extra_var[lay.k]))
    return dataclasses.replace(fit, calibration_sd=cal_sd, radius_sd=radius_sd)


def _unseen_lag(fit: CorFit, sol: Solution, model: ReadingModel) -> CorFit:
    """``fit`` with the COR's shift for a small slide lag its motion cannot show, in ``quality``.

    On a motion that circles one way a slide lag is, to first order, a rotation of the COR
    (:mod:`exodesign.cor.selfcal`): the fit finds no lag to keep, and a lag there would still
    be there, unseen. The first-order shift of the centre for
    :data:`~exodesign.cor.quality.UNSEEN_LAG_PROBE` of lag
    (:func:`~exodesign.cor.extended.consider_shifts`) is kept as ``quality.unseen_lag_vector``;
    on a motion that turns back, the out and back legs cancel it.
    The fit gives no warning for it: where it exceeds the COR's largest SD the verdict's reason
    states the condition ("if the slide does not lag the arm"), and ``adjust`` warns when such
    a lag would cost the plan a move's worth (:mod:`exodesign.adjust.unseen_lag`), the one
    place it is actionable.
    """
    lag = candidates(("lag_dl",))
    g = consider_shifts(sol, model.with_params(model.params + lag), lag,
                        np.array([UNSEEN_LAG_PROBE]))["lag_dl"]
    if not np.any(g) or fit.quality is None or not np.all(np.isfinite(np.diag(fit.covariance))):
        return fit
    vector = (float(g[0]), float(g[1]), float(g[2]))
    return dataclasses.replace(fit, quality=dataclasses.replace(fit.quality,
                                                                unseen_lag_vector=vector))


def _refine_regressors(model: ReadingModel, sol: Solution, obs: Observability, loss: Loss,
                       noise: float, max_sd: float, fixed_radius: float | None
                       ) -> tuple[Solution, Observability, ReadingModel]:
    """Re-derive the regressors that depend on the fit from the current one, refit, until stable.

    - The slide backlash regressor follows the slide path the sphere predicts; a first sphere
      biased by the backlash itself gives a slightly wrong path.
    - The migration regressor measures the arm elevation from the migrating centre
      ``c0 + m (e_i − ē)``; the first one is measured from the plain sphere's centre, which
      the migration itself biases.

    Each round updates both, then warm-starts a few Gauss–Newton steps from the last solution
    in its gauge (the observable directions do not change with the regressors); observability
    is judged once, at the end.
    """
    names = [p.name for p in model.params]
    mig = [j for j, p in enumerate(model.params) if p.kind == "migration"]
    axes = [model.params[j].axis for j in mig]
    for _ in range(_PATH_ROUNDS + 2 * bool(mig)):
        sphere = sphere_of(sol)
        kappa = sol.layout.kappa(sol.x)
        true_dl, width, path = None, None, None
        if "backlash_dl" in names:
            true_dl = model.predicted_slide_calibrated(sphere.centre, sphere.radius, kappa)
            width = float(kappa[names.index("backlash_dl")])
        if mig:
            path = np.tile(sphere.centre, (model.n_points, 1))
            for j, axis in zip(mig, axes, strict=True):
                path[:, axis] += kappa[j] * model._regressor(model.params[j].form)
        model = model.with_params(model.params, true_dl, width, path)
        sol = solve(model, sol.layout, sol.x, loss=loss, noise=noise, max_iter=_PATH_ITER)
        if float(np.linalg.norm(sol.layout.centre(sol.x) - sphere.centre)) < _PATH_TOL:
            break
    new_obs = judge(model, sol.layout.centre(sol.x), sol.layout.radius(sol.x),
                    sol.layout.kappa(sol.x), max_sd, fixed_radius is not None)
    if new_obs.basis.shape[1] != obs.basis.shape[1]:
        sol, new_obs = fit_model(model, sphere_of(sol), sol.layout.kappa(sol.x), loss=loss,
                                 noise=noise, max_sd=max_sd, fixed_radius=fixed_radius)
    return sol, new_obs, model
