r"""Best settings for many shoulders at once, vectorised (populations, range redesign).

Signature (everything SI)::

    recommend_batch(device, cors, *, frame="torso", setting=None, objective="worst",
                    stepped=True, lower=None, upper=None, lock=()) -> BatchAdjustment

* ``cors``: side → (n, 3) COR positions, one row per person; give ``right``, ``left`` or both
  (every person of one call has the same sides; split a population with one-sided subjects into
  calls per side set). ``frame="torso"`` (a population CSV) or ``"kcf"`` (misalignments in each
  side's KCF at ``setting``, as fits give them).
* ``objective``: ``worst`` (default: a person is accommodated within a tolerance iff the worst
  side is) or ``mean`` over the sides.
* ``stepped``: exact on the notches (enumeration, :mod:`~exodesign.adjust.discrete`), or
  continuous. ``lower``/``upper`` (n_axes,) replace the device's ranges (a redesign); notches then
  run from ``lower`` in the axis's step.
* Returns :class:`BatchAdjustment`: ``setting`` (n, n_axes), ``residual`` {side: (n,)},
  ``objective`` (n,), ``at_bound`` (n, n_axes) (which moving axes end on a bound).

Continuous, exact and vectorised for prismatic devices with at most one shared axis (the default
device): for a fixed shared value each side is a box-constrained least-squares problem, solved
exactly by enumerating its active sets (``3^k`` patterns, ``k`` own axes); the side-optimised
objective is convex in the shared axis and is minimised by golden-section search to floating-point
accuracy; ties (a flat objective in the shared axis) are broken as everywhere else in this package,
by the smaller sum of squared side values. Stepped answers equal :func:`recommend`'s full plan;
continuous ones equal its convex solution to solver accuracy. The per-COR uncertainty options of
:func:`recommend` are not offered here (one nominal COR per side and person).
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from exodesign.adjust.bilateral import AxisSplit, golden_minimise, level_edge, split_axes
from exodesign.adjust.discrete import lexargmin, solve_stepped
from exodesign.adjust.objective import TIE_BAND, TIE_TOL, Aggregate, Objective
from exodesign.adjust.recommend import current_setting
from exodesign.adjust.targets import SideTargets
from exodesign.device import SIDES, Device, Side
from exodesign.device.kinematics import linearise
from exodesign.exceptions import AdjustmentError, DeviceError
from exodesign.typing import BoolArray, FloatArray

_AT_BOUND = 1e-9
_MAX_OWN = 6


@dataclass(frozen=True)
class BatchAdjustment:
    """Best settings for ``n`` shoulders (SI).

    Attributes:
        axis_names: the axes, in the column order of ``setting``.
        setting: (n, n_axes) best absolute settings.
        residual: side → (n,) misalignment after the setting, m.
        objective: (n,) the objective (worst or mean over the sides), m.
        at_bound: (n, n_axes) whether a moving axis ends on a bound of its range.
    """

    axis_names: tuple[str, ...]
    setting: FloatArray
    residual: dict[Side, FloatArray]
    objective: FloatArray
    at_bound: BoolArray


class BoxLsq:
    """Exact ``min ‖A x - b‖`` over ``lo ≤ x ≤ hi`` for many right-hand sides ``b``.

    Every active-set pattern (each variable free, at its lower or at its upper bound) is solved by
    least squares on its free columns; the optimum's own pattern is among them, so the best
    feasible candidate is the optimum (ties: the smaller ``‖x‖``). Patterns whose free columns are
    rank deficient are skipped (some optimum then has more variables on bounds). The patterns'
    pseudo-inverses are computed once; all patterns are solved in one vectorised pass. With
    orthogonal columns the problem separates and clipping is exact (no enumeration).

    Args:
        A: (3, k) matrix; lo, hi: (k,) bounds (``lo ≤ 0 ≤ hi`` is not required).
    """

    def __init__(self, A: FloatArray, lo: FloatArray, hi: FloatArray) -> None:
        self.A, self.lo, self.hi = A, lo, hi
        k = A.shape[1]
        gram = A.T @ A
        scale = max(float(np.abs(gram).max()), 1e-300) if k else 1.0
        # Orthogonal columns (every slider along its own direction, as on the default device):
        # the problem separates per variable and clipping the unconstrained solution is exact.
        self.separable = bool(k) and bool(np.all(np.abs(gram - np.diag(np.diag(gram)))
                                                 <= 1e-12 * scale)) and bool(
            np.all(np.diag(gram) > 1e-12 * scale))
        self.sep_gain = (A / np.diag(gram)).T if self.separable else np.zeros((k, 3))
        fixed, gains, free_masks = [], [], []
        for pattern in itertools.product((0, 1, 2), repeat=k):
            pat = np.array(pattern, dtype=int)
            free = pat == 0
            G = np.zeros((k, 3))
            if free.any():
                Af = A[:, free]
                if np.linalg.matrix_rank(Af, tol=1e-12) < free.sum():
                    continue
                G[free] = np.linalg.pinv(Af)
            fixed.append(np.where(free, 0.0, np.where(pat == 1, lo, hi)))
            gains.append(G)
            free_masks.append(free)
        # pattern p: x = F_p + G_p (b - A F_p), G_p the free columns' pseudo-inverse (rows)
        self.F = np.array(fixed, dtype=float).reshape(-1, k)
        self.G = np.array(gains, dtype=float).reshape(-1, k, 3)
        self.free = np.array(free_masks, dtype=bool).reshape(-1, k)
        self.AF = self.F @ A.T

    def solve(self, b: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``(x (n, k), residual norm (n,))`` for right-hand sides ``b`` (n, 3)."""
        n, k = b.shape[0], self.A.shape[1]
        if k == 0:
            return np.zeros((n, 0)), np.linalg.norm(b, axis=1)
        if self.separable:
            x = np.clip(b @ self.sep_gain.T, self.lo, self.hi)
            return x, np.linalg.norm(x @ self.A.T - b, axis=1)
        rhs = b[:, None, :] - self.AF[None]
        x = self.F[None] + np.einsum("pkj,npj->npk", self.G, rhs, optimize=True)
        inside = (x >= self.lo - 1e-12) & (x <= self.hi + 1e-12)
        ok = np.all(inside | ~self.free[None], axis=2)
        x = np.clip(x, self.lo, self.hi)
        e = x @ self.A.T - b[:, None, :]
        v = np.where(ok, np.sqrt(np.einsum("npi,npi->np", e, e)), np.inf)
        c = np.einsum("npk,npk->np", x, x)
        best = lexargmin([v, c], [TIE_TOL, 0.0])
        rows = np.arange(n)
        return x[rows, best], v[rows, best]


def _as_cors(device: Device, cors: Mapping[str, npt.ArrayLike], frame: str,
             current: Mapping[str, float]) -> dict[Side, FloatArray]:
    if not isinstance(cors, Mapping) or not cors:
        raise AdjustmentError("recommend_batch: give cors as {'right': (n, 3), 'left': (n, 3)}")
    if frame not in ("torso", "kcf"):
        raise AdjustmentError(f"frame must be 'torso' or 'kcf', got {frame!r}")
    poses = device.kcf_pose(current) if frame == "kcf" else None
    out: dict[Side, FloatArray] = {}
    for side, value in cors.items():
        if side not in SIDES:
            raise AdjustmentError(f"unknown side {side!r}; sides are right, left")
        if not device.has_side(side):
            raise AdjustmentError(f"{device.path}: the device has no {side} arm (it has "
                                  f"{' and '.join(device.sides)} only)")
        h = np.asarray(value, dtype=float)
        if h.ndim != 2 or h.shape[1] != 3 or h.shape[0] == 0:
            raise AdjustmentError(f"{side} CORs must be an (n, 3) array in m, got shape {h.shape}")
        bad = ~np.all(np.isfinite(h), axis=1)
        if bad.any():
            raise AdjustmentError(f"{side} COR of row {int(np.argmax(bad))} is not finite")
        if poses is not None:
            h = poses[side].translation + h @ np.asarray(poses[side].rotation).T
        out[side] = h
    sizes = {h.shape[0] for h in out.values()}
    if len(sizes) > 1:
        raise AdjustmentError(f"every side needs the same number of rows, got "
                              f"{ {s: h.shape[0] for s, h in out.items()} }")
    return {s: out[s] for s in SIDES if s in out}


def _ranges(device: Device, lower: npt.ArrayLike | None, upper: npt.ArrayLike | None
            ) -> tuple[FloatArray, FloatArray]:
    n = len(device.axes)
    lo = device.lower if lower is None else np.asarray(lower, dtype=float).reshape(-1)
    hi = device.upper if upper is None else np.asarray(upper, dtype=float).reshape(-1)
    if lo.shape != (n,) or hi.shape != (n,):
        raise AdjustmentError(f"lower and upper need one value per axis ({n})")
    if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))) or np.any(lo > hi):
        raise AdjustmentError("lower and upper must be finite with lower <= upper")
    return lo, hi


def recommend_batch(device: Device, cors: Mapping[str, npt.ArrayLike], *, frame: str = "torso",
                    setting: Mapping[str, float] | None = None, objective: Aggregate = "worst",
                    stepped: bool = True, lower: npt.ArrayLike | None = None,
                    upper: npt.ArrayLike | None = None,
                    lock: Iterable[str] = ()) -> BatchAdjustment:
    """Best settings for many shoulders at once (vectorised; exact).

    Args:
        device: the device.
        cors: side → (n, 3) COR positions in m, one row per person; ``right``, ``left`` or both
            (the same ``n`` for each side given; people with one side only go in another call).
        frame: ``torso`` (positions in the torso frame, as a population CSV has them) or ``kcf``
            (misalignments in each side's KCF at ``setting``, as fits give them).
        setting: the current setting (SI); axes held (locked, or serving no side given) stay
            there. Default: centred.
        objective: ``worst`` (the larger side misalignment: accommodation within a tolerance) or
            ``mean`` over the sides.
        stepped: on the notches (``lower + k step``), or continuous.
        lower: (n_axes,) range lower ends, SI, replacing the device's (a redesign).
        upper: (n_axes,) range upper ends, SI.
        lock: names of axes that must not move.

    Returns:
        :class:`BatchAdjustment` (``setting`` (n, n_axes), ``residual`` {side: (n,)},
        ``objective`` (n,), ``at_bound`` (n, n_axes)).

    Raises:
        AdjustmentError: malformed CORs or ranges, an unknown axis, a non-prismatic device or
            more than one shared axis for the continuous search.
    """
    obj = Objective(objective)
    current = current_setting(device, setting, stepped=False)
    h = _as_cors(device, cors, frame, current)
    lo, hi = _ranges(device, lower, upper)
    q0 = np.array([current[a.name] for a in device.axes])
    locked = set()
    for name in lock:
        try:
            locked.add(device.axis(name).name)
        except DeviceError as exc:
            raise AdjustmentError(f"lock: {exc}") from exc
    movable = [a.name not in locked for a in device.axes]
    sides = list(h)
    split = split_axes(device, sides, movable)
    moving = np.ones(len(device.axes), dtype=bool)
    moving[list(split.held)] = False
    targets = {s: SideTargets.from_torso(s, v) for s, v in h.items()}
    if stepped and any(device.axes[i].step > 0 for i in np.flatnonzero(moving)):
        sol = solve_stepped(device, targets, obj, q0, lo, hi, list(moving))
        q, value, residual = sol.q, sol.value, sol.side
    else:
        q, value, residual = _continuous(device, h, obj, q0, lo, hi, split)
    at_bound = moving & ((q <= lo + _AT_BOUND) | (q >= hi - _AT_BOUND)) & (hi > lo)
    return BatchAdjustment(axis_names=device.axis_names, setting=q, residual=residual,
                           objective=value, at_bound=at_bound)


def _continuous(device: Device, h: Mapping[Side, FloatArray], obj: Objective, q0: FloatArray,
                lo: FloatArray, hi: FloatArray, split: AxisSplit
                ) -> tuple[FloatArray, FloatArray, dict[Side, FloatArray]]:
    if not device.is_affine:
        raise AdjustmentError("the continuous batch search needs a device whose adjustment axes "
                              "are all prismatic; use stepped=True or recommend() per shoulder")
    sides = list(h)
    shared = split.shared
    if len(shared) > 1:
        raise AdjustmentError(f"the continuous batch search handles one shared axis, this problem "
                              f"has {len(shared)}; use stepped=True or recommend() per shoulder")
    if any(len(split.own[s]) > _MAX_OWN for s in sides):
        raise AdjustmentError(f"the continuous batch search handles at most {_MAX_OWN} axes per "
                              f"side")
    lin = linearise(device, q0)
    n = next(iter(h.values())).shape[0]
    base = {s: h[s] - lin.origin[s] for s in sides}

    solvers = {}
    for s in sides:
        own = list(split.own[s])
        solvers[s] = BoxLsq(lin.jacobian[s][:, own], lo[own] - q0[own], hi[own] - q0[own])

    def side_fit(s: Side, shared_value: FloatArray) -> tuple[FloatArray, FloatArray]:
        b = base[s]
        if shared:
            b = b - np.outer(shared_value - q0[shared[0]], lin.jacobian[s][:, shared[0]])
        return solvers[s].solve(b)

    def values(shared_value: FloatArray) -> tuple[FloatArray, FloatArray]:
        r = [side_fit(s, shared_value)[1] for s in sides]
        return obj.combine(r), np.sum([ri * ri for ri in r], axis=0)

    q = np.tile(q0, (n, 1))
    if shared:
        c = shared[0]
        a = np.full(n, lo[c])
        b = np.full(n, hi[c])
        best = golden_minimise(lambda x: values(x)[0], a, b)
        level = values(best)[0] + TIE_BAND
        left = level_edge(lambda x: values(x)[0], best, a, level)
        right = level_edge(lambda x: values(x)[0], best, b, level)
        s_best = golden_minimise(lambda x: values(x)[1], left, right)
        keep = values(s_best)[0] <= level
        q[:, c] = np.where(keep, s_best, best)
        shared_value = q[:, c]
    else:
        shared_value = np.zeros(n)
    residual = {}
    for s in sides:
        x, r = side_fit(s, shared_value)
        q[:, list(split.own[s])] = q0[list(split.own[s])] + x
        residual[s] = r
    value = obj.combine([residual[s] for s in sides])
    return q, value, residual
