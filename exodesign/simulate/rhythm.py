"""A shoulder that moves as published shoulder kinematics say: the scapulohumeral rhythm.

The glenohumeral centre rides on the scapula and clavicle. As the arm elevates it rises, moves
medially and — depending on the plane of elevation — backwards or forwards; the rise is not
linear in the elevation and does not stop at 120°. :class:`ShoulderRhythm` moves the COR as

    Δc(e, p) = s(e) · (−a(p), v, −m)         (anterior, superior, lateral parts, mm)

with ``e`` the humeral elevation (the arm's angle from the downward vertical, degrees), ``p``
the plane of elevation (0° frontal: abduction; 90° sagittal: flexion), ``v`` and ``m`` the
superior and medial slopes and ``a(p) = a_frontal cos² p + a_sagittal sin² p`` the posterior
slope, all in mm per degree at 90° of elevation. The shape ``s(e)`` (degrees) makes every slope
grow exponentially with the elevation, by the factor ``exp(steepening)`` per 100°:
``ds/de = exp(steepening (e − 90) / 100)``. ``Δc`` is taken relative to the start pose, so
the given COR is the one at the calibration pose (as for the linear
:class:`~exodesign.simulate.shoulder.Migration`).

Magnitudes, and where they come from. Issue 20 of this repository summarises published
thoracoscapular kinematics (arm elevation in the frontal and sagittal planes, inverse
kinematics of a scapulothoracic model): the glenohumeral centre rises by roughly 0.5–0.8 mm
per degree of humeral elevation between 40° and 140°, with a medial part of 0.2–0.4 mm/deg and
an anterior–posterior part that differs between the planes, on a curve that steepens at high
elevation. Ludewig et al. (2009, "Motion of the shoulder complex during multiplanar humeral
elevation", J Bone Joint Surg Am 91(2):378-389) measured the clavicle's elevation and
retraction and the scapula's rotations in the frontal, scapular and sagittal planes, with
retraction larger in abduction than in flexion. The defaults take the middle of those ranges
(superior 0.55, medial 0.3, posterior 0.2 mm/deg in the frontal plane and −0.1 in the
sagittal, steepening 0.5: slopes 0.75× at 40° and 1.28× at 140°). With ``random=True`` each
trial draws its own person uniformly within the ranges :data:`SPREAD` (superior 0.3–0.8,
medial 0–0.4, posterior 0–0.3 frontal and −0.3–0 sagittal, steepening 0.2–0.8) and records
the draw in the truth. These shapes are the mock-up's assumption, not a fitted model; the
fit's own migration model (:mod:`exodesign.cor.migration`) is written apart from it on purpose
(linear in the elevation), so that the benchmarks can show the fit being wrong.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, ClassVar

import numpy as np

from exodesign.exceptions import SimulationError
from exodesign.simulate.shoulder import elevation_deg
from exodesign.simulate.sources import ErrorSource, HumanMotion, Stage, check_magnitude
from exodesign.typing import FloatArray

SPREAD: dict[str, tuple[float, float]] = {
    "superior_mm_per_deg": (0.3, 0.8),
    "medial_mm_per_deg": (0.0, 0.4),
    "posterior_frontal_mm_per_deg": (0.0, 0.3),
    "posterior_sagittal_mm_per_deg": (-0.3, 0.0),
    "steepening": (0.2, 0.8),
}
"""Person-to-person ranges a random rhythm is drawn from (uniformly; module docstring)."""


def rhythm_shape(e_deg: FloatArray, steepening: float) -> FloatArray:
    """``s(e)`` (degrees): ``∫₀^e exp(steepening (x − 90) / 100) dx`` (closed form)."""
    e = np.asarray(e_deg, dtype=float)
    if abs(steepening) < 1e-9:
        return e
    k = steepening / 100.0
    return (np.exp(k * (e - 90.0)) - math.exp(-90.0 * k)) / k


def plane_of_elevation_deg(directions: FloatArray, up: FloatArray, anterior: FloatArray
                           ) -> FloatArray:
    """Plane of elevation (degrees, 0 frontal, 90 sagittal) of unit arm directions (n, 3).

    The angle of the arm's horizontal part from the lateral direction towards anterior;
    ``up`` and ``anterior`` are unit vectors, the lateral one completes them.
    """
    d = np.asarray(directions, dtype=float)
    a = d @ anterior
    horizontal = d - np.outer(d @ up, up) - np.outer(a, anterior)
    lateral = np.linalg.norm(horizontal, axis=1)
    return np.degrees(np.arctan2(a, lateral))


@dataclass(frozen=True)
class ShoulderRhythm(ErrorSource):
    """COR migration with elevation *and* plane of elevation, non-linear (module docstring).

    Attributes:
        superior_mm_per_deg: superior slope at 90° elevation, mm/deg.
        medial_mm_per_deg: medial slope at 90°, mm/deg.
        posterior_frontal_mm_per_deg: posterior slope at 90° in the frontal plane, mm/deg.
        posterior_sagittal_mm_per_deg: the same in the sagittal plane (negative: anterior).
        steepening: log of the slopes' growth per 100° of elevation.
        random: draw every magnitude per trial from :data:`SPREAD` (the fields are then
            ignored).
    """

    kind: ClassVar[str] = "shoulder-rhythm"
    order: ClassVar[int] = 11
    stage: ClassVar[Stage] = "human"
    superior_mm_per_deg: float = 0.55
    medial_mm_per_deg: float = 0.3
    posterior_frontal_mm_per_deg: float = 0.2
    posterior_sagittal_mm_per_deg: float = -0.1
    steepening: float = 0.5
    random: bool = False

    def __post_init__(self) -> None:
        for name in SPREAD:
            check_magnitude(self.kind, name, getattr(self, name), signed=True)
        if abs(self.steepening) > 3.0:
            raise SimulationError(f"error source {self.kind!r}: steepening must be within "
                                  f"±3 (a factor of e³ per 100°), got {self.steepening!r}")
        if not isinstance(self.random, bool):
            raise SimulationError(f"error source {self.kind!r}: random must be true or "
                                  f"false, got {self.random!r}")

    def person(self, rng: np.random.Generator) -> dict[str, float]:
        """The magnitudes of this trial: the fields, or a draw from :data:`SPREAD`."""
        if not self.random:
            return {name: float(getattr(self, name)) for name in SPREAD}
        return {name: float(rng.uniform(lo, hi)) for name, (lo, hi) in SPREAD.items()}

    def perturb_human(self, motion: HumanMotion, rng: np.random.Generator,
                      notes: dict[str, Any]) -> HumanMotion:
        """Move the COR with the elevation and its plane."""
        who = self.person(rng)
        up = motion.torso_to_kcf @ np.array([0.0, 1.0, 0.0])
        anterior = motion.torso_to_kcf @ np.array([1.0, 0.0, 0.0])
        dirs = np.vstack([motion.start[None, :], motion.directions])
        e = elevation_deg(dirs, up)
        p = np.radians(plane_of_elevation_deg(dirs, up, anterior))
        s = rhythm_shape(e, who["steepening"])
        post = (who["posterior_frontal_mm_per_deg"] * np.cos(p) ** 2
                + who["posterior_sagittal_mm_per_deg"] * np.sin(p) ** 2)
        parts = np.stack([-post * s, who["superior_mm_per_deg"] * s,
                          -who["medial_mm_per_deg"] * s], axis=1) * 1e-3
        basis = np.stack([motion.anatomical(1.0, 0.0, 0.0), motion.anatomical(0.0, 1.0, 0.0),
                          motion.anatomical(0.0, 0.0, 1.0)], axis=0)
        shift = parts @ basis
        shift = shift[1:] - shift[0]
        notes["rhythm"] = who
        notes["migration_max_mm"] = float(np.linalg.norm(shift, axis=1).max() * 1e3)
        return replace(motion, cor=motion.cor + shift)
