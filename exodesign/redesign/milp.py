r"""Least added travel for a target accommodation, exactly: a mixed-integer program on notches.

For a device of axis-aligned, stepped sliders, a redesign adds whole notches ``e_d >= 0`` to
each bound ``d`` (2 per axis). A person is accommodated by ``e`` iff ``e >= v`` for one of
their finitely many *minimal extension vectors* ``v``. They factor: choose a shared-axis notch
``t`` (it fixes the shared bound's need and leaves each side a misalignment budget
``B_s(t) = tol^2 - (e_s - a_s t)^2 - (uncontrolled coordinates)^2``); then each listed side
needs one point of its *staircase* — the minimal per-side notch extensions ``k`` with
``sum_j r_j(k_j)^2 <= B_s(t)``, ``r_j`` the nearest-notch residual of axis ``j``. With binary
threshold variables ``b_{g,k} = [e_g >= k]`` (``g`` a bound, or a mirrored pair of bounds when
the design is symmetric), binary ``y_{i,t}`` (person ``i`` fitted at shared notch ``t``) and
continuous ``x`` (which staircase point serves each side):

.. math::

    \min \sum_g c_g \sum_k b_{g,k} \quad \text{s.t.} \quad
    b_{g,k+1} \le b_{g,k},\;
    y_{i,t} \le b_{h(t)},\;
    y_{i,t} \le \sum_v x_{i,t,s,v},\;
    x_{i,t,s,v} \le b_{g,v_g},\;
    \sum_t y_{i,t} \le 1,\;
    \sum_{i,t} w_i y_{i,t} \ge \text{need},

solved by HiGHS (``scipy.optimize.milp``). The optimum is exact on the notch lattice (to the
solver's MIP gap, 0 by default). People already accommodated, or that no ranges can
accommodate, stay out of the program.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp
from scipy.optimize import Bounds, LinearConstraint, milp

from exodesign.exceptions import SolverError
from exodesign.redesign.accommodation import TIE, Accommodator
from exodesign.redesign.ranges import Ranges
from exodesign.typing import FloatArray, IntArray


@dataclass(frozen=True, eq=False)
class LatticeProblem:
    """The mixed-integer program, built (and inspectable) before it is solved.

    Attributes:
        c: objective per variable (cost of each threshold ``b``; 0 for ``y`` and ``x``).
        A: sparse constraint matrix; ``lb <= A z <= ub``.
        lb: lower bounds of the rows.
        ub: upper bounds of the rows.
        integrality: 1 for binary variables, 0 for continuous ones.
        b_index: (n_groups, K) variable index of ``b_{g,k}`` (k = 1..K), -1 beyond the cap.
        group_of: (2 n,) bound → group index.
        need: accommodated weight the candidates must add.
        n_candidates: people in the program.
    """

    c: FloatArray
    A: sp.csr_matrix
    lb: FloatArray
    ub: FloatArray
    integrality: IntArray
    b_index: IntArray
    group_of: IntArray
    need: float
    n_candidates: int


def _nearest(u: float, lo: float, hi: float, step: float) -> float:
    """The setting in [lo, hi] nearest u: a notch ``lo + k step``, or any value if step 0."""
    if step <= 0:
        return min(max(u, lo), hi)
    k = min(max(round((u - lo) / step), 0), round((hi - lo) / step))
    return lo + k * step


def _residuals(u: float, coef: float, lo: float, hi: float, step: float, ext: float,
               cap: int) -> tuple[int, list[float]]:
    """Bound (0 lower, 1 upper, -1 none) and residuals |a| |q - u| for 0..K added ``ext``."""
    if lo - TIE <= u <= hi + TIE:
        return -1, [abs(coef) * abs(_nearest(u, lo, hi, step) - u)]
    side = 0 if u < lo else 1
    out = []
    for k in range(cap + 1):
        a, b = (lo - k * ext, hi) if side == 0 else (lo, hi + k * ext)
        out.append(abs(coef) * abs(_nearest(u, a, b, step) - u))
        if (side == 0 and a <= u) or (side == 1 and b >= u):
            break
    return side, out


def _staircase(res: list[list[float]], budget: float) -> list[tuple[int, ...]]:
    """Minimal ``k`` vectors with ``sum_j res[j][k_j]^2 <= budget`` (each res[j] decreasing)."""
    if not res:
        return [()] if budget >= -TIE else []
    last = np.asarray(res[-1]) ** 2
    first_fit: dict[tuple[int, ...], int] = {}
    for head in itertools.product(*(range(len(r)) for r in res[:-1])):
        left = budget - sum(res[j][k] ** 2 for j, k in enumerate(head))
        ok = np.flatnonzero(last <= left + TIE)
        if ok.size:
            first_fit[head] = int(ok[0])
    # More notches on the head never need more on the last axis (residuals decrease), so
    # a vector is dominated exactly when a head one notch smaller needs the same last
    # count: checking those neighbours replaces a quadratic all-pairs comparison.
    out = []
    for head, k_last in first_fit.items():
        smaller = ((*head[:q], head[q] - 1, *head[q + 1:]) for q in range(len(head))
                   if head[q] > 0)
        if not any(first_fit.get(h) == k_last for h in smaller):
            out.append((*head, k_last))
    return out


def build_lattice_problem(acc: Accommodator, base: Ranges, need: float,
                          axis_weights: FloatArray, groups: IntArray,
                          max_notches: IntArray, candidates: IntArray,
                          lattice: FloatArray | None = None) -> LatticeProblem:
    """Build the program: ``candidates`` must add ``need`` accommodated weight to ``base``.

    Args:
        acc: the population against the device (axis-aligned sliders).
        base: the ranges to grow (on notches).
        need: weight of candidates to accommodate (``target * total - already in``).
        axis_weights: cost per m of added travel, per axis.
        groups: (2 n,) group index per bound (``2 j`` lower, ``2 j + 1`` upper of axis j).
        max_notches: (2 n,) most notches a bound may gain.
        candidates: subjects not accommodated by ``base`` (others would count twice).
        lattice: (n,) what one "notch" of extension is per axis, m: the scale step on
            stepped axes (the default), a design resolution on continuous ones. There
            per-side settings stay continuous (exact) while the shared axis is tried at
            half-resolution points (conservative: a design found is always valid).
    """
    sep = acc.kcf.separable
    setting_step = acc.kcf.step
    step = setting_step.copy() if lattice is None else np.asarray(lattice, dtype=float)
    if sep is None or np.any(step <= 0) or np.any((setting_step > 0) & (step != setting_step)):
        raise SolverError("the notch-lattice program needs axis-aligned sliders, and a "
                          "positive lattice equal to the step on stepped axes")
    tol2 = acc.tolerance ** 2
    lo, hi = base.lower, base.upper
    n = step.size
    n_groups = int(groups.max()) + 1
    cap_g = np.zeros(n_groups, dtype=np.int64)
    for d in range(2 * n):
        cap_g[groups[d]] = max(cap_g[groups[d]], int(max_notches[d]))
    b_index = np.full((n_groups, max(1, int(cap_g.max()))), -1, dtype=np.int64)
    cost: list[float] = []
    for g in range(n_groups):
        members = np.flatnonzero(groups == g)
        per_notch = float(sum(axis_weights[d // 2] * step[d // 2] for d in members))
        for k in range(int(cap_g[g])):
            b_index[g, k] = len(cost)
            cost.append(per_notch)
    rows: list[dict[int, float]] = []
    row_lb: list[float] = []
    row_ub: list[float] = []
    for g in range(n_groups):
        for k in range(int(cap_g[g]) - 1):
            rows.append({b_index[g, k + 1]: 1.0, b_index[g, k]: -1.0})
            row_lb.append(-np.inf)
            row_ub.append(0.0)
    integrality = [1] * len(cost)
    n_var = len(cost)

    def new_var(binary: bool) -> int:
        nonlocal n_var
        cost.append(0.0)
        integrality.append(1 if binary else 0)
        n_var += 1
        return n_var - 1

    def need_var(d: int, k: int) -> int | None:
        """Index of ``b`` meaning 'bound d gained >= k notches'; None if beyond the cap."""
        if k > max_notches[d]:
            return None
        return int(b_index[groups[d], k - 1])

    k_sh = sep.shared
    classes: dict[tuple[tuple[int, tuple[tuple[tuple[int, ...], ...], ...]], ...], float] = {}
    for i in candidates.tolist():
        tgt = acc.target[i]
        pres = acc.present[i]
        options = []
        if k_sh is None:
            t_options: list[tuple[float, int, int]] = [(0.0, -1, 0)]
        else:
            t_options = _shared_options(tgt, pres, sep.coord[:, k_sh], sep.coef[:, k_sh],
                                        float(lo[k_sh]), float(hi[k_sh]),
                                        float(setting_step[k_sh]), float(step[k_sh]),
                                        acc.tolerance, int(max_notches[2 * k_sh]),
                                        int(max_notches[2 * k_sh + 1]))
        for t, t_dir, t_k in t_options:
            side_stairs = []
            feasible = True
            for s in range(2):
                if not pres[s]:
                    continue
                budget = tol2
                axes_res = []
                axes_dir = []
                for c in range(3):
                    owners = [j for j in range(n) if sep.coord[s, j] == c]
                    if not owners:
                        budget -= tgt[s, c] ** 2
                    elif owners[0] == k_sh:
                        budget -= (tgt[s, c] - sep.coef[s, k_sh] * t) ** 2
                    else:
                        j = owners[0]
                        cap = int(max(max_notches[2 * j], max_notches[2 * j + 1]))
                        side, res = _residuals(tgt[s, c] / sep.coef[s, j], sep.coef[s, j],
                                               float(lo[j]), float(hi[j]),
                                               float(setting_step[j]), float(step[j]), cap)
                        axes_res.append(res)
                        axes_dir.append(2 * j + side if side >= 0 else -1)
                stair = _staircase(axes_res, budget)
                stair_vars = []
                for v in stair:
                    idx = [need_var(axes_dir[q], k) for q, k in enumerate(v) if k > 0]
                    if all(x is not None for x in idx):
                        stair_vars.append(tuple(sorted(x for x in idx if x is not None)))
                if not stair_vars:
                    feasible = False
                    break
                if () not in stair_vars:            # () = this side fits without extension
                    side_stairs.append(tuple(sorted(stair_vars)))
            if not feasible:
                continue
            t_var = need_var(2 * k_sh + t_dir, t_k) if (k_sh is not None and t_k > 0) else -1
            if t_var is None:
                continue
            options.append((t_var, tuple(sorted(side_stairs))))
        if options:
            # People with the same options are accommodated by exactly the same ranges:
            # one binary per class of them, with their summed weight.
            key = tuple(sorted(options))
            classes[key] = classes.get(key, 0.0) + float(acc.weight[i])
    cover: dict[int, float] = {}
    for key, weight in classes.items():
        y_vars = []
        for t_need, stairs in key:
            y = new_var(True)
            y_vars.append(y)
            cover[y] = weight
            if t_need >= 0:
                rows.append({y: 1.0, t_need: -1.0})
                row_lb.append(-np.inf)
                row_ub.append(0.0)
            for points in stairs:
                row = {y: 1.0}
                for v in points:
                    x = new_var(False)
                    row[x] = -1.0
                    for b in v:
                        rows.append({x: 1.0, b: -1.0})
                        row_lb.append(-np.inf)
                        row_ub.append(0.0)
                rows.append(row)
                row_lb.append(-np.inf)
                row_ub.append(0.0)
        if len(y_vars) > 1:
            rows.append(dict.fromkeys(y_vars, 1.0))
            row_lb.append(-np.inf)
            row_ub.append(1.0)
    rows.append(cover)
    row_lb.append(need)
    row_ub.append(np.inf)
    data, ri, ci = [], [], []
    for r, row in enumerate(rows):
        for col, val in row.items():
            ri.append(r)
            ci.append(col)
            data.append(val)
    A = sp.csr_matrix((data, (ri, ci)), shape=(len(rows), n_var))
    return LatticeProblem(c=np.asarray(cost), A=A, lb=np.asarray(row_lb), ub=np.asarray(row_ub),
                          integrality=np.asarray(integrality, dtype=np.int64), b_index=b_index,
                          group_of=np.asarray(groups, dtype=np.int64), need=need,
                          n_candidates=int(candidates.size))


def _shared_options(tgt: FloatArray, pres: npt.NDArray[np.bool_], coord: IntArray,
                    coef: FloatArray, lo: float, hi: float, step: float, ext: float,
                    tol: float, cap_lo: int, cap_hi: int) -> list[tuple[float, int, int]]:
    """Shared settings worth trying: (t, bound 0/1 or -1 inside, notches added).

    Stepped: every notch near the person. Continuous: points ``ext / 2`` apart (and the
    bounds), each charged the whole ``ext`` notches it needs.
    """
    centres = [tgt[s, coord[s]] / coef[s] for s in range(2) if pres[s]]
    reach = tol / float(np.min(np.abs(coef)))
    t_min, t_max = min(centres) - reach, max(centres) + reach
    if step > 0:
        top = round((hi - lo) / step)
        ks = range(max(math.floor((t_min - lo) / step), -cap_lo),
                   min(math.ceil((t_max - lo) / step), top + cap_hi) + 1)
        ts = [lo + k * step for k in ks]
    else:
        half = 0.5 * ext
        ts = [lo - k * half for k in range(1, 2 * cap_lo + 1) if lo - k * half >= t_min - half]
        ts += [hi + k * half for k in range(1, 2 * cap_hi + 1) if hi + k * half <= t_max + half]
        ts += list(np.linspace(lo, hi, max(2, math.ceil((hi - lo) / half) + 1)))
    out = []
    for t in ts:
        if not all(abs(tgt[s, coord[s]] - coef[s] * t) <= tol + TIE
                   for s in range(2) if pres[s]):
            continue
        if t < lo - TIE:
            out.append((t, 0, math.ceil((lo - t) / ext - 1e-9)))
        elif t > hi + TIE:
            out.append((t, 1, math.ceil((t - hi) / ext - 1e-9)))
        else:
            out.append((t, -1, 0))
    return out


class LatticeSolution(NamedTuple):
    """Notches added per bound group, whether HiGHS proved optimality, and its lower bound."""

    notches: IntArray
    optimal: bool
    lower_bound: float


def solve_lattice_problem(problem: LatticeProblem, time_limit: float = 60.0,
                          tie_break: bool = True) -> LatticeSolution:
    """Solve the program (HiGHS, MIP gap 0).

    Args:
        problem: from :func:`build_lattice_problem`.
        time_limit: seconds for each HiGHS run; past it the best design found is returned
            with ``optimal`` false.
        tie_break: among designs of least added travel, then take one that accommodates the
            most weight (a second program with the travel fixed).

    Raises:
        SolverError: HiGHS finds no feasible point (should not happen: the program is built
            only from people some ranges accommodate).
    """
    n_groups = problem.b_index.shape[0]
    if problem.need <= 0:
        return LatticeSolution(np.zeros(n_groups, dtype=np.int64), True, 0.0)
    bounds = Bounds(np.zeros(problem.c.size), np.ones(problem.c.size))
    options = {"time_limit": float(time_limit), "mip_rel_gap": 0.0, "presolve": True}
    res = milp(problem.c, integrality=problem.integrality, bounds=bounds,
               constraints=LinearConstraint(problem.A, problem.lb, problem.ub),
               options=options)
    if res.x is None:
        raise SolverError(f"notch-lattice program: HiGHS ended without a solution "
                          f"({res.message})")
    optimal = bool(res.status == 0)
    bound = float(getattr(res, "mip_dual_bound", np.nan))
    if not math.isfinite(bound):
        bound = float(res.fun) if optimal else 0.0
    x = res.x
    if tie_break and optimal:
        # Same travel (to half the smallest notch cost), most accommodated weight.
        slack = 0.5 * float(problem.c[problem.c > 0].min(initial=1.0))
        cover = -problem.A[-1].toarray().ravel()
        A2 = sp.vstack([problem.A, sp.csr_matrix(problem.c[None, :])])
        second = milp(cover, integrality=problem.integrality, bounds=bounds,
                      constraints=LinearConstraint(
                          A2, np.append(problem.lb, -np.inf),
                          np.append(problem.ub, float(res.fun) + slack)),
                      options=options)
        if second.x is not None and second.status == 0:
            x = second.x
    z = np.rint(x)
    notches = np.zeros(n_groups, dtype=np.int64)
    for g in range(n_groups):
        idx = problem.b_index[g][problem.b_index[g] >= 0]
        notches[g] = int(z[idx].sum()) if idx.size else 0
    return LatticeSolution(notches, optimal, bound)
