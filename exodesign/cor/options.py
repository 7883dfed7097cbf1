"""Typed options of the COR fits: :class:`TrialFitOptions` and :class:`PointFitOptions`.

Each checks itself at construction and names what was expected; ``fit_trial(..., **kw)`` and
``fit_points(..., **kw)`` accept the same names as keywords (``options.replace(**kw)``), so an
unknown name is refused with the list of valid ones.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from exodesign.cor.losses import LOSSES
from exodesign.exceptions import FitError

MIGRATION_MODES = ("nominal", "fit")
"""How a human shoulder's migration is handled (:class:`TrialFitOptions`)."""
LAG_FORMS = ("either", "first-order", "delay")
"""What a slide lag is (:class:`TrialFitOptions`, :func:`~exodesign.cor.sensor_ml.fit_ml`)."""
DEFAULT_LAG_FORM = "either"
"""Not known which: on the mock-up's first-order lag and pure delay alike the estimated lag's
COR is then covered (``benchmarks/results/cor_coverage.md``, the ``cuff-lag`` and
``daq-skew`` rows), where ``first-order`` leaves a delay's COR 2.6× outside its SD."""


def _positive(where: str, name: str, value: float | None, *, optional: bool = False) -> None:
    if value is None and optional:
        return
    try:
        ok = value is not None and math.isfinite(float(value)) and float(value) > 0
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise FitError(f"{where}: {name} must be a positive finite number, got {value!r}")


def _non_negative(where: str, name: str, value: float) -> None:
    try:
        ok = math.isfinite(float(value)) and float(value) >= 0
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise FitError(f"{where}: {name} must be a finite number >= 0, got {value!r}")


class _Replace:
    def replace(self, **changes: Any) -> Any:
        """A copy with ``changes`` (itself when none); unknown names are refused, valid listed."""
        if not changes:
            return self
        names = [f.name for f in dataclasses.fields(self)]  # type: ignore[arg-type]
        unknown = sorted(set(changes) - set(names))
        if unknown:
            raise FitError(f"{type(self).__name__}: unknown option(s) {', '.join(unknown)}; "
                           f"valid: {', '.join(names)}")
        return dataclasses.replace(self, **changes)  # type: ignore[type-var]


@dataclass(frozen=True)
class TrialFitOptions(_Replace):
    """Options of :func:`~exodesign.cor.fit_trial` (SI unless the name says otherwise).

    Attributes:
        sigma_deg: assumed SD of the angle sensors, degrees.
        sigma_theta_deg: SD of the theta sensor if it differs, degrees (``None``: as phi).
        sigma_mm: assumed SD of the slide sensor, mm.
        calibrate: ``"auto"``, ``"none"``, or calibration parameter names.
        loss: robust loss name (``linear`` = least squares; ``robust`` uses ``soft_l1``).
        loss_scale: scale of the robust loss, in noise SDs.
        max_sd: observability threshold, m.
        z_min: significance a calibration parameter needs.
        fixed_radius: hold the radius at this value, m.
        fixed_calibration: name → SI value to apply instead of estimating.
        start_centre: (3,) m, where the ``ml``/``robust`` solver starts.
        zero_sd_deg: how well the angle sensors' zeros are known, SD in degrees. A zero offset
            the trial cannot determine (a theta offset rotates every point about the vertical
            and the COR with them) biases the COR; with ``zero_sd_deg > 0`` that bias is in the
            covariance (first order). ``None`` (the default) takes the tolerance the trial
            states (:attr:`~exodesign.trial.Trial.zero_sd`, a trial CSV's ``# zero_sd_deg:``)
            and trusts the zeros (0) if it states none; a number overrides the trial's.
        lag_sd_ms: how well the slide's timing is known, SD in ms: a lag of the slide behind
            the arm (a compliant cuff, a filtered channel) that the trial cannot determine
            (a one-way spiral turns it into a rotation of the COR) enters the covariance
            (first order). 0 (the default) trusts the timing; a lag the motion does show is
            estimated (``lag_dl``) whatever this says.
        lag_form: what a slide lag is: ``"either"`` (the default, :data:`DEFAULT_LAG_FORM`:
            a first-order lag or a delay, not known which: half a delay's second-order
            correction, ± half in the covariance), ``"first-order"`` (a compliant cuff, an RC
            filter; the lag term is exact for it) or ``"delay"`` (a skewed channel read late,
            whose second-order part the fit then corrects;
            :func:`~exodesign.cor.sensor_ml.fit_ml`). Sensor-space fits only.
        reject_blocks: leave out one time block whose COR disagrees with the rest of the
            trial (:func:`~exodesign.cor.covariance.outlying_block`: a cuff that slipped for a
            while, a wearer who shifted) and fit again without it, saying so (default on).
        shoulder: ``"human"`` or ``"rigid"`` (a mock-up): whether the COR migrates with the
            arm, so that a migration the motion cannot determine, or the unknown form of one it
            does, enters the covariance (:func:`~exodesign.cor.migration.
            migration_considered`). ``None`` (the default) takes the trial's statement
            (:attr:`~exodesign.trial.Trial.shoulder`) and a human one if it states none.
        migration: how a human shoulder's migration is handled: ``"nominal"`` (the default)
            takes the literature's middle migration out of the points and the person's
            departure from it into the covariance; ``"fit"`` estimates a linear rate from the
            trial where the motion determines one (right when the migration is known to be
            linear, as on a mock-up; biased by centimetres on a real shoulder's curve:
            docs/cor.md).
    """

    sigma_deg: float | None = None
    sigma_theta_deg: float | None = None
    sigma_mm: float | None = None
    calibrate: str | tuple[str, ...] = "auto"
    loss: str | None = None
    loss_scale: float | None = None
    max_sd: float | None = None
    z_min: float | None = None
    fixed_radius: float | None = None
    fixed_calibration: Mapping[str, float] | None = None
    start_centre: npt.ArrayLike | None = None
    zero_sd_deg: float | None = None
    lag_sd_ms: float = 0.0
    lag_form: str = DEFAULT_LAG_FORM
    reject_blocks: bool = True
    shoulder: str | None = None
    migration: str = "nominal"

    def __post_init__(self) -> None:
        where = "fit_trial"
        for name in ("sigma_deg", "sigma_theta_deg", "sigma_mm", "loss_scale", "max_sd",
                     "z_min", "fixed_radius"):
            _positive(where, name, getattr(self, name), optional=True)
        if self.zero_sd_deg is not None:
            _non_negative(where, "zero_sd_deg", self.zero_sd_deg)
        _non_negative(where, "lag_sd_ms", self.lag_sd_ms)
        if self.shoulder is not None and self.shoulder not in ("human", "rigid"):
            raise FitError(f"{where}: shoulder must be 'human' or 'rigid', got "
                           f"{self.shoulder!r}"[:200])
        if self.lag_form not in LAG_FORMS:
            raise FitError(f"{where}: lag_form must be one of {', '.join(LAG_FORMS)}, "
                           f"got {self.lag_form!r}")
        if self.migration not in MIGRATION_MODES:
            raise FitError(f"{where}: migration must be one of {', '.join(MIGRATION_MODES)}, "
                           f"got {self.migration!r}"[:200])
        if self.loss is not None and self.loss not in LOSSES:
            raise FitError(f"{where}: unknown loss {self.loss!r}; losses are "
                           f"{', '.join(LOSSES)}")
        if self.start_centre is not None:
            c = np.asarray(self.start_centre, dtype=float)
            if c.shape != (3,) or not np.all(np.isfinite(c)):
                raise FitError(f"{where}: start_centre must be 3 finite numbers (m), got "
                               f"{self.start_centre!r}")


@dataclass(frozen=True)
class PointFitOptions(_Replace):
    """Options of :func:`~exodesign.cor.fit_points` (SI).

    Attributes:
        cov: point covariances (3, 3) or (n, 3, 3), m² (used by ``ml``).
        sigma: isotropic point SD, m, for observability decisions.
        loss: robust loss name.
        loss_scale: its scale, in noise SDs.
        max_sd: observability threshold, m.
        fixed_radius: hold the radius at this value, m.
    """

    cov: npt.ArrayLike | None = field(default=None, compare=False)
    sigma: float | None = None
    loss: str | None = None
    loss_scale: float | None = None
    max_sd: float | None = None
    fixed_radius: float | None = None

    def __post_init__(self) -> None:
        where = "fit_points"
        for name in ("sigma", "loss_scale", "max_sd", "fixed_radius"):
            _positive(where, name, getattr(self, name), optional=True)
        if self.loss is not None and self.loss not in LOSSES:
            raise FitError(f"{where}: unknown loss {self.loss!r}; losses are "
                           f"{', '.join(LOSSES)}")
