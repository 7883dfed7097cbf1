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

import numpy as np

from exodesign.cor.algebraic import SphereEstimate
from exodesign.cor.covariance import (
    block_jackknife,
    correlation_time,
    parameter_sd,
)
from exodesign.cor.discrepancy import (
    consider_shifts,
    extended_evaluation,
    hausman_shift,
    probe_terms,
)
from exodesign.cor.engine import (
    MAX_SD,
    assemble,
    fit_model,
    information,
    initial_estimate,
    judge,
    known_radius,
    noise_variance,
)
from exodesign.cor.losses import LINEAR, Loss, robust_noise
from exodesign.cor.migration import (
    form_regressor,
    migration_considered,
    migration_point_derivative,
    migration_regressor,
    migration_unsupported,
)
from exodesign.cor.observability import Observability
from exodesign.cor.problem import FixedPoints, Layout, evaluate
from exodesign.cor.quality import ACTIONABLE_SHIFT
from exodesign.cor.result import CorFit
from exodesign.cor.selfcal import CATALOGUE, Z_MIN, CalParam, candidates, decide, design
from exodesign.cor.solver import Solution, solve
from exodesign.device import Device, Side
from exodesign.exceptions import FitError
from exodesign.typing import FloatArray

DEFAULT_SIGMA_DEG = 0.2
"""Assumed SD of the angle sensors, degrees (the ``noise`` error model)."""
DEFAULT_SIGMA_MM = 0.2
"""Assumed SD of the slide sensor, mm (the ``noise`` error model)."""
_PATH_ROUNDS = 4
_PATH_ITER = 4
_PATH_TOL = 1e-5


def sensor_sigma(sigma_deg: float = DEFAULT_SIGMA_DEG, sigma_mm: float = DEFAULT_SIGMA_MM,
                 sigma_theta_deg: float | None = None) -> FloatArray:
    """Reading noise SDs ``(σ_φ, σ_θ, σ_d)`` in rad, rad, m."""
    th = sigma_deg if sigma_theta_deg is None else sigma_theta_deg
    return np.array([math.radians(sigma_deg), math.radians(th), sigma_mm * 1e-3])


class ReadingModel:
    """Contact points of a trial's readings through the device chain, with calibration.

    Args:
        device: the device.
        side: the arm.
        readings: (n, 3) ``phi, theta, d_l`` in rad, rad, m.
        l_init: initial interface length, m (``None`` = the device's).
        sigma: reading noise SDs (3,), rad, rad, m.
        params: calibration parameters ``κ`` (:mod:`exodesign.cor.selfcal`).
        true_dl: the slide path (n,) m a sphere fit predicts, for the slide backlash regressor
            (default: the detected directions of motion).
        slide_width: the backlash width, m, to build that regressor with (default: estimated
            from the path).
        migration_centre: the centre (3,) m the arm elevation of the migration regressor is
            measured from (:mod:`exodesign.cor.migration`; default: the KCF origin).
        time: sample times (n,) s, for the slide lag regressor (``None``: no lag column).
    """

    def __init__(self, device: Device, side: Side, readings: FloatArray, l_init: float | None,
                 sigma: FloatArray, params: tuple[CalParam, ...] = (),
                 true_dl: FloatArray | None = None, slide_width: float | None = None,
                 migration_centre: FloatArray | None = None, time: FloatArray | None = None,
                 _base: tuple[FloatArray, FloatArray, FloatArray, FloatArray] | None = None,
                 _cache: dict[str, FloatArray] | None = None,
                 _migration: FloatArray | None = None) -> None:
        self.device = device
        self.side = side
        self.readings = np.asarray(readings, dtype=float)
        self.l_init = l_init
        self.sigma = np.asarray(sigma, dtype=float)
        self.params = params
        self.time = None if time is None else np.asarray(time, dtype=float)
        r = self.readings
        if _base is None:
            p0, J0 = device.contact_jacobian(side, r[:, 0], r[:, 1], r[:, 2], l_init)
            _base = (p0, J0, np.ascontiguousarray(p0.T),
                     np.ascontiguousarray(J0.transpose(1, 2, 0)))
        self._base = _base
        self.p0, self.J0, self._p0t, self._Jt = _base
        self.true_dl = true_dl
        self._cache: dict[str, FloatArray] = _cache if _cache is not None else {}
        self.migration_centre = migration_centre
        self._migration = _migration
        cols = []
        for p in params:
            if p.kind == "migration":
                cols.append(np.zeros((r.shape[0], 3)))
                continue
            if p.name not in self._cache:
                self._cache[p.name] = design((p,), r, self.sigma, true_dl,
                                             slide_width, self.time)[:, :, 0]
            cols.append(self._cache[p.name])
        self.D = np.stack(cols, axis=2) if cols else np.zeros((r.shape[0], 3, 0))
        # Each parameter moves one reading channel: dp/dκ_j = J[:, :, ch] D[:, ch, j]. Stored
        # as (m, 3, n) rows (fast arithmetic); dP0 is the (n, 3, m) view of it.
        self._dPt = np.empty((len(params), 3, r.shape[0]))
        for j, p in enumerate(params):
            if p.kind == "migration":
                self._dPt[j] = migration_point_derivative(self._regressor(p.form), p.axis)
            else:
                self._dPt[j] = self._Jt[:, p.channel] * self.D[:, p.channel, j]
        self.dP0 = self._dPt.transpose(2, 1, 0)
        # The slide is a prismatic joint: points are affine in d_l, so parameters that act on
        # the slide only move the points exactly linearly (no chain evaluation needed); the
        # migration moves them exactly linearly too.
        self.linear = all(p.channel == 2 or p.kind == "migration" for p in params)
        self._mig = [j for j, p in enumerate(params) if p.kind == "migration"]
        self._sig2 = self.sigma**2

    def with_params(self, params: tuple[CalParam, ...], true_dl: FloatArray | None = None,
                    slide_width: float | None = None,
                    migration_centre: FloatArray | None = None) -> ReadingModel:
        """The same trial with another set of calibration parameters (chain not re-evaluated).

        A new slide path ``true_dl`` (with the backlash width ``slide_width`` to use for its
        regressor, m) rebuilds the design; otherwise the columns are reused. A new
        ``migration_centre`` (m) re-derives the migration regressor; otherwise it is reused.
        """
        same = true_dl is None
        new_mig = migration_centre is not None
        return ReadingModel(self.device, self.side, self.readings, self.l_init, self.sigma,
                            params, self.true_dl if same else true_dl, slide_width,
                            migration_centre if new_mig else self.migration_centre,
                            self.time, _base=self._base, _cache=self._cache if same else None,
                            _migration=None if new_mig else self._migration)

    def _regressor(self, form: str) -> FloatArray:
        """The regressor (n,) a migration term of that form multiplies."""
        if form == "linear":
            return self.migration_g
        return form_regressor(self.p0, self.migration_centre, form)

    @property
    def migration_g(self) -> FloatArray:
        """The migration regressor ``e_i − ē`` (n,) rad (computed on first use)."""
        if self._migration is None:
            self._migration = migration_regressor(self.p0, self.migration_centre)
        return self._migration

    def predicted_slide_calibrated(self, centre: FloatArray, radius: float,
                                   kappa: FloatArray) -> FloatArray:
        """:meth:`predicted_slide` from the calibrated readings and points."""
        p, _ = self.points(kappa)
        diff = p - centre
        dist = np.linalg.norm(diff, axis=1)
        normals = diff / np.where(dist > 0, dist, 1.0)[:, None]
        rate = np.einsum("ni,ni->n", normals, self.J0[:, :, 2])
        rate = np.where(np.abs(rate) > 1e-6, rate, 1e-6)
        return self.corrected(kappa)[:, 2] - (dist - radius) / rate

    def predicted_slide(self, centre: FloatArray, radius: float) -> FloatArray:
        """The slide readings (n,) m that would put each point on the sphere.

        One Newton step along the slide from the measured ones: the slide's true path, as the
        angles say.
        """
        diff = self.p0 - centre
        dist = np.linalg.norm(diff, axis=1)
        normals = diff / np.where(dist > 0, dist, 1.0)[:, None]
        rate = np.einsum("ni,ni->n", normals, self.J0[:, :, 2])
        rate = np.where(np.abs(rate) > 1e-6, rate, 1e-6)
        return self.readings[:, 2] - (dist - radius) / rate

    @property
    def n_points(self) -> int:
        """Number of samples."""
        return int(self.readings.shape[0])

    @property
    def n_cal(self) -> int:
        """Number of calibration parameters."""
        return len(self.params)

    def corrected(self, kappa: FloatArray) -> FloatArray:
        """Readings after calibration (n, 3)."""
        return self.readings + self.D @ np.asarray(kappa, dtype=float)

    def points(self, kappa: FloatArray, exact: bool = False) -> tuple[FloatArray, FloatArray]:
        """Points (n, 3) at the corrected readings and ``∂p/∂κ`` (n, 3, m).

        Slide-only parameters are applied exactly as ``p0 + (∂p/∂κ) κ``; angle parameters go
        through the device chain.
        """
        if self.n_cal == 0 or not np.any(kappa):
            return self.p0, self.dP0
        if self.linear:
            pt = self._p0t.copy()
            for j, k in enumerate(np.asarray(kappa, dtype=float).tolist()):
                pt += k * self._dPt[j]
            return pt.T, self.dP0
        k = np.asarray(kappa, dtype=float)
        r = self.corrected(k)
        shift = sum((k[j] * self._dPt[j] for j in self._mig), np.zeros((3, r.shape[0]))).T
        if exact:
            p, J = self.device.contact_jacobian(self.side, r[:, 0], r[:, 1], r[:, 2], self.l_init)
            dP = self.dP0.copy()
            for j, par in enumerate(self.params):
                if par.kind != "migration":
                    dP[:, :, j] = J[:, :, par.channel] * self.D[:, par.channel, j][:, None]
            return p + shift, dP
        return self.device.contact_points(self.side, r[:, 0], r[:, 1], r[:, 2],
                                          self.l_init) + shift, self.dP0

    def variances(self, normals: FloatArray) -> FloatArray:
        """``σ_i² = Σ_k σ_k² (n_i · ∂p_i/∂r_k)²`` (n,), m²."""
        nt = np.ascontiguousarray(normals.T)
        Jt = self._Jt
        out = np.zeros(nt.shape[1])
        for k in range(3):
            a = nt[0] * Jt[0, k] + nt[1] * Jt[1, k] + nt[2] * Jt[2, k]
            out += self._sig2[k] * (a * a)
        return out


LATE_KINDS = ("lag",)
"""Calibration kinds tried after the others are settled (:func:`_forward_step`)."""


def fit_ml(device: Device, side: Side, readings: FloatArray, *, l_init: float | None = None,
           sigma: FloatArray | None = None, calibrate: str | tuple[str, ...] | None = "auto",
           loss: Loss = LINEAR, max_sd: float = MAX_SD, z_min: float = Z_MIN,
           method: str = "ml", start: SphereEstimate | None = None,
           fixed_radius: float | None = None, fixed_calibration: dict[str, float] | None = None,
           zero_sd: float = 0.0, time: FloatArray | None = None, lag_sd: float = 0.0,
           human: bool = False) -> CorFit:
    """Maximum-likelihood COR from readings, with self-calibration where the data allow it.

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
            enters the covariance (:func:`~exodesign.cor.discrepancy.consider_shifts`).
        time: sample times (n,) s, increasing (the slide lag needs them; ``None``: not tried).
        lag_sd: SD (s) of the slide's lag behind the arm where the fit does not estimate it
            (a one-way motion cannot tell a lag from the COR): its first-order effect enters
            the covariance, as ``zero_sd`` does (needs ``time``).
        human: whether a human shoulder turned the interface (its COR migrates): the
            migration's undetermined rate or form then enters the covariance
            (:func:`~exodesign.cor.migration.migration_considered`); ``False`` (the default of
            this low-level function; :func:`~exodesign.cor.fit_trial` takes the trial's
            statement, human when it states none) for a rigid mock-up.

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
        sol, obs = fit_model(base, _sphere(sol), loss=loss, noise=noise, max_sd=max_sd,
                             fixed_radius=fixed_radius)
    dropped: dict[str, str] = {}
    sol_base, obs_base, begin_base = sol, obs, _sphere(sol)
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
            elif p.kind == "lag" and t is None:
                dropped[p.name] = "no sample times"
            elif np.any(base.with_params((p,)).dP0):
                live.append(p)
            else:
                dropped[p.name] = "no motion of that sensor in this trial"
        params = tuple(live)
    late = tuple(p for p in params if p.kind in LATE_KINDS)
    params = tuple(p for p in params if p.kind not in LATE_KINDS)
    if params:
        params = _observable_params(base, params, sol, fixed_radius, dropped)
    if params:
        params = _screen(base, params, sol, fixed_radius, z_min, dropped)
    if params:
        full = base.with_params(params)
        sol, obs = fit_model(full, _sphere(sol), np.zeros(len(params)), loss=loss, noise=noise,
                             max_sd=max_sd, fixed_radius=fixed_radius)
        keep, kappa = _significant(sol, params, fixed_radius, z_min, dropped)
        runaway = any(v.startswith("implausibly") for v in dropped.values())
        if not keep:
            sol, obs = sol_base, obs_base
        else:
            model = full if len(keep) == len(params) else full.with_params(
                tuple(params[j] for j in keep))
            if len(keep) < len(params):
                sol, obs = fit_model(model, begin_base if runaway else _sphere(sol),
                                     kappa * (not runaway), loss=loss, noise=noise,
                                     max_sd=max_sd, fixed_radius=fixed_radius)
            if any(p.name == "backlash_dl" or p.kind == "migration" for p in model.params):
                sol, obs, model = _refine_regressors(model, sol, obs, loss, noise, max_sd,
                                                     fixed_radius)
    if late:
        # Screened alone first (with the COR and the radius, at the plain fit): on a one-way
        # spiral the slide lag is too uncertain, and the extra fit is skipped.
        late = _observable_params(base, late, sol_base, fixed_radius, dropped)
    if late:
        late = _screen(model, late, sol, fixed_radius, z_min, dropped)
    if late:
        sol, obs, model = _forward_step(model, sol, obs, late, loss=loss, noise=noise,
                                        max_sd=max_sd, fixed_radius=fixed_radius, z_min=z_min,
                                        dropped=dropped)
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
    migration_terms = migration_considered(kept_rate, dropped, obs.full) \
        if human and not fixed_calibration and calibrate != "none" else []
    consider += [(CATALOGUE[name], sd) for name, sd in migration_terms]
    if lag_sd > 0:
        if t is None:
            raise FitError("a slide lag tolerance needs the trial's sample times")
        consider += [(p, lag_sd) for p in candidates(("lag_dl",)) if p not in model.params]
    systematic: dict[str, FloatArray] = {}
    if consider and sol.layout.k:
        terms = tuple(p for p, _ in consider)
        systematic = consider_shifts(sol, model.with_params(model.params + terms), terms,
                                     np.array([sd for _, sd in consider]))
    fit = assemble(sol, obs, method=method, is_trial=True, warnings=notes,
                   systematic=systematic,
                   cal_names=tuple(p.name for p in model.params), cal_dropped=dropped,
                   discrepancy=disc)
    if t is not None and lag_sd == 0 and "lag_dl" in dropped and sol.layout.k:
        fit = _unseen_lag_warning(fit, sol, model)
    if fit.quality is None or not systematic:
        return fit
    # The tolerances that did enter (not the zeros or the lag the fit estimated itself).
    names = set(systematic)
    migration = math.sqrt(sum(float(g @ g) for name, g in fit.systematic.items()
                              if name.startswith("migration")))
    return dataclasses.replace(fit, quality=dataclasses.replace(
        fit.quality, zero_sd=zero_sd if names & {"phi_offset", "theta_offset"} else 0.0,
        lag_sd=lag_sd if "lag_dl" in names else 0.0, migration_sd=migration,
        migration_fitted=bool(np.any(kept_rate))))


LAG_PROBE = 0.01
"""Slide lag, s, whose unseen effect on the COR :func:`_unseen_lag_warning` reports."""


def _unseen_lag_warning(fit: CorFit, sol: Solution, model: ReadingModel) -> CorFit:
    """``fit`` with a warning when a small slide lag would move its COR by more than its SD.

    The shift is always kept in ``quality.unseen_lag_shift``; the warning is given only when
    it exceeds both the reported SD along it and
    :data:`~exodesign.cor.quality.ACTIONABLE_SHIFT` (a shift that could change a
    recommendation): on the default spiral a 10 ms lag moves the COR by about 0.2 mm, which
    no notch would show, and a warning every clean fit carries is never read.

    On a motion that circles one way a slide lag is, to first order, a rotation of the COR
    (:mod:`exodesign.cor.selfcal`): the fit finds no lag to keep, and a lag there would still
    be there, unseen. The first-order shift of the centre for :data:`LAG_PROBE` of lag
    (:func:`~exodesign.cor.discrepancy.consider_shifts`) is compared with the reported SD
    along it; on a motion that turns back, the out and back legs cancel it.
    """
    lag = candidates(("lag_dl",))
    g = consider_shifts(sol, model.with_params(model.params + lag), lag,
                        np.array([LAG_PROBE]))["lag_dl"]
    size = float(np.linalg.norm(g))
    ok = np.isfinite(np.diag(fit.covariance))
    if size == 0 or not np.all(ok):
        return fit
    sd = math.sqrt(max(float(g @ fit.covariance @ g) / size**2, 0.0))
    if fit.quality is not None:
        fit = dataclasses.replace(fit, quality=dataclasses.replace(fit.quality,
                                                                   unseen_lag_shift=size))
    if size <= sd or size < ACTIONABLE_SHIFT:
        return fit  # in quality only: it could not change a recommendation
    note = (f"a slide lag is hard to tell from the COR on this motion: {LAG_PROBE * 1e3:g} ms "
            f"of lag would move the COR by {size * 1e3:.2f} mm unseen ({size / sd:.1f}x its SD "
            f"that way); if the cuff or the channel may lag, turn back at the end of the motion "
            f"(spiral-return) or state --lag-sd-ms")
    return dataclasses.replace(fit, warnings=(*fit.warnings, note))


SCREEN_MARGIN = 0.5
"""Share of its significance threshold below which :func:`_screen` drops a term unfitted."""


def _screen(model: ReadingModel, params: tuple[CalParam, ...], sol: Solution,
            fixed_radius: float | None, z_min: float, dropped: dict[str, str]
            ) -> tuple[CalParam, ...]:
    """Drop, before any fit with them, the terms that are clearly not significant.

    One Gauss–Newton step of ``model`` with ``params`` appended, from the solution ``sol``
    (of ``model`` alone), estimates them to first order; a term whose estimate is below
    :data:`SCREEN_MARGIN` of its threshold against its white-noise SD goes. The full test
    (:func:`_significant`) judges against the larger of the white-noise and jackknife SDs, so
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


def _forward_step(model: ReadingModel, sol: Solution, obs: Observability,
                  late: tuple[CalParam, ...], *, loss: Loss, noise: float, max_sd: float,
                  fixed_radius: float | None, z_min: float, dropped: dict[str, str]
                  ) -> tuple[Solution, Observability, ReadingModel]:
    """Try each of the ``late`` terms on top of the selected model, one at a time.

    A term is kept when it passes :func:`_significant` in the model with it; terms kept before
    that then fail (they stood in for it) are dropped. Tried jointly with the others from the
    start instead, a term that is nearly confounded with them on the motion (the slide lag
    with the slide backlash; on a one-way spiral, with a rotation of the COR) inflates their
    SDs and pushes out terms the data do determine.
    """
    for p in late:
        params = (*model.params, p)
        extended = model.with_params(params)
        kappa0 = np.concatenate([sol.layout.kappa(sol.x), [0.0]])
        sol_ext, obs_ext = fit_model(extended, _sphere(sol), kappa0, loss=loss, noise=noise,
                                     max_sd=max_sd, fixed_radius=fixed_radius)
        why: dict[str, str] = {}
        keep, kappa = _significant(sol_ext, params, fixed_radius, z_min, why)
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
            sol, obs = fit_model(model, _sphere(sol_ext), kappa, loss=loss, noise=noise,
                                 max_sd=max_sd, fixed_radius=fixed_radius)
    return sol, obs, model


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
        sphere = _sphere(sol)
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
        sol, new_obs = fit_model(model, _sphere(sol), sol.layout.kappa(sol.x), loss=loss,
                                 noise=noise, max_sd=max_sd, fixed_radius=fixed_radius)
    return sol, new_obs, model


def _info(sol: Solution, fixed_radius: float | None) -> FloatArray:
    F = information(sol.evaluation, sol.weights)
    return F if fixed_radius is None else known_radius(F)


def _observable_params(base: ReadingModel, params: tuple[CalParam, ...], sol: Solution,
                       fixed_radius: float | None, dropped: dict[str, str]
                       ) -> tuple[CalParam, ...]:
    """Drop the candidates the motion cannot tell apart, judged at the plain fit (κ = 0).

    First each candidate on its own (with the COR and radius only): one that is confounded or
    too uncertain even alone is dropped before any joint test, so that it cannot push out a
    parameter that is observable (a slide ``l_init`` error that the motion does not determine,
    jointly with the slide backlash, used to make the COR migration look confounded and switch
    it off). Then the rest jointly, one at a time (:func:`decide`).
    """
    s2 = _judged_variance(sol)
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


def _significant(sol: Solution, params: tuple[CalParam, ...], fixed_radius: float | None,
                 z_min: float, dropped: dict[str, str]) -> tuple[list[int], FloatArray]:
    """Backward elimination of insignificant parameters on the linearised full fit.

    Returns the indices kept and their estimates conditioned on the dropped ones being zero.
    """
    F = _info(sol, fixed_radius)
    s2 = _significance_variance(sol, params, z_min)
    kappa = sol.layout.kappa(sol.x).copy()
    keep = list(range(len(params)))
    while keep:
        idx = [0, 1, 2, 3] + [4 + j for j in keep]
        Fk = F[np.ix_(idx, idx)]
        verdict = decide(Fk, kappa[keep], tuple(params[j] for j in keep), s2[keep], z_min)
        if verdict is None:
            break
        i, why = verdict
        dropped[params[keep[i]].name] = why.reason
        cov = np.linalg.pinv(Fk, rcond=1e-13, hermitian=True)
        col = 4 + i
        if cov[col, col] > 0:
            shift = cov[4:, col] / cov[col, col] * kappa[keep[i]]
            kappa[keep] -= shift
        del keep[i]
    return keep, kappa[keep]


def _significance_variance(sol: Solution, params: tuple[CalParam, ...], z_min: float
                           ) -> FloatArray:
    """Variance factors ``s²_j`` (m,) the significance test of each calibration term uses.

    A term is kept only if it stands out by ``z_min`` SDs against the SD the fit reports for
    it (the block jackknife with its Student factor,
    :func:`~exodesign.cor.covariance.parameter_sd`, valid for time-correlated residuals) and by
    ``z_min · z_factor`` against its white-noise SD. With ``SD_j = sqrt(s²_j / info_j)`` both
    are ``|κ_j| ≥ z_min · z_factor_j · SD_j``. Under correlated sensor noise a white-noise
    test keeps spurious backlash and migration terms that follow slow sensor drift; the
    reported SD does not.
    """
    base = max(noise_variance(sol.evaluation, sol.layout.size, sol.weights), 1.0)
    m = len(params)
    honest = block_jackknife(sol.evaluation.jac(sol.layout), sol.evaluation.e, sol.weights,
                             sol.layout.k)
    first = honest.parameters.shape[0] - m
    reported = np.array([parameter_sd(honest, first + j) ** 2 for j in range(m)])
    white = np.diag(honest.fisher)[-m:]
    inflation = np.divide(reported, white, out=np.ones(m), where=white > 0)
    factor2 = np.array([p.z_factor for p in params]) ** 2
    return base * np.maximum(inflation, factor2) / factor2


def _judged_variance(sol: Solution) -> float:
    """Variance factor the observability screen judges with: ``max(s², 1) · √τ``.

    ``τ`` is the residuals' integrated autocorrelation time (:mod:`exodesign.cor.covariance`):
    time-correlated residuals carry fewer independent samples, so a term must be determined
    more tightly to count as observable. Its significance is judged against its block-jackknife
    SD (:func:`_significance_variance`).
    """
    s2 = max(noise_variance(sol.evaluation, sol.layout.size, sol.weights), 1.0)
    tau, _ = correlation_time(sol.weights * sol.evaluation.e)
    return s2 * math.sqrt(tau)


def _sphere(sol: Solution) -> SphereEstimate:
    return SphereEstimate(sol.layout.centre(sol.x), sol.layout.radius(sol.x))
