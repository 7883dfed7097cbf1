"""Adjustment ranges: the value type a redesign changes (one ``[lower, upper]`` per axis).

Ranges are SI (m) in the device's axis order. On a stepped axis a redesigned range keeps the
device's notch grid (notches at ``device lower + k * step``), so its bounds must lie on that
grid: a redesign adds whole notches.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from exodesign.device import AdjustmentAxis
from exodesign.device.affine import AffineKcf
from exodesign.exceptions import DeviceError
from exodesign.typing import FloatArray

_GRID_TOL = 1e-9   # m: how far off a notch a bound may be (rounding of mm values)


@dataclass(frozen=True, eq=False)
class Ranges:
    """One ``[lower, upper]`` range per adjustment axis, SI.

    Attributes:
        names: axis names, in the device's order.
        lower: lower bounds, m, shape (n,).
        upper: upper bounds, m, shape (n,).
    """

    names: tuple[str, ...]
    lower: FloatArray
    upper: FloatArray

    def __post_init__(self) -> None:
        lo = np.asarray(self.lower, dtype=float).reshape(-1).copy()
        hi = np.asarray(self.upper, dtype=float).reshape(-1).copy()
        names = tuple(self.names)
        if lo.shape != (len(names),) or hi.shape != (len(names),):
            raise DeviceError(f"ranges need {len(names)} lower and upper bounds, got "
                              f"{lo.size} and {hi.size}")
        for name, a, b in zip(names, lo, hi, strict=True):
            if not (math.isfinite(a) and math.isfinite(b)) or a > b:
                raise DeviceError(f"range of axis {name!r}: [{a * 1e3:g}, {b * 1e3:g}] mm is "
                                  f"not a finite interval with lower <= upper")
        lo.setflags(write=False)
        hi.setflags(write=False)
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)

    @classmethod
    def of(cls, kcf: AffineKcf) -> Ranges:
        """The device's own ranges."""
        return cls(kcf.names, kcf.lower, kcf.upper)

    @classmethod
    def from_mm(cls, kcf: AffineKcf, ranges_mm: Mapping[str, Sequence[float]]) -> Ranges:
        """Ranges from ``{axis: [lo_mm, hi_mm]}``; axes left out keep the device's range."""
        unknown = sorted(set(ranges_mm) - set(kcf.names))
        if unknown:
            raise DeviceError(f"unknown axis {unknown[0]!r} in ranges; axes are "
                              f"{', '.join(kcf.names)}")
        lo, hi = kcf.lower.copy(), kcf.upper.copy()
        for j, name in enumerate(kcf.names):
            if name in ranges_mm:
                pair = list(ranges_mm[name])
                if len(pair) != 2:
                    raise DeviceError(f"range of axis {name!r} must be [lower_mm, upper_mm]")
                lo[j], hi[j] = float(pair[0]) * 1e-3, float(pair[1]) * 1e-3
        return snap(kcf, cls(kcf.names, lo, hi))

    def extended(self, down: npt.ArrayLike, up: npt.ArrayLike) -> Ranges:
        """These ranges grown by ``down`` below and ``up`` above (m, per axis, >= 0)."""
        d = np.broadcast_to(np.asarray(down, dtype=float), self.lower.shape)
        u = np.broadcast_to(np.asarray(up, dtype=float), self.upper.shape)
        if np.any(d < 0) or np.any(u < 0):
            raise DeviceError("range extensions must be >= 0")
        return Ranges(self.names, self.lower - d, self.upper + u)

    def added(self, base: Ranges) -> tuple[FloatArray, FloatArray]:
        """Travel added below and above ``base`` per axis, m (negative where shrunk)."""
        return base.lower - self.lower, self.upper - base.upper

    def added_travel(self, base: Ranges, weights: npt.ArrayLike | None = None) -> float:
        """Total (optionally weighted) range added over all axes and both ends, m."""
        down, up = self.added(base)
        w = np.ones(len(self.names)) if weights is None else np.asarray(weights, dtype=float)
        return float(w @ (down + up))

    def contains(self, other: Ranges) -> bool:
        """Whether every range of ``other`` lies within these ranges."""
        return bool(np.all(self.lower <= other.lower + _GRID_TOL)
                    and np.all(self.upper >= other.upper - _GRID_TOL))

    def to_mm(self, axes: Sequence[AdjustmentAxis] | None = None) -> dict[str, list[float]]:
        """``{axis: [lower_mm, upper_mm]}`` rounded to 1e-6 (degrees for rotary ``axes``)."""
        scale = [1e3] * len(self.names) if axes is None else [a.scale for a in axes]
        return {n: [round(float(a) * k, 6) + 0.0, round(float(b) * k, 6) + 0.0]
                for n, a, b, k in zip(self.names, self.lower, self.upper, scale, strict=True)}


def snap(kcf: AffineKcf, ranges: Ranges) -> Ranges:
    """``ranges`` with stepped bounds put exactly on the device's notch grid.

    Raises:
        DeviceError: a bound is off the grid by more than 1e-9 m, or the axis names differ.
    """
    if ranges.names != kcf.names:
        raise DeviceError(f"ranges are for axes {', '.join(ranges.names)}, the device has "
                          f"{', '.join(kcf.names)}")
    lo, hi = ranges.lower.copy(), ranges.upper.copy()
    for j, a in enumerate(kcf.axes):
        if a.step <= 0:
            continue
        for arr, which in ((lo, "lower"), (hi, "upper")):
            k = (arr[j] - a.lower) / a.step
            if abs(k - round(k)) * a.step > _GRID_TOL:
                raise DeviceError(
                    f"axis {a.name!r}: {which} bound {arr[j] * 1e3:g} mm is not on the scale's "
                    f"notches ({a.lower * 1e3:g} mm + k × {a.step * 1e3:g} mm)")
            arr[j] = a.lower + round(k) * a.step
    return Ranges(ranges.names, lo, hi)
