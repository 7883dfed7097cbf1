"""Exact optimum on the device's scale steps, by enumeration (vectorised numpy).

**Exact by construction.** The stepped search space is small (the default device has 7 height
notches and 9 × 9 notches per side). Every notch combination is evaluated; the bilateral
decomposition of :mod:`~exodesign.adjust.bilateral` makes that ``n_shared · (n_right + n_left)``
evaluations instead of the full product, without losing exactness. Nothing is rounded: the result
is the minimum over the whole grid, with ties broken as :mod:`~exodesign.adjust.objective` says
(then by fewer notch clicks, then by the first combination).

**Kinematics.** With every revolute axis fixed, the KCF origins are affine in the prismatic axes
(a slider adds a translation whose direction depends on the rotations upstream only). Candidates
are therefore exact: one Pinocchio evaluation per distinct combination of rotary notches, then
``o = o_u + J_u (q - q_u)`` for all prismatic notches at once.

Axes with a step of 0 (continuous) are handled by :func:`solve_mixed`: enumeration over the
stepped axes, the convex solver over the continuous ones.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Mapping, Sequence
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from exodesign.adjust.bilateral import split_axes
from exodesign.adjust.objective import TIE_TOL, Objective
from exodesign.adjust.targets import SideTargets
from exodesign.device import Device, Side
from exodesign.device.kinematics import linearise
from exodesign.exceptions import AdjustmentError
from exodesign.typing import FloatArray, IntArray

MAX_CANDIDATES = 4_000_000
"""Largest number of notch combinations (summed over the sides) searched exhaustively."""
MAX_MIXED = 400
"""Largest number of stepped combinations for which the continuous remainder is solved."""
_CHUNK_BUDGET = 3_000_000
_HOLD_TOL = 1e-9
_NOTCH_TOL = 1e-9


class SteppedSolution(NamedTuple):
    """Best settings for ``n`` shoulders.

    ``q`` (n, n_axes) SI, the objective ``value`` (n,) m, and each side's value (n,) m.
    """

    q: FloatArray
    value: FloatArray
    side: dict[Side, FloatArray]


def notch_values(lower: float, upper: float, step: float) -> FloatArray:
    """The notches ``lower + k step`` within ``[lower, upper]`` (SI)."""
    if step <= 0:
        raise AdjustmentError("notch_values: a continuous axis has no notches")
    n = int(np.floor((upper - lower) / step + _NOTCH_TOL))
    return np.asarray(lower + step * np.arange(n + 1), dtype=float)


def lexargmin(keys: Sequence[FloatArray], tols: Sequence[float]) -> IntArray:
    """Index along the last axis minimising ``keys`` lexicographically, each within its tolerance.

    Entries within ``tol`` of a key's minimum tie on it and go on to the next key; the first of
    the remaining entries wins.
    """
    mask = np.ones(np.broadcast_shapes(*(k.shape for k in keys)), dtype=bool)
    for key, tol in zip(keys, tols, strict=True):
        k = np.where(mask, key, np.inf)
        mask = k <= k.min(axis=-1, keepdims=True) + tol
    return np.asarray(np.argmax(mask, axis=-1), dtype=np.int64)


def candidate_origins(device: Device, side: Side, Q: FloatArray, q_ref: FloatArray) -> FloatArray:
    """Exact KCF origins (m, 3) of ``side`` in the torso frame for setting vectors ``Q`` (m, n)."""
    rot = [i for i, a in enumerate(device.axes) if a.kind == "revolute"]
    if not rot:
        lin = linearise(device, q_ref)
        return lin.origin[side] + (Q - q_ref) @ lin.jacobian[side].T
    out = np.empty((Q.shape[0], 3))
    if len(rot) == 1:                   # one rotary axis: a 1-D unique (much faster)
        values, inverse = np.unique(Q[:, rot[0]], return_inverse=True)
        combos = values[:, None]
    else:
        combos, inverse = np.unique(Q[:, rot], axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    for u, combo in enumerate(combos):
        q_u = q_ref.copy()
        q_u[rot] = combo
        lin = linearise(device, q_u)
        rows = inverse == u
        out[rows] = lin.origin[side] + (Q[rows] - q_u) @ lin.jacobian[side].T
    return out


def _count(columns: tuple[int, ...], grids: Mapping[int, FloatArray]) -> int:
    """How many rows :func:`_grid` would make (without making them)."""
    return math.prod(int(grids[i].size) for i in columns)


def _grid(columns: tuple[int, ...], grids: Mapping[int, FloatArray]) -> FloatArray:
    if not columns:
        return np.zeros((1, 0))
    return np.array(list(itertools.product(*(grids[i] for i in columns))), dtype=float)


def _clicks(values: FloatArray, columns: tuple[int, ...], q_ref: FloatArray,
            steps: FloatArray) -> FloatArray:
    if not columns:
        return np.zeros(values.shape[0])
    return np.abs(values - q_ref[list(columns)]) @ (1.0 / steps[list(columns)])


def solve_stepped(device: Device, targets: Mapping[Side, SideTargets], objective: Objective,
                  q_ref: npt.ArrayLike, lower: npt.ArrayLike, upper: npt.ArrayLike,
                  movable: Sequence[bool], *,
                  held_origin: Mapping[Side, FloatArray] | None = None) -> SteppedSolution:
    """The exact best notch combination for every shoulder in ``targets``.

    Args:
        device: the device (its kinematics; steps from its axes).
        targets: side → targets of ``n`` shoulders (the same ``n`` for every side).
        objective: the objective.
        q_ref: (n_axes,) current setting vector, SI; held axes stay there and notch clicks are
            counted from it.
        lower: (n_axes,) lower ends of the ranges, SI (the device's, or a redesign's).
        upper: (n_axes,) upper ends of the ranges, SI.
        movable: which axes may move.
        held_origin: side → KCF origin at ``q_ref`` when partly observable CORs hold their unknown
            directions (combinations that move the KCF along them are excluded).

    Raises:
        AdjustmentError: a movable axis is continuous, or the grid is too large to enumerate.
    """
    q0 = np.asarray(q_ref, dtype=float)
    lo = np.asarray(lower, dtype=float)
    hi = np.asarray(upper, dtype=float)
    steps = np.array([a.step for a in device.axes])
    sides = list(targets)
    split = split_axes(device, sides, movable)
    grids = {}
    for i in split.shared + tuple(j for s in sides for j in split.own[s]):
        if steps[i] <= 0:
            raise AdjustmentError(f"axis {device.axes[i].name!r} is continuous: the stepped "
                                  f"search needs a step on every moving axis")
        grids[i] = notch_values(lo[i], hi[i], steps[i])
    total = _count(split.shared, grids) * sum(_count(split.own[s], grids) for s in sides)
    if total > MAX_CANDIDATES:      # counted before anything is built: never exhaust memory
        raise AdjustmentError(f"the stepped search would enumerate {total} notch combinations "
                              f"(limit {MAX_CANDIDATES}); use continuous settings")
    S = _grid(split.shared, grids)
    shared_clicks = _clicks(S, split.shared, q0, steps)
    own = {s: _grid(split.own[s], grids) for s in sides}
    origins: dict[Side, FloatArray] = {}
    feasible: dict[Side, FloatArray] = {}
    for s in sides:
        n_i, n_j = S.shape[0], own[s].shape[0]
        Q = np.tile(q0, (n_i, n_j, 1))
        Q[:, :, list(split.shared)] = S[:, None, :]
        Q[:, :, list(split.own[s])] = own[s][None, :, :]
        C = candidate_origins(device, s, Q.reshape(-1, q0.size), q0)
        origins[s] = C
        ok = np.ones(C.shape[0], dtype=bool)
        t = targets[s]
        if held_origin is not None and t.partial:
            for H in t.hold:
                ok &= np.linalg.norm((C - held_origin[s]) @ H.T, axis=1) <= _HOLD_TOL
        feasible[s] = ok.reshape(n_i, n_j)
    n = next(iter(targets.values())).h.shape[0]
    per_row = max(1, sum(t.n_cors * origins[s].shape[0] for s, t in targets.items()))
    chunk = max(1, _CHUNK_BUDGET // per_row)
    q_out = np.empty((n, q0.size))
    value = np.empty(n)
    side_out = {s: np.empty(n) for s in sides}
    for start in range(0, n, chunk):
        rows = slice(start, min(n, start + chunk))
        best_side, best_j, clicks = {}, {}, {}
        for s in sides:
            t = targets[s]
            sub = SideTargets(s, t.h[rows], t.proj, t.hold, t.cov, t.labels)
            n_i, n_j = feasible[s].shape
            v = objective.side_value(objective.cor_values(origins[s], sub)).reshape(-1, n_i, n_j)
            v = np.where(feasible[s][None], v, np.inf)
            oc = _clicks(own[s], split.own[s], q0, steps)
            j = lexargmin([v, np.broadcast_to(oc, v.shape)], [TIE_TOL, _NOTCH_TOL])
            best_j[s] = j
            best_side[s] = np.take_along_axis(v, j[..., None], axis=-1)[..., 0]
            clicks[s] = oc[j]
        P = objective.combine([best_side[s] for s in sides])
        S2 = np.sum([best_side[s] ** 2 for s in sides], axis=0)
        C2 = shared_clicks[None, :] + np.sum([clicks[s] for s in sides], axis=0)
        pick = lexargmin([P, S2, C2], [TIE_TOL, 1e-12, _NOTCH_TOL])
        m = pick.size
        q = np.tile(q0, (m, 1))
        q[:, list(split.shared)] = S[pick]
        for s in sides:
            j = best_j[s][np.arange(m), pick]
            q[:, list(split.own[s])] = own[s][j]
            side_out[s][rows] = best_side[s][np.arange(m), pick]
        q_out[rows] = q
        value[rows] = P[np.arange(m), pick]
    if not np.all(np.isfinite(value)):
        raise AdjustmentError("no notch combination keeps the unobservable COR directions held")
    return SteppedSolution(q=q_out, value=value, side=side_out)


ContinuousRemainder = Callable[[FloatArray, FloatArray, FloatArray], tuple[FloatArray, float]]


def solve_mixed(device: Device, q_ref: npt.ArrayLike, lower: npt.ArrayLike,
                upper: npt.ArrayLike, movable: Sequence[bool], sides: Sequence[Side],
                remainder: ContinuousRemainder,
                score: Callable[[FloatArray], tuple[float, float]]) -> FloatArray:
    """Best setting when some moving axes are stepped and others continuous (one shoulder).

    Every combination of the stepped moving axes' notches is fixed in turn and ``remainder``
    optimises the continuous axes (exactly, by the convex solver); the best combination wins.

    Args:
        device: the device.
        q_ref: (n_axes,) current setting vector, SI.
        lower: (n_axes,) lower ends of the ranges, SI.
        upper: (n_axes,) upper ends of the ranges, SI.
        movable: which axes may move.
        sides: the sides involved.
        remainder: ``(q_start, lower, upper) → (q, value)`` over the continuous axes, with the
            stepped ones locked by equal bounds.
        score: ``q → (objective, sum of squared side values)`` for the tie-break.

    Raises:
        AdjustmentError: more than :data:`MAX_MIXED` stepped combinations.
    """
    q0 = np.asarray(q_ref, dtype=float)
    lo = np.asarray(lower, dtype=float)
    hi = np.asarray(upper, dtype=float)
    split = split_axes(device, sides, movable)
    moving = split.shared + tuple(j for s in sides for j in split.own[s])
    stepped = tuple(i for i in moving if device.axes[i].step > 0)
    grids = {i: notch_values(lo[i], hi[i], device.axes[i].step) for i in stepped}
    n_combos = _count(stepped, grids)
    if n_combos > MAX_MIXED:
        raise AdjustmentError(f"{n_combos} combinations of stepped axes with continuous "
                              f"ones (limit {MAX_MIXED}); use continuous settings")
    combos = _grid(stepped, grids)
    steps = np.array([a.step if a.step > 0 else 1.0 for a in device.axes])
    free_lo = np.where(movable, lo, q0)
    free_hi = np.where(movable, hi, q0)
    results = []
    for combo in combos:
        l_c, h_c = free_lo.copy(), free_hi.copy()
        l_c[list(stepped)] = combo
        h_c[list(stepped)] = combo
        start = np.clip(q0, l_c, h_c)
        q, _ = remainder(start, l_c, h_c)
        p, s2 = score(q)
        results.append((q, p, s2, float(_clicks(combo[None], stepped, q0, steps)[0])))
    keys = [np.array([r[k] for r in results]) for k in (1, 2, 3)]
    best = int(lexargmin(keys, [TIE_TOL, 1e-12, _NOTCH_TOL]))
    return results[best][0]
