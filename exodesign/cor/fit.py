"""Entry points: :func:`fit_trial` (readings → COR in the KCF) and :func:`fit_points`.

Methods (:data:`METHODS`): ``kasa`` (the seed paper's algebraic fit, the baseline), ``hyper``
(bias-corrected algebraic), ``geometric`` (geometric least squares), ``ml`` (maximum likelihood
in sensor space with self-calibration; the default for trials) and ``robust`` (``ml`` with a
soft-L1 loss; on points, geometric with a soft-L1 loss). For points the default is
``geometric`` (``ml`` with point covariances ``cov=`` is its gradient-weighted form).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

from exodesign.cor.algebraic import SphereEstimate
from exodesign.cor.engine import MAX_SD
from exodesign.cor.geometric import POINT_SIGMA, fit_algebraic, fit_geometric
from exodesign.cor.result import CorFit
from exodesign.cor.robust import DEFAULT_SCALE, LINEAR, Loss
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

FloatArray = npt.NDArray[np.float64]

METHODS: dict[str, str] = {
    "kasa": "algebraic (Kasa) sphere fit of the contact points: the seed paper's baseline",
    "hyper": "bias-corrected algebraic (Hyper) sphere fit of the contact points",
    "geometric": "geometric least squares on the contact points",
    "ml": "maximum likelihood in sensor space, with self-calibration where observable",
    "robust": "maximum likelihood with a robust (soft-L1) loss, for outliers",
}
DEFAULT_TRIAL_METHOD = "ml"
DEFAULT_POINTS_METHOD = "geometric"

_TRIAL_OPTIONS = ("sigma_deg", "sigma_mm", "sigma_theta_deg", "calibrate", "loss",
                  "loss_scale", "max_sd", "z_min", "fixed_radius", "fixed_calibration",
                  "start_centre")
_POINT_OPTIONS = ("cov", "sigma", "loss", "loss_scale", "max_sd", "fixed_radius")


def _method(method: str | None, default: str) -> str:
    name = default if method is None else str(method)
    if name not in METHODS:
        raise FitError(f"unknown method {name!r}; methods are {', '.join(METHODS)}")
    return name


def _check_options(options: dict[str, Any], valid: tuple[str, ...], where: str) -> None:
    unknown = sorted(set(options) - set(valid))
    if unknown:
        raise FitError(f"{where}: unknown option(s) {', '.join(unknown)}; valid: "
                       f"{', '.join(valid)}")


def _loss(options: dict[str, Any], robust: bool) -> Loss:
    name = options.get("loss", "soft_l1" if robust else "linear")
    return LINEAR if name == "linear" else Loss(name, float(options.get("loss_scale",
                                                                          DEFAULT_SCALE)))


def _start(centre: Any, radius: Any) -> SphereEstimate | None:
    if centre is None:
        return None
    c = np.asarray(centre, dtype=float).reshape(3)
    return SphereEstimate(c, float(radius) if radius is not None else 0.18)


def fit_trial(trial: Trial, device: Device | None = None, *, method: str | None = None,
              l_init: float | None = None, **options: Any) -> CorFit:
    """The COR of one trial, in the arm's KCF.

    The default fit also estimates a COR migration with arm elevation where the motion shows
    one (:mod:`exodesign.cor.migration`); the centre is then the trial's time-averaged COR.

    Args:
        trial: the readings.
        device: the device (default: the packaged one).
        method: a key of :data:`METHODS` (default ``ml``).
        l_init: initial interface length, m (default: the trial's, else the device's).
        **options: ``sigma_deg``/``sigma_theta_deg`` (angle sensor SDs, deg), ``sigma_mm``
            (slide SD, mm), ``calibrate`` (``"auto"``, ``"none"`` or parameter names),
            ``loss``/``loss_scale`` (robust loss), ``max_sd`` (observability threshold, m),
            ``z_min`` (calibration significance), ``fixed_radius`` (m),
            ``fixed_calibration`` (name → SI values to apply instead of estimating),
            ``start_centre`` ((3,) m, where the ``ml``/``robust`` solver starts).

    Raises:
        FitError: unknown method or option, or data from which no COR can be fitted.
    """
    name = _method(method, DEFAULT_TRIAL_METHOD)
    _check_options(options, _TRIAL_OPTIONS, "fit_trial")
    for key in ("sigma_deg", "sigma_mm", "sigma_theta_deg"):
        value = options.get(key)
        if value is not None and not (math.isfinite(float(value)) and float(value) > 0):
            raise FitError(f"fit_trial: {key} must be a positive finite number, got {value!r}")
    dev = device if device is not None else Device.default()
    length = l_init if l_init is not None else trial.l_init
    max_sd = float(options.get("max_sd", MAX_SD))
    r = trial.readings
    if r.shape[0] < 4:
        raise FitError(f"need at least 4 samples, got {r.shape[0]}")
    if name in ("ml", "robust"):
        sigma = sensor_sigma(float(options.get("sigma_deg", DEFAULT_SIGMA_DEG)),
                             float(options.get("sigma_mm", DEFAULT_SIGMA_MM)),
                             options.get("sigma_theta_deg"))
        return fit_ml(dev, trial.side, r, l_init=length, sigma=sigma,
                      calibrate=options.get("calibrate", "auto"),
                      loss=_loss(options, name == "robust"), max_sd=max_sd,
                      z_min=float(options.get("z_min", Z_MIN)), method=name,
                      fixed_radius=options.get("fixed_radius"),
                      fixed_calibration=options.get("fixed_calibration"),
                      start=_start(options.get("start_centre"), options.get("fixed_radius")))
    # The point fits do not weight the points, but what the motion determines is judged with
    # the trial's sensor noise (propagated through the chain), as for the ML fit.
    sigma = sensor_sigma(float(options.get("sigma_deg", DEFAULT_SIGMA_DEG)),
                         float(options.get("sigma_mm", DEFAULT_SIGMA_MM)),
                         options.get("sigma_theta_deg"))
    noise = ReadingModel(dev, trial.side, r, length, sigma)
    points = noise.p0
    if name in ("kasa", "hyper"):
        return fit_algebraic(points, name, max_sd=max_sd, is_trial=True, judge_model=noise)
    return fit_geometric(points, max_sd=max_sd, method=name, is_trial=True,
                         fixed_radius=options.get("fixed_radius"), judge_model=noise)


def fit_points(points_m: npt.ArrayLike, *, method: str | None = None, **options: Any) -> CorFit:
    """The centre of the sphere (or circle) through measured points, in their frame.

    Args:
        points_m: (n, 3) points, m.
        method: a key of :data:`METHODS` (default ``geometric``; ``ml`` uses ``cov``).
        **options: ``cov`` (point covariances (3, 3) or (n, 3, 3), m²), ``sigma`` (isotropic
            point SD, m, for observability), ``loss``/``loss_scale``, ``max_sd`` (m),
            ``fixed_radius`` (m).

    Raises:
        FitError: unknown method or option, too few or degenerate points.
    """
    name = _method(method, DEFAULT_POINTS_METHOD)
    _check_options(options, _POINT_OPTIONS, "fit_points")
    P = np.asarray(points_m, dtype=float)
    if P.ndim != 2 or P.shape[1] != 3:
        raise FitError(f"points must be an (n, 3) array, got shape {P.shape}")
    if not np.all(np.isfinite(P)):
        raise FitError("points contain NaN or infinite values")
    if P.shape[0] < 4:
        raise FitError(f"need at least 4 points, got {P.shape[0]}")
    max_sd = float(options.get("max_sd", MAX_SD))
    sigma = float(options.get("sigma", POINT_SIGMA))
    if name in ("kasa", "hyper"):
        return fit_algebraic(P, name, sigma=sigma, max_sd=max_sd)
    cov = options.get("cov") if name == "ml" else None
    return fit_geometric(P, cov=None if cov is None else np.asarray(cov, dtype=float),
                         loss=_loss(options, name == "robust"), sigma=sigma, max_sd=max_sd,
                         method=name, fixed_radius=options.get("fixed_radius"))
