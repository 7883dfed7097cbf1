"""The KCR (Cramér–Rao) bound on the COR for a planned protocol and sensor error model.

For errors-in-variables sphere fitting with point noise covariances ``S_i`` the bound is
(Kanatani; Chernov)

    Cov(c, R) ⪰ ( Σ_i g_i g_iᵀ / (n_iᵀ S_i n_i) )⁻¹,     g_i = [n_i; 1],

with ``n_i`` the unit normal at the true point. Sensor-space noise ``Σ = diag(σ_φ², σ_θ², σ_d²)``
enters through ``S_i = J_i Σ J_iᵀ`` (``J_i = ∂p/∂(phi, theta, d_l)`` at the true readings), so
``n_iᵀ S_i n_i = Σ_k σ_k² (n_i · J_ik)²``. Only the observable part of the centre has a finite
bound; the rest is reported as unobservable.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

from exodesign.cor.engine import MAX_SD
from exodesign.cor.observability import Observability, centre_observability, restricted_covariance
from exodesign.device import Device, Side
from exodesign.exceptions import FitError
from exodesign.typing import FloatArray


class Bound(NamedTuple):
    """A KCR bound.

    Attributes:
        covariance: lower bound (3, 3) on the centre's covariance, m² (NaN where unobservable).
        information: Fisher information of ``[c, R]`` (4, 4), 1/m².
        observability: observable directions of the centre.
        radius: the true radius, m.
        n_points: number of samples.
    """

    covariance: FloatArray
    information: FloatArray
    observability: Observability
    radius: float
    n_points: int

    @property
    def rms(self) -> float:
        """``sqrt(trace(covariance))`` over the observable part, m: the RMS error bound."""
        B = self.observability.basis
        cov = restricted_covariance(self.information, B, 1.0)
        return float(math.sqrt(max(float(np.trace(cov)), 0.0)))

    def to_json(self) -> dict[str, Any]:
        """The bound in mm for the ``bounds`` command."""
        cov = [[None if not math.isfinite(v) else round(float(v) * 1e6, 12) + 0.0 for v in row]
               for row in self.covariance]
        sd = [None if not math.isfinite(self.covariance[j, j])
              else round(math.sqrt(max(self.covariance[j, j], 0.0)) * 1e3, 9)
              for j in range(3)]
        axes = [a for a, ok in zip("xyz", self.observability.axes, strict=True) if ok]
        return {"cor_sd_mm": sd, "cor_cov_mm2": cov, "rms_mm": round(self.rms * 1e3, 9),
                "radius_mm": round(self.radius * 1e3, 9), "n_points": self.n_points,
                "observable": axes}


def kcr_bound(device: Device, side: Side, readings: npt.ArrayLike, cor: npt.ArrayLike, *,
              sigma: npt.ArrayLike, l_init: float | None = None, radius: float | None = None,
              max_sd: float = MAX_SD) -> Bound:
    """The KCR bound for true readings on a sphere about ``cor`` and reading noise ``sigma``.

    Args:
        device: the device.
        side: the arm.
        readings: the true (noise-free) readings (n, 3): phi, theta rad, d_l m.
        cor: the true COR in the KCF (3,), m.
        sigma: reading noise SDs ``(σ_φ, σ_θ, σ_d)``, rad, rad, m.
        l_init: initial interface length, m (``None`` = the device's).
        radius: the true radius, m (default: the mean distance of the points from ``cor``).
        max_sd: directions with a bound SD above this (m) count as unobservable.

    Raises:
        FitError: fewer than four samples or a zero noise model.
    """
    r = np.asarray(readings, dtype=float).reshape(-1, 3)
    sig = np.asarray(sigma, dtype=float).reshape(3)
    if r.shape[0] < 4:
        raise FitError(f"a bound needs at least 4 samples, got {r.shape[0]}")
    if not np.all(sig >= 0) or not np.any(sig > 0):
        raise FitError("the error model has no sensor noise: the bound is zero")
    c = np.asarray(cor, dtype=float).reshape(3)
    p, J = device.contact_jacobian(side, r[:, 0], r[:, 1], r[:, 2], l_init)
    diff = p - c
    dist = np.linalg.norm(diff, axis=1)
    n = diff / dist[:, None]
    a = np.einsum("ni,nik->nk", n, J)
    var = (a * a) @ (sig * sig)
    g = np.hstack([n, np.ones((n.shape[0], 1))])
    F = (g / var[:, None]).T @ g
    obs = centre_observability(F, 1.0, max_sd)
    cov = restricted_covariance(F, obs.basis, 1.0)
    cov[~obs.axes, :] = np.nan
    cov[:, ~obs.axes] = np.nan
    R = float(np.mean(dist)) if radius is None else float(radius)
    return Bound(cov, F, obs, R, int(r.shape[0]))


def error_model_sigma(errors: Any) -> FloatArray:
    """Reading noise SDs ``(σ_φ, σ_θ, σ_d)`` (rad, rad, m) of a simulator error model.

    White noise sources count; an ADC step ``q`` adds its uniform variance ``q² / 12``.
    Systematic sources (backlash, play, offsets) are not noise and do not enter the bound.
    """
    from exodesign.simulate import AngleNoise, Quantisation, SlideNoise, error_model

    model = error_model(errors)
    var = np.zeros(3)
    for src in model.sources:
        if isinstance(src, AngleNoise):
            var[0] += math.radians(src.phi_deg) ** 2
            var[1] += math.radians(src.theta_deg) ** 2
        elif isinstance(src, SlideNoise):
            var[2] += (src.sd_mm * 1e-3) ** 2
        elif isinstance(src, Quantisation):
            var[0] += math.radians(src.angle_step_deg) ** 2 / 12.0
            var[1] += math.radians(src.angle_step_deg) ** 2 / 12.0
            var[2] += (src.slide_step_mm * 1e-3) ** 2 / 12.0
    return np.sqrt(var)


def protocol_bound(device: Device, side: Side, cor_kcf: npt.ArrayLike, *,
                   protocol: Any = "spiral", errors: Any = "noise", n_samples: int = 1000,
                   max_sd: float = MAX_SD, **protocol_options: Any) -> Bound:
    """The KCR bound of a planned protocol (a simulator protocol) and error model.

    The protocol is simulated without errors to get the true readings; the error model's
    white-noise magnitudes give ``σ`` (:func:`error_model_sigma`).
    """
    from exodesign.simulate import simulate_trial

    trial = simulate_trial(device, side, cor_kcf, protocol=protocol, errors="none", seed=0,
                           n_samples=n_samples, **protocol_options)
    radius = trial.truth.get("radius_mm")
    return kcr_bound(device, side, trial.readings, cor_kcf, sigma=error_model_sigma(errors),
                     l_init=trial.l_init, max_sd=max_sd,
                     radius=None if radius is None else float(radius) * 1e-3)
