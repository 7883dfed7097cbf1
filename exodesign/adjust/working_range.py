"""Align for the work, not for the trial: the centre averaged over a working range of elevation.

A fit of a human shoulder gives its time-averaged centre ``c0`` at the trial's mean arm
elevation ``ē_t`` and, where the motion determined it, the migration rate ``m`` (m/rad) of the
linear model of :mod:`exodesign.cor.migration`: ``c(e) = c0 + m (e − ē_t)``. Work done with the
arm between ``LO`` and ``HI`` of elevation (taken uniformly over the range) sees the centre move
along ``m``; the static setting that serves it best puts the KCF origin at the centre averaged
over the range,

    c̄ = c0 + m (ē_w − ē_t),    ē_w = (LO + HI) / 2,

and even there the centre passes by at a distance ``‖m‖ |e − ē_w|``: the **floor**, what no
static setting can remove, has RMS ``‖m‖ (HI − LO) / √12`` and maximum ``‖m‖ (HI − LO) / 2``
over the range (the misalignment at any static ``o`` has RMS ``√(‖o − c̄‖² + floor²)``).

Where the rate comes from: the fit's (axes it did not keep count as zero), its SDs added to
the target's covariance as ``(ē_w − ē_t)² σ_m²`` (the rate's correlation with ``c0`` is not
kept by a fit and is left out); for a human shoulder whose fit kept no rate (the default fit
holds it at the literature's nominal, :data:`~exodesign.cor.migration.NOMINAL_MM_PER_DEG`),
the literature's
(:data:`~exodesign.cor.migration.NOMINAL_RATE_MM_PER_DEG` superior, SDs
:data:`~exodesign.cor.migration.RATE_RMS_MM_PER_DEG`), with a warning; for a ``rigid``
shoulder (a mock-up) none: its centre does not move. The linear model has no term in the plane
of elevation, so a working plane would not change the target and is not taken.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from exodesign.adjust.cors import Cor
from exodesign.device import Side
from exodesign.exceptions import AdjustmentError
from exodesign.typing import FloatArray

_PER_DEG = 180.0 / math.pi * 1e-3  # mm/deg -> m/rad
SQRT12 = math.sqrt(12.0)


def prior_rate() -> tuple[FloatArray, FloatArray]:
    """The literature's migration rate and its SDs (3,) m/rad in the KCF (x, y superior, z)."""
    from exodesign.cor.migration import NOMINAL_RATE_MM_PER_DEG, RATE_RMS_MM_PER_DEG

    rate = np.array([0.0, NOMINAL_RATE_MM_PER_DEG, 0.0]) * _PER_DEG
    return rate, np.asarray(RATE_RMS_MM_PER_DEG, dtype=float) * _PER_DEG


@dataclass(frozen=True)
class WorkingRange:
    """A range of humeral elevation the device is aligned for, rad (``0 <= low < high <= π``)."""

    low: float
    high: float

    @classmethod
    def from_deg(cls, low_deg: float, high_deg: float) -> WorkingRange:
        """From degrees; refuses a range outside 0–180° or with ``low >= high``."""
        lo, hi = float(low_deg), float(high_deg)
        if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo < hi <= 180.0):
            raise AdjustmentError(f"working range: expected LO:HI degrees of elevation with "
                                  f"0 <= LO < HI <= 180, got {lo:g}:{hi:g}")
        return cls(math.radians(lo), math.radians(hi))

    @property
    def mean(self) -> float:
        """The range's mean elevation ``ē_w``, rad."""
        return 0.5 * (self.low + self.high)

    @property
    def span(self) -> float:
        """``HI − LO``, rad."""
        return self.high - self.low

    def to_deg(self) -> list[float]:
        """``[LO, HI]`` in degrees."""
        return [round(math.degrees(self.low), 9) + 0.0, round(math.degrees(self.high), 9) + 0.0]


def floor(rate: FloatArray, working: WorkingRange) -> tuple[Any, Any]:
    """``(rms, max)`` misalignment (m) over the range that no static setting removes.

    Args:
        rate: the migration rate (3,) m/rad (floats back), or several (..., 3) (arrays back).
        working: the working range.
    """
    speed = np.linalg.norm(np.asarray(rate, dtype=float), axis=-1)
    return speed * working.span / SQRT12, speed * working.span / 2.0


@dataclass(frozen=True)
class CorTarget:
    """One COR moved to its working-range centre.

    Attributes:
        label: the COR's label.
        trial_elevation: the trial's mean arm elevation ``ē_t``, rad.
        rate: the migration rate used (3,) m/rad (KCF).
        rate_source: ``fit``, ``prior`` (the literature's) or ``rigid`` (no migration).
        shift: ``rate (ē_w − ē_t)`` (3,) m, added to the fitted centre.
        floor_rms: the floor's RMS over the range, m.
        floor_max: its maximum, m.
    """

    label: str
    trial_elevation: float
    rate: FloatArray
    rate_source: str
    shift: FloatArray
    floor_rms: float
    floor_max: float


def retarget(cor: Cor, working: WorkingRange) -> tuple[Cor, CorTarget, list[str]]:
    """The COR at the working range's centre, what it took and the warnings.

    Raises:
        AdjustmentError: the COR has no trial behind it (its trial's elevation is unknown).
    """
    if cor.elevation_mean is None:
        raise AdjustmentError(f"{cor.label}: a working range needs the trial's arm elevation: "
                              f"give the trial (--trial) or its fit saved by 'exodesign fit "
                              f"--json' (field 'trial_elevation_mean_deg'), not a bare COR")
    notes = []
    if cor.shoulder == "rigid":
        rate, sd, source = np.zeros(3), np.zeros(3), "rigid"
    elif cor.migration is None:
        rate, sd = prior_rate()
        source = "prior"
        sds = ", ".join(f"{a} {v / _PER_DEG:.2f}" for a, v in zip("xyz", sd, strict=True))
        notes.append(f"{cor.label}: the fit kept no migration rate; the working range uses the "
                     f"literature's {rate[1] / _PER_DEG:.2f} mm/deg superior (SD {sds} mm/deg, "
                     f"in the target's covariance)")
    else:
        rate = np.asarray(cor.migration, dtype=float)
        sd = np.zeros(3) if cor.migration_sd is None else np.asarray(cor.migration_sd, float)
        source = "fit"
    delta = working.mean - cor.elevation_mean
    shift = rate * delta
    position = cor.position + shift
    if cor.observable is not None:
        position = cor.observable @ (cor.observable.T @ position)
    cov = cor.covariance
    if cov is not None:
        extra = np.diag((sd * delta) ** 2)
        if cor.observable is not None:
            proj = cor.observable @ cor.observable.T
            extra = proj @ extra @ proj
        cov = np.asarray(cov) + extra
    rms, worst = floor(rate, working)
    moved = dataclasses.replace(cor, position=position, covariance=cov)
    return moved, CorTarget(cor.label, float(cor.elevation_mean), rate, source, shift,
                            float(rms), float(worst)), notes


@dataclass(frozen=True)
class WorkingRangeResult:
    """What aligning for a working range did, per side (SI)."""

    working: WorkingRange
    targets: Mapping[Side, tuple[CorTarget, ...]]

    def side_floor(self, side: Side) -> tuple[float, float]:
        """``(rms, max)`` floor of a side, m (RMS / maximum over its CORs' floors)."""
        ts = self.targets[side]
        rms = math.sqrt(sum(t.floor_rms ** 2 for t in ts) / len(ts))
        return rms, max(t.floor_max for t in ts)

    def to_json(self, sides: tuple[Side, ...]) -> dict[str, Any]:
        """The ``adjust --json`` keys: ``working_range_deg``, ``misalignment_floor_mm``, ...

        One side: numbers; both sides: ``{side: value}``.
        """
        def mm(v: float) -> float:
            return round(float(v) * 1e3, 6) + 0.0

        def per_side(f: Any) -> Any:
            if len(sides) == 1:
                return f(sides[0])
            return {s: f(s) for s in sides}

        def detail(s: Side) -> list[dict[str, Any]]:
            return [{"label": t.label,
                     "trial_elevation_mean_deg": round(math.degrees(t.trial_elevation), 6) + 0.0,
                     "migration_mm_per_deg": [round(float(v) / _PER_DEG, 6) + 0.0
                                              for v in t.rate],
                     "rate_source": t.rate_source,
                     "target_shift_mm": [mm(v) for v in t.shift]} for t in self.targets[s]]

        return {
            "working_range_deg": self.working.to_deg(),
            "misalignment_floor_mm": per_side(lambda s: mm(self.side_floor(s)[0])),
            "misalignment_floor_max_mm": per_side(lambda s: mm(self.side_floor(s)[1])),
            "working_range": {s: detail(s) for s in sides},
        }


def retarget_all(cors: Mapping[Side, tuple[Cor, ...]], working: WorkingRange
                 ) -> tuple[dict[Side, tuple[Cor, ...]], WorkingRangeResult, list[str]]:
    """:func:`retarget` every COR of every side."""
    out: dict[Side, tuple[Cor, ...]] = {}
    targets: dict[Side, tuple[CorTarget, ...]] = {}
    notes: list[str] = []
    for side, cs in cors.items():
        moved = [retarget(c, working) for c in cs]
        out[side] = tuple(m[0] for m in moved)
        targets[side] = tuple(m[1] for m in moved)
        notes += [n for m in moved for n in m[2]]
    return out, WorkingRangeResult(working, targets), notes
