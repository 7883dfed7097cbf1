"""Named motion protocols: generators of arm directions over a trial.

Every protocol starts at a *start pose* given as device readings (``start_phi_deg``,
``start_theta_deg``; ``d_l = 0``). That pose is the calibration pose: the interface is strapped
on there and the slide is zeroed, so it fixes the contact radius ``r = |P0 - c|`` and the start
arm direction ``w0 = (P0 - c) / r`` (see :mod:`exodesign.simulate.motion`). The protocol then
moves the arm about the shoulder COR; the contact point is ``P(t) = c + r w(t)``.

The 3D protocols start by default in the scapular plane (``theta = 30°``, arm horizontal,
``phi = 0``), in the middle of the default device's reading ranges; ``start_theta_deg=0`` starts
in the frontal plane (all readings zero). The planar protocol starts with the arm pointing
forward (``theta = 90°``), so that its plane of motion is the KCF's X-Y plane, the plane of the
paper's 2D mock-up presets (:func:`exodesign.simulate.paper_grid_2d`).

Observability is the protocol's business, not hidden: points on one circle (:class:`Cone`)
leave the COR unobservable along the cone axis, points in one plane (:class:`Planar`) along the
plane normal. The trial's ground truth records that axis (``cone_axis_kcf``,
``plane_normal_kcf``) so a study can show it.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import asdict, dataclass
from typing import Any, ClassVar

import numpy as np
import numpy.typing as npt

from exodesign.exceptions import SimulationError
from exodesign.simulate.motion import ArmFrame, Motion, slerp_path
from exodesign.typing import FloatArray

GOLDEN_ANGLE = math.pi * (3.0 - math.sqrt(5.0))


def _check(cls: str, name: str, value: float, lo: float, hi: float, *, integer: bool = False
           ) -> None:
    ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
    if ok and integer:
        ok = float(value).is_integer()
    if not ok or not lo <= value <= hi:
        kind = "an integer" if integer else "a number"
        raise SimulationError(f"protocol {cls!r}: {name} must be {kind} in [{lo:g}, {hi:g}], "
                              f"got {value!r}")


@dataclass(frozen=True, kw_only=True)
class Protocol(ABC):
    """A motion protocol: arm directions over normalised time, from a start (calibration) pose.

    Attributes:
        start_phi_deg: ``phi`` reading of the start pose, degrees.
        start_theta_deg: ``theta`` reading of the start pose, degrees.
    """

    name: ClassVar[str]
    description: ClassVar[str]
    start_phi_deg: float = 0.0
    start_theta_deg: float = 30.0

    def __post_init__(self) -> None:
        _check(self.name, "start_phi_deg", self.start_phi_deg, -180, 180)
        _check(self.name, "start_theta_deg", self.start_theta_deg, -180, 180)

    def params(self) -> dict[str, Any]:
        """The protocol's parameters (display units), for the trial's ground truth."""
        return asdict(self)

    def motion(self, s: npt.ArrayLike, frame: ArmFrame) -> Motion:
        """Arm directions (n, 3) and segment labels at normalised times ``s`` in [0, 1]."""
        sa = np.asarray(s, dtype=float).reshape(-1)
        return self._motion(sa, frame)

    def axes(self, frame: ArmFrame) -> dict[str, list[float]]:
        """Directions a study needs to know (e.g. an unobservable axis), unit vectors in the KCF."""
        return {}

    @abstractmethod
    def _motion(self, s: FloatArray, frame: ArmFrame) -> Motion: ...

    @staticmethod
    def _one_segment(w: FloatArray) -> Motion:
        return Motion(w, np.zeros(w.shape[0], dtype=np.int64))


@dataclass(frozen=True, kw_only=True)
class PaperCircle(Protocol):
    """The paper's field-study motion: the stretched arm circles through markers.

    Reading of Ott et al. (2025, Sect. 5.1): "a circular motion defined by markers ... in a
    100° spherical sector". Here the sector is the cone of 100° apex angle (half-angle 50°)
    centred on the start pose; ``n_markers`` markers sit evenly on its rim. The arm goes from
    the start pose out to the first marker, from marker to marker along great-circle arcs (the
    shortest path of a stretched arm, so the path dips slightly inside the rim between
    markers) for ``laps`` laps, then back to the start, at constant angular speed (the
    metronome). The radial legs and the dips are all that make the COR observable along the
    sector's axis: with many markers the motion tends to a pure cone.
    """

    name: ClassVar[str] = "paper-circle"
    description: ClassVar[str] = ("the paper's circular arm motion through markers on the rim "
                                  "of a 100° spherical sector")
    half_angle_deg: float = 50.0
    n_markers: int = 8
    laps: int = 2

    def __post_init__(self) -> None:
        super().__post_init__()
        _check(self.name, "half_angle_deg", self.half_angle_deg, 1, 89)
        _check(self.name, "n_markers", self.n_markers, 3, 360, integer=True)
        _check(self.name, "laps", self.laps, 1, 100, integer=True)

    def _motion(self, s: FloatArray, frame: ArmFrame) -> Motion:
        n, laps = int(self.n_markers), int(self.laps)
        psi = 2 * np.pi * np.arange(n) / n
        markers = frame.polar(np.full(n, math.radians(self.half_angle_deg)), psi)
        ring = np.concatenate([np.tile(markers, (laps, 1)), markers[:1]])
        way = np.concatenate([frame.start[None], ring, frame.start[None]])
        w, arc = slerp_path(way, s)
        seg = np.where((arc == 0) | (arc == len(way) - 2), -1, (arc - 1) // n)
        return Motion(w, seg.astype(np.int64))


@dataclass(frozen=True, kw_only=True)
class Cap(Protocol):
    """Directions spread uniformly (by area) over a spherical cap around the start direction.

    A deterministic golden-angle (Fibonacci) point set: sample ``k`` of ``n`` lies at angle
    ``rho_k`` from the start with ``cos(rho_k)`` uniform in ``[cos(half_angle), 1]`` and
    azimuth ``k × 137.5°``. Consecutive samples jump across the cap: a point-set protocol for
    estimator studies, not a continuous human motion.
    """

    name: ClassVar[str] = "cap"
    description: ClassVar[str] = "directions uniform by area over a spherical cap (point set)"
    half_angle_deg: float = 40.0

    def __post_init__(self) -> None:
        super().__post_init__()
        _check(self.name, "half_angle_deg", self.half_angle_deg, 1, 89)

    def _motion(self, s: FloatArray, frame: ArmFrame) -> Motion:
        k = np.arange(s.size)
        c = 1.0 - (1.0 - math.cos(math.radians(self.half_angle_deg))) * (k + 0.5) / s.size
        return self._one_segment(frame.polar(np.arccos(c), k * GOLDEN_ANGLE))


@dataclass(frozen=True, kw_only=True)
class Spiral(Protocol):
    """An Archimedean spiral from the start direction out to a cap's rim.

    ``rho(s) = half_angle × s`` and azimuth ``psi(s) = 2π × turns × s``: a continuous motion
    that covers the cap, so the COR is observable in every direction.
    """

    name: ClassVar[str] = "spiral"
    description: ClassVar[str] = "a spiral from the start pose out to the rim of a cap (default)"
    half_angle_deg: float = 50.0
    turns: float = 5.0

    def __post_init__(self) -> None:
        super().__post_init__()
        _check(self.name, "half_angle_deg", self.half_angle_deg, 1, 89)
        _check(self.name, "turns", self.turns, 0.5, 1000)

    def _motion(self, s: FloatArray, frame: ArmFrame) -> Motion:
        rho = math.radians(self.half_angle_deg) * s
        return self._one_segment(frame.polar(rho, 2 * np.pi * self.turns * s))


@dataclass(frozen=True, kw_only=True)
class SpiralReturn(Protocol):
    """The spiral out to the rim and back along it to the start, turning the other way.

    ``u(s) = (1 − cos 2π s) / 2`` (0 → 1 → 0), ``rho = half_angle × u``, azimuth
    ``psi = 2π × turns × u``: ``turns`` turns each way. The arm starts from rest, slows to a
    stop at the rim and turns back, as an arm does: a motion that reversed instantly (the
    first version, ``u = 1 − |2 s − 1|``) had a kink no cuff follows, and a lag fitted across
    it left a misfit at the turn that the time blocks saw as scatter (the median reported SD
    was then 2.5 times the median error, ``benchmarks/results/cor_coverage.md`` at commit
    f28a25e). On a one-way spiral or circle a lag of the slide behind the arm
    (a compliant cuff, a filtered channel) is, to first order, a rotation of the COR about the
    motion's axis, and no fit can tell the two apart; turning back reverses that rotation, so
    the lag is measured and the COR freed of it.
    """

    name: ClassVar[str] = "spiral-return"
    description: ClassVar[str] = ("a spiral out to the rim and back, turning the other way "
                                  "(a slide lag becomes measurable)")
    half_angle_deg: float = 50.0
    turns: float = 2.5

    def __post_init__(self) -> None:
        super().__post_init__()
        _check(self.name, "half_angle_deg", self.half_angle_deg, 1, 89)
        _check(self.name, "turns", self.turns, 0.5, 1000)

    def _motion(self, s: FloatArray, frame: ArmFrame) -> Motion:
        u = 0.5 * (1.0 - np.cos(2.0 * np.pi * s))
        rho = math.radians(self.half_angle_deg) * u
        return self._one_segment(frame.polar(rho, 2 * np.pi * self.turns * u))


@dataclass(frozen=True, kw_only=True)
class FigureEight(Protocol):
    """A figure-eight (1:2 Lissajous curve) centred on the start direction.

    Tangent coordinates ``forward = width × sin(2π c s)``, ``up = height × sin(4π c s)`` with
    ``c`` = ``cycles``; the lobes lie forward and backward of the start pose.
    """

    name: ClassVar[str] = "figure-eight"
    description: ClassVar[str] = "a figure-eight (1:2 Lissajous) around the start pose"
    width_deg: float = 50.0
    height_deg: float = 30.0
    cycles: float = 2.0

    def __post_init__(self) -> None:
        super().__post_init__()
        _check(self.name, "width_deg", self.width_deg, 1, 89)
        _check(self.name, "height_deg", self.height_deg, 1, 89)
        _check(self.name, "cycles", self.cycles, 0.25, 1000)

    def _motion(self, s: FloatArray, frame: ArmFrame) -> Motion:
        fwd = math.radians(self.width_deg) * np.sin(2 * np.pi * self.cycles * s)
        up = math.radians(self.height_deg) * np.sin(4 * np.pi * self.cycles * s)
        return self._one_segment(frame.direction(up, fwd))


@dataclass(frozen=True, kw_only=True)
class Planar(Protocol):
    """The 2D mock-up: the arm rotates about one axis only, parallel to DOF I (``phi``).

    The arm turns about the DOF I axis direction of the start pose through the COR, by
    ``half_angle × sin(2π × cycles × s)``: ``theta`` stays at its start value and the contact
    points stay in one plane (normal ``plane_normal_kcf`` in the ground truth), so the COR
    component along that normal is not observable. The default start points the arm forward
    (``theta = 90°``): the plane of motion is then the KCF's X-Y plane.
    """

    name: ClassVar[str] = "planar"
    description: ClassVar[str] = "the 2D mock-up: rotation about the DOF I axis only (phi)"
    start_theta_deg: float = 90.0
    half_angle_deg: float = 50.0
    cycles: float = 2.0

    def __post_init__(self) -> None:
        super().__post_init__()
        _check(self.name, "half_angle_deg", self.half_angle_deg, 0.5, 179)
        _check(self.name, "cycles", self.cycles, 0.25, 1000)

    def axes(self, frame: ArmFrame) -> dict[str, list[float]]:
        """The plane normal (the DOF I axis): the COR is not observable along it."""
        return {"plane_normal_kcf": frame.phi_axis.tolist()}

    def _motion(self, s: FloatArray, frame: ArmFrame) -> Motion:
        beta = math.radians(self.half_angle_deg) * np.sin(2 * np.pi * self.cycles * s)
        return self._one_segment(frame.about_phi_axis(beta))


@dataclass(frozen=True, kw_only=True)
class Cone(Protocol):
    """A pure cone: the arm circles at a fixed angle around the start direction.

    All contact points lie on one circle, so the COR is NOT observable along the cone axis
    (``cone_axis_kcf`` in the ground truth). The start pose is the cone's axis and is not
    itself a sample.
    """

    name: ClassVar[str] = "cone"
    description: ClassVar[str] = "a pure cone: points on one circle (COR unobservable on its axis)"
    half_angle_deg: float = 30.0
    turns: float = 3.0

    def __post_init__(self) -> None:
        super().__post_init__()
        _check(self.name, "half_angle_deg", self.half_angle_deg, 1, 89)
        _check(self.name, "turns", self.turns, 0.1, 1000)

    def axes(self, frame: ArmFrame) -> dict[str, list[float]]:
        """The cone axis: the COR is not observable along it."""
        return {"cone_axis_kcf": frame.start.tolist()}

    def _motion(self, s: FloatArray, frame: ArmFrame) -> Motion:
        rho = np.full(s.size, math.radians(self.half_angle_deg))
        return self._one_segment(frame.polar(rho, 2 * np.pi * self.turns * s))


@dataclass(frozen=True, kw_only=True)
class Segments(Protocol):
    """Small angular segments: short spirals around several centres, joined by transits.

    Segment 0 is centred on the start pose, the others evenly on a ring at
    ``sector_half_angle`` around it (tangent coordinates of the start frame). Each segment is a
    spiral of ``segment_half_angle`` with ``turns`` turns (observable on its own, weakly);
    transits (label ``-1``) take ``transit_fraction`` of the trial. This is the input of
    segment-wise COR fits (the paper averaged the CORs of small segments).
    """

    name: ClassVar[str] = "segments"
    description: ClassVar[str] = "small spiral segments around several centres (segment labels)"
    n_segments: int = 7
    sector_half_angle_deg: float = 35.0
    segment_half_angle_deg: float = 10.0
    turns: float = 2.0
    transit_fraction: float = 0.2

    def __post_init__(self) -> None:
        super().__post_init__()
        _check(self.name, "n_segments", self.n_segments, 1, 100, integer=True)
        _check(self.name, "sector_half_angle_deg", self.sector_half_angle_deg, 0, 80)
        _check(self.name, "segment_half_angle_deg", self.segment_half_angle_deg, 0.5, 45)
        _check(self.name, "turns", self.turns, 0.5, 100)
        _check(self.name, "transit_fraction", self.transit_fraction, 0, 0.9)

    def _motion(self, s: FloatArray, frame: ArmFrame) -> Motion:
        m = int(self.n_segments)
        ring = math.radians(self.sector_half_angle_deg)
        psi = 2 * np.pi * np.arange(m - 1) / max(m - 1, 1)
        centres = np.concatenate([[[0.0, 0.0]], np.stack([ring * np.cos(psi),
                                                          ring * np.sin(psi)], 1)])
        transit = self.transit_fraction if m > 1 else 0.0
        seg_len = (1.0 - transit) / m
        tr_len = transit / (m - 1) if m > 1 else 0.0
        w = np.empty((s.size, 3))
        label = np.empty(s.size, dtype=np.int64)
        small = math.radians(self.segment_half_angle_deg)

        def spiral(j: int, u: FloatArray) -> FloatArray:
            rho, ph = small * u, 2 * np.pi * self.turns * u
            return frame.direction(centres[j, 0] + rho * np.cos(ph),
                                   centres[j, 1] + rho * np.sin(ph))

        t0 = 0.0
        for j in range(m):
            if j > 0:  # transit from the end of segment j-1 to the centre of segment j
                mask = (s >= t0) & (s < t0 + tr_len)
                if mask.any():
                    way = np.concatenate([spiral(j - 1, np.ones(1)),
                                          frame.direction(*centres[j])])
                    w[mask], _ = slerp_path(way, (s[mask] - t0) / tr_len)
                    label[mask] = -1
                t0 += tr_len
            end = t0 + seg_len
            mask = (s >= t0) & ((s < end) if j < m - 1 else (s <= 1.0))
            w[mask] = spiral(j, np.clip((s[mask] - t0) / seg_len, 0.0, 1.0))
            label[mask] = j
            t0 = end
        return Motion(w, label)


PROTOCOLS: dict[str, type[Protocol]] = {
    p.name: p for p in (Spiral, PaperCircle, Cap, FigureEight, SpiralReturn, Planar, Segments,
                        Cone)
}
"""Protocol name → class (call it with keyword parameters); each has a ``description``."""

DEFAULT_PROTOCOL = Spiral.name


def make_protocol(protocol: str | Protocol, **params: Any) -> Protocol:
    """A protocol from its name (with keyword parameters) or a protocol object as is.

    Raises:
        SimulationError: unknown name, unknown or bad parameter, parameters given with an
            object.
    """
    if isinstance(protocol, Protocol):
        if params:
            raise SimulationError(f"protocol parameters {sorted(params)} given with a protocol "
                                  f"object; set them on the object instead")
        return protocol
    if not isinstance(protocol, str) or protocol not in PROTOCOLS:
        raise SimulationError(f"unknown protocol {protocol!r}; protocols are "
                              f"{', '.join(PROTOCOLS)}")
    cls = PROTOCOLS[protocol]
    known = set(cls.__dataclass_fields__)
    unknown = sorted(set(params) - known)
    if unknown:
        raise SimulationError(f"protocol {protocol!r}: unknown parameter(s) {', '.join(unknown)}; "
                              f"parameters are {', '.join(sorted(known))}")
    return cls(**params)


PAPER_MOCKUPS: dict[str, Protocol] = {
    "paper-2d": Planar(half_angle_deg=14.5),
    "paper-3d": Spiral(half_angle_deg=7.9),
}
"""The seed paper's mock-up motions, keyed by their error preset (a reading of Ott et al. 2025).

The paper moved the mock-ups by hand "at moderate velocities" and, because of sensor noise,
fitted the circle (2D) or sphere (3D) to "multiple measurement points ... recorded and
interpolated throughout a small angular range" (Sect. 4.2); it does not give the range. Here:

- ``paper-2d``: the 2D mock-up swings about DOF I only, back and forth twice through
  ± ``half_angle_deg`` about the horizontal zero plane (the :class:`Planar` protocol, link
  along X at zero angle, as the paper's presets);
- ``paper-3d``: the 3D mock-up is moved over a small spherical cap around the start pose (a
  :class:`Spiral` out to ``half_angle_deg``), both DOFs moving.

The half-angles are the calibrated quantity: with the ``paper-2d`` / ``paper-3d`` error presets
and the default 1000 samples they make a Kasa fit of the raw points reproduce the paper's mean
errors (``benchmarks/calibrate_paper_presets.py``). These are not registry entries: pass the
object, ``simulate_trial(..., protocol=PAPER_MOCKUPS["paper-3d"], errors="paper-3d")``.
"""
