"""The human side: shoulder COR, contact radius, COR migration and soft tissue.

The contact point is fixed on the upper arm (the paper's assumption). At the start
(calibration) pose — readings ``(phi0, theta0)``, ``d_l = 0`` — the interface is at
``P0 = device.contact_points(side, phi0, theta0, 0, l_init)`` in the KCF, so the contact radius
is ``r = |P0 - c|`` and, as the arm turns about the COR ``c``, the contact point is
``P(t) = c + r w(t)``. Two human effects break this ideal, each an error source of the
``human`` stage:

- :class:`Migration`: the glenohumeral centre moves with the shoulder girdle as the arm
  elevates, so ``c`` becomes ``c(t)``;
- :class:`SoftTissue`: the cuff deviates from the arm by a small angle ``gamma`` that the soft
  tissue absorbs, and the contact slips along the arm, so ``r`` becomes ``r(t)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from exodesign.device import Side
from exodesign.device.chain import rotate
from exodesign.exceptions import SimulationError
from exodesign.simulate.errors import gauss_markov
from exodesign.simulate.sources import (
    ErrorSource,
    HumanMotion,
    Stage,
    check_magnitude,
    check_positive,
)
from exodesign.typing import FloatArray

if TYPE_CHECKING:
    from exodesign.device import Device


# Ludewig et al. 2004: maximum clavicular elevation 11-15° during arm elevation (midpoint 13°).
CLAVICLE_ELEVATION_DEG = 13.0
# Humeral elevation over which that is reached (assumption: the range the study covered).
HUMERAL_ELEVATION_SPAN_DEG = 120.0
# Sternoclavicular joint to glenohumeral centre (assumption: a typical adult clavicle length).
CLAVICLE_LEVER_MM = 150.0
SUPERIOR_MM_PER_DEG = CLAVICLE_LEVER_MM * math.radians(CLAVICLE_ELEVATION_DEG
                                                       / HUMERAL_ELEVATION_SPAN_DEG)
"""Default superior migration, mm per degree of humeral elevation (≈ 0.28)."""


@dataclass(frozen=True)
class StartPose:
    """The start (calibration) pose of one arm, in the KCF (SI).

    Attributes:
        point: the interface position ``P0`` at readings ``(phi0, theta0, 0)``, m.
        d_phi: derivative of the contact point with respect to ``phi`` there, m/rad.
        d_theta: derivative with respect to ``theta``, m/rad.
        phi_axis: the DOF I axis direction there (unit).
    """

    point: FloatArray
    d_phi: FloatArray
    d_theta: FloatArray
    phi_axis: FloatArray

    @classmethod
    def at(cls, device: Device, side: Side, phi0: float, theta0: float, l_init: float
           ) -> StartPose:
        """Evaluate the chain at readings ``(phi0, theta0, 0)`` (rad) with ``l_init`` (m)."""
        P, J = device.contact_jacobian(side, [phi0], [theta0], [0.0], l_init=l_init)
        ch = device.chain(side)
        axis = rotate(ch.axis_theta, np.array([theta0]), (ch.B_R @ ch.axis_phi)[None, :])[0]
        return cls(point=P[0], d_phi=J[0, :, 0], d_theta=J[0, :, 1], phi_axis=ch.A_R @ axis)

    def radius(self, cor: FloatArray) -> float:
        """Contact radius ``|P0 - c|`` (m) for a COR ``c`` in the KCF (m)."""
        r = float(np.linalg.norm(self.point - cor))
        if r < 1e-3:
            raise SimulationError(f"the COR {np.round(cor * 1e3, 3).tolist()} mm coincides with "
                                  f"the contact point at the start pose: no radius")
        return r


def elevation_deg(directions: FloatArray, up: FloatArray) -> FloatArray:
    """Humeral elevation (degrees): the angle between the arm and the downward vertical."""
    return np.degrees(np.arccos(np.clip(-(directions @ up), -1.0, 1.0)))


@dataclass(frozen=True)
class Migration(ErrorSource):
    """COR migration with arm elevation: the glenohumeral centre rides on the shoulder girdle.

    Linear model: ``c(t) = c + rate × (e(t) - e0)``, with ``e`` the humeral elevation (angle
    between the arm and the downward vertical, degrees) clipped to
    ``[elevation_min_deg, elevation_max_deg]`` and ``e0`` its value at the start pose, so the
    given COR is the COR at the calibration pose. ``rate`` is a torso-frame vector in mm per
    degree, given by its superior, posterior and medial parts.

    Default magnitude: Ludewig et al. (2004, "Three-dimensional clavicular motion during arm
    elevation: reliability and descriptive data", J Orthop Sports Phys Ther 34(3):140-149)
    measured a maximum clavicular elevation of 11-15° relative to the thorax during arm
    elevation (retraction 15-29°). Taking 13° over 120° of humeral elevation (assumed) on a
    150 mm lever from the sternoclavicular joint to the glenohumeral centre (assumed, a typical
    adult clavicle) gives 150 mm × (13/120)° ≈ 0.28 mm superior per degree of elevation. This
    is a moderate value: Rettig et al. (2015, BMC Musculoskelet Disord) report up to 32° of
    clavicular elevation in bilateral abduction. Retraction would add a posterior part (the
    same reasoning gives ≈ 0.48 mm/deg at 22°); it depends on the plane of elevation and is off
    by default.
    """

    kind: ClassVar[str] = "migration"
    order: ClassVar[int] = 10
    stage: ClassVar[Stage] = "human"
    superior_mm_per_deg: float = SUPERIOR_MM_PER_DEG
    posterior_mm_per_deg: float = 0.0
    medial_mm_per_deg: float = 0.0
    elevation_min_deg: float = 0.0
    elevation_max_deg: float = HUMERAL_ELEVATION_SPAN_DEG

    def __post_init__(self) -> None:
        for name in ("superior_mm_per_deg", "posterior_mm_per_deg", "medial_mm_per_deg"):
            check_magnitude(self.kind, name, getattr(self, name), signed=True)
        check_magnitude(self.kind, "elevation_min_deg", self.elevation_min_deg)
        check_magnitude(self.kind, "elevation_max_deg", self.elevation_max_deg)
        if not self.elevation_min_deg < self.elevation_max_deg <= 180:
            raise SimulationError(f"error source {self.kind!r}: need 0 <= elevation_min_deg < "
                                  f"elevation_max_deg <= 180, got {self.elevation_min_deg}, "
                                  f"{self.elevation_max_deg}")

    def perturb_human(self, motion: HumanMotion, rng: np.random.Generator,
                      notes: dict[str, Any]) -> HumanMotion:
        """Move the COR with the elevation."""
        up = motion.torso_to_kcf @ np.array([0.0, 1.0, 0.0])
        lo, hi = self.elevation_min_deg, self.elevation_max_deg
        e = np.clip(elevation_deg(motion.directions, up), lo, hi)
        e0 = float(np.clip(elevation_deg(motion.start[None, :], up)[0], lo, hi))
        rate = motion.anatomical(-self.posterior_mm_per_deg, self.superior_mm_per_deg,
                                 -self.medial_mm_per_deg) * 1e-3
        shift = (e - e0)[:, None] * rate
        notes["migration_max_mm"] = float(np.linalg.norm(shift, axis=1).max() * 1e3)
        return replace(motion, cor=motion.cor + shift)


@dataclass(frozen=True)
class SoftTissue(ErrorSource):
    """Soft tissue under the cuff: angular deviation ``gamma`` and contact slip.

    Reading of the paper's ``gamma`` (Ott et al. 2025, Fig. 1: the relative angular deviation
    between the human and the interface, absorbed by the soft tissue): the geometric deviation
    of the exo link from the arm is absorbed without moving the contact point (the paper's
    assumption); on top of it the cuff rocks on the tissue by a random angle ``gamma(t)``, a
    stationary Gauss-Markov process with SD ``gamma_deg`` and correlation time ``tau_s``
    started at 0 at the first sample. The measured point sits ``lever_mm`` above the tissue
    pivot, so a rock by ``gamma`` moves it by ``lever_mm × sin(gamma)`` along the arm (the
    sideways part keeps the point on the sphere to first order and is left out). The contact
    also slips along the arm: a random walk from 0 whose SD at the end of the trial is
    ``slip_mm``. Both change the contact radius: ``r(t) = r + lever sin(gamma(t)) + slip(t)``.
    """

    kind: ClassVar[str] = "soft-tissue"
    order: ClassVar[int] = 20
    stage: ClassVar[Stage] = "human"
    gamma_deg: float = 2.0
    lever_mm: float = 20.0
    tau_s: float = 1.0
    slip_mm: float = 0.0

    def __post_init__(self) -> None:
        for name in ("gamma_deg", "lever_mm", "tau_s", "slip_mm"):
            check_magnitude(self.kind, name, getattr(self, name))
        check_positive(self.kind, "tau_s", self.tau_s)

    def perturb_human(self, motion: HumanMotion, rng: np.random.Generator,
                      notes: dict[str, Any]) -> HumanMotion:
        """Change the radius by the rocking cuff and the slip."""
        t = motion.time
        n = t.size
        eps = rng.standard_normal((2, n))
        dt = np.diff(t, prepend=t[0])
        gamma = gauss_markov(t, math.radians(self.gamma_deg), self.tau_s, eps[0], start=0.0)
        span = float(t[-1] - t[0]) if n > 1 else 1.0
        steps = np.sqrt(dt / span) * self.slip_mm * 1e-3 * eps[1]
        steps[0] = 0.0
        slip = np.cumsum(steps)
        notes["gamma_rms_deg"] = float(np.degrees(np.sqrt(np.mean(gamma ** 2))))
        notes["slip_end_mm"] = float(slip[-1] * 1e3)
        radius = motion.radius + self.lever_mm * 1e-3 * np.sin(gamma) + slip
        return replace(motion, radius=radius)


@dataclass(frozen=True)
class CuffSlip(ErrorSource):
    """One slip of the cuff: for ``duration_s`` the contact sits ``step_mm`` further out.

    The cuff slides along the arm (the wearer bumped it, or it rode up over a muscle) and is
    pushed back a moment later: the contact radius steps by ``step_mm`` at a time drawn
    uniformly within the middle 80 % of the trial and steps back after ``duration_s``. The
    realised start is in the truth (``slip_start_s``). A fit sees a stretch of samples that
    disagrees with the rest (:func:`~exodesign.cor.covariance.outlying_block`).
    """

    kind: ClassVar[str] = "cuff-slip"
    order: ClassVar[int] = 21
    stage: ClassVar[Stage] = "human"
    step_mm: float = 3.0
    duration_s: float = 2.0

    def __post_init__(self) -> None:
        check_magnitude(self.kind, "step_mm", self.step_mm, signed=True)
        check_magnitude(self.kind, "duration_s", self.duration_s)

    def perturb_human(self, motion: HumanMotion, rng: np.random.Generator,
                      notes: dict[str, Any]) -> HumanMotion:
        """Step the radius out and back."""
        t = motion.time
        t0, t1 = float(t[0]), float(t[-1])
        start = t0 + (t1 - t0) * (0.1 + 0.8 * float(rng.uniform()))
        on = (t >= start) & (t < start + self.duration_s)
        notes["slip_start_s"] = start
        return replace(motion, radius=motion.radius + self.step_mm * 1e-3 * on)

