"""Bilateral coupling: which axes are shared between the shoulders, and the search over them.

A shared axis (the back height) moves both KCFs; every other axis moves one. For fixed values of
the shared axes the problem therefore separates into one problem per side, and both aggregates
keep that structure:

    min over (s, a, b) of agg(f_R(s, a), f_L(s, b)) = min over s of agg(min_a f_R, min_b f_L)

for ``agg`` = rms, mean or maximum (each is increasing in each argument). The exact stepped search
(:mod:`~exodesign.adjust.discrete`) enumerates the shared notches and, inside, each side's own
notches: ``n_s (n_R + n_L)`` evaluations instead of ``n_s n_R n_L``. The continuous batch search
(:mod:`~exodesign.adjust.batch`) minimises the side-optimised objective, which is convex in the
shared axis (a partial minimum of a convex function), over one shared axis.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from exodesign.device import Device, Side
from exodesign.typing import FloatArray

_GOLDEN = (np.sqrt(5.0) - 1.0) / 2.0


@dataclass(frozen=True)
class AxisSplit:
    """The movable axes of a problem, split by the sides they serve (axis indices).

    Attributes:
        shared: axes that move two or more of the sides involved.
        own: side → axes that move that side only (among the sides involved).
        held: axes that stay where they are (locked, or serving no side involved).
    """

    shared: tuple[int, ...]
    own: dict[Side, tuple[int, ...]]
    held: tuple[int, ...]

    def serving(self, side: Side) -> tuple[int, ...]:
        """Every movable axis that moves ``side`` (shared first)."""
        return self.shared + self.own[side]


def split_axes(device: Device, sides: Sequence[Side], movable: Sequence[bool]) -> AxisSplit:
    """Split the axes of ``device`` for the sides involved; ``movable`` flags each axis."""
    shared, held = [], []
    own: dict[Side, list[int]] = {s: [] for s in sides}
    for i, (axis, free) in enumerate(zip(device.axes, movable, strict=True)):
        serves = [s for s in sides if axis.serves(s)]
        if not free or not serves:
            held.append(i)
        elif len(serves) > 1:
            shared.append(i)
        else:
            own[serves[0]].append(i)
    return AxisSplit(tuple(shared), {s: tuple(v) for s, v in own.items()}, tuple(held))


def golden_minimise(f: Callable[[FloatArray], FloatArray], lo: FloatArray, hi: FloatArray,
                    iterations: int = 64) -> FloatArray:
    """Minimisers of convex functions of one variable, many at once (golden-section search).

    Args:
        f: maps points (n,) to values (n,) (one convex function per entry).
        lo: (n,) lower ends of the brackets.
        hi: (n,) upper ends of the brackets.
        iterations: each shrinks the brackets by 0.618 (64 → 4e-14 of the bracket).

    Returns:
        (n,) points within the final brackets, where ``f`` is smallest among those tried.
    """
    a, b = lo.astype(float).copy(), hi.astype(float).copy()
    c = b - _GOLDEN * (b - a)
    d = a + _GOLDEN * (b - a)
    fc, fd = f(c), f(d)
    for _ in range(iterations):
        left = fc <= fd
        b = np.where(left, d, b)
        a = np.where(left, a, c)
        new = np.where(left, b - _GOLDEN * (b - a), a + _GOLDEN * (b - a))
        fn = f(new)
        c, d = np.where(left, new, d), np.where(left, c, new)
        fc, fd = np.where(left, fn, fd), np.where(left, fc, fn)
    return np.where(fc <= fd, c, d)


def level_edge(f: Callable[[FloatArray], FloatArray], inside: FloatArray, outside: FloatArray,
               level: FloatArray, iterations: int = 52) -> FloatArray:
    """Where a convex ``f`` crosses ``level`` between ``inside`` (f ≤ level) and ``outside``.

    Returns the last point found with ``f ≤ level`` (bisection), per entry.
    """
    a, b = inside.astype(float).copy(), outside.astype(float).copy()
    ok = f(b) <= level
    for _ in range(iterations):
        mid = 0.5 * (a + b)
        below = f(mid) <= level
        a = np.where(below, mid, a)
        b = np.where(below, b, mid)
    return np.where(ok, outside, a)
