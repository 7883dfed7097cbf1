r"""Least added travel that accommodates *every* person of a chosen set: a convex program.

With one free setting :math:`q_i` per person, the ranges ``[L, U]`` grown from the base
``[L_0, U_0]`` accommodate all of the set iff

.. math::

    \min_{L, U, q}\; w^\top\big((L_0 - L) + (U - U_0)\big) \quad\text{s.t.}\quad
    \lVert o_{0s} + A_s q_i - h_{is} \rVert \le \text{tol},\;
    L \le q_i \le U,\; L \le L_0,\; U \ge U_0,

a second-order cone program (cvxpy, Clarabel), exact for continuous settings and any affine
``A``. Built in millimetres for conditioning; ``build_cover_problem`` returns it unsolved.
"""

from __future__ import annotations

from typing import NamedTuple

import cvxpy as cp
import numpy as np
import numpy.typing as npt

from exodesign.convex import RESOLVE_ATTEMPTS, solve_clarabel
from exodesign.exceptions import SolverError
from exodesign.redesign.accommodation import Accommodator
from exodesign.redesign.ranges import Ranges
from exodesign.typing import FloatArray, IntArray

MM = 1e3
#: The program uses a tolerance this much tighter (m), so that its answer passes the exact
#: accommodation test despite the solver's ~1e-9 m accuracy.
MARGIN = 1e-7


class CoverProblem(NamedTuple):
    """The cover program and the handles to read its solution (all in mm).

    ``box_lower`` / ``box_upper`` are the constraints ``q_i >= L`` / ``q_i <= U``; their dual
    values say how much each person pushes each bound.
    """

    problem: cp.Problem
    lower: cp.Variable
    upper: cp.Variable
    settings: cp.Variable
    box_lower: cp.Constraint
    box_upper: cp.Constraint


def build_cover_problem(acc: Accommodator, rows: npt.ArrayLike, base: Ranges,
                        axis_weights: FloatArray | None = None,
                        groups: IntArray | None = None,
                        max_extension: float | None = None) -> CoverProblem:
    """The SOCP that accommodates every subject in ``rows`` with the least added travel.

    Args:
        acc: the population against the device.
        rows: subject indices (or a mask) that must all be accommodated.
        base: the ranges to grow.
        axis_weights: cost per m of added travel, per axis (default 1).
        groups: (2 n,) bound → group; bounds of one group grow by the same amount
            (a symmetric design); default: every bound free.
        max_extension: most a bound may grow, m (default: unlimited).
    """
    idx = np.arange(acc.n)[np.asarray(rows)]
    n = acc.kcf.n_axes
    w = np.ones(n) if axis_weights is None else np.asarray(axis_weights, dtype=float)
    L = cp.Variable(n, name="lower_mm")
    U = cp.Variable(n, name="upper_mm")
    Q = cp.Variable((max(idx.size, 1), n), name="settings_mm")
    lo0, hi0 = base.lower * MM, base.upper * MM
    ones = np.ones((max(idx.size, 1), 1))
    box_lower = Q >= ones @ cp.reshape(L, (1, n), order="C")
    box_upper = Q <= ones @ cp.reshape(U, (1, n), order="C")
    cons = [box_lower, box_upper, L <= lo0, U >= hi0]
    tol = (acc.tolerance - MARGIN) * MM
    for s in range(2):
        sel = np.flatnonzero(acc.present[idx, s])
        if sel.size:
            D = acc.target[idx[sel], s] * MM
            cons.append(cp.norm(Q[sel] @ acc.kcf.jacobian[s].T - D, 2, axis=1) <= tol)
    down, up = lo0 - L, U - hi0
    if max_extension is not None:
        cons += [down <= max_extension * MM, up <= max_extension * MM]
    if groups is not None:
        ext = cp.hstack([down[j] if b == 0 else up[j] for j in range(n) for b in (0, 1)])
        for g in np.unique(groups):
            members = np.flatnonzero(groups == g)
            cons += [ext[members[0]] == ext[k] for k in members[1:]]
    problem = cp.Problem(cp.Minimize(w @ (down + up)), cons)
    return CoverProblem(problem, L, U, Q, box_lower, box_upper)


def solve_cover_problem(cover: CoverProblem, base: Ranges) -> Ranges:
    """Solve the cover program with Clarabel; the grown ranges (m, never inside ``base``).

    Raises:
        SolverError: the solver fails or the program is infeasible (a subject no ranges can
            accommodate, or one beyond ``max_extension``).
    """
    try:
        solve_clarabel(cover.problem, "cover SOCP", RESOLVE_ATTEMPTS)
    except SolverError as exc:
        raise SolverError(f"{exc}: some subject cannot be accommodated by any allowed ranges, "
                          f"or the solver stalled") from exc.__cause__
    if cover.lower.value is None or cover.upper.value is None:
        raise SolverError("cover SOCP returned no ranges")
    lo = np.asarray(cover.lower.value, dtype=float) / MM
    hi = np.asarray(cover.upper.value, dtype=float) / MM
    return Ranges(base.names, np.minimum(lo, base.lower), np.maximum(hi, base.upper))


def pushes(cover: CoverProblem) -> FloatArray:
    """How much each subject of a solved cover program pushes the bounds (sum of duals)."""
    dl = cover.box_lower.dual_value
    du = cover.box_upper.dual_value
    if dl is None or du is None:
        return np.zeros(cover.settings.shape[0])
    return np.asarray(np.abs(dl).sum(axis=1) + np.abs(du).sum(axis=1), dtype=float)
