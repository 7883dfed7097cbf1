"""Whether a slide lag the trials' motion cannot show would change the plan.

On a motion that circles one way a lag of the slide behind the arm (a compliant cuff, a
filtered channel) is, to first order, a shift of the fitted COR, and the fit cannot see it
(:mod:`exodesign.cor.selfcal`). Each such fit keeps how far 10 ms of lag would move its COR
(``quality.unseen_lag_vector``; :attr:`~exodesign.adjust.cors.Cor.unseen_lag` when that is
more than the COR's SD along it). Whether it matters is a question about the plan, not the
fit: the plan is made again with every such COR moved by its shift, one way and the other (a
lag, or a channel that leads), and :func:`lag_warning` names the axes whose recommended
setting would then differ. A lag that changes no instruction is not worth a word.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from exodesign.adjust.cors import Cor
from exodesign.adjust.result import Adjustment
from exodesign.device import Device, Side
from exodesign.exceptions import AdjustmentError, SolverError

LAG_PROBE_MS = 10.0
"""The slide lag, ms, whose shift the fits keep (``exodesign.cor.sensor_ml.LAG_PROBE``)."""

Cors = Mapping[Side, tuple[Cor, ...]]


def shifted(cors: Cors, sign: float) -> dict[Side, tuple[Cor, ...]] | None:
    """The CORs with each unseen-lag shift added ``sign`` times; ``None`` if none has one."""
    if not any(c.unseen_lag is not None for cs in cors.values() for c in cs):
        return None
    return {side: tuple(c if c.unseen_lag is None else dataclasses.replace(
        c, position=c.position + sign * c.unseen_lag, unseen_lag=None) for c in cs)
        for side, cs in cors.items()}


def changed_axes(device: Device, a: Mapping[str, float], b: Mapping[str, float]) -> list[str]:
    """The axes (device order) whose values differ between two settings."""
    return [ax.name for ax in device.axes
            if abs(float(a.get(ax.name, 0.0)) - float(b.get(ax.name, 0.0))) > 1e-9]


def lag_warning(device: Device, adj: Adjustment, cors: Cors,
                replan: Callable[[Any], Adjustment]) -> str | None:
    """A warning when an unseen slide lag would change ``adj``'s recommended setting.

    ``replan`` makes the same plan (same options) for other CORs (side → CORs). ``None``
    when no COR has an unseen-lag shift beyond its SD, or when neither shift changes the
    recommended setting.
    """
    moved: set[str] = set()
    for sign in (1.0, -1.0):
        other = shifted(cors, sign)
        if other is None:
            return None
        try:
            plan = replan(other)
        except (AdjustmentError, SolverError):
            continue  # no plan for the shifted CORs: nothing to compare
        moved.update(changed_axes(device, adj.setting, plan.setting))
    if not moved:
        return None
    size = max(float(np.linalg.norm(c.unseen_lag)) for cs in cors.values() for c in cs
               if c.unseen_lag is not None)
    names = ", ".join(a.name for a in device.axes if a.name in moved)
    return (f"a slide lag the trials' motion cannot show would change this plan: "
            f"{LAG_PROBE_MS:g} ms of lag either way moves the COR by up to {size * 1e3:.2f} mm "
            f"and the recommended {names}; if the cuff or the channel may lag, record with a "
            f"motion that turns back (spiral-return), which measures the lag, or state "
            f"--lag-sd-ms")
