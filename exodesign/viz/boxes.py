"""The adjustment box of one arm: every KCF origin the adjustment ranges can reach.

For prismatic adjustment axes the KCF origin is affine in the setting, so the box of settings
(``lo <= q <= hi`` on the axes that move this arm) maps to a parallelepiped in the torso frame
(a rectangle-sided box for the default device, whose sliders are along the torso axes). Its
corners are the KCF origins at the corners of the settings box, computed by Pinocchio forward
kinematics of the device model. Redesigned ranges may lie outside the device's URDF limits, so
the forward kinematics here does not check the setting against them.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from exodesign.device import Device, Side
from exodesign.device.kinematics import kinematics
from exodesign.exceptions import DeviceError
from exodesign.typing import FloatArray

Ranges = Mapping[str, tuple[float, float]]


def as_range_map(ranges: Any) -> dict[str, tuple[float, float]]:
    """Ranges as ``{axis: (lo, hi)}`` (SI).

    From a mapping, or from an object with ``names``, ``lower`` and ``upper`` (such as
    :class:`exodesign.redesign.Ranges`).
    """
    if ranges is None:
        return {}
    if isinstance(ranges, Mapping):
        return {str(k): (float(v[0]), float(v[1])) for k, v in ranges.items()}
    try:
        return {str(n): (float(lo), float(hi))
                for n, lo, hi in zip(ranges.names, ranges.lower, ranges.upper, strict=True)}
    except (AttributeError, TypeError, ValueError) as exc:
        raise DeviceError(f"ranges must map axis names to (lo, hi) or have names, lower and "
                          f"upper, got {type(ranges).__name__}") from exc


def kcf_origin_at(device: Device, side: Side, values: Mapping[str, float]) -> FloatArray:
    """KCF origin of ``side`` in the torso frame (m) for axis values (SI), limits not checked.

    Axes missing from ``values`` take their centred value. The device's KCF kinematics
    (:func:`exodesign.device.kinematics`) computes it.
    """
    q = np.array([float(values.get(a.name, a.centre)) for a in device.axes])
    return kinematics(device).origins(q)[side].copy()


@dataclass(frozen=True)
class AdjustmentBox:
    """The reachable KCF origins of one arm, as a parallelepiped in the torso frame (m).

    Attributes:
        side: the arm.
        axes: the axes that span it (those moving this arm with a non-empty range).
        ranges: ``{axis: (lo, hi)}`` SI, for ``axes``.
        corners: (2**k, 3) KCF origins at the corners; corner ``i`` has axis ``j`` at its upper
            bound when bit ``j`` of ``i`` is set.
        edges: pairs of corner indices joined by an edge.
        quads: the faces, four corner indices each, in order around the face.
    """

    side: Side
    axes: tuple[str, ...]
    ranges: Mapping[str, tuple[float, float]]
    corners: FloatArray
    edges: tuple[tuple[int, int], ...]
    quads: tuple[tuple[int, int, int, int], ...]

    @property
    def lower(self) -> FloatArray:
        """Smallest torso coordinates of the box (3,), m."""
        return np.asarray(self.corners.min(axis=0))

    @property
    def upper(self) -> FloatArray:
        """Largest torso coordinates of the box (3,), m."""
        return np.asarray(self.corners.max(axis=0))

    @property
    def segments(self) -> FloatArray:
        """The edges as segments (m, 2, 3), m."""
        if not self.edges:
            return np.zeros((0, 2, 3))
        return np.stack([self.corners[[i, j]] for i, j in self.edges])


def adjustment_box(device: Device, side: Side, ranges: Ranges | Any = None) -> AdjustmentBox:
    """The adjustment box of ``side`` for ``ranges`` (default: the device's own ranges).

    Args:
        device: the device.
        side: ``right`` or ``left``.
        ranges: ``{axis: (lo, hi)}`` in SI (m, rad) for some or all axes, or a redesign's
            ``Ranges`` (``names``, ``lower``, ``upper``); axes left out keep the device's range.

    Raises:
        DeviceError: an unknown axis, or a range with ``lo > hi`` or a non-finite bound.
    """
    given = as_range_map(ranges)
    full: dict[str, tuple[float, float]] = {}
    for name, (lo, hi) in given.items():
        device.axis(name)
        if not (np.isfinite(lo) and np.isfinite(hi)) or lo > hi:
            raise DeviceError(f"range of axis {name!r} must be finite with lo <= hi, "
                              f"got [{lo}, {hi}]")
    for a in device.axes_for(side):
        lo, hi = given.get(a.name, (a.lower, a.upper))
        if hi > lo:
            full[a.name] = (float(lo), float(hi))
    names = tuple(full)
    k = len(names)
    base = {n: 0.5 * (lo + hi) for n, (lo, hi) in given.items()}
    corners = []
    for i in range(2 ** k):
        values = dict(base)
        for j, n in enumerate(names):
            values[n] = full[n][(i >> j) & 1]
        corners.append(kcf_origin_at(device, side, values))
    edges = tuple((i, i | (1 << j)) for i in range(2 ** k) for j in range(k) if not i >> j & 1)
    quads = []
    for p, r in itertools.combinations(range(k), 2):
        for i in range(2 ** k):
            if not (i >> p & 1 or i >> r & 1):
                quads.append((i, i | 1 << p, i | 1 << p | 1 << r, i | 1 << r))
    return AdjustmentBox(side=side, axes=names, ranges=full, corners=np.array(corners),
                         edges=edges, quads=tuple(quads))
