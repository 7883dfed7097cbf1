"""The adjustment's input: human COR estimates, each in its side's KCF at the current setting.

A COR "in the KCF" is the vector from the KCF origin to the human COR, i.e. the misalignment
(docs/frames.md). A fit may leave part of it unobservable; then only the components along an
orthonormal ``observable`` basis are known, and the others must not be guessed.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, TypeAlias

import numpy as np
import numpy.typing as npt

from exodesign.device import SIDES, Side
from exodesign.exceptions import AdjustmentError, DeviceError
from exodesign.typing import FloatArray

if TYPE_CHECKING:
    from exodesign.cor import CorFit
    from exodesign.device import Device


_ORTHO_TOL = 1e-6
_PSD_TOL = 1e-15  # m², absolute slack on the covariance's smallest eigenvalue
_AXES = "xyz"
VERDICTS = ("good", "doubtful", "unusable")
"""The fit quality verdicts (:mod:`exodesign.cor.quality`)."""


def _direction(v: FloatArray) -> str:
    """A direction as text: ``y`` for a coordinate axis, else ``[0.71, 0, 0.71]``."""
    k = int(np.argmax(np.abs(v)))
    if abs(abs(v[k]) - 1.0) < 1e-9:
        return _AXES[k]
    return "[" + ", ".join(f"{c:.3g}" for c in v) + "]"


@dataclass(frozen=True)
class Cor:
    """One human COR estimate in its side's KCF at the current setting (SI).

    Attributes:
        position: (3,) m, the vector from the KCF origin to the COR (the misalignment). Entries
            along unobservable directions may be NaN; they are never used.
        covariance: (3, 3) m², the estimate's covariance, or ``None`` when unknown.
        observable: (3, r) orthonormal basis (columns) of the observable directions in the KCF,
            or ``None`` when the whole COR is observable.
        label: what error messages call this COR (``right COR #2``); set by :func:`as_cors`.
        setting: the adjustment setting the COR was measured at (axis → SI; e.g. what a trial
            file records), or ``None`` when not recorded. CORs that record one must agree
            (:func:`measured_setting`).
        verdict: the fit's quality verdict (``good``, ``doubtful``, ``unusable``;
            ``exodesign.cor.quality``), or ``None`` when the COR comes without a fit.
        verdict_reason: the verdict's reason, or ``None``.
        elevation_mean: the trial's mean arm elevation (rad, the angle between the arm and
            the downward vertical of the KCF; :func:`exodesign.cor.migration.elevation`), or
            ``None`` when the COR comes without a trial. ``position`` is the centre at this
            elevation (a fit's time-averaged COR).
        migration: the fit's migration rate (3,) m/rad in the KCF, zero on the axes it did not
            keep, or ``None`` when it kept none (:mod:`exodesign.cor.migration`).
        migration_sd: the rate's SDs (3,) m/rad (zero on the axes not kept), or ``None``.
        shoulder: what the trial says turned the arm (``human``, ``rigid``) or ``None``.
        unseen_lag: the COR's first-order shift (3,) m for 10 ms of slide lag the trial's
            motion cannot show (``quality.unseen_lag_vector`` of its fit), when it exceeds the
            COR's SD along it; else ``None``. :mod:`exodesign.adjust.unseen_lag` makes the plan
            again with the COR moved by it, both ways.
    """

    position: FloatArray
    covariance: FloatArray | None = None
    observable: FloatArray | None = None
    label: str = "COR"
    setting: Mapping[str, float] | None = None
    verdict: str | None = None
    verdict_reason: str | None = None
    elevation_mean: float | None = None
    migration: FloatArray | None = None
    migration_sd: FloatArray | None = None
    shoulder: str | None = None
    unseen_lag: FloatArray | None = None

    def __post_init__(self) -> None:
        if self.verdict not in (None, *VERDICTS):
            raise AdjustmentError(f"{self.label}: verdict must be one of {', '.join(VERDICTS)}, "
                                  f"got {self.verdict!r}")
        p = np.asarray(self.position, dtype=float)
        if p.shape != (3,):
            raise AdjustmentError(f"{self.label}: position must have 3 components (x, y, z), "
                                  f"got shape {p.shape}")
        basis = None
        if self.observable is not None:
            basis = np.asarray(self.observable, dtype=float).reshape(3, -1)
            if not np.all(np.isfinite(basis)) or not np.allclose(
                    basis.T @ basis, np.eye(basis.shape[1]), atol=_ORTHO_TOL):
                raise AdjustmentError(f"{self.label}: the observable basis must have orthonormal "
                                      f"columns")
            if basis.shape[1] == 3:
                basis = None
        known = np.isfinite(p)
        if basis is None and not known.all():
            bad = ", ".join(_AXES[i] for i in np.flatnonzero(~known))
            raise AdjustmentError(f"{self.label}: component(s) {bad} are not finite numbers; a "
                                  f"COR must be known (or its fit must say which directions are "
                                  f"observable)")
        if basis is not None and np.any(np.abs(basis[~known]) > _ORTHO_TOL):
            raise AdjustmentError(f"{self.label}: a component along an observable direction is "
                                  f"not a finite number")
        p = np.where(known, p, 0.0)
        if basis is not None:
            p = basis @ (basis.T @ p)
        object.__setattr__(self, "position", p)
        object.__setattr__(self, "observable", basis)
        if self.covariance is not None:
            c = np.asarray(self.covariance, dtype=float)
            if c.shape != (3, 3):
                raise AdjustmentError(f"{self.label}: covariance must be 3x3, got {c.shape}")
            if basis is not None:
                proj = basis @ basis.T
                c = proj @ np.where(np.isfinite(c), c, 0.0) @ proj
            if not np.all(np.isfinite(c)):
                raise AdjustmentError(f"{self.label}: covariance has non-finite entries")
            if not np.allclose(c, c.T, rtol=1e-9, atol=1e-15):
                raise AdjustmentError(f"{self.label}: covariance is not symmetric")
            c = 0.5 * (c + c.T)
            if np.linalg.eigvalsh(c)[0] < -_PSD_TOL - 1e-9 * float(np.trace(np.abs(c))):
                raise AdjustmentError(f"{self.label}: covariance is not positive semidefinite")
            object.__setattr__(self, "covariance", c)
        if self.unseen_lag is not None:
            g = np.asarray(self.unseen_lag, dtype=float)
            if g.shape != (3,) or not np.all(np.isfinite(g)):
                raise AdjustmentError(f"{self.label}: unseen_lag must be 3 finite numbers (m), "
                                      f"got {self.unseen_lag!r}"[:160])
            object.__setattr__(self, "unseen_lag", g)

    @property
    def fully_observable(self) -> bool:
        """Whether every component of the COR is known."""
        return self.observable is None

    @property
    def unobservable(self) -> FloatArray:
        """(3, 3 - r) orthonormal basis of the unobservable directions (KCF); (3, 0) if none."""
        if self.observable is None:
            return np.zeros((3, 0))
        u, _, _ = np.linalg.svd(np.eye(3) - self.observable @ self.observable.T)
        return u[:, : 3 - self.observable.shape[1]]

    def describe_unobservable(self) -> str:
        """The unobservable directions as text (``y``, or unit vectors in the KCF)."""
        return ", ".join(_direction(v) for v in self.unobservable.T)

    @classmethod
    def from_fit(cls, fit: Any, label: str = "COR",
                 setting: Mapping[str, float] | None = None,
                 shoulder: str | None = None) -> Cor:
        """A COR from a COR fit result (``exodesign.cor``): its centre, covariance, observability.

        ``setting`` is the setting the fitted trial was recorded at (``Trial.setting``), if any;
        ``shoulder`` the trial's ``shoulder``. The fit's quality verdict and its reason
        (``fit.quality.verdict()``) are carried when the fit has them; for a trial fit also
        the trial's mean arm elevation and the fitted migration rate (for
        :mod:`exodesign.adjust.working_range`), and the shift an unseen slide lag would make
        (``quality.unseen_lag_vector``, kept when beyond the SD along it: :func:`beyond_sd`).

        The fit's ``centre`` (3,) m (NaN where undetermined) and ``covariance`` (3, 3) m² are
        read; its observable directions from ``observable_basis`` (3, r), or from the boolean
        per-axis mask ``observable`` when the basis has oblique directions that need a component
        the fit left undetermined (``exodesign.cor.CorFit`` gives both).
        """
        centre = np.asarray(fit.centre, dtype=float)
        cov = getattr(fit, "covariance", None)
        basis = getattr(fit, "observable_basis", None)
        mask = None
        obs = getattr(fit, "observable", None)
        if obs is not None:
            arr = np.asarray(obs)
            if arr.dtype == bool and arr.shape == (3,):
                mask = arr
            elif arr.ndim == 2 and arr.shape[0] == 3 and basis is None:
                basis = arr.astype(float)
        if basis is not None and mask is not None and centre.shape == (3,):
            basis = np.asarray(basis, dtype=float).reshape(3, -1)
            unknown = ~np.isfinite(centre)
            if np.any(np.abs(basis[unknown]) > _ORTHO_TOL):
                # An oblique observable direction needs a component the fit left out (NaN):
                # keep only the axes the fit determined.
                basis = np.eye(3)[:, mask]
        elif basis is None and mask is not None:
            basis = np.eye(3)[:, mask]
        if cov is not None:
            cov = np.asarray(cov, dtype=float)
            if cov.shape == (3, 3):
                used = np.ones(3, dtype=bool) if basis is None else np.any(
                    np.abs(np.asarray(basis, dtype=float).reshape(3, -1)) > _ORTHO_TOL, axis=1)
                if not np.all(np.isfinite(cov[np.ix_(used, used)])):
                    cov = None  # no usable covariance in the fit: unknown, not guessed
        verdict = reason = None
        quality = getattr(fit, "quality", None)
        if quality is not None and callable(getattr(quality, "verdict", None)):
            verdict, reason = quality.verdict()
        elevation_mean, rate, rate_sd = _trial_migration(fit, centre)
        lag = getattr(quality, "unseen_lag_vector", None)
        return cls(position=centre, covariance=cov,
                   observable=None if basis is None else np.asarray(basis, float), label=label,
                   setting=setting, verdict=verdict, verdict_reason=reason,
                   elevation_mean=elevation_mean, migration=rate, migration_sd=rate_sd,
                   shoulder=shoulder, unseen_lag=beyond_sd(lag, cov))

    def axis_sd(self) -> list[float | None]:
        """SD of each KCF component (x, y, z), m; ``None`` where unobservable or unknown."""
        if self.covariance is None:
            return [None, None, None]
        sd = np.sqrt(np.clip(np.diag(self.covariance), 0.0, None))
        if self.observable is None:
            return [float(v) for v in sd]
        inside = np.einsum("ij,ij->i", self.observable, self.observable)
        return [float(v) if abs(w - 1.0) < _ORTHO_TOL else None
                for v, w in zip(sd, inside, strict=True)]


def beyond_sd(shift: Any, covariance: FloatArray | None) -> FloatArray | None:
    """``shift`` (3,) m when it is non-zero and longer than the SD along it, else ``None``.

    A COR without a covariance is taken as exact: any non-zero shift exceeds its SD.
    """
    if shift is None:
        return None
    g = np.asarray(shift, dtype=float)
    size = float(np.linalg.norm(g)) if g.shape == (3,) and np.all(np.isfinite(g)) else 0.0
    if size == 0.0:
        return None
    if covariance is None:
        return g
    var = float(g @ np.asarray(covariance, dtype=float) @ g) / size**2
    return g if math.isfinite(var) and size > math.sqrt(max(var, 0.0)) else None


def _trial_migration(fit: Any, centre: FloatArray
                     ) -> tuple[float | None, FloatArray | None, FloatArray | None]:
    """A trial fit's mean arm elevation (rad) and migration rate and SDs (m/rad), if any."""
    from exodesign.cor.migration import AXIS_NAMES, trial_mean_elevation

    if not np.all(np.isfinite(centre)):
        return None, None, None
    mean = trial_mean_elevation(fit)
    if mean is None:
        return None, None, None
    cal = getattr(fit, "calibration", {}) or {}
    cal_sd = getattr(fit, "calibration_sd", {}) or {}
    names = [f"migration_{a}" for a in AXIS_NAMES]
    if not any(n in cal for n in names):
        return mean, None, None
    rate = np.array([float(cal.get(n, 0.0)) for n in names])
    sd = np.array([float(cal_sd.get(n, 0.0)) if n in cal else 0.0 for n in names])
    return mean, rate, sd


CorLike: TypeAlias = "Cor | CorFit | npt.ArrayLike"
CorsInput: TypeAlias = "Mapping[str, CorLike | Sequence[CorLike]]"


def _one(value: Any, label: str) -> Cor:
    if isinstance(value, Cor):
        keep = value.label if value.label != "COR" else label
        return dataclasses.replace(value, label=keep)
    if hasattr(value, "centre"):
        return Cor.from_fit(value, label)
    return Cor(np.asarray(value, dtype=float), label=label)


def as_cors(cors: CorsInput) -> dict[Side, tuple[Cor, ...]]:
    """Normalise the CORs of one or both sides into :class:`Cor` tuples.

    Args:
        cors: side (``right``/``left``) → one COR or several (segment CORs, a migrating COR):
            a :class:`Cor`, a COR fit, a (3,) array in m, a (k, 3) array, or a sequence of these.

    Raises:
        AdjustmentError: no COR, an unknown side, a malformed or non-finite COR.
    """
    if not isinstance(cors, Mapping) or not cors:
        raise AdjustmentError("no COR given: pass {'right': cor} and/or {'left': cor}")
    out: dict[Side, tuple[Cor, ...]] = {}
    for side, value in cors.items():
        if side not in SIDES:
            raise AdjustmentError(f"unknown side {side!r} for a COR; sides are right, left")
        if isinstance(value, Cor) or hasattr(value, "centre"):
            items: list[Any] = [value]
        elif isinstance(value, np.ndarray | list | tuple) and not (
                isinstance(value, list | tuple) and any(
                    isinstance(v, Cor) or hasattr(v, "centre") for v in value)):
            arr = np.asarray(value, dtype=float)
            if arr.size == 0:
                raise AdjustmentError(f"{side}: an empty list of CORs")
            if arr.ndim == 1:
                items = [arr]
            elif arr.ndim == 2 and arr.shape[1] == 3:
                items = list(arr)
            else:
                raise AdjustmentError(f"{side} COR: expected (3,) or (k, 3) metres, got shape "
                                      f"{arr.shape}")
        else:
            items = list(value)  # type: ignore[arg-type]
        if not items:
            raise AdjustmentError(f"{side}: an empty list of CORs")
        many = len(items) > 1
        out[side] = tuple(_one(v, f"{side} COR #{i + 1}" if many else f"{side} COR")
                          for i, v in enumerate(items))
    return {s: out[s] for s in SIDES if s in out}


_SAME_SETTING_TOL = 1e-9  # m or rad


def measured_setting(device: Device, cors: Mapping[Side, Sequence[Cor]],
                     setting: Mapping[str, float] | None) -> Mapping[str, float] | None:
    """The setting the CORs are in the KCF at: ``setting``, else the one they were measured at.

    A COR in the KCF only means something at the setting it was measured at. CORs measured at
    different settings cannot be combined into one recommendation, and a current ``setting``
    other than the measured one would silently move them.

    Args:
        device: the device (settings are completed with centred axes before comparing).
        cors: side → CORs, as :func:`as_cors` returns them.
        setting: the current setting the caller gave (SI), or ``None``.

    Returns:
        ``setting`` when given, else the CORs' common measured setting, else ``None``.

    Raises:
        AdjustmentError: two CORs recorded at different settings, a given setting that differs
            from the recorded one, or a recorded setting the device does not have.
    """
    first: tuple[str, dict[str, float]] | None = None
    for cs in cors.values():
        for c in cs:
            if c.setting is None:
                continue
            try:
                full = device.check_setting(c.setting)
            except DeviceError as exc:
                raise AdjustmentError(f"{c.label}: recorded setting: {exc}") from exc
            if first is None:
                first = (c.label, full)
            elif not _same(first[1], full):
                raise AdjustmentError(f"{c.label} was measured at another setting than "
                                      f"{first[0]}; every COR must be in the KCF at the same "
                                      f"setting")
    if first is None:
        return setting
    if setting is None:
        return first[1]
    try:
        given = device.check_setting(setting)
    except DeviceError as exc:
        raise AdjustmentError(str(exc)) from exc
    if not _same(given, first[1]):
        raise AdjustmentError(f"the current setting differs from the one {first[0]} was "
                              f"measured at; the COR is in the KCF at the measured one")
    return setting


def _same(a: Mapping[str, float], b: Mapping[str, float]) -> bool:
    return all(abs(a[k] - b[k]) <= _SAME_SETTING_TOL for k in a)
