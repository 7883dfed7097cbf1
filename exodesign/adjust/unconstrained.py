r"""The unconstrained optimum (no range limits) in closed form, for the common case.

"How much more travel would the best setting need?" is answered by the optimum without bounds.
For a prismatic device, one fully observable COR per side (``nominal`` objective) and at
most one shared axis it needs no solver. For a fixed change ``x`` of the shared axis each side's
own axes remove the part of the misalignment in their span (weighted least norm), leaving

.. math:: r_s(x)^2 = \|u_s - v_s x\|^2, \qquad u_s = (I - Π_s) b_s,\ v_s = (I - Π_s) a_s,

with ``Π_s`` the projector on the span of the side's own Jacobian columns, ``b_s`` the
misalignment and ``a_s`` the shared column. The
objective ``agg(r_R, r_L)`` is convex in ``x`` and its minimisers lie between the sides' own
minimisers ``x_s = u_s·v_s / |v_s|²``; a golden-section search finds the minimum, bisection the
ends of its tie interval, and the sum of squares ``Σ r_s²`` (a quadratic) picks the tie-break
point in closed form. Other cases return ``None`` and the caller uses the convex program.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping

import numpy as np

from exodesign.adjust.bilateral import AxisSplit
from exodesign.adjust.objective import TIE_BAND, Objective
from exodesign.adjust.targets import SideTargets
from exodesign.device import Side
from exodesign.device.kinematics import Linearisation
from exodesign.typing import FloatArray

_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0
_ITERATIONS = 200


def _golden(f: Callable[[float], float], a: float, b: float) -> float:
    c, d = b - _GOLDEN * (b - a), a + _GOLDEN * (b - a)
    fc, fd = f(c), f(d)
    for _ in range(_ITERATIONS):
        if b - a <= 1e-15 * (1.0 + abs(a) + abs(b)):
            break
        if fc <= fd:
            b, d, fd = d, c, fc
            c = b - _GOLDEN * (b - a)
            fc = f(c)
        else:
            a, c, fc = c, d, fd
            d = a + _GOLDEN * (b - a)
            fd = f(d)
    return c if fc <= fd else d


def _edge(f: Callable[[float], float], inside: float, outside: float, level: float) -> float:
    if f(outside) <= level:
        return outside
    for _ in range(_ITERATIONS):
        mid = 0.5 * (inside + outside)
        if mid in (inside, outside):
            break
        if f(mid) <= level:
            inside = mid
        else:
            outside = mid
    return inside


def unconstrained_optimum(lin: Linearisation, targets: Mapping[Side, SideTargets],
                          objective: Objective, split: AxisSplit,
                          ranges: FloatArray) -> FloatArray | None:
    """The unconstrained optimum's setting vector (SI), or ``None`` when out of scope.

    Args:
        lin: origins and Jacobians at the current setting (a prismatic device: exact).
        targets: side → one shoulder's targets.
        objective: the objective (``nominal`` only: ``expected`` and ``robust`` are left to the
            convex program).
        split: the movable axes, split by side.
        ranges: (n,) axis ranges, SI, weighting the least-norm choice among ties.
    """
    if objective.uncertainty != "nominal" or len(split.shared) > 1:
        return None
    if any(t.n_cors != 1 or t.partial for t in targets.values()):
        return None
    q = lin.q.copy()
    w = np.maximum(ranges, 1e-12)
    parts = {}
    for s, t in targets.items():
        own = list(split.own[s])
        J = lin.jacobian[s]
        b = t.h[0, 0] - lin.origin[s]
        sd2 = 0.0
        A = J[:, own] * w[own]
        pinv = np.linalg.pinv(A, rcond=1e-12)
        proj = A @ pinv
        a = J[:, split.shared[0]] if split.shared else np.zeros(3)
        u = b - proj @ b
        v = a - proj @ a
        parts[s] = (own, pinv, b, a, u, v, sd2)
    x = 0.0
    if split.shared:
        coef = {s: (float(p[4] @ p[4]), float(p[4] @ p[5]), float(p[5] @ p[5]), p[6])
                for s, p in parts.items()}

        def side_values(xx: float) -> list[float]:
            return [math.sqrt(max(uu - 2.0 * uv * xx + vv * xx * xx, 0.0) + sd)
                    for uu, uv, vv, sd in coef.values()]

        def f(xx: float) -> float:
            return float(objective.combine([np.asarray(v) for v in side_values(xx)]))

        mins = [uv / vv for uu, uv, vv, sd in coef.values() if vv > 1e-30]
        if mins:
            lo, hi = min(mins), max(mins)
            best = _golden(f, lo, hi) if hi > lo else lo
            level = f(best) + TIE_BAND
            left, right = _edge(f, best, lo, level), _edge(f, best, hi, level)
            num = sum(uv for uu, uv, vv, sd in coef.values())
            den = sum(vv for uu, uv, vv, sd in coef.values())
            x = min(max(num / den, left), right) if den > 0 else best
        q[split.shared[0]] += x
    for own, pinv, b, a, _, _, _ in parts.values():
        q[own] += w[own] * (pinv @ (b - a * x))
    return q
