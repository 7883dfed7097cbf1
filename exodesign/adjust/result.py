"""What a recommendation returns: plans (settings, residuals, active bounds) and the adjustment."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

from exodesign.adjust.cors import Cor
from exodesign.adjust.instructions import expected_worse, moves, plan_instructions
from exodesign.adjust.objective import Objective
from exodesign.adjust.prediction import Prediction
from exodesign.adjust.prior import CorPrior
from exodesign.adjust.verdict import quality_json
from exodesign.adjust.working_range import WorkingRangeResult
from exodesign.device import AdjustmentAxis, Side

PlanName = Literal["full", "on_body", "none"]


def _mm(v: float) -> float:
    return round(float(v) * 1e3, 6) + 0.0


@dataclass(frozen=True)
class Limit:
    """An active bound: the best setting sits on it and the unconstrained optimum lies beyond.

    Attributes:
        axis: the axis name.
        bound: the bound's value, SI.
        end: ``lower`` or ``upper``.
        needs: how much further than the bound the unconstrained optimum goes, SI (> 0).
    """

    axis: str
    bound: float
    end: Literal["lower", "upper"]
    needs: float

    def text(self, axis: AdjustmentAxis) -> str:
        """``width_right: needs 23 mm beyond +20 mm``."""
        need = round(axis.to_display(self.needs), 1)
        bound = round(axis.to_display(self.bound), 6) + 0.0
        return f"{self.axis}: needs {need:g} {axis.unit} beyond {bound:+g} {axis.unit}"


@dataclass(frozen=True)
class Plan:
    """One plan: the best setting when the axes in ``movable`` may move.

    Attributes:
        name: ``full`` (every axis) or ``on_body`` (axes adjustable while worn).
        setting: axis → recommended absolute value, SI.
        change: axis → change from the current setting, SI.
        residual: side → misalignment after the plan (its CORs aggregated by the objective's
            rule, nominal distances), m.
        residual_cor: side → nominal misalignment of each COR, m.
        value: side → the side's value under the objective (``expected``/``robust`` aware), m.
        objective: the objective's value, m.
        limits: active bounds, with the travel the unconstrained optimum would need.
        movable: the axes this plan may move.
        method: ``enumeration``, ``enumeration + convex``, ``convex`` or ``sequential convex``.
        iterations: convex solves of the sequential method (0 otherwise).
        prediction: side → the true misalignment after the plan under the COR covariance
            (:mod:`~exodesign.adjust.prediction`).
    """

    name: PlanName
    setting: dict[str, float]
    change: dict[str, float]
    residual: dict[Side, float]
    residual_cor: dict[Side, tuple[float, ...]]
    value: dict[Side, float]
    objective: float
    limits: tuple[Limit, ...]
    movable: tuple[str, ...]
    method: str
    iterations: int = 0
    prediction: Mapping[Side, Prediction] = field(default_factory=dict)

    @property
    def at_limit(self) -> tuple[str, ...]:
        """Names of the axes whose bound is active."""
        return tuple(lim.axis for lim in self.limits)

    def notches(self, axes: tuple[AdjustmentAxis, ...]) -> dict[str, int | None]:
        """Axis → notch index of the setting (``None`` for continuous axes)."""
        return {a.name: a.notch(self.setting[a.name]) for a in axes}


@dataclass(frozen=True)
class Adjustment:
    """A recommendation: the on-body plan, the full plan, and which one to follow.

    Attributes:
        axes: the device's adjustment axes (for display units and notches).
        current: the setting the CORs were measured at, SI.
        sides: the sides recommended for.
        objective: the objective used.
        stepped: whether settings are on the scales' notches.
        residual_before: side → misalignment at the current setting, m.
        on_body: the best plan using only axes adjustable while the device is worn.
        full: the best plan using every axis.
        recommended: the plan to follow: ``full`` when it gains at least ``min_doff_gain`` over
            the on-body plan (taking the device off pays), else ``on_body``; ``none`` (leave
            every scale where it is) when every plan is expected to leave a shoulder worse
            than not moving.
        min_doff_gain: that threshold, m.
        instructions: the steps of the recommended plan, for a person at the scales.
        warnings: anything the user must know (held unobservable directions, ...).
        cors: side → the CORs recommended for, with their fits' verdicts.
        prediction_before: side → the true misalignment at the current setting under the COR
            covariance.
        stay: the "no change" plan (the current setting), recommended when ``recommended`` is
            ``none``.
        declined: why a plan was not recommended (a shoulder expected worse), one line each.
        working_range: what aligning for a working range did (the targets' shifts, the floor),
            or ``None`` when aligned for the trial.
        prior: the prior the CORs were combined with (:mod:`~exodesign.adjust.prior`), or
            ``None``.
        min_gain: the least expected gain (m) for which a shoulder was moved.
        min_confidence: the least chance of ending better for which a shoulder was moved.
        uncertainty_requested: the ``uncertainty`` asked for (``robust`` may have given way
            to ``expected``: :func:`~exodesign.adjust.recommend.recommend`'s ``robust_margin``).
    """

    axes: tuple[AdjustmentAxis, ...]
    current: dict[str, float]
    sides: tuple[Side, ...]
    objective: Objective
    stepped: bool
    residual_before: dict[Side, float]
    on_body: Plan
    full: Plan
    recommended: PlanName
    min_doff_gain: float
    instructions: tuple[str, ...]
    warnings: tuple[str, ...] = ()
    cors: Mapping[Side, tuple[Cor, ...]] = field(default_factory=dict)
    prediction_before: Mapping[Side, Prediction] = field(default_factory=dict)
    stay: Plan | None = None
    declined: tuple[str, ...] = ()
    working_range: WorkingRangeResult | None = None
    prior: CorPrior | None = None
    min_gain: float = 0.0
    min_confidence: float = 0.0
    uncertainty_requested: str | None = None

    @property
    def plan(self) -> Plan:
        """The recommended plan."""
        if self.recommended == "none" and self.stay is not None:
            return self.stay
        return self.full if self.recommended == "full" else self.on_body

    @property
    def doffing_gain(self) -> float:
        """How much taking the device off improves the objective, m (≥ 0)."""
        return max(0.0, self.on_body.objective - self.full.objective)

    @property
    def setting(self) -> dict[str, float]:
        """The recommended absolute setting, SI."""
        return self.plan.setting

    @property
    def residual(self) -> dict[Side, float]:
        """Side → misalignment after the recommended plan, m."""
        return self.plan.residual

    def _axis(self, name: str) -> AdjustmentAxis:
        return next(a for a in self.axes if a.name == name)

    def _disp(self, values: dict[str, float]) -> dict[str, float]:
        return {n: round(self._axis(n).to_display(v), 6) + 0.0 for n, v in values.items()}

    def _per_side(self, values: dict[Side, float]) -> float | dict[str, float]:
        if len(self.sides) == 1:
            return _mm(values[self.sides[0]])
        return {s: _mm(v) for s, v in values.items()}

    def plan_dict(self, plan: Plan, instructions: list[str] | None = None) -> dict[str, Any]:
        """One plan as JSON-ready values (mm, degrees for rotary axes)."""
        out: dict[str, Any] = {
            "setting_mm": self._disp(plan.setting),
            "change_mm": self._disp(plan.change),
            "residual_mm": self._per_side(plan.residual),
            "residual_cor_mm": {s: [_mm(v) for v in vs] for s, vs in plan.residual_cor.items()},
            "objective_mm": _mm(plan.objective),
            "at_limit": list(plan.at_limit),
            "needs_beyond_mm": {lim.axis: round(self._axis(lim.axis).to_display(lim.needs), 6)
                                for lim in plan.limits},
            "limits": [lim.text(self._axis(lim.axis)) for lim in plan.limits],
            "notch": plan.notches(self.axes) if self.stepped else
            {a.name: None for a in self.axes},
            "movable": list(plan.movable),
            "method": plan.method,
        }
        if self.objective.uncertainty != "nominal":
            out[f"{self.objective.uncertainty}_mm"] = self._per_side(plan.value)
        if plan.iterations:
            out["iterations"] = plan.iterations
        if plan.prediction:
            out["prediction"] = self._predictions(plan.prediction)
        if instructions is not None:
            out["instructions"] = instructions
        return out

    def _predictions(self, values: Mapping[Side, Prediction]) -> dict[str, Any]:
        if len(self.sides) == 1:
            return values[self.sides[0]].to_json()
        return {s: p.to_json() for s, p in values.items()}

    def worse_notes(self, plan: Plan, label: str) -> list[str]:
        """Why ``plan`` is not to be followed: each shoulder it is expected to leave worse."""
        if not plan.prediction or not self.prediction_before:
            return []
        before = {s: p.decisive for s, p in self.prediction_before.items()}
        after = {s: p.decisive for s, p in plan.prediction.items()}
        expected = any(p.expected is not None for p in plan.prediction.values())
        return expected_worse(before, after, label, expected)

    def to_json(self) -> dict[str, Any]:
        """The ``exodesign adjust --json`` object (docs/cli.md; mm and degrees)."""
        plan = self.plan
        body_moves = moves(self.axes, self.current, self.on_body.setting, self.stepped)
        body_moves = body_moves or ["leave every scale where it is"]
        body_moves += [f"note: {w}" for w in self.worse_notes(self.on_body, "on-body")]
        body = self.plan_dict(self.on_body, body_moves)
        full_moves = plan_instructions(
            self.axes, self.current, self.on_body.setting, self.full.setting,
            recommend_full=True, gain_mm=self.doffing_gain * 1e3,
            min_gain_mm=self.min_doff_gain * 1e3, stepped=self.stepped,
            objective=self.objective.aggregate)
        full_moves += [f"note: {w}" for w in self.worse_notes(self.full, "full")]
        full = self.plan_dict(self.full, full_moves)
        out: dict[str, Any] = {
            "setting_mm": self._disp(plan.setting),
            "change_mm": self._disp(plan.change),
            "residual_mm": self._per_side(plan.residual),
            "at_limit": list(plan.at_limit),
            "instructions": list(self.instructions),
            "needs_beyond_mm": {"on_body": body, "full": full}.get(
                self.recommended, {"needs_beyond_mm": {}})["needs_beyond_mm"],
            "limits": [lim.text(self._axis(lim.axis)) for lim in plan.limits],
            "notch": plan.notches(self.axes) if self.stepped else {a.name: None
                                                                  for a in self.axes},
            "notch_before": {a.name: a.notch(self.current[a.name]) if self.stepped else None
                             for a in self.axes},
            "setting_before_mm": self._disp(self.current),
            "residual_before_mm": self._per_side(self.residual_before),
            "recommended": self.recommended,
            "doffing_gain_mm": _mm(self.doffing_gain),
            "min_doffing_gain_mm": _mm(self.min_doff_gain),
            "min_gain_mm": _mm(self.min_gain),
            "min_confidence": self.min_confidence,
            "on_body": body,
            "full": full,
            "units": {a.name: a.unit for a in self.axes},
            "sides": list(self.sides),
            "objective": self.objective.aggregate,
            "uncertainty": self.objective.uncertainty,
            "uncertainty_requested": self.uncertainty_requested or self.objective.uncertainty,
            "stepped": self.stepped,
            "warnings": list(self.warnings),
            "declined": list(self.declined),
            "cor_quality": {s: [quality_json(c) for c in cs] for s, cs in self.cors.items()},
        }
        if plan.prediction:
            out["prediction"] = self._predictions(plan.prediction)
        if self.prediction_before:
            out["prediction_before"] = self._predictions(self.prediction_before)
        if self.objective.uncertainty == "robust":
            out["confidence"] = self.objective.confidence
        if self.working_range is not None:
            out.update(self.working_range.to_json(self.sides))
        if self.prior is not None:
            out["prior"] = self.prior.to_json()
        return out
