"""What-ifs on the scales: another notch pitch, an axis made adjustable while worn, longer ranges.

:func:`what_if` returns the modified :class:`~exodesign.device.Device` (same kinematics, other
adjustment axes); everything downstream (accommodation, the on-body answers, the redesign and its
Pareto front, export) then runs on it unchanged. Order: ranges first, then pitches (a pitch must
divide its axis's new range), then on-body flags. Notches run from each range's lower end.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Mapping

from exodesign.device import Device
from exodesign.exceptions import DeviceError


def what_if(device: Device, *, step: Mapping[str, float] | None = None,
            on_body: Iterable[str] = (),
            ranges: Mapping[str, tuple[float, float]] | None = None) -> Device:
    """``device`` with some scales changed (SI: m for sliders, rad for rotary axes).

    Args:
        device: the device.
        step: axis → new notch pitch (> 0); it must divide the axis's range.
        on_body: axes made adjustable while the device is worn.
        ranges: axis → new ``(lower, upper)``; must contain the centred setting's neighbourhood
            as any range does: finite with ``lower < upper``.

    Returns:
        The modified device (the original is unchanged).

    Raises:
        DeviceError: an unknown axis, a pitch that is not positive or does not divide the range,
            a range that is not a finite interval.
    """
    axes = {a.name: a for a in device.axes}

    def known(name: str, what: str) -> str:
        if name not in axes:
            raise DeviceError(f"{what}: unknown axis {name!r}; axes are "
                              f"{', '.join(device.axis_names)}")
        return name

    for name, (lo, hi) in (ranges or {}).items():
        a = axes[known(name, "range")]
        if not (math.isfinite(lo) and math.isfinite(hi)) or lo >= hi:
            raise DeviceError(f"range of axis {name!r}: [{a.to_display(lo):g}, "
                              f"{a.to_display(hi):g}] {a.unit} must be finite with lower < upper")
        axes[name] = dataclasses.replace(a, lower=float(lo), upper=float(hi),
                                         step=_fit_step(a.step, float(lo), float(hi), name,
                                                        a.unit, a.scale, given=False)
                                         if name not in (step or {}) else 0.0)
    for name, value in (step or {}).items():
        a = axes[known(name, "step")]
        if not (math.isfinite(value) and value > 0):
            raise DeviceError(f"step of axis {name!r} must be > 0, got "
                              f"{a.to_display(value):g} {a.unit}")
        axes[name] = dataclasses.replace(a, step=_fit_step(value, a.lower, a.upper, name, a.unit,
                                                           a.scale, given=True))
    for name in on_body:
        a = axes[known(name, "on-body")]
        axes[name] = dataclasses.replace(a, on_body=True)
    return device.with_axes([axes[n] for n in device.axis_names])


def _fit_step(step: float, lo: float, hi: float, name: str, unit: str, scale: float, *,
              given: bool) -> float:
    """``step`` when it divides ``hi - lo``, else an error (the pitch must divide the range)."""
    if step <= 0:
        return step
    n = (hi - lo) / step
    if abs(n - round(n)) > 1e-6:
        what = "step" if given else "the axis's step"
        raise DeviceError(f"axis {name!r}: {what} {step * scale:g} {unit} does not divide the "
                          f"range [{lo * scale:g}, {hi * scale:g}] {unit}; give a range that is "
                          f"a whole number of steps, or another step")
    return step
