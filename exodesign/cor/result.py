"""The one result type of every COR estimator: :class:`CorFit`."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from exodesign.cor.observability import AXES
from exodesign.cor.quality import FitQuality
from exodesign.cor.selfcal import CATALOGUE, MIGRATION
from exodesign.typing import FloatArray


def _mm(v: float) -> float | None:
    return None if not math.isfinite(v) else round(float(v) * 1e3, 9) + 0.0


def _cov_mm2(C: FloatArray) -> list[list[float | None]]:
    # 1e-9 mm^2: far below any real uncertainty, and above the last-bit differences of the
    # linear algebra between runs (same seed, same bytes).
    return [[None if not math.isfinite(v) else round(float(v) * 1e6, 9) + 0.0 for v in row]
            for row in C]


@dataclass(frozen=True)
class CorFit:
    """A fitted centre of rotation with its uncertainty and diagnostics (SI).

    Attributes:
        centre: COR (3,), m, in the KCF (trials) or the points' frame; a component the data
            cannot determine is NaN (``observable`` says which), never a guess. When the fit
            kept a COR migration with elevation (``migration_*`` in ``calibration``), this is
            the time-averaged COR over the trial (:mod:`exodesign.cor.migration`).
        radius: sphere radius, m (the circle's radius when a direction is unobservable).
        covariance: covariance (3, 3) of ``centre``, m², the one the fit stands behind: valid
            for time-correlated residuals and scaled so that ``eᵀ C⁻¹ e ≤ 7.815`` holds the
            true COR in 95 % of trials (:mod:`exodesign.cor.covariance`); NaN in
            unobservable rows/columns.
        residuals: geometric residuals ``|p_i - c| - R`` (n,), m, at the points used.
        n_points: number of points (samples) used.
        method: the estimator's name (a key of ``exodesign.cor.METHODS``).
        warnings: human-readable warnings, one line each.
        points: the points used (n, 3), m (after self-calibration, for trials).
        observable: per axis x, y, z, whether the component is determined (3,) bool.
        observable_basis: orthonormal observable directions (3, k).
        radius_sd: SD of the radius, m (NaN when not determined).
        calibration: self-calibration parameters kept, name → SI value.
        calibration_sd: their SDs, SI.
        calibration_dropped: parameters tried and switched off, name → reason.
        information: Fisher information of ``[c, R, κ]`` (normalised residuals).
        parameter_names: names of the information's rows.
        noise_scale: RMS normalised residual ``s`` (1 when the assumed noise is right).
        n_iter: solver iterations (0 for closed-form fits).
        converged: whether the solver converged.
        is_trial: whether the fit came from a trial (readings) rather than points.
        gauge_centre: the solver's centre (3,), m: equal to ``centre`` where that is
            determined; along unobservable directions it holds the starting value (a gauge,
            not an estimate). Only its projection on ``observable_basis`` means anything; it
            serves :meth:`error` and :meth:`centre_along` when the observable directions are
            not frame axes (then ``centre`` may be all NaN).
        covariance_fisher: the white-noise (Fisher) covariance ``s² F⁻¹`` (3, 3), m²: right
            only when the residuals are independent.
        quality: residual structure and the verdict (:class:`~exodesign.cor.quality.FitQuality`).
        systematic: the centre's first-order shift (3,), m, per one stated SD of each error
            the fit did not estimate but was told about (a sensor zero tolerance, a timing
            tolerance), by term name; their outer products are part of ``covariance``. They
            are systematic: trials on one device share them, so
            :func:`~exodesign.cor.combine.combine_fits` does not average them down.
    """

    centre: FloatArray
    radius: float
    covariance: FloatArray
    residuals: FloatArray
    n_points: int
    method: str
    warnings: tuple[str, ...]
    points: FloatArray
    observable: npt.NDArray[np.bool_]
    observable_basis: FloatArray
    radius_sd: float = math.nan
    calibration: Mapping[str, float] = field(default_factory=dict)
    calibration_sd: Mapping[str, float] = field(default_factory=dict)
    calibration_dropped: Mapping[str, str] = field(default_factory=dict)
    information: FloatArray = field(default_factory=lambda: np.zeros((4, 4)))
    parameter_names: tuple[str, ...] = ("cx", "cy", "cz", "radius")
    noise_scale: float = math.nan
    n_iter: int = 0
    converged: bool = True
    is_trial: bool = False
    gauge_centre: FloatArray | None = None
    covariance_fisher: FloatArray | None = None
    quality: FitQuality | None = None
    systematic: Mapping[str, FloatArray] = field(default_factory=dict)

    @property
    def fully_observable(self) -> bool:
        """All three components determined."""
        return bool(np.all(self.observable))

    @property
    def misalignment(self) -> float:
        """``|centre|``, m (NaN when a component is not determined)."""
        return float(np.linalg.norm(self.centre)) if self.fully_observable else math.nan

    @property
    def rms_residual(self) -> float:
        """RMS geometric residual, m."""
        return float(np.sqrt(np.mean(self.residuals**2))) if self.residuals.size else math.nan

    def centre_along(self, directions: npt.ArrayLike) -> FloatArray:
        """Components of the centre along unit ``directions`` (k, 3) in the observable subspace."""
        V = np.atleast_2d(np.asarray(directions, dtype=float))
        c = self._gauge()
        gauge = self.observable_basis @ (self.observable_basis.T @ c)
        return V @ gauge

    def _gauge(self) -> FloatArray:
        if self.gauge_centre is not None:
            return np.asarray(self.gauge_centre, dtype=float)
        return np.where(np.isfinite(self.centre), self.centre, 0.0)

    def error(self, truth: npt.ArrayLike) -> float:
        """Distance, m, of the observable part of the centre from a true centre."""
        t = np.asarray(truth, dtype=float)
        B = self.observable_basis
        c = self._gauge()
        return float(np.linalg.norm(B.T @ (c - t)) if B.shape[1] < 3 else np.linalg.norm(c - t))

    def to_json(self) -> dict[str, Any]:
        """The ``fit`` JSON object of docs/cli.md (mm; ``null`` for undetermined numbers)."""
        cov = _cov_mm2(self.covariance)
        sd = [None if not math.isfinite(self.covariance[j, j])
              else _mm(math.sqrt(max(self.covariance[j, j], 0.0))) for j in range(3)]
        out: dict[str, Any] = {
            "cor_mm": [_mm(v) for v in self.centre],
            "radius_mm": _mm(self.radius),
            "cor_cov_mm2": cov,
            "cor_sd_mm": sd,
            "cor_cov_fisher_mm2": None if self.covariance_fisher is None
            else _cov_mm2(self.covariance_fisher),
        }
        if self.is_trial:
            out["misalignment_mm"] = _mm(self.misalignment)
        b = self.observable_basis
        out.update({
            "n_points": int(self.n_points),
            "method": self.method,
            "warnings": list(self.warnings),
            "observable": [a for a, ok in zip(AXES, self.observable, strict=True) if ok],
            "observable_directions": [[round(float(v), 9) + 0.0 for v in col] for col in b.T],
            "cor_along_directions_mm": [_mm(float(v)) for v in self.centre_along(b.T)]
            if b.shape[1] else [],
            "radius_sd_mm": _mm(self.radius_sd),
            "rms_residual_mm": _mm(self.rms_residual),
            "noise_scale": None if not math.isfinite(self.noise_scale)
            else round(float(self.noise_scale), 6),
            "converged": bool(self.converged),
        })
        if self.quality is not None:
            out["quality"] = self.quality.to_json()
        if self.is_trial:
            cal: dict[str, Any] = {}
            for name, value in self.calibration.items():
                p = CATALOGUE[name]
                cal[f"{name}_{p.unit}"] = round(value * p.display_scale, 9) + 0.0
                cal[f"{name}_sd_{p.unit}"] = round(
                    self.calibration_sd[name] * p.display_scale, 9) + 0.0
            mig = [n for n in MIGRATION if n in self.calibration]
            if mig:
                # The rate as one vector; a component switched off is null, not zero.
                cal["migration_mm_per_deg"] = [
                    round(self.calibration[n] * CATALOGUE[n].display_scale, 9) + 0.0
                    if n in self.calibration else None for n in MIGRATION]
                cal["migration_sd_mm_per_deg"] = [
                    round(self.calibration_sd[n] * CATALOGUE[n].display_scale, 9) + 0.0
                    if n in self.calibration else None for n in MIGRATION]
            out["calibration"] = cal
            out["calibration_off"] = dict(self.calibration_dropped)
        return out
