"""Entry points: :func:`fit_trial` (readings → COR in the KCF) and :func:`fit_points`.

Methods (:data:`METHODS`): ``kasa`` (the seed paper's algebraic fit, the baseline), ``hyper``
(bias-corrected algebraic), ``geometric`` (geometric least squares), ``ml`` (maximum likelihood
in sensor space with self-calibration; the default for trials) and ``robust`` (``ml`` with a
soft-L1 loss; on points, geometric with a soft-L1 loss). For points the default is
``geometric`` (``ml`` with point covariances ``cov=`` is its gradient-weighted form).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import numpy.typing as npt

from exodesign.cor.algebraic import SphereEstimate
from exodesign.cor.covariance import block_edges
from exodesign.cor.engine import MAX_SD
from exodesign.cor.geometric import POINT_SIGMA, fit_algebraic, fit_geometric
from exodesign.cor.losses import DEFAULT_SCALE, LINEAR, Loss
from exodesign.cor.options import DEFAULT_LAG_FORM, PointFitOptions, TrialFitOptions
from exodesign.cor.result import CorFit
from exodesign.cor.selfcal import Z_MIN
from exodesign.cor.sensor_ml import (
    DEFAULT_SIGMA_DEG,
    DEFAULT_SIGMA_MM,
    ReadingModel,
    fit_ml,
    sensor_sigma,
)
from exodesign.device import Device
from exodesign.exceptions import FitError
from exodesign.trial import Trial

METHODS: dict[str, str] = {
    "kasa": "algebraic (Kasa) sphere fit of the contact points: the seed paper's baseline",
    "hyper": "bias-corrected algebraic (Hyper) sphere fit of the contact points",
    "geometric": "geometric least squares on the contact points",
    "ml": "maximum likelihood in sensor space, with self-calibration where observable",
    "robust": "maximum likelihood with a robust (soft-L1) loss, for outliers",
}
DEFAULT_TRIAL_METHOD = "ml"
DEFAULT_POINTS_METHOD = "geometric"


def _method(method: str | None, default: str) -> str:
    name = default if method is None else str(method)
    if name not in METHODS:
        raise FitError(f"unknown method {name!r}; methods are {', '.join(METHODS)}")
    return name


def _loss(name: str | None, scale: float | None, robust: bool) -> Loss:
    loss = name if name is not None else ("soft_l1" if robust else "linear")
    return LINEAR if loss == "linear" else Loss(loss, DEFAULT_SCALE if scale is None else scale)


def _start(centre: npt.ArrayLike | None, radius: float | None) -> SphereEstimate | None:
    if centre is None:
        return None
    c = np.asarray(centre, dtype=float).reshape(3)
    return SphereEstimate(c, float(radius) if radius is not None else 0.18)


def _or(value: float | None, default: float) -> float:
    return default if value is None else float(value)


def fit_trial(trial: Trial, device: Device | None = None, *, method: str | None = None,
              l_init: float | None = None, options: TrialFitOptions | None = None,
              **changes: Any) -> CorFit:
    """The COR of one trial, in the arm's KCF.

    The default fit also estimates a COR migration with arm elevation where the motion shows
    one (:mod:`exodesign.cor.migration`); the centre is then the trial's time-averaged COR.
    Its covariance is valid for time-correlated residuals (:mod:`exodesign.cor.covariance`).
    A time block whose COR disagrees with the rest of the trial is left out and the rest
    refitted, with a warning (``reject_blocks``; :func:`_without_blocks`).

    Args:
        trial: the readings.
        device: the device (default: the packaged one).
        method: a key of :data:`METHODS` (default ``ml``).
        l_init: initial interface length, m (default: the trial's, else the device's).
        options: :class:`~exodesign.cor.options.TrialFitOptions` (default: all defaults).
        **changes: option fields to change, by name (``calibrate="none"``).

    Raises:
        FitError: unknown method or option, a bad option value, or data from which no COR
            can be fitted.
    """
    name = _method(method, DEFAULT_TRIAL_METHOD)
    opt = (options or TrialFitOptions()).replace(**changes)
    dev = device if device is not None else Device.default()
    length = l_init if l_init is not None else trial.l_init
    max_sd = _or(opt.max_sd, MAX_SD)
    r = trial.readings
    if r.shape[0] < 4:
        raise FitError(f"need at least 4 samples, got {r.shape[0]}")
    sigma = sensor_sigma(_or(opt.sigma_deg, DEFAULT_SIGMA_DEG), _or(opt.sigma_mm, DEFAULT_SIGMA_MM),
                         opt.sigma_theta_deg)
    for what in ("zero_sd_deg", "lag_sd_ms"):
        value = getattr(opt, what)
        if value is not None and value > 0 and name not in ("ml", "robust"):
            raise FitError(f"fit_trial: {what} applies to the sensor-space fits (ml, robust), "
                           f"not to {name}")
    if opt.lag_form != DEFAULT_LAG_FORM and name not in ("ml", "robust"):
        raise FitError(f"fit_trial: lag_form applies to the sensor-space fits (ml, robust), "
                       f"not to {name}")
    zero_sd = _zero_sd(opt, trial)
    if name in ("ml", "robust"):
        fit = fit_ml(dev, trial.side, r, l_init=length, sigma=sigma, calibrate=opt.calibrate,
                     loss=_loss(opt.loss, opt.loss_scale, name == "robust"), max_sd=max_sd,
                     z_min=_or(opt.z_min, Z_MIN), method=name, fixed_radius=opt.fixed_radius,
                     fixed_calibration=None if opt.fixed_calibration is None
                     else dict(opt.fixed_calibration),
                     start=_start(opt.start_centre, opt.fixed_radius), zero_sd=zero_sd,
                     time=trial.time, lag_sd=opt.lag_sd_ms * 1e-3, lag_form=opt.lag_form,
                     human=(opt.shoulder or trial.shoulder or "human") == "human",
                     migration=opt.migration)
        if opt.reject_blocks and fit.quality is not None and fit.quality.outlying_block >= 0:
            return _without_blocks(trial, dev, name, length, opt, fit)
        return fit
    # The point fits do not weight the points, but what the motion determines is judged with
    # the trial's sensor noise (propagated through the chain), as for the ML fit.
    noise = ReadingModel(dev, trial.side, r, length, sigma)
    points = noise.p0
    if name in ("kasa", "hyper"):
        point_fit = fit_algebraic(points, name, max_sd=max_sd, is_trial=True, judge_model=noise)
    else:
        point_fit = fit_geometric(points, max_sd=max_sd, method=name, is_trial=True,
                                  fixed_radius=opt.fixed_radius, judge_model=noise)
    if zero_sd == 0:
        return point_fit
    note = (f"the trial states its sensor zeros to {math.degrees(zero_sd):g}° (zero_sd_deg); "
            f"the {name} fit leaves that out of its covariance (the ml fit takes it in)")
    return dataclasses.replace(point_fit, warnings=(*point_fit.warnings, note))


def _zero_sd(opt: TrialFitOptions, trial: Trial) -> float:
    """The sensor zero tolerance of a fit, rad: the option's, else the trial's, else 0."""
    if opt.zero_sd_deg is not None:
        return math.radians(opt.zero_sd_deg)
    return 0.0 if trial.zero_sd is None else float(trial.zero_sd)


def _more_certain(refit: CorFit, fit: CorFit) -> bool:
    """Whether ``refit`` determines the COR better than ``fit``.

    Smaller ``trace C`` over the same observable directions: a block that spoils the rest
    inflates the jackknife, and leaving it out shrinks the covariance; a block with
    information the rest lacks does the opposite.
    """
    if not np.array_equal(refit.observable, fit.observable):
        return False
    ok = fit.observable
    return bool(np.trace(refit.covariance[np.ix_(ok, ok)]) <
                np.trace(fit.covariance[np.ix_(ok, ok)]))


MAX_REJECTED_SHARE = 0.25
"""Most of a trial's samples that outlying blocks may take out; beyond it the trial is kept."""


def _without_blocks(trial: Trial, device: Device, method: str, l_init: float | None,
                    opt: TrialFitOptions, fit: CorFit) -> CorFit:
    """Fit again without the trial's outlying time blocks, one at a time, saying so.

    A block found outlying (:func:`~exodesign.cor.covariance.outlying_block`) is left out and
    the rest refitted, until no block stands out or :data:`MAX_REJECTED_SHARE` of the samples
    are gone (a slip longer than one block takes several rounds). A refit is taken only when it
    is more certain than the fit with the block (:func:`_more_certain`); when it is not, when
    the rest cannot be fitted, or when too much would go, the fit keeps the samples it has and
    its verdict says a block disagrees.
    """
    single = opt.replace(reject_blocks=False)
    current, result, spans = trial, fit, []
    while result.quality is not None and result.quality.outlying_block >= 0:
        q = result.quality
        edges = block_edges(current.n_samples, q.n_blocks)
        lo, hi = int(edges[q.outlying_block]), int(edges[q.outlying_block + 1])
        if trial.n_samples - current.n_samples + (hi - lo) > MAX_REJECTED_SHARE * trial.n_samples:
            break
        keep = np.ones(current.n_samples, dtype=bool)
        keep[lo:hi] = False
        part = dataclasses.replace(current, time=current.time[keep], phi=current.phi[keep],
                                   theta=current.theta[keep], d_l=current.d_l[keep], truth={})
        try:
            refit = fit_trial(part, device, method=method, l_init=l_init, options=single)
        except FitError:
            break
        if not _more_certain(refit, result):
            break  # the block carried information the rest lacks (a reversal, the rim)
        spans.append((float(current.time[lo]), float(current.time[hi - 1])))
        current, result = part, refit
    if not spans:
        return fit
    assert result.quality is not None
    moved = float(np.linalg.norm(np.nan_to_num(result.centre - fit.centre))) * 1e3
    shown = ", ".join(f"{a:.2f}–{b:.2f} s" for a, b in sorted(spans))
    note = (f"{len(spans)} time block(s) disagreed with the rest of the trial and were left out "
            f"({shown}); with them the COR was {moved:.2f} mm away")
    return dataclasses.replace(
        result, warnings=(*result.warnings, note),
        quality=dataclasses.replace(result.quality, rejected_spans=tuple(sorted(spans))))


def fit_points(points_m: npt.ArrayLike, *, method: str | None = None,
               options: PointFitOptions | None = None, **changes: Any) -> CorFit:
    """The centre of the sphere (or circle) through measured points, in their frame.

    The points' order is taken as their time order (rows of a points file): the covariance
    allows for correlated errors between neighbours (:mod:`exodesign.cor.covariance`).

    Args:
        points_m: (n, 3) points, m.
        method: a key of :data:`METHODS` (default ``geometric``; ``ml`` uses ``cov``).
        options: :class:`~exodesign.cor.options.PointFitOptions` (default: all defaults).
        **changes: option fields to change, by name (``cov=...``, ``sigma=...``).

    Raises:
        FitError: unknown method or option, too few or degenerate points.
    """
    name = _method(method, DEFAULT_POINTS_METHOD)
    opt = (options or PointFitOptions()).replace(**changes)
    P = np.asarray(points_m, dtype=float)
    if P.ndim != 2 or P.shape[1] != 3:
        raise FitError(f"points must be an (n, 3) array, got shape {P.shape}")
    if not np.all(np.isfinite(P)):
        raise FitError("points contain NaN or infinite values")
    if P.shape[0] < 4:
        raise FitError(f"need at least 4 points, got {P.shape[0]}")
    max_sd = _or(opt.max_sd, MAX_SD)
    sigma = _or(opt.sigma, POINT_SIGMA)
    if name in ("kasa", "hyper"):
        return fit_algebraic(P, name, sigma=sigma, max_sd=max_sd)
    cov = opt.cov if name == "ml" else None
    return fit_geometric(P, cov=None if cov is None else np.asarray(cov, dtype=float),
                         loss=_loss(opt.loss, opt.loss_scale, name == "robust"), sigma=sigma,
                         max_sd=max_sd, method=name, fixed_radius=opt.fixed_radius)
