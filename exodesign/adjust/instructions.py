"""Instructions a person follows on the device's scales.

One line per axis that moves, in the spec's order, e.g.
``right width: move from notch 4 (0 mm) to notch 7 (+15 mm), outward``. Notches count from 0 at
the lower end of the scale (:meth:`AdjustmentAxis.notch`); continuous axes give the value only.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from exodesign.device import AdjustmentAxis, Side

_OPPOSITE = {
    "up": "down", "forward": "backward", "outward": "inward", "anterior": "posterior",
    "superior": "inferior", "lateral": "medial", "right": "left", "longer": "shorter",
    "wider": "narrower", "clockwise": "counter-clockwise", "positive": "negative",
    "out": "in", "open": "close", "raise": "lower", "extend": "retract",
}
_OPPOSITE.update({v: k for k, v in list(_OPPOSITE.items())})
_CHANGE_TOL = 1e-9
WORSE_TOL = 1e-6
"""A side counts as made worse when its misalignment grows by more than this, m (1 µm)."""


def negative_direction(positive: str) -> str:
    """The words for a negative change, given the words for a positive one."""
    key = positive.strip().lower()
    if key in _OPPOSITE:
        return _OPPOSITE[key]
    return f"opposite to {positive}"


def format_value(axis: AdjustmentAxis, value: float, stepped: bool) -> str:
    """A setting as read on the scale: ``+15 mm``, ``0 mm``, ``-2.5 deg``."""
    v = axis.to_display(value)
    v = round(v, 6) if stepped and axis.step > 0 else round(v, 1)
    if v == 0:
        return f"0 {axis.unit}"
    return f"{v:+g} {axis.unit}"


def format_position(axis: AdjustmentAxis, value: float, stepped: bool) -> str:
    """``notch 7 (+15 mm)`` on a stepped scale, ``+12.3 mm`` on a continuous one."""
    text = format_value(axis, value, stepped)
    notch = axis.notch(value) if stepped else None
    return f"notch {notch} ({text})" if notch is not None else text


def move_line(axis: AdjustmentAxis, before: float, after: float, stepped: bool) -> str:
    """One instruction: ``right width: move from notch 4 (0 mm) to notch 7 (+15 mm), outward``."""
    direction = axis.positive if after > before else negative_direction(axis.positive)
    return (f"{axis.label}: move from {format_position(axis, before, stepped)} to "
            f"{format_position(axis, after, stepped)}, {direction}")


def changed_axes(axes: Sequence[AdjustmentAxis], before: Mapping[str, float],
                 after: Mapping[str, float]) -> list[str]:
    """The axes (in ``axes`` order) whose values differ between two settings (missing: 0)."""
    return [a.name for a in axes
            if abs(float(after.get(a.name, 0.0)) - float(before.get(a.name, 0.0))) > _CHANGE_TOL]


def moves(axes: Sequence[AdjustmentAxis], before: Mapping[str, float],
          after: Mapping[str, float], stepped: bool, only: set[str] | None = None) -> list[str]:
    """Instruction lines for every axis (of ``only``, if given) that changes."""
    out = []
    for a in axes:
        if only is not None and a.name not in only:
            continue
        if abs(after[a.name] - before[a.name]) > _CHANGE_TOL:
            out.append(move_line(a, before[a.name], after[a.name], stepped))
    return out


def worse_sides(before: Mapping[Side, float], after: Mapping[Side, float], plan: str) -> list[str]:
    """One line per side the plan leaves more misaligned than before (misalignments in m).

    ``after`` holds the sides the plan was made for; e.g. ``this on-body plan makes the right
    shoulder worse: 40.3 mm now, 46.1 mm after (the left goes from 34.8 to 8.0 mm)``.
    """
    out = []
    for side, a in after.items():
        b = before[side]
        if a <= b + WORSE_TOL:
            continue
        others = [f"the {o} goes from {before[o] * 1e3:.1f} to {after[o] * 1e3:.1f} mm"
                  for o in after if o != side]
        why = f" ({'; '.join(others)})" if others else ""
        out.append(f"this {plan} plan makes the {side} shoulder worse: {b * 1e3:.1f} mm now, "
                   f"{a * 1e3:.1f} mm after{why}")
    return out


def expected_worse(before: Mapping[Side, float], after: Mapping[Side, float], plan: str,
                   expected: bool) -> list[str]:
    """One line per side the plan is expected to leave worse than not moving (m).

    ``before`` and ``after`` are the values a decision compares: the expected true misalignment
    under the fit's covariance when ``expected``, else the misalignment at the estimated COR.
    """
    how = "expected under the fit's covariance" if expected else "at the estimated COR"
    return [f"the {plan} plan is expected to leave the {side} shoulder worse than not moving: "
            f"{before[side] * 1e3:.1f} mm now, {a * 1e3:.1f} mm after ({how})"
            for side, a in after.items() if a > before[side] + WORSE_TOL]


def plan_instructions(axes: Sequence[AdjustmentAxis], current: Mapping[str, float],
                      on_body: Mapping[str, float], full: Mapping[str, float], *,
                      recommend_full: bool, gain_mm: float, min_gain_mm: float,
                      stepped: bool, objective: str = "") -> list[str]:
    """The steps of the recommended plan, the on-body plan first.

    Args:
        axes: the device's axes, in instruction order.
        current: the current setting (SI).
        on_body: the best setting using only axes adjustable while worn (SI).
        full: the best setting using every axis (SI).
        recommend_full: whether taking the device off pays (the full plan is recommended).
        gain_mm: how much the full plan improves on the on-body one, mm.
        min_gain_mm: the gain that justifies taking the device off, mm.
        stepped: whether positions are notches.
        objective: the objective the gain is measured in (``rms``, ``mean``, ``worst``), named
            in the text when given.
    """
    unit = f" mm ({objective} misalignment)" if objective else " mm"
    worn = {a.name for a in axes if a.on_body}
    off = {a.name for a in axes if not a.on_body}
    off_moves = moves(axes, current, full, stepped, off)
    if recommend_full and off_moves:
        labels = ", ".join(a.label for a in axes
                           if a.name in off and abs(full[a.name] - current[a.name]) > _CHANGE_TOL)
        lines = [f"take the device off to adjust {labels} (gains {gain_mm:.1f}{unit} over the "
                 f"best on-body plan):", *off_moves, "put the device back on, then:"]
        lines += moves(axes, current, full, stepped, worn)
        return lines
    lines = moves(axes, current, on_body, stepped, worn)
    if not lines:
        lines = ["leave every scale where it is: this is already the best reachable on-body "
                 "setting"]
    if off_moves:
        labels = ", ".join(a.label for a in axes
                           if a.name in off and abs(full[a.name] - current[a.name]) > _CHANGE_TOL)
        lines.append(f"(taking the device off to adjust {labels} would gain only "
                     f"{gain_mm:.2f}{unit}, less than {min_gain_mm:g} mm: not worth it)")
    return lines
