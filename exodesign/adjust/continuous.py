"""Solving the continuous problem: set the parameters of a cached cvxpy program, call Clarabel.

Programs are built once per structure (number of axes, CORs per side, objective, holds, stage;
they do not depend on the device) and re-solved with new parameter values: cvxpy's DPP
compilation is done once, a warm re-solve costs about a millisecond.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import NamedTuple

import cvxpy as cp
import numpy as np
import numpy.typing as npt

from exodesign.adjust.objective import TIE_BAND, TIE_TOL, Objective
from exodesign.adjust.program import Stage, build_adjustment_problem
from exodesign.adjust.targets import SideTargets
from exodesign.adjust.uncertainty import covariance_factor
from exodesign.convex import solve_clarabel
from exodesign.device import Side
from exodesign.device.kinematics import Linearisation
from exodesign.exceptions import SolverError
from exodesign.typing import FloatArray

MM = 1e3
"""Scale of the program's variables: metres → mm, radians → mrad."""
_BOUND_SLACK_MM = TIE_BAND * MM
_REG = 1e-3
_SOLVER_OPTIONS: tuple[dict[str, float], ...] = tuple(
    # Tight tolerances first: the argmin of a norm is only as accurate as sqrt(gap x residual).
    # Clarabel keeps its settings between solves of one problem, so every attempt sets all.
    {"tol_gap_abs": tol, "tol_gap_rel": tol, "tol_feas": tol,
     "reduced_tol_gap_abs": reduced, "reduced_tol_gap_rel": reduced, "reduced_tol_feas": reduced}
    for tol, reduced in ((1e-12, 1e-9), (1e-10, 1e-8), (1e-8, 5e-5))
)

_REQUIRED_TOL = 1e-8
"""The loosest gap and feasibility a step is accepted at (the last attempt's own tolerance)."""

_PROBLEMS: dict[tuple[object, ...], cp.Problem] = {}


class ConvexResult(NamedTuple):
    """A solved continuous step: the change ``delta`` (n,) SI and the solver's objective, m."""

    delta: FloatArray
    value: float


def _problem(n: int, n_cors: Mapping[Side, int], objective: Objective, hold: bool,
             stage: Stage) -> cp.Problem:
    key = (n, tuple(n_cors.items()), objective.aggregate, objective.uncertainty,
           objective.confidence if objective.uncertainty == "robust" else None, hold, stage)
    if key not in _PROBLEMS:
        _PROBLEMS[key] = build_adjustment_problem(n, n_cors, objective, hold=hold, stage=stage)
    return _PROBLEMS[key]


def _solve(problem: cp.Problem, what: str) -> None:
    """Solve with tight tolerances; when Clarabel stalls there, again with looser ones.

    An inexact answer counts when it met 1e-8 (the loosest attempt's own tolerance); one that
    met only the last attempt's reduced tolerances is a failure, not an optimum
    (:func:`exodesign.convex.solve_clarabel`).
    """
    solve_clarabel(problem, what, _SOLVER_OPTIONS, required=_REQUIRED_TOL)


def _fill(problem: cp.Problem, lin: Linearisation, targets: Mapping[Side, SideTargets],
          objective: Objective, lower: FloatArray, upper: FloatArray,
          held_origin: Mapping[Side, FloatArray] | None) -> None:
    p = problem.param_dict
    p["lower"].value = lower * MM
    p["upper"].value = upper * MM
    for side, t in targets.items():
        J = lin.jacobian[side]
        o = lin.origin[side]
        factors = None
        if objective.uncertainty != "nominal":
            assert t.cov is not None
            factors = covariance_factor(t.proj @ t.cov @ t.proj.transpose(0, 2, 1))
        for k in range(t.n_cors):
            name = f"{side}_{k}"
            P = t.proj[k]
            p[f"A_{name}"].value = P @ J
            p[f"m_{name}"].value = MM * (P @ (t.h[0, k] - o))
            if factors is not None:
                p[f"L_{name}"].value = MM * factors[k]
            if held_origin is not None:
                H = t.hold[k]
                p[f"H_{name}"].value = H @ J
                p[f"g_{name}"].value = -MM * (H @ (o - held_origin[side]))


def _ties_possible(lin: Linearisation, targets: Mapping[Side, SideTargets],
                   free: npt.NDArray[np.bool_]) -> bool:
    """Whether the primary optimum may be non-unique (several norms, or a rank-deficient one)."""
    if sum(t.n_cors for t in targets.values()) > 1:
        return True
    side, t = next(iter(targets.items()))
    A = (t.proj[0] @ lin.jacobian[side])[:, free]
    return bool(np.linalg.matrix_rank(A, tol=1e-9) < A.shape[1])


def _model_value(lin: Linearisation, targets: Mapping[Side, SideTargets], objective: Objective,
                 z: FloatArray) -> float:
    """The objective of the linear model at ``z`` (mm / mrad), m."""
    sides = [objective.side_value(objective.cor_values(
        (lin.origin[s] + lin.jacobian[s] @ (z / MM))[None], t))[0, 0] for s, t in targets.items()]
    return float(objective.combine(sides))


def _pull_back(lin: Linearisation, targets: Mapping[Side, SideTargets], objective: Objective,
               z1: FloatArray, z2: FloatArray) -> FloatArray:
    """Move from the primary solution ``z1`` towards the tie-break one ``z2``.

    As far as the objective stays within :data:`TIE_TOL` of ``z1``'s (it is convex along the
    segment), so the tie-break never costs more than a tie.
    """
    p1 = _model_value(lin, targets, objective, z1)
    p2 = _model_value(lin, targets, objective, z2)
    if p2 <= p1 + TIE_TOL:
        return z2
    t = TIE_TOL / (p2 - p1)
    return z1 + t * (z2 - z1)


def solve_convex(lin: Linearisation, targets: Mapping[Side, SideTargets], objective: Objective,
                 lower: npt.ArrayLike, upper: npt.ArrayLike, *,
                 held_origin: Mapping[Side, FloatArray] | None = None,
                 ranges: npt.ArrayLike | None = None, made: npt.ArrayLike | None = None,
                 tiebreak: bool = True) -> ConvexResult:
    """Minimise the linearised objective over changes ``lower ≤ Δ ≤ upper`` (SI, from ``lin.q``).

    Args:
        lin: origins and Jacobians at the linearisation point.
        targets: side → targets of one shoulder.
        objective: the objective.
        lower: (n,) lower bounds on the change from ``lin.q``, SI.
        upper: (n,) upper bounds on the change, SI (equal bounds lock an axis).
        held_origin: side → KCF origin at the current setting, when partly observable CORs hold
            their unknown directions (no motion along them); ``None`` otherwise.
        ranges: (n,) axis ranges, SI, scaling the tie-break's small change term.
        made: (n,) change already made before ``lin.q`` (the sequential method), SI: the
            tie-break's change term counts the total change ``made + Δ``.
        tiebreak: run the tie-break stage when ties are possible (several CORs, or more free
            axes than the single COR's observable directions can tell apart).

    Raises:
        SolverError: Clarabel fails or returns a non-optimal status.
    """
    n = lin.q.size
    lo = np.asarray(lower, dtype=float)
    hi = np.asarray(upper, dtype=float)
    n_cors = {s: t.n_cors for s, t in targets.items()}
    hold = held_origin is not None
    primary = _problem(n, n_cors, objective, hold, "primary")
    _fill(primary, lin, targets, objective, lo, hi, held_origin)
    _solve(primary, "adjustment problem")
    z = np.asarray(primary.var_dict["z"].value, dtype=float)
    best = float(primary.value)
    if tiebreak and _ties_possible(lin, targets, lo < hi):
        second = _problem(n, n_cors, objective, hold, "tiebreak")
        _fill(second, lin, targets, objective, lo, hi, held_origin)
        r = np.ones(n) if ranges is None else np.asarray(ranges, dtype=float) * MM
        reg = _REG / np.maximum(r, 1.0)
        second.param_dict["reg"].value = reg
        z0 = np.zeros(n) if made is None else np.asarray(made, dtype=float) * MM
        second.param_dict["reg_offset"].value = reg * z0
        for widen in (1.0, 10.0, 100.0):
            second.param_dict["bound"].value = best + widen * max(_BOUND_SLACK_MM, 1e-10 * best)
            try:
                _solve(second, "adjustment problem (tie-break stage)")
            except SolverError:
                continue
            z = _pull_back(lin, targets, objective, z, np.asarray(second.var_dict["z"].value,
                                                                   dtype=float))
            break
    delta = np.clip(z / MM, lo, hi)
    return ConvexResult(delta=delta, value=best / MM)
