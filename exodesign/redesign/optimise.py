"""Range redesign: the least added travel that accommodates a target fraction of a population.

:func:`optimise_ranges` picks the method the device allows:

* axis-aligned, stepped sliders (the default device): the exact mixed-integer program on the
  notch lattice (:mod:`exodesign.redesign.milp`, HiGHS);
* a device with rotary axes (no affine model): whole notches added greedily, the best
  accommodation gain per added travel first, exact accommodation at every step
  (:mod:`exodesign.redesign.rotary`), then pruned; not proven least-travel;
* otherwise, an *iterative convex* method: the cover SOCP (:mod:`exodesign.redesign.cover`,
  solved by a working set) for every candidate, then people are dropped, those pushing the
  bounds hardest first (the duals of ``L <= q_i <= U``), while the rest still reach the
  target; the best design seen is then shrunk bound by bound as far as the exact
  accommodation test allows; on stepped axes the last few designs reaching the target
  (:data:`ROUNDED`) are each rounded out to notches, repaired and pruned notch by notch, and
  the least travel wins.

:func:`cover_all` is the "every person of a chosen set" case (exact: the SOCP, or the same
mixed-integer program). Every answer's accommodation is recomputed exactly before it is
returned.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from exodesign.device import AdjustmentAxis
from exodesign.exceptions import DeviceError, PopulationError, ResourceError, UnreachableTargetError
from exodesign.limits import MAX_LATTICE_NOTCHES
from exodesign.redesign import cover as cover_mod
from exodesign.redesign.accommodation import TIE, Accommodator, fraction
from exodesign.redesign.milp import build_lattice_problem, solve_lattice_problem
from exodesign.redesign.notches import greedy_notches, group_ext, notch_repair, with_ext
from exodesign.redesign.ranges import Ranges, snap
from exodesign.redesign.stops import REACH, mirrored_bounds, reach_of, unbounded
from exodesign.typing import FloatArray, IntArray

Progress = Callable[[float, str], None]
ROUNDED = 3
"""Continuous designs of the iterative convex method rounded to notches (the cheapest last)."""


@dataclass(frozen=True, eq=False)
class RangeDesign:
    """A redesign: new ranges, what they add and whom they accommodate.

    Attributes:
        base: the ranges it grows.
        ranges: the redesigned ranges.
        tolerance: allowed misalignment, m.
        target: the accommodation asked for (weighted fraction of subjects).
        fraction_base: accommodation by ``base``.
        fraction: accommodation by ``ranges`` (recomputed exactly).
        axis_weights: cost per m of added travel, per axis, as asked for (the optimisation
            uses them relative to the largest: only their ratios matter).
        method: ``none needed``, ``milp``, ``socp``, ``iterative convex`` or (a device with
            rotary axes) ``greedy notches``.
        optimal: whether the design is proven least-travel (for its lattice: whole notches
            on stepped axes).
        lower_bound: a proven lower bound on the weighted added travel, m (0 if unknown).
    """

    base: Ranges
    ranges: Ranges
    tolerance: float
    target: float
    fraction_base: float
    fraction: float
    axis_weights: FloatArray
    method: str
    optimal: bool
    lower_bound: float

    @property
    def added(self) -> tuple[FloatArray, FloatArray]:
        """Travel added below and above the base ranges per axis, m."""
        return self.ranges.added(self.base)

    @property
    def added_travel(self) -> float:
        """Total range added over all axes and both ends, m (unweighted)."""
        return self.ranges.added_travel(self.base)

    @property
    def cost(self) -> float:
        """Weighted added travel, m (what was minimised, up to the weights' common scale)."""
        return self.ranges.added_travel(self.base, self.axis_weights)

    def added_mm(self, axes: Sequence[AdjustmentAxis] | None = None) -> dict[str, list[float]]:
        """``{axis: [added below, added above]}`` in mm (degrees for rotary ``axes``)."""
        down, up = self.added
        scale = [1e3] * len(down) if axes is None else [a.scale for a in axes]
        return {n: [round(float(a) * k, 6) + 0.0, round(float(b) * k, 6) + 0.0]
                for n, a, b, k in zip(self.ranges.names, down, up, scale, strict=True)}


def _groups(acc: Accommodator, symmetric: bool) -> IntArray:
    n = acc.kcf.n_axes
    groups = np.arange(2 * n, dtype=np.int64)
    if symmetric:
        for g, grp in enumerate(mirrored_bounds(acc.kcf)):
            for j, s in grp.members:
                groups[2 * j + s] = g
    return groups


MAX_WEIGHT_RATIO = 1e9
"""Largest ratio of two axis weights: beyond it the lighter axis's cost is below the
solvers' tolerances, so the redesign would not be the one the weights ask for."""


def relative_axis_weights(axis_weights: npt.ArrayLike | None, names: Sequence[str]
                          ) -> FloatArray:
    """Axis weights rescaled so the largest is 1: only their ratios matter.

    Any uniform scaling (``1e-300`` ... ``1e300`` on every axis) gives the same weights and
    so the same redesign; the rescaling works on logarithms, so nothing underflows.

    Raises:
        PopulationError: not one finite number > 0 per axis, or two weights further apart
            than :data:`MAX_WEIGHT_RATIO`.
    """
    n = len(names)
    w = np.ones(n) if axis_weights is None else np.asarray(axis_weights, dtype=float)
    if w.shape != (n,) or not np.all(np.isfinite(w)) or np.any(w <= 0):
        raise PopulationError(f"axis weights must be {n} finite numbers > 0 (one per axis: "
                              f"{', '.join(names)}), got {w.tolist()}")
    log_w = np.log10(w)
    spread = float(log_w.max() - log_w.min())
    if spread > math.log10(MAX_WEIGHT_RATIO):
        lo, hi = int(np.argmin(log_w)), int(np.argmax(log_w))
        raise PopulationError(f"axis weights {names[hi]} {w[hi]:g} and {names[lo]} {w[lo]:g} "
                              f"differ by more than a factor {MAX_WEIGHT_RATIO:g}: the lighter "
                              f"axis's cost would vanish in the solver; bring them closer")
    return np.power(10.0, log_w - log_w.max())


def _weights(acc: Accommodator, axis_weights: npt.ArrayLike | None
             ) -> tuple[FloatArray, FloatArray]:
    """The weights as asked for (checked) and relative to the largest (what is optimised)."""
    relative = relative_axis_weights(axis_weights, acc.kcf.names)
    asked = np.ones(relative.size) if axis_weights is None else \
        np.asarray(axis_weights, dtype=float).copy()
    return asked, relative


def _lattice(acc: Accommodator, resolution: float) -> FloatArray:
    if not (math.isfinite(resolution) and resolution > 0):
        raise PopulationError(f"resolution must be a positive length, got {resolution!r} m")
    return np.where(acc.kcf.step > 0, acc.kcf.step, resolution)


def _max_notches(acc: Accommodator, base: Ranges, rows: IntArray, reach: float,
                 step: FloatArray) -> IntArray:
    """Most notches any candidate could need per bound (a cap for the program)."""
    sep = acc.kcf.separable
    assert sep is not None
    out = np.zeros(2 * step.size, dtype=np.int64)
    cap = np.ceil(reach / step - 1e-9).astype(np.int64)
    for j in range(step.size):
        far_lo = far_hi = 0.0
        for s in range(2):
            c = int(sep.coord[s, j])
            if c < 0 or rows.size == 0:
                continue
            pres = acc.present[rows, s]
            u = acc.target[rows, s, c][pres] / sep.coef[s, j]
            if u.size:
                slack = acc.tolerance / abs(sep.coef[s, j])
                far_lo = max(far_lo, float(np.max(base.lower[j] - u)) + slack)
                far_hi = max(far_hi, float(np.max(u - base.upper[j])) + slack)
        out[2 * j] = min(cap[j], max(0, math.ceil(far_lo / step[j]) + 1))
        out[2 * j + 1] = min(cap[j], max(0, math.ceil(far_hi / step[j]) + 1))
    _check_lattice_size(acc, out, step)
    return out


def _check_lattice_size(acc: Accommodator, caps: IntArray, step: FloatArray) -> None:
    """Refuse, before it is built, a mixed-integer program with too fine a notch grid.

    Raises:
        ResourceError: more than :data:`~exodesign.limits.MAX_LATTICE_NOTCHES` notch
            variables; names the axis with the most and how much coarser would fit.
    """
    total = int(caps.sum())
    if total <= MAX_LATTICE_NOTCHES:
        return
    per_axis = caps.reshape(-1, 2).sum(axis=1)
    j = int(np.argmax(per_axis))
    raise ResourceError(
        f"the redesign's notch grid is too fine: {total} notches to choose from (most on "
        f"{acc.kcf.names[j]}, step {step[j] * 1e3:g} mm); at most {MAX_LATTICE_NOTCHES}: give "
        f"notches about {total / MAX_LATTICE_NOTCHES:.2g}x coarser (--step-mm, or step_mm in "
        f"the spec) or limit the growth (--max-extension-mm)")


def _design(acc: Accommodator, base: Ranges, ranges: Ranges, target: float, asked: FloatArray,
            method: str, optimal: bool, bound: float, frac0: float) -> RangeDesign:
    """The design; ``bound`` is in the relative weights' units, reported in ``asked``'s."""
    return RangeDesign(base=base, ranges=ranges, tolerance=acc.tolerance, target=target,
                       fraction_base=frac0, fraction=acc.fraction(ranges), axis_weights=asked,
                       method=method, optimal=optimal,
                       lower_bound=max(0.0, bound) * float(np.max(asked)))


def _from_notches(base: Ranges, notches: IntArray, groups: IntArray, lattice: FloatArray
                  ) -> Ranges:
    ext = notches[groups] * np.repeat(lattice, 2)
    return base.extended(ext[0::2], ext[1::2])


def optimise_ranges(acc: Accommodator, target: float = 0.95, *, base: Ranges | None = None,
                    axis_weights: npt.ArrayLike | None = None, symmetric: bool = False,
                    max_extension: float | None = None, time_limit: float = 60.0,
                    resolution: float | None = None, progress: Progress | None = None
                    ) -> RangeDesign:
    """The least (weighted) added travel whose ranges accommodate ``target`` of the subjects.

    Args:
        acc: the population against the device.
        target: weighted fraction of subjects to accommodate, in (0, 1].
        base: ranges to grow (default: the device's); ranges only grow.
        axis_weights: cost per m of added travel per axis (default 1: total added travel).
        symmetric: mirrored right/left axes grow alike (see
            :func:`~exodesign.redesign.stops.mirrored_bounds`).
        max_extension: most any bound may grow, m (default 1 m: unlimited in practice).
        time_limit: seconds for each mixed-integer solve.
        resolution: design resolution of continuous axes' bounds, m (the program's
            lattice there; the result is then fitted exactly and shrunk continuously);
            default 2 mm for up to 200 candidates, 5 mm above (a finer lattice finds
            better sets of people, a coarser one is solved faster).
        progress: called with (fraction done, what) on long work.

    Raises:
        PopulationError: a bad target or weights.
        UnreachableTargetError: a target no ranges within ``max_extension`` can reach (it
            carries the best reachable fraction).
    """
    if not (math.isfinite(target) and 0.0 < target <= 1.0):
        raise PopulationError(f"target must be an accommodation fraction in (0, 1], "
                              f"got {target!r}")
    note = progress or (lambda _f, _m: None)
    asked, w = _weights(acc, axis_weights)
    base = snap(acc.kcf, base or acc.ranges())
    base_acc = acc.evaluate(base)
    frac0 = base_acc.fraction
    if frac0 >= target - TIE:
        return _design(acc, base, base, target, asked, "none needed", True, 0.0, frac0)
    reach = REACH if max_extension is None else float(max_extension)
    reachable = acc.evaluate(unbounded(acc, base, max_extension)).accommodated
    best_frac = fraction(reachable, acc.weight)
    if best_frac < target - TIE:
        raise UnreachableTargetError(
            f"target {target:g} cannot be reached: any ranges (each bound grown by up to "
            f"{reach * 1e3:g} mm) accommodate at most {best_frac:.4f} of the subjects",
            target=target, best_fraction=best_frac)
    cand = np.flatnonzero(~base_acc.accommodated & reachable)
    total = float(acc.weight.sum())
    need = target * total - float(acc.weight[base_acc.accommodated].sum()) - TIE * total
    groups = _groups(acc, symmetric)
    note(0.05, "candidates")
    if acc.kcf.separable is not None:
        if resolution is None:
            resolution = 2e-3 if cand.size <= 200 else 5e-3
        lattice = _lattice(acc, resolution)
        caps = _max_notches(acc, base, cand, reach, lattice)
        problem = build_lattice_problem(acc, base, need, w, groups, caps, cand, lattice)
        note(0.3, "mixed-integer program")
        stepped = bool(np.all(acc.kcf.step > 0))
        sol = solve_lattice_problem(problem, time_limit=time_limit, tie_break=stepped)
        ranges = _from_notches(base, sol.notches, groups, lattice)
        note(0.9, "checking")
        if stepped:
            return _design(acc, base, ranges, target, asked, "milp", sol.optimal,
                           sol.lower_bound, frac0)
        # The lattice program chose whom to fit; the cover SOCP fits exactly those people
        # with continuous bounds, then every bound shrinks as far as the target allows.
        # The iterative convex method gives a second candidate; the cheaper one wins.
        note(0.5, "iterative convex")
        found = [(_polish(acc, base, ranges, cand, target, w, groups, max_extension),
                  f"milp ({resolution * 1e3:g} mm lattice) + socp")]
        peeled = _peel(acc, base, cand, need, w, groups, max_extension, note)
        found.append((_polish(acc, base, peeled, cand, target, w, groups, max_extension),
                      "iterative convex"))
        ranges, method = min(found, key=lambda f: f[0].added_travel(base, w))
        return _design(acc, base, ranges, target, asked, method, False, 0.0, frac0)
    if acc.has_rotary:
        # No affine model to propose ranges from: grow whole notches greedily from the base
        # (exact accommodation at every step), then prune.
        note(0.3, "greedy notches")
        ranges = greedy_notches(acc, base, target, w, groups, reach_of(acc, max_extension))
        note(1.0, "done")
        return _design(acc, base, ranges, target, asked, "greedy notches", False, 0.0, frac0)
    designs = _peel_all(acc, base, cand, need, w, groups, max_extension, note)
    if np.any(acc.kcf.step > 0):
        # the cheapest continuous design need not round to the cheapest notches: the last
        # few are rounded, the least travel (then the most accommodated) wins
        rounded = [notch_repair(acc, base, r, target, w, groups) for r in designs[-ROUNDED:]]
        ranges = min(rounded, key=lambda r: (round(r.added_travel(base, w), 12),
                                             -acc.fraction(r)))
    else:
        ranges = _shrink(acc, base, designs[-1], target, w, groups)
    note(1.0, "done")
    return _design(acc, base, ranges, target, asked, "iterative convex", False, 0.0, frac0)


def cover_all(acc: Accommodator, subjects: npt.ArrayLike, *, base: Ranges | None = None,
              axis_weights: npt.ArrayLike | None = None, symmetric: bool = False,
              max_extension: float | None = None, time_limit: float = 60.0
              ) -> RangeDesign:
    """The least added travel that accommodates *every* subject where ``subjects`` is true.

    Exact: the cover SOCP for continuous axes (any affine device), the notch-lattice
    mixed-integer program for axis-aligned stepped sliders.

    Raises:
        PopulationError: a chosen subject that no ranges within ``max_extension`` accommodate.
    """
    if acc.has_rotary:
        raise DeviceError("cover_all needs prismatic adjustment axes (an affine device); use "
                          "optimise_ranges(target=...) for a device with rotary axes")
    mask = np.asarray(subjects, dtype=bool)
    asked, w = _weights(acc, axis_weights)
    base = snap(acc.kcf, base or acc.ranges())
    base_acc = acc.evaluate(base)
    reach = REACH if max_extension is None else float(max_extension)
    reachable = acc.evaluate(unbounded(acc, base, max_extension)).accommodated
    if np.any(mask & ~reachable):
        i = int(np.flatnonzero(mask & ~reachable)[0])
        raise PopulationError(f"subject {acc.subjects.ids[i]!r} cannot be accommodated by "
                              f"any ranges (bounds grown by up to {reach * 1e3:g} mm)")
    cand = np.flatnonzero(mask & ~base_acc.accommodated)
    target = fraction(mask | base_acc.accommodated, acc.weight)
    groups = _groups(acc, symmetric)
    if cand.size == 0:
        return _design(acc, base, base, target, asked, "none needed", True, 0.0,
                       base_acc.fraction)
    if acc.kcf.separable is not None and np.all(acc.kcf.step > 0):
        need = float(acc.weight[cand].sum()) * (1 - 1e-12)
        step = acc.kcf.step
        problem = build_lattice_problem(acc, base, need, w, groups,
                                        _max_notches(acc, base, cand, reach, step), cand)
        sol = solve_lattice_problem(problem, time_limit=time_limit, tie_break=False)
        return _design(acc, base, _from_notches(base, sol.notches, groups, step), target, asked,
                       "milp", sol.optimal, sol.lower_bound, base_acc.fraction)
    prob = cover_mod.build_cover_problem(acc, cand, base, w, groups, max_extension)
    ranges = cover_mod.solve_cover_problem(prob, base)
    cost = ranges.added_travel(base, w)
    exact = not np.any(acc.kcf.step > 0)
    if not exact:
        ranges = notch_repair(acc, base, ranges, target, w, groups, rows=cand)
    return _design(acc, base, ranges, target, asked, "socp", exact, cost if exact else 0.0,
                   base_acc.fraction)


def _polish(acc: Accommodator, base: Ranges, ranges: Ranges, cand: IntArray, target: float,
            w: FloatArray, groups: IntArray, max_extension: float | None) -> Ranges:
    """The exact cover of whom ``ranges`` fit, then each bound shrunk as far as it can."""
    chosen = cand[acc.accommodated(ranges.lower, ranges.upper, cand)]
    prob = cover_mod.build_cover_problem(acc, chosen, base, w, groups, max_extension)
    exact = cover_mod.solve_cover_problem(prob, base)
    if exact.added_travel(base, w) <= ranges.added_travel(base, w):
        ranges = exact
    return _shrink(acc, base, ranges, target, w, groups)


# ---------------------------------------------------------------------- iterative convex
def _peel(acc: Accommodator, base: Ranges, cand: IntArray, need: float, w: FloatArray,
          groups: IntArray, max_extension: float | None, note: Progress) -> Ranges:
    """Cover SOCPs on shrinking sets: drop the people pushing the bounds hardest first."""
    return _peel_all(acc, base, cand, need, w, groups, max_extension, note)[-1]


def _peel_all(acc: Accommodator, base: Ranges, cand: IntArray, need: float, w: FloatArray,
              groups: IntArray, max_extension: float | None, note: Progress,
              whole: bool = False) -> list[Ranges]:
    """The iterative convex method's designs reaching the target, each cheaper, best last.

    ``whole``: every cover program over all of its people (the working set's reference).
    """
    keep = cand.copy()
    best: Ranges | None = None
    best_cost = math.inf
    found: list[Ranges] = []
    start = float(acc.weight[keep].sum()) - need
    cover = cover_mod.WorkingCover(acc, cand, base, w, groups, max_extension, whole=whole)
    while True:
        # who of the candidates the cover fits continuously (on notches it is rounded later)
        ranges, push = cover.solve(keep)
        cost = ranges.added_travel(base, w)
        if cost < best_cost and cover.reaches(acc.weight[cand], need):
            best, best_cost = ranges, cost
            found.append(ranges)
        surplus = float(acc.weight[keep].sum()) - need
        note(0.05 + 0.8 * (1 - surplus / max(start, 1e-12)), "iterative convex")
        push = push / acc.weight[keep]
        if surplus <= 0 or not np.any(push > 1e-9):
            break
        order = np.argsort(-push, kind="stable")
        order = order[push[order] > 1e-9]
        cum = np.cumsum(acc.weight[keep][order])
        n_drop = max(1, int(np.searchsorted(cum, 0.25 * surplus, side="right")))
        n_drop = min(n_drop, int(np.searchsorted(cum, surplus, side="right")))
        if n_drop == 0:
            break
        keep = np.delete(keep, order[:n_drop])
    if best is None:                         # cannot happen: the first set reaches the target
        raise PopulationError("iterative convex redesign found no design reaching the target")
    return found


def _ok(acc: Accommodator, r: Ranges, target: float, rows: IntArray | None) -> bool:
    if rows is None:
        return acc.fraction(r) >= target - TIE
    return bool(np.all(acc.accommodated(r.lower, r.upper, rows)))


def _shrink(acc: Accommodator, base: Ranges, ranges: Ranges, target: float, w: FloatArray,
            groups: IntArray) -> Ranges:
    """Shrink each bound group as far as the target allows (bisection, exact test)."""
    ext = group_ext(acc, base, ranges, groups)
    for _ in range(4):
        moved = False
        for g in np.argsort(-ext):
            if ext[g] <= 0:
                continue
            lo, hi = 0.0, float(ext[g])
            trial = ext.copy()
            trial[g] = 0.0
            if _ok(acc, with_ext(base, trial, groups), target, None):
                ext, moved = trial, True
                continue
            for _ in range(40):
                mid = 0.5 * (lo + hi)
                trial[g] = mid
                if _ok(acc, with_ext(base, trial, groups), target, None):
                    hi = mid
                else:
                    lo = mid
            if hi < ext[g] - 1e-10:
                ext[g], moved = hi, True
        if not moved:
            break
    return with_ext(base, ext, groups)
