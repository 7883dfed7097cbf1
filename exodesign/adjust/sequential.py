r"""Devices with rotary adjustments: sequential convex steps on Pinocchio Jacobians.

When an adjustment axis is revolute the KCF origin ``o(q)`` is no longer affine in the setting.
Each step linearises it at the iterate, ``o(q_k + Δ) ≈ o(q_k) + J(q_k) Δ`` (Pinocchio frame
Jacobian), and solves the convex problem of :mod:`~exodesign.adjust.program` for ``Δ`` within the
range and a trust region on the rotary axes. A step is accepted when the true objective
(forward kinematics) does not increase; otherwise the trust region shrinks. The iteration stops
when an accepted step moves every KCF origin by less than ``tol`` (1e-9 m = 1e-6 mm), or when the
trust region has shrunk below 1e-12 rad.

With every rotary axis fixed the origins are affine in the sliders, so the linear model is exact
along them and the method behaves like Gauss–Newton on the rotary axes alone.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from exodesign.adjust.continuous import solve_convex
from exodesign.adjust.objective import TIE_TOL, Objective
from exodesign.adjust.targets import SideTargets
from exodesign.device import Device, Side
from exodesign.device.kinematics import kinematics
from exodesign.exceptions import AdjustmentError
from exodesign.typing import FloatArray

TOL = 1e-9
"""Convergence: largest KCF-origin motion of an accepted step, m (1e-6 mm)."""
_TRUST0 = 0.1
_TRUST_MIN = 1e-12
_DECREASE_SLACK = 1e-13


class SequentialResult(NamedTuple):
    """Result of the sequential method.

    The setting ``q`` (n,) SI, the objective ``value`` m, the number of ``iterations`` (steps),
    whether it ``converged``, and the ``last_step`` the method proposed for the KCF origins, m.
    """

    q: FloatArray
    value: float
    iterations: int
    converged: bool
    last_step: float


def true_value(device: Device, targets: Mapping[Side, SideTargets], objective: Objective,
               q: FloatArray) -> float:
    """The objective at ``q`` by forward kinematics (one shoulder), m."""
    o = kinematics(device).origins(q)
    sides = [objective.side_value(objective.cor_values(o[s][None], t))[0, 0]
             for s, t in targets.items()]
    return float(objective.combine(sides))


def solve_sequential(device: Device, targets: Mapping[Side, SideTargets], objective: Objective,
                     q_start: npt.ArrayLike, lower: npt.ArrayLike, upper: npt.ArrayLike, *,
                     held_origin: Mapping[Side, FloatArray] | None = None,
                     ranges: npt.ArrayLike | None = None, tol: float = TOL,
                     max_iterations: int = 200) -> SequentialResult:
    """Minimise the objective over ``lower ≤ q ≤ upper`` (SI) by sequential convex steps.

    Args:
        device: the device (any mix of prismatic and revolute adjustment axes).
        targets: side → targets of one shoulder.
        objective: the objective.
        q_start: (n,) starting setting (the current one), SI, within the bounds.
        lower: (n,) absolute lower bounds, SI.
        upper: (n,) absolute upper bounds, SI (equal bounds lock an axis).
        held_origin: as for :func:`~exodesign.adjust.continuous.solve_convex`.
        ranges: (n,) axis ranges for the tie-break scaling.
        tol: convergence threshold on the KCF-origin step, m.
        max_iterations: most convex solves.

    Raises:
        AdjustmentError: no convergence within ``max_iterations``.
        SolverError: a convex step fails.
    """
    kin = kinematics(device)
    lo = np.asarray(lower, dtype=float)
    hi = np.asarray(upper, dtype=float)
    q = np.clip(np.asarray(q_start, dtype=float), lo, hi)
    q_first = q.copy()
    rotary = np.array([a.kind == "revolute" for a in device.axes])
    f = true_value(device, targets, objective, q)
    trust = _TRUST0
    step = np.inf
    def step_from(q: FloatArray, trust: float, tiebreak: bool) -> tuple[FloatArray, float,
                                                                        float, bool]:
        lin = kin.linearise(q)
        d_lo = np.where(rotary, np.maximum(lo - q, -trust), lo - q)
        d_hi = np.where(rotary, np.minimum(hi - q, trust), hi - q)
        res = solve_convex(lin, targets, objective, d_lo, d_hi, held_origin=held_origin,
                           ranges=ranges, made=q - q_first, tiebreak=tiebreak)
        q_new = np.clip(q + res.delta, lo, hi)
        o_new = kin.origins(q_new)
        moved = max(float(np.linalg.norm(o_new[s] - lin.origin[s])) for s in targets)
        on_edge = bool(np.any(rotary & (np.abs(np.abs(res.delta) - trust) < 1e-12)))
        return q_new, true_value(device, targets, objective, q_new), moved, on_edge

    def polished(q: FloatArray, f: float, it: int, step: float) -> SequentialResult:
        # The tie-break stage may spend a tie band of the objective; one primary-only step
        # from the converged point takes it back when that gains more than a tie.
        q_new, f_new, _, _ = step_from(q, trust, tiebreak=False)
        if f_new < f - TIE_TOL:
            q, f = q_new, f_new
        return SequentialResult(q, f, it + 1, True, step)

    for it in range(1, max_iterations + 1):
        q_new, f_new, moved, on_edge = step_from(q, trust, tiebreak=True)
        if f_new <= f + _DECREASE_SLACK:
            q, f, step = q_new, f_new, moved
            if moved < tol:
                return polished(q, f, it, step)
            if on_edge:
                trust = min(4.0 * trust, np.pi)
        else:
            if moved < tol:
                return polished(q, f, it, moved)
            trust *= 0.25
            if trust < _TRUST_MIN:
                return polished(q, f, it, step)
    raise AdjustmentError(f"the sequential convex method did not converge in {max_iterations} "
                          f"steps (last KCF step {step * 1e3:.3g} mm)")
