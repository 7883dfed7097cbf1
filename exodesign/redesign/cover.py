r"""Least added travel that accommodates *every* person of a chosen set: a convex program.

With one free setting :math:`q_i` per person, the ranges ``[L, U]`` grown from the base
``[L_0, U_0]`` accommodate all of the set iff

.. math::

    \min_{L, U, q}\; w^\top\big((L_0 - L) + (U - U_0)\big) \quad\text{s.t.}\quad
    \lVert o_{0s} + A_s q_i - h_{is} \rVert \le \text{tol},\;
    L \le q_i \le U,\; L \le L_0,\; U \ge U_0,

a second-order cone program (cvxpy, Clarabel), exact for continuous settings and any affine
``A``. Built in millimetres for conditioning; ``build_cover_problem`` returns it unsolved.
:class:`WorkingCover` reaches the same optimum through a small working set of people (those
at the ranges' edges), for the iterative convex redesign's sequence of shrinking sets.
"""

from __future__ import annotations

from typing import NamedTuple

import cvxpy as cp
import numpy as np
import numpy.typing as npt

from exodesign.convex import RESOLVE_ATTEMPTS, solve_clarabel
from exodesign.exceptions import SolverError
from exodesign.redesign.accommodation import TIE, Accommodator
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
    problem = cp.Problem(*_ranges_part(L, U, base, w, groups, max_extension, cons))
    return CoverProblem(problem, L, U, Q, box_lower, box_upper)


def _ranges_part(L: cp.Variable, U: cp.Variable, base: Ranges, w: FloatArray,
                 groups: IntArray | None, max_extension: float | None,
                 cons: list[cp.Constraint]) -> tuple[cp.Minimize, list[cp.Constraint]]:
    """The objective and the constraints on the bounds alone (all in mm)."""
    n = w.size
    lo0, hi0 = base.lower * MM, base.upper * MM
    down, up = lo0 - L, U - hi0
    if max_extension is not None:
        cons = [*cons, down <= max_extension * MM, up <= max_extension * MM]
    if groups is not None:
        ext = cp.hstack([down[j] if b == 0 else up[j] for j in range(n) for b in (0, 1)])
        for g in np.unique(groups):
            members = np.flatnonzero(groups == g)
            cons = cons + [ext[members[0]] == ext[k] for k in members[1:]]
    return cp.Minimize(w @ (down + up)), cons


ABSENT_MM = 1e5
"""The slot program's tolerance for a side a person does not list, mm (no constraint)."""


class _SlotProgram:
    """The cover program for ``capacity`` people as cvxpy parameters: compiled once (DPP).

    Rows past the working set repeat its first person (the same constraint again: the
    optimum is unchanged, that person's push is the sum over the copies).
    """

    def __init__(self, acc: Accommodator, base: Ranges, capacity: int,
                 axis_weights: FloatArray | None, groups: IntArray | None,
                 max_extension: float | None) -> None:
        self.acc, self.capacity = acc, capacity
        n = acc.kcf.n_axes
        w = np.ones(n) if axis_weights is None else np.asarray(axis_weights, dtype=float)
        L = cp.Variable(n, name="lower_mm")
        U = cp.Variable(n, name="upper_mm")
        Q = cp.Variable((capacity, n), name="settings_mm")
        ones = np.ones((capacity, 1))
        box_lower = Q >= ones @ cp.reshape(L, (1, n), order="C")
        box_upper = Q <= ones @ cp.reshape(U, (1, n), order="C")
        cons = [box_lower, box_upper, L <= base.lower * MM, U >= base.upper * MM]
        self.target = [cp.Parameter((capacity, 3)) for _ in range(2)]
        self.tol = [cp.Parameter(capacity, nonneg=True) for _ in range(2)]
        for s in range(2):
            cons.append(cp.norm(Q @ acc.kcf.jacobian[s].T - self.target[s], 2, axis=1)
                        <= self.tol[s])
        problem = cp.Problem(*_ranges_part(L, U, base, w, groups, max_extension, cons))
        self.cover = CoverProblem(problem, L, U, Q, box_lower, box_upper)

    def fill(self, rows: IntArray) -> CoverProblem:
        """The program for subjects ``rows`` (at most ``capacity``), ready to solve."""
        acc = self.acc
        slots = np.concatenate([rows, np.full(self.capacity - rows.size, rows[0])])
        tol = (acc.tolerance - MARGIN) * MM
        for s in range(2):
            listed = acc.present[slots, s]
            self.target[s].value = np.where(listed[:, None], acc.target[slots, s] * MM, 0.0)
            self.tol[s].value = np.where(listed, tol, ABSENT_MM)
        return self.cover

    def pushes(self, n_rows: int) -> FloatArray:
        """Each of the ``n_rows`` people's push (the first one's summed over its copies)."""
        p = pushes(self.cover)
        out = p[:n_rows].copy()
        out[0] += p[n_rows:].sum()
        return out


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


NEAR = 1e-6
"""m: people this close to the cover's tolerance are at the edge (their duals are pushes)."""
VIOLATED = 1e-9
"""m: a person beyond the cover's tolerance by more than this is violated (the solver's ~1e-9)."""
START_PER_BOUND = 8
"""People per bound in the first working set: those whose ideal setting lies farthest out."""
ADD_PER_ROUND = 32
"""Most violated people added to the working set per round (the most violated first)."""
MIN_SLOTS = 32
"""Fewest people a compiled working-set program holds (then 64, 128, ...)."""
KEEP_WITHIN = 2e-3
"""m: working-set people this close to the tolerance stay for the next call (the next edge)."""


class WorkingCover:
    """The cover program by a working set: the same optimum, a much smaller program.

    Only the few people at the ranges' edges shape the cover's optimum (about 6 of the 1,400
    candidates of ANSUR II with tilted width sliders). :meth:`solve` solves the program for a
    working set, checks every other person asked for, adds the most violated
    (:data:`ADD_PER_ROUND`) and solves again, until none is violated: the answer is then
    feasible for the whole set and optimal for a relaxation, so it is the whole set's
    optimum. Checks are cheap: each person keeps a witness setting (the last one found);
    clipped to the new ranges it bounds their misalignment from above, and only when many
    are not cleared that way are they solved exactly (certified vectorised continuous
    accommodation; a person found beyond the tolerance by ranges containing the new ones is
    so again). The people at or near the edge (:data:`KEEP_WITHIN`) start the next call (a
    shrinking set of people). The programs are compiled once per capacity
    (:class:`_SlotProgram`).

    Args:
        acc: the population against the device.
        check: every subject any call may ask for (indices); each call's rows are among them.
        base, axis_weights, groups, max_extension: as for :func:`build_cover_problem`.
        whole: solve the whole program every time instead (the reference the working set is
            measured against: same answers, see ``benchmarks/bench_general_study.py``).
    """

    def __init__(self, acc: Accommodator, check: IntArray, base: Ranges,
                 axis_weights: FloatArray | None = None, groups: IntArray | None = None,
                 max_extension: float | None = None, *, whole: bool = False) -> None:
        self.acc, self.base, self.whole = acc, base, whole
        self.check = np.asarray(check, dtype=np.int64)
        self.options = (axis_weights, groups, max_extension)
        n = acc.kcf.n_axes
        big = np.full(n, 10.0)
        self.witness = acc.best(-big, big, self.check, continuous=True)[1]   # ideal settings
        start: list[IntArray] = []
        for j in range(n):
            for beyond in (base.lower[j] - self.witness[:, j], self.witness[:, j] - base.upper[j]):
                top = np.argsort(-beyond, kind="stable")[:START_PER_BOUND]
                start.append(top[beyond[top] > 0])
        self.work = np.unique(np.concatenate(start)) if start else np.zeros(0, np.int64)
        self._programs: dict[int, _SlotProgram] = {}
        #: per person, ranges known not to fit them (none yet: an empty box)
        self.unfit_lo = np.full((self.check.size, n), np.inf)
        self.unfit_hi = np.full((self.check.size, n), -np.inf)

    def _upper(self, pos: IntArray, q: FloatArray) -> FloatArray:
        """Worse-side misalignment (m',) of people ``check[pos]`` at settings ``q`` (m', n)."""
        rows = self.check[pos]
        d = np.einsum("sci,mi->msc", self.acc.kcf.jacobian, q) - self.acc.target[rows]
        dist = np.sqrt(np.einsum("msc,msc->ms", d, d))
        return np.where(self.acc.present[rows], dist, -np.inf).max(axis=1)

    def _program(self, size: int) -> _SlotProgram:
        """The compiled slot program holding ``size`` people (capacities double)."""
        cap = max(MIN_SLOTS, 1 << (size - 1).bit_length())
        if cap not in self._programs:
            self._programs[cap] = _SlotProgram(self.acc, self.base, cap, *self.options)
        return self._programs[cap]

    def _witnessed(self, work: IntArray, prob: CoverProblem, ranges: Ranges) -> FloatArray:
        """Upper bounds on everybody's misalignment by ``ranges`` (their clipped witnesses)."""
        if prob.settings.value is not None:
            self.witness[work] = np.asarray(prob.settings.value, dtype=float)[:work.size] / MM
        self.witness = np.clip(self.witness, ranges.lower, ranges.upper)
        return self._upper(np.arange(self.check.size), self.witness)

    def solve(self, rows: IntArray) -> tuple[Ranges, FloatArray]:
        """Cover every subject of ``rows``: the ranges and each row's push.

        ``push`` is :func:`pushes` for the people at the tolerance (within :data:`NEAR`), 0
        for the others (their constraints are slack: any dual there is the solver's noise).
        """
        acc = self.acc
        pos = np.searchsorted(self.check, rows)
        if not np.array_equal(self.check[np.minimum(pos, self.check.size - 1)], rows):
            raise ValueError("WorkingCover.solve: rows must be among check, in its order")
        asked = np.zeros(self.check.size, dtype=bool)
        asked[pos] = True
        work = pos if self.whole else self.work[asked[self.work]]
        if work.size == 0:
            work = pos[:1]
        limit = acc.tolerance - MARGIN
        while True:
            if self.whole:
                prob = build_cover_problem(self.acc, self.check[work], self.base, *self.options)
                ranges = solve_cover_problem(prob, self.base)
                ub = self._witnessed(work, prob, ranges)
                at_edge = ub[work] > limit - NEAR
                self._last = (ranges, ub)
                return ranges, np.where(at_edge, pushes(prob)[:work.size], 0.0)
            program = self._program(work.size)
            prob = program.fill(self.check[work])
            ranges = solve_cover_problem(prob, self.base)
            ub = self._witnessed(work, prob, ranges)
            outside = asked.copy()
            outside[work] = False
            # whoever's witness does not clear them may be violated: a few join at once;
            # of many, those the exact test finds the most violated
            maybe = np.flatnonzero(outside & (ub > limit + VIOLATED))
            if maybe.size == 0:
                break
            if maybe.size > ADD_PER_ROUND:
                ub[maybe] = self._exact(maybe, ranges)
                maybe = maybe[ub[maybe] > limit + VIOLATED]
                if maybe.size == 0:
                    break
            work = np.union1d(work, maybe[np.argsort(-ub[maybe], kind="stable")[:ADD_PER_ROUND]])
        self._last = (ranges, ub)
        # a slack constraint's dual is the solver's noise (1e-9 .. 1e-7): no push
        at_edge = ub[work] > limit - NEAR
        push = np.zeros(self.check.size)
        push[work] = np.where(at_edge, program.pushes(work.size), 0.0)
        # the next call starts from the people at or near the edge
        self.work = work[ub[work] > limit - KEEP_WITHIN]
        return ranges, push[pos]

    def reaches(self, weight: FloatArray, need: float) -> bool:
        """Whether the last ranges fit ``check`` people of total ``weight`` >= ``need``.

        Exact continuous accommodation (misalignment <= tolerance + ``TIE``); solved only
        when the witnesses do not already show enough people fit.
        """
        acc = self.acc
        ranges, ub = self._last
        fit = ub <= acc.tolerance + TIE
        if float(weight[fit].sum()) >= need:
            return True
        unsure = np.flatnonzero(~fit)
        fit[unsure] = self._exact(unsure, ranges) <= acc.tolerance + TIE
        return float(weight[fit].sum()) >= need

    def _exact(self, pos: IntArray, ranges: Ranges) -> FloatArray:
        """Exact misalignment of ``check[pos]`` by ``ranges`` (``inf``: beyond the tolerance)."""
        acc = self.acc
        # a person found beyond the tolerance by some ranges is so by any ranges inside them
        unfit = np.all((self.unfit_lo[pos] <= ranges.lower) & (self.unfit_hi[pos] >= ranges.upper),
                       axis=1)
        mis = np.full(pos.size, np.inf)
        redo = np.flatnonzero(~unfit)
        if redo.size:
            m_r, q_r = acc.best(ranges.lower, ranges.upper, self.check[pos[redo]],
                                continuous=True)
            mis[redo] = m_r
            self.witness[pos[redo]] = q_r
            out = pos[redo[m_r > acc.tolerance + TIE]]
            self.unfit_lo[out], self.unfit_hi[out] = ranges.lower, ranges.upper
        return mis
