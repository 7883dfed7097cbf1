"""The on-body answers of a study: who fits without taking the device off, and how well.

A wearer is *accommodated on-body* when some setting of the axes adjustable while worn
(``on_body = true`` in the spec) fits them, with every other axis left at the current setting
(by default centred: the notch nearest the middle of its range). Such a wearer is accommodated
by the full ranges too, so ``needs_doffing = full - on_body`` is the share that fits only after
the device is taken off to move an off-body axis (the back height of the default device).

Misalignment statistics are over subjects, weighted as the fractions are: ``mean``, and
percentiles by the inverse of the weighted distribution function (the smallest misalignment
whose cumulative weight reaches the level).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from exodesign.exceptions import DeviceError
from exodesign.redesign.accommodation import Accommodation, Accommodator
from exodesign.redesign.ranges import Ranges, snap
from exodesign.typing import FloatArray


def centred(acc: Accommodator, ranges: Ranges) -> FloatArray:
    """The centred setting of ``ranges`` (on a notch of stepped axes), SI, (n,)."""
    mid = 0.5 * (ranges.lower + ranges.upper)
    step = acc.kcf.step
    k = np.where(step > 0, np.round((mid - ranges.lower) / np.where(step > 0, step, 1.0)), 0.0)
    return np.asarray(np.where(step > 0, ranges.lower + k * step, mid))


def on_body_ranges(acc: Accommodator, ranges: Ranges | None = None,
                   setting: Mapping[str, float] | None = None) -> Ranges:
    """``ranges`` with every axis not adjustable while worn held at the current setting.

    Args:
        acc: the population against the device (its axes say which are on-body).
        ranges: the ranges (default: the device's).
        setting: axis → current value, SI, for held axes (default: centred); a stepped axis's
            value must be on its notches, within the range.

    Raises:
        DeviceError: an unknown axis, or a held value off the range or its notches.
    """
    r = snap(acc.kcf, ranges or acc.ranges())
    q = centred(acc, r)
    for name, value in (setting or {}).items():
        if name not in r.names:
            raise DeviceError(f"setting: unknown axis {name!r}; axes are {', '.join(r.names)}")
        j = r.names.index(name)
        a = acc.kcf.axes[j]
        shown = f"{a.to_display(value):g} {a.unit}"
        if not (math.isfinite(value) and r.lower[j] - 1e-12 <= value <= r.upper[j] + 1e-12):
            raise DeviceError(f"setting of axis {name!r} = {shown} is outside its range "
                              f"[{a.to_display(r.lower[j]):g}, {a.to_display(r.upper[j]):g}] "
                              f"{a.unit}")
        if a.step > 0 and abs((value - r.lower[j]) / a.step
                              - round((value - r.lower[j]) / a.step)) > 1e-6:
            raise DeviceError(f"setting of axis {name!r} = {shown} is between notches (step "
                              f"{a.to_display(a.step):g} {a.unit} from "
                              f"{a.to_display(r.lower[j]):g} {a.unit})")
        q[j] = value
    lo, hi = r.lower.copy(), r.upper.copy()
    for j, a in enumerate(acc.kcf.axes):
        if not a.on_body:
            lo[j] = hi[j] = q[j]
    return snap(acc.kcf, Ranges(r.names, lo, hi))


def on_body_accommodation(acc: Accommodator, ranges: Ranges | None = None,
                          setting: Mapping[str, float] | None = None) -> Accommodation:
    """Accommodation with the off-body axes held (see :func:`on_body_ranges`)."""
    return acc.evaluate(on_body_ranges(acc, ranges, setting))


def weighted_quantile(values: FloatArray, weight: FloatArray, level: float) -> float:
    """The smallest value whose cumulative weight reaches ``level`` (0 < level <= 1)."""
    order = np.argsort(values, kind="stable")
    cum = np.cumsum(weight[order])
    k = int(np.searchsorted(cum, level * cum[-1] * (1.0 - 1e-12), side="left"))
    return float(values[order][min(k, values.size - 1)])


def misalignment_stats(acc: Accommodation) -> dict[str, float]:
    """``{mean, p50, p95}`` of the best worst-side misalignment, mm (weighted)."""
    mm = acc.misalignment * 1e3
    w = acc.weight
    return {"mean": float(np.sum(w * mm) / np.sum(w)),
            "p50": weighted_quantile(mm, w, 0.5), "p95": weighted_quantile(mm, w, 0.95)}
