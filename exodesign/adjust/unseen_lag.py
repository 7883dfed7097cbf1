"""Whether a slide lag the trials' motion cannot show would cost the plan a move's worth.

On a motion that circles one way a lag of the slide behind the arm (a compliant cuff, a
filtered channel) is, to first order, a shift of the fitted COR, and the fit cannot see it
(:mod:`exodesign.cor.selfcal`). Each such fit keeps how far 10 ms of lag
(:data:`~exodesign.cor.quality.UNSEEN_LAG_PROBE`) would move its COR
(``quality.unseen_lag_vector``; :attr:`~exodesign.adjust.cors.Cor.unseen_lag` when that is
more than the COR's SD along it). Whether it matters is a question about the plan, not the
fit: the plan is made again with every such COR moved by its shift, one way and the other (a
lag, or a channel that leads), and the plan made for the measured CORs is judged there against
the plan of the same kind made for the moved ones (:func:`side_regret`, per shoulder, by the
plan's own objective). :func:`lag_warning` speaks only when a shoulder would do worse by at
least the gain worth a move (``recommend``'s ``min_gain``, 1 mm by default; 0: any cost). A
lag that changes no instruction, or flips one between two notches about equally near the
target, is not worth a word.

Trials combined into one COR (``fit --repeat``, the demo's final plans) carry no shift: the
combination does not keep it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from exodesign.adjust.cors import Cor
from exodesign.adjust.instructions import changed_axes
from exodesign.adjust.objective import evaluate_setting
from exodesign.adjust.result import Adjustment
from exodesign.adjust.targets import side_targets
from exodesign.cor.quality import UNSEEN_LAG_PROBE
from exodesign.device import Device, Side
from exodesign.exceptions import AdjustmentError, SolverError

TOLERANCE = 1e-9
"""Slack (m) on the comparison with ``min_gain``, as ``recommend``'s own gain rules."""

Cors = Mapping[Side, tuple[Cor, ...]]


def shifted(cors: Cors, sign: float) -> dict[Side, tuple[Cor, ...]] | None:
    """The CORs with each unseen-lag shift added ``sign`` times; ``None`` if none has one."""
    if not any(c.unseen_lag is not None for cs in cors.values() for c in cs):
        return None
    return {side: tuple(c if c.unseen_lag is None else dataclasses.replace(
        c, position=c.position + sign * c.unseen_lag, unseen_lag=None) for c in cs)
        for side, cs in cors.items()}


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


def side_regret(device: Device, adj: Adjustment, other: Adjustment) -> dict[Side, float]:
    """Per shoulder, how much worse ``adj``'s plan is than ``other``'s like plan, m.

    Both settings (:func:`like_for_like`) are judged on ``other``'s CORs (the shifted ones) by
    ``adj``'s objective (with ``robust`` the two plans may have been chosen by different ones).
    """
    targets = {s: side_targets(device, s, cs, other.current) for s, cs in other.cors.items()}
    ours, theirs = (evaluate_setting(device, adj.objective, s, targets)[1]
                    for s in like_for_like(adj, other))
    return {side: ours[side] - theirs[side] for side in ours}


def lag_warning(device: Device, adj: Adjustment, cors: Cors,
                replan: Callable[[Any], Adjustment], worth: float) -> str | None:
    """A warning when an unseen slide lag would cost a shoulder of ``adj`` ``worth`` (m).

    ``replan`` makes the same plan (same options) for other CORs (side → CORs). For each
    sign of the lag, the plan for the shifted CORs is made and ``adj``'s plan judged against
    its like there (:func:`side_regret`); the warning names the costliest shoulder, the lag's
    sign and the axes the other plan moves otherwise. ``None`` when no COR has an unseen-lag
    shift beyond its SD, or no shoulder would lose at least ``worth`` (any cost when 0).
    """
    worst: tuple[float, float, Side, list[str]] | None = None
    for sign in (1.0, -1.0):
        other = shifted(cors, sign)
        if other is None:
            return None
        try:
            plan = replan(other)
        except (AdjustmentError, SolverError):
            continue  # no plan for the shifted CORs: nothing to compare
        for side, cost in side_regret(device, adj, plan).items():
            if cost > TOLERANCE and cost >= worth - TOLERANCE and (
                    worst is None or cost > worst[0]):
                worst = (cost, sign, side, changed_axes(device.axes, *like_for_like(adj, plan)))
    if worst is None:
        return None
    cost, sign, side, moved = worst
    size = max(float(np.linalg.norm(c.unseen_lag)) for cs in cors.values() for c in cs
               if c.unseen_lag is not None)
    what = "lag" if sign > 0 else "lead (a channel ahead of the arm)"
    moved_text = ", ".join(moved) if moved else "the same scales"
    return (f"a slide lag the trials' motion cannot show could cost the {side} shoulder "
            f"{cost * 1e3:.1f} mm with this plan: with {UNSEEN_LAG_PROBE * 1e3:g} ms of {what} "
            f"(the COR moved by up to {size * 1e3:.2f} mm) a plan that moves {moved_text} "
            f"otherwise would "
            f"do better; if the cuff or the channel may lag, record with a motion that turns "
            f"back (spiral-return), which measures the lag, or state --lag-sd-ms")
