"""Whether a slide lag the trials' motion cannot show would change the plan.

On a motion that circles one way a lag of the slide behind the arm (a compliant cuff, a
filtered channel) is, to first order, a shift of the fitted COR, and the fit cannot see it
(:mod:`exodesign.cor.selfcal`). Each such fit keeps how far 10 ms of lag would move its COR
(``quality.unseen_lag_vector``; :attr:`~exodesign.adjust.cors.Cor.unseen_lag` when that is
more than the COR's SD along it). Whether it matters is a question about the plan, not the
fit: the plan is made again with every such COR moved by its shift, one way and the other (a
lag, or a channel that leads), the plan made for the measured COR is judged there against
it (:func:`regret`), and :func:`lag_warning` speaks only when it would then do worse by at
least the gain worth a move (``recommend``'s ``min_gain``, 1 mm by default). A lag that
changes no instruction, or flips one between two notches equally near the target, is not
worth a word.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from exodesign.adjust.cors import Cor
from exodesign.adjust.objective import evaluate
from exodesign.adjust.result import Adjustment
from exodesign.adjust.targets import side_targets
from exodesign.device import Device, Side
from exodesign.device.kinematics import kinematics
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


def like_for_like(adj: Adjustment, other: Adjustment) -> tuple[dict[str, float],
                                                               dict[str, float]]:
    """The settings of ``adj``'s recommended plan and of ``other``'s plan of the same kind.

    On-body against on-body, full against full (taking the device off is a choice the
    threshold ``min_doff_gain`` makes, not an error); no change against ``other``'s
    recommendation.
    """
    if adj.recommended in ("on_body", "full"):
        return (getattr(adj, adj.recommended).setting,
                getattr(other, adj.recommended).setting)
    return adj.setting, other.setting


def regret(device: Device, adj: Adjustment, other: Adjustment) -> float:
    """How much worse ``adj``'s plan is than ``other``'s like plan under ``other``'s CORs, m.

    Both settings (:func:`like_for_like`) are judged by ``other``'s objective on its own CORs
    (the shifted ones).
    """
    targets = {s: side_targets(device, s, cs, other.current) for s, cs in other.cors.items()}
    origins = kinematics(device).origins

    def value(setting: Mapping[str, float]) -> float:
        q = np.array([setting[a.name] for a in device.axes])
        return evaluate(other.objective, origins(q), targets)[0]

    ours, theirs = like_for_like(adj, other)
    return value(ours) - value(theirs)


def lag_warning(device: Device, adj: Adjustment, cors: Cors,
                replan: Callable[[Any], Adjustment], worth: float) -> str | None:
    """A warning when an unseen slide lag would cost ``adj`` at least ``worth`` (m).

    ``replan`` makes the same plan (same options) for other CORs (side → CORs). For each
    sign of the lag, the plan for the shifted CORs is made and ``adj``'s plan judged against
    its like there (:func:`regret`); the warning names the axes of the plan that would do
    better by at least ``worth`` (the least gain worth a move, ``recommend``'s ``min_gain``).
    A plan that only flips between two notches the target straddles costs nothing and says
    nothing. ``None`` when no COR has an unseen-lag shift beyond its SD, or no shift costs
    that much.
    """
    worst, moved = 0.0, []
    for sign in (1.0, -1.0):
        other = shifted(cors, sign)
        if other is None:
            return None
        try:
            plan = replan(other)
        except (AdjustmentError, SolverError):
            continue  # no plan for the shifted CORs: nothing to compare
        cost = regret(device, adj, plan)
        if cost > worst and cost >= worth and cost > 0:
            worst, moved = cost, changed_axes(device, *like_for_like(adj, plan))
    if not moved:
        return None
    size = max(float(np.linalg.norm(c.unseen_lag)) for cs in cors.values() for c in cs
               if c.unseen_lag is not None)
    return (f"a slide lag the trials' motion cannot show could cost this plan "
            f"{worst * 1e3:.1f} mm: with {LAG_PROBE_MS:g} ms of lag (the COR {size * 1e3:.2f} mm "
            f"away) a plan that moves {', '.join(moved)} otherwise would do better; if the cuff "
            f"or the channel may lag, record with a motion that turns back (spiral-return), "
            f"which measures the lag, or state --lag-sd-ms")
