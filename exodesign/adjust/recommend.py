"""``recommend``: the best reachable settings for measured CORs, on-body plan first.

Given the human COR(s) of one or both shoulders, each in its KCF at the current setting, find the
setting of every adjustment axis, within its range (and on its notches when ``stepped``), that
minimises the misalignment objective (:mod:`~exodesign.adjust.objective`). Two plans come back:
the best using only the axes adjustable while the device is worn, and the best using every axis;
the full plan is recommended only when it gains at least ``min_doff_gain`` (taking the device off
must pay). Each plan lists its active bounds with the extra travel the unconstrained optimum would
need: the redesign signal.

Solvers: exact enumeration for stepped axes (:mod:`~exodesign.adjust.discrete`), a convex program
for continuous axes of a prismatic device (:mod:`~exodesign.adjust.continuous`), sequential convex
steps when an axis is rotary (:mod:`~exodesign.adjust.sequential`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from exodesign.adjust.bilateral import AxisSplit, split_axes
from exodesign.adjust.continuous import solve_convex
from exodesign.adjust.cors import CorsInput, as_cors, measured_setting
from exodesign.adjust.discrete import solve_mixed, solve_stepped
from exodesign.adjust.instructions import WORSE_TOL, plan_instructions
from exodesign.adjust.instructions import moves as _moves
from exodesign.adjust.objective import (
    Aggregate,
    Objective,
    Uncertainty,
    evaluate,
    evaluate_setting,
)
from exodesign.adjust.prediction import Prediction, predict
from exodesign.adjust.prior import CorPrior, apply_prior
from exodesign.adjust.result import Adjustment, Limit, Plan, PlanName
from exodesign.adjust.sequential import solve_sequential
from exodesign.adjust.targets import SideTargets, side_targets
from exodesign.adjust.unconstrained import unconstrained_optimum
from exodesign.adjust.unseen_lag import lag_warning
from exodesign.adjust.verdict import verdict_warnings
from exodesign.adjust.working_range import WorkingRange, retarget_all
from exodesign.device import Device, Side
from exodesign.device.kinematics import kinematics, linearise
from exodesign.exceptions import AdjustmentError, DeviceError
from exodesign.typing import FloatArray

MIN_DOFF_GAIN = 1e-3
"""Default gain (m) that justifies taking the device off to adjust an off-body axis."""
MIN_GAIN = 1e-3
"""Default expected gain (m) of a shoulder, under its COR's covariance, that justifies moving
its own scales: a fifth of the default device's 5 mm notch. Below it the true change is a
coin toss: on the sized trials of ``benchmarks/results/adjust_robust.md`` (with the sizing
prior) it cuts the shoulders left worse than not moving from 18.2 to 6.5 %, at nearly the same
mean (6.52 → 6.59 mm)."""
ROBUST_MARGIN = 1e-3
"""Least lowering (m) of its percentile for which the ``robust`` plan is preferred to the
``expected`` one: the least gain's fifth of a notch. Under a Gaussian COR error the two differ
only where notches or ranges bind, and there the percentile's plan bought a twentieth of a
millimetre of stated tail (median 22.64 against 22.69 mm) for +0.59 mm of mean true
misalignment against nominal (the unsized set of ``benchmarks/results/adjust_robust.md``; with
the margin +0.06 mm)."""
MIN_CONFIDENCE = 0.75
"""Default least probability, under the COR's covariance, that moving a shoulder's own scales
leaves it better than not moving (three chances in four). Chosen on tuning trials of its own
(``benchmarks/results/min_confidence_tuning.md``: sized wearers, not the reported ones): with
the least gain alone 6.7 % of the shoulders ended worse than not moving, with this 3.3 %, for
0.12 mm more mean misalignment; on the report set (``adjust_robust.md``) 6.5 → 2.5 %."""
_AT_BOUND = 1e-9
_GAIN_TOL = 1e-9
_NEEDS_MIN = 1e-6
_NOTCH_TOL = 1e-6
_UNBOUNDED = 10.0


def current_setting(device: Device, setting: Mapping[str, float] | None,
                    stepped: bool) -> dict[str, float]:
    """The validated current setting (SI), every axis filled in (centred when not given).

    Raises:
        AdjustmentError: an unknown axis, a value outside the range or not finite, or (when
            ``stepped``) a value between two notches of a stepped axis.
    """
    try:
        full = device.check_setting(setting)
    except DeviceError as exc:
        raise AdjustmentError(str(exc)) from exc
    if stepped:
        for a in device.axes:
            if a.step > 0:
                k = (full[a.name] - a.lower) / a.step
                if abs(k - round(k)) > _NOTCH_TOL:
                    raise AdjustmentError(
                        f"setting of axis {a.name!r} = {a.to_display(full[a.name]):g} {a.unit} "
                        f"is between notches (step {a.to_display(a.step):g} {a.unit} from "
                        f"{a.to_display(a.lower):g} {a.unit}); give a notch, or ask for "
                        f"continuous settings (CLI: --continuous)")
    return full


@dataclass(frozen=True)
class _Context:
    device: Device
    targets: dict[Side, SideTargets]
    objective: Objective
    q0: FloatArray
    stepped: bool
    held_origin: dict[Side, FloatArray] | None

    @property
    def ranges(self) -> FloatArray:
        return self.device.upper - self.device.lower


def _split(ctx: _Context, movable: Iterable[bool]) -> AxisSplit:
    return split_axes(ctx.device, list(ctx.targets), list(movable))


def _continuous(ctx: _Context, q_start: FloatArray, lo: FloatArray, hi: FloatArray
                ) -> tuple[FloatArray, str, int]:
    if ctx.device.is_affine:
        lin = linearise(ctx.device, ctx.q0)
        res = solve_convex(lin, ctx.targets, ctx.objective, lo - ctx.q0, hi - ctx.q0,
                           held_origin=ctx.held_origin, ranges=ctx.ranges)
        return np.clip(ctx.q0 + res.delta, lo, hi), "convex", 0
    seq = solve_sequential(ctx.device, ctx.targets, ctx.objective, q_start, lo, hi,
                           held_origin=ctx.held_origin, ranges=ctx.ranges)
    return seq.q, "sequential convex", seq.iterations


def _evaluate(ctx: _Context, q: FloatArray, objective: Objective | None = None
              ) -> tuple[float, dict[Side, float], dict[Side, FloatArray]]:
    """Objective, side values and per-COR values at the setting vector ``q`` (FK)."""
    o = kinematics(ctx.device).origins(q)
    return evaluate(objective or ctx.objective, o, ctx.targets)


def _solve(ctx: _Context, movable: list[bool]) -> tuple[FloatArray, str, int]:
    """Best setting vector with the given axes free (the others held at the current setting)."""
    dev = ctx.device
    split = _split(ctx, movable)
    free = np.ones(len(dev.axes), dtype=bool)
    free[list(split.held)] = False
    lo = np.where(free, dev.lower, ctx.q0)
    hi = np.where(free, dev.upper, ctx.q0)
    if not free.any():
        return ctx.q0.copy(), "none", 0
    stepped_axes = [dev.axes[i].step > 0 for i in np.flatnonzero(free)]
    if ctx.stepped and all(stepped_axes):
        sol = solve_stepped(dev, ctx.targets, ctx.objective, ctx.q0, lo, hi, list(free),
                            held_origin=ctx.held_origin)
        return sol.q[0], "enumeration", 0
    if ctx.stepped and any(stepped_axes):
        iterations = [0]

        def remainder(q_start: FloatArray, l_c: FloatArray, h_c: FloatArray
                      ) -> tuple[FloatArray, float]:
            q, _, it = _continuous(ctx, q_start, l_c, h_c)
            iterations[0] += it
            return q, _evaluate(ctx, q)[0]

        def score(q: FloatArray) -> tuple[float, float]:
            value, side, _ = _evaluate(ctx, q)
            return value, sum(v * v for v in side.values())

        q = solve_mixed(dev, ctx.q0, lo, hi, list(free), list(ctx.targets), remainder, score)
        return q, "enumeration + convex", iterations[0]
    return _continuous(ctx, ctx.q0, lo, hi)


def _unconstrained(ctx: _Context, split: AxisSplit) -> FloatArray:
    """The optimum without range limits (closed form when possible, else the convex solvers)."""
    dev = ctx.device
    if dev.is_affine and ctx.held_origin is None:
        q = unconstrained_optimum(linearise(dev, ctx.q0), ctx.targets, ctx.objective, split,
                                  ctx.ranges)
        if q is not None:
            return q
    free = np.ones(len(dev.axes), dtype=bool)
    free[list(split.held)] = False
    wide = np.array([math.pi if a.kind == "revolute" else _UNBOUNDED for a in dev.axes])
    lo = np.where(free, ctx.q0 - wide, ctx.q0)
    hi = np.where(free, ctx.q0 + wide, ctx.q0)
    return _continuous(ctx, ctx.q0, lo, hi)[0]


def _limits(ctx: _Context, q: FloatArray, movable: list[bool]) -> tuple[Limit, ...]:
    """Active bounds of a plan, with the travel the unconstrained optimum needs beyond them."""
    dev = ctx.device
    split = _split(ctx, movable)
    free = np.ones(len(dev.axes), dtype=bool)
    free[list(split.held)] = False
    span = dev.upper > dev.lower
    at_lo = free & span & (q <= dev.lower + _AT_BOUND)
    at_hi = free & span & (q >= dev.upper - _AT_BOUND)
    if not (at_lo.any() or at_hi.any()):
        return ()
    q_free = _unconstrained(ctx, split)
    out = []
    for i, a in enumerate(dev.axes):
        if at_hi[i] and q_free[i] - a.upper > _NEEDS_MIN:
            out.append(Limit(a.name, a.upper, "upper", float(q_free[i] - a.upper)))
        elif at_lo[i] and a.lower - q_free[i] > _NEEDS_MIN:
            out.append(Limit(a.name, a.lower, "lower", float(a.lower - q_free[i])))
    return tuple(out)


def _plan(ctx: _Context, name: PlanName, movable: list[bool]) -> Plan:
    q, method, iterations = _solve(ctx, movable)
    value, side_value, _ = _evaluate(ctx, q)
    nominal = Objective(ctx.objective.aggregate, "nominal")
    _, residual, per_cor = _evaluate(ctx, q, nominal)
    dev = ctx.device
    setting = dev.setting_from_vector(q)
    change = {a.name: float(q[i] - ctx.q0[i]) for i, a in enumerate(dev.axes)}
    return Plan(
        name=name, setting=setting, change=change, residual=residual,
        residual_cor={s: tuple(float(x) for x in v) for s, v in per_cor.items()},
        value=side_value, objective=value,
        limits=_limits(ctx, q, movable) if name != "none" else (),
        movable=tuple(a.name for a, m in zip(dev.axes, movable, strict=True) if m),
        method=method, iterations=iterations,
        prediction=predict(ctx.objective, kinematics(dev).origins(q), ctx.targets,
                           None if name == "none" else kinematics(dev).origins(ctx.q0)))


def _stay(ctx: _Context) -> Plan:
    """The "no change" plan: every axis at the current setting."""
    return _plan(ctx, "none", [False] * len(ctx.device.axes))


def _worse(before: Mapping[Side, Prediction], plan: Plan) -> bool:
    """Whether the plan is expected to leave some shoulder worse than not moving."""
    return any(p.decisive > before[s].decisive + WORSE_TOL for s, p in plan.prediction.items())


def recommend(device: Device, cors: CorsInput, setting: Mapping[str, float] | None = None, *,
              stepped: bool = True, objective: Aggregate = "rms",
              uncertainty: Uncertainty = "nominal", confidence: float = 0.95,
              lock: Iterable[str] = (), min_doff_gain: float = MIN_DOFF_GAIN,
              unobservable: str = "error", accept_unusable: bool = False,
              working_range: WorkingRange | None = None,
              prior: CorPrior | None = None, min_gain: float = MIN_GAIN,
              min_confidence: float = MIN_CONFIDENCE,
              robust_margin: float = ROBUST_MARGIN) -> Adjustment:
    """The best reachable settings for the measured COR(s), on-body plan first.

    Args:
        device: the device.
        cors: side → COR(s) in that side's KCF at ``setting``: a (3,) array in m, a (k, 3) array
            (segment CORs, a migrating COR), a :class:`~exodesign.adjust.cors.Cor` (with its
            covariance and observability), a COR fit, or a sequence of these. Both sides →
            a bilateral recommendation (the shared axes serve both).
        setting: the current setting, axis → SI value (m, rad); missing axes are centred.
            ``None``: the setting the CORs record (``Cor.setting``), else centred. CORs that
            record different settings, or a ``setting`` other than the recorded one, are an
            error (:func:`~exodesign.adjust.cors.measured_setting`).
        stepped: settings on the scales' notches (exact), or continuous.
        objective: how the misalignments over the CORs and the sides combine: ``rms``
            (root-mean-square, default), ``mean`` or ``worst``. The doffing gain is measured in
            it.
        uncertainty: ``nominal``; ``expected`` (the expected true misalignment under the COR
            covariance); ``robust`` (its ``confidence`` percentile;
            :mod:`~exodesign.adjust.uncertainty`).
        confidence: the percentile ``robust`` minimises.
        lock: axes that must not move.
        min_doff_gain: gain (m) over the on-body plan that makes the full plan the recommended
            one (it needs the device taken off).
        unobservable: ``error`` (default) rejects a COR with unobservable directions; ``hold``
            keeps the KCF where it is along them and optimises the observable part only.
        accept_unusable: give instructions even from a fit whose verdict is ``unusable``
            (:mod:`~exodesign.adjust.verdict`; a warning says so); by default that is an error.
        working_range: align for this range of arm elevation instead of the trial's: each
            COR moves to its centre averaged over the range, and ``working_range`` of the
            result reports the floor no static setting removes
            (:mod:`~exodesign.adjust.working_range`).
        prior: where each centre was expected before the trial (the device sized from body
            measurements): every COR is replaced by its posterior under it, covariance
            included (:mod:`~exodesign.adjust.prior`); ``None``: the fits alone.
        min_gain: a shoulder whose expected gain under its COR's covariance is below this (m)
            keeps its own scales where they are, and the plan is made again without them
            (a COR without a covariance is taken as exact: no such rule). 0 turns it off.
        min_confidence: likewise, a shoulder whose probability of ending better than not
            moving (under its COR's covariance: ``Prediction.better``) is below this keeps its
            own scales where they are. 0 turns it off.
        robust_margin: ``robust`` only: the plan minimising the percentile is recommended
            when it lowers the percentile by at least this much (m) against the ``expected``
            plan; otherwise the expected plan is, and a warning says why. 0: always the
            percentile's plan.

    Returns:
        The :class:`~exodesign.adjust.result.Adjustment`; a warning when a slide lag the
        trials' motion cannot show would cost a shoulder at least ``min_gain`` with its plan
        (:mod:`~exodesign.adjust.unseen_lag`). A plan expected to leave a shoulder
        worse than not moving (the expected true misalignment under the COR covariance, or the
        nominal one without a covariance) is never recommended: the on-body plan replaces a
        full plan that is, and ``none`` (no change) an on-body plan that is; ``declined`` says
        why.

    Raises:
        AdjustmentError: bad COR (NaN, wrong shape, unobservable), a fit whose verdict is
            ``unusable`` (unless accepted), unknown or locked axis, setting out of range or
            between notches, bad option, a working range for a COR without a trial.
        SolverError: the convex solver fails.
    """
    options: dict[str, Any] = dict(
        stepped=stepped, objective=objective, confidence=confidence, lock=lock,
        min_doff_gain=min_doff_gain, unobservable=unobservable, accept_unusable=accept_unusable,
        working_range=working_range, prior=prior, min_gain=min_gain,
        min_confidence=min_confidence)
    if not (isinstance(robust_margin, int | float) and math.isfinite(robust_margin)
            and robust_margin >= 0):
        raise AdjustmentError(f"robust_margin must be a length >= 0, got {robust_margin!r}")

    def plan(given: Any) -> Adjustment:  # side → CORs, as lag_warning passes them
        adj = _recommend_once(device, given, setting, uncertainty=uncertainty, **options)
        if uncertainty != "robust" or robust_margin == 0:
            return adj
        return _robust_or_expected(device, adj, _recommend_once(
            device, given, setting, uncertainty="expected", **options), robust_margin)

    given = as_cors(cors)
    adj = plan(given)
    note = lag_warning(device, adj, given, plan, min_gain)
    return adj if note is None else dataclasses.replace(adj, warnings=(*adj.warnings, note))


def _robust_or_expected(device: Device, robust: Adjustment, expected: Adjustment,
                        margin: float) -> Adjustment:
    """The robust plan if it lowers its percentile by ``margin`` (m), else the expected one.

    Both are judged by the robust objective (the percentile, aggregated over the sides) at
    their recommended settings; when the two settings agree the robust result is returned.
    The expected one says so in ``uncertainty`` (``expected``) and in a warning.
    """
    targets = {s: side_targets(device, s, cs, robust.current) for s, cs in robust.cors.items()}

    def value(objective: Objective, adj: Adjustment) -> float:
        """The objective at the adjustment's recommended setting (each plan holds its own)."""
        if adj.objective == objective:
            return adj.plan.objective
        return evaluate_setting(device, objective, adj.setting, targets)[0]

    lowered = value(robust.objective, expected) - value(robust.objective, robust)
    if lowered >= margin or expected.setting == robust.setting:
        return robust
    cost = value(expected.objective, robust) - value(expected.objective, expected)
    pct = f"{100 * robust.objective.confidence:g}th percentile"
    note = (f"the robust plan would lower the {pct} of the misalignment by "
            f"{max(lowered, 0.0) * 1e3:.1f} mm, less than the {margin * 1e3:g} mm worth its "
            f"cost of {max(cost, 0.0) * 1e3:.1f} mm in the expected misalignment: the expected "
            f"plan is recommended")
    return dataclasses.replace(expected, warnings=(*expected.warnings, note),
                               uncertainty_requested="robust")


def _recommend_once(device: Device, cors: CorsInput,
                    setting: Mapping[str, float] | None = None, *, stepped: bool = True,
                    objective: Aggregate = "rms",
                    uncertainty: Uncertainty = "nominal", confidence: float = 0.95,
                    lock: Iterable[str] = (), min_doff_gain: float = MIN_DOFF_GAIN,
                    unobservable: str = "error", accept_unusable: bool = False,
                    working_range: WorkingRange | None = None,
                    prior: CorPrior | None = None, min_gain: float = MIN_GAIN,
                    min_confidence: float = MIN_CONFIDENCE) -> Adjustment:
    """:func:`recommend` for one objective (``robust`` not compared with ``expected``)."""
    if unobservable not in ("error", "hold"):
        raise AdjustmentError(f"unobservable must be 'error' or 'hold', got {unobservable!r}")
    for name, value in (("min_doff_gain", min_doff_gain), ("min_gain", min_gain)):
        if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
            raise AdjustmentError(f"{name} must be a length >= 0, got {value!r}")
    if not (isinstance(min_confidence, int | float) and 0 <= min_confidence < 1):
        raise AdjustmentError(f"min_confidence must be a probability in [0, 1), got "
                              f"{min_confidence!r}")
    obj = Objective(objective, uncertainty, confidence)
    cor_sets = as_cors(cors)
    current = current_setting(device, measured_setting(device, cor_sets, setting), stepped)
    if prior is not None:
        cor_sets = apply_prior(cor_sets, prior)
    warnings = []
    aligned = None
    if working_range is not None:
        cor_sets, aligned, notes = retarget_all(cor_sets, working_range)
        warnings += notes
    for cs in cor_sets.values():
        for c in cs:
            if c.fully_observable:
                continue
            if unobservable == "error":
                raise AdjustmentError(
                    f"{c.label} is not observable along {c.describe_unobservable()} (KCF): "
                    f"adjusting along it would be a guess; record a motion that covers it, or "
                    f"hold those directions explicitly (unobservable='hold'; CLI: "
                    f"--hold-unobservable)")
            warnings.append(f"{c.label}: not observable along {c.describe_unobservable()} "
                            f"(KCF); the KCF is held there and residuals count the observable "
                            f"part only")
    partial = bool(warnings)
    warnings += verdict_warnings(cor_sets, accept_unusable=accept_unusable,
                                 unobservable=unobservable)
    if all(c.observable is not None and c.observable.shape[1] == 0
           for cs in cor_sets.values() for c in cs):
        raise AdjustmentError("no COR has an observable direction: there is nothing to adjust "
                              "on (holding every direction would report 0 mm misalignment)")
    locked = set()
    for name in lock:
        try:
            locked.add(device.axis(name).name)
        except DeviceError as exc:
            raise AdjustmentError(f"lock: {exc}") from exc
    targets = {s: side_targets(device, s, cs, current) for s, cs in cor_sets.items()}
    obj.check(targets)
    q0 = np.array([current[a.name] for a in device.axes])
    held = None
    if partial:
        o0 = kinematics(device).origins(q0)
        held = {s: o0[s] for s in targets}
    ctx = _Context(device, targets, obj, q0, stepped, held)
    full_movable = [a.name not in locked for a in device.axes]
    body_movable = [m and a.on_body for a, m in zip(device.axes, full_movable, strict=True)]
    full = _plan(ctx, "full", full_movable)
    split = _split(ctx, full_movable)
    off_needed = any(not device.axes[i].on_body for i in range(len(device.axes))
                     if i not in split.held)
    on_body = _plan(ctx, "on_body", body_movable) if off_needed else Plan(
        **{**full.__dict__, "name": "on_body"})
    gain = max(0.0, on_body.objective - full.objective)
    off_moves = _moves(device.axes, current, full.setting, stepped,
                      {a.name for a in device.axes if not a.on_body})
    recommend_full = bool(off_moves) and gain >= min_doff_gain
    _, before, _ = _evaluate(ctx, q0, Objective(obj.aggregate, "nominal"))
    stay = _stay(ctx)
    order = [full, on_body] if recommend_full else [on_body]
    chosen = next((p for p in order if not _worse(stay.prediction, p)), stay)
    result = Adjustment(
        axes=device.axes, current=current, sides=tuple(targets), objective=obj,
        stepped=stepped, residual_before=before, on_body=on_body, full=full,
        recommended=chosen.name, min_doff_gain=float(min_doff_gain), instructions=(),
        cors=cor_sets, prediction_before=stay.prediction, stay=stay, working_range=aligned,
        prior=prior, min_gain=float(min_gain), min_confidence=float(min_confidence),
        uncertainty_requested=uncertainty)
    rejected = order if chosen is stay else order[:order.index(chosen)]
    declined = [w for p in rejected for w in result.worse_notes(p, p.name.replace("_", "-"))]
    if chosen is stay:
        lines = [f"leave every scale where it is: {declined[0]}" if declined else
                 "leave every scale where it is"]
    else:
        lines = plan_instructions(device.axes, current, on_body.setting, full.setting,
                                  recommend_full=chosen is full, gain_mm=gain * 1e3,
                                  min_gain_mm=min_doff_gain * 1e3, stepped=stepped,
                                  objective=obj.aggregate)
        if declined:  # the full plan was declined: it is not "not worth it", it is worse
            lines = [x for x in lines if not x.startswith("(taking the device off")]
            lines += [f"note: {w}; the on-body plan is recommended instead" for w in declined]
    small = _small_gains(device, chosen, stay, locked, min_gain, min_confidence)
    if small:
        again = _recommend_once(
            device, cors, setting, stepped=stepped, objective=objective,
            uncertainty=uncertainty, confidence=confidence, lock=[*locked, *small],
            min_doff_gain=min_doff_gain, unobservable=unobservable,
            accept_unusable=accept_unusable, working_range=working_range, prior=prior,
            min_gain=min_gain, min_confidence=min_confidence)
        notes = [_small_gain_note(s, chosen, stay, min_gain, min_confidence)
                 for s in chosen.prediction if any(device.axis(a).scope == s for a in small)]
        steps = again.instructions
        if again.recommended == "none" or all(
                abs(again.setting[a.name] - again.current[a.name]) <= _AT_BOUND
                for a in device.axes):
            steps = (f"leave every scale where it is: {'; '.join(notes)}",)
        return dataclasses.replace(again, instructions=steps,
                                   warnings=(*again.warnings, *notes),
                                   declined=(*again.declined, *notes))
    shared = _shared_notes(device, chosen, stay, min_gain, min_confidence) \
        if chosen is not stay else []
    return dataclasses.replace(result, instructions=tuple(lines),
                               warnings=tuple(warnings + declined + shared),
                               declined=tuple(declined))


def _worth_it(before: Prediction, after: Prediction, min_gain: float,
              min_confidence: float) -> bool:
    """Whether a shoulder's move gains enough and helps with enough probability."""
    if after.expected is None or after.better is None:
        return True  # exact COR, or the side is not moved
    gain_ok = before.decisive - after.decisive >= min_gain - _GAIN_TOL
    return gain_ok and after.better >= min_confidence


def _small_gains(device: Device, chosen: Plan, stay: Plan, locked: set[str],
                 min_gain: float, min_confidence: float) -> list[str]:
    """The own axes of the shoulders the plan moves for too little gain or confidence.

    Shared axes serve both sides and are not held for one (a side they would leave expected
    worse is the rule of ``_worse``); :func:`_shared_notes` names such a side.
    """
    if chosen is stay or (min_gain <= 0 and min_confidence <= 0):
        return []
    out = []
    for side, p in chosen.prediction.items():
        if _worth_it(stay.prediction[side], p, min_gain, min_confidence):
            continue
        out += [a.name for a in device.axes if a.scope == side and a.name not in locked
                and abs(chosen.setting[a.name] - stay.setting[a.name]) > _AT_BOUND]
    return out


def _shared_notes(device: Device, chosen: Plan, stay: Plan, min_gain: float,
                  min_confidence: float) -> list[str]:
    """A line for each side moved only by shared axes for too little gain or confidence."""
    out = []
    for side, p in chosen.prediction.items():
        if _worth_it(stay.prediction[side], p, min_gain, min_confidence):
            continue
        moved = [a for a in device.axes
                 if abs(chosen.setting[a.name] - stay.setting[a.name]) > _AT_BOUND]
        if moved and all(a.scope == "shared" for a in moved if a.scope in (side, "shared")):
            names = ", ".join(a.name for a in moved if a.scope == "shared")
            gain = stay.prediction[side].decisive - p.decisive
            chance = 1.0 if p.better is None else p.better
            out.append(f"{side}: moved only by the shared {names}, which the other side needs: "
                       f"{gain * 1e3:.1f} mm expected gain, {100 * chance:.0f} % chance of "
                       f"ending better than not moving (less than a move of its own scales "
                       f"would need)")
    return out


def _small_gain_note(side: Side, chosen: Plan, stay: Plan, min_gain: float,
                     min_confidence: float) -> str:
    after = chosen.prediction[side]
    gain = stay.prediction[side].decisive - after.decisive
    chance = after.better if after.better is not None else 1.0
    why = []
    if gain < min_gain - _GAIN_TOL:
        why.append(f"less than the {min_gain * 1e3:g} mm")
    if chance < min_confidence:
        why.append(f"a chance below the {100 * min_confidence:.0f} %")
    return (f"{side}: moving its scales would gain {gain * 1e3:.1f} mm expected (chance of "
            f"ending better than not moving: {100 * chance:.0f} %; now "
            f"{stay.prediction[side].text()}), {' and '.join(why)} worth a move on this COR's "
            f"uncertainty: its own scales stay where they are")
