"""Exploring redesigns: accommodation as ranges grow, and the accommodation/travel Pareto front.

* :func:`growth_curves` — accommodation as one bound group grows (one bound, or a mirrored
  right/left pair, :func:`~exodesign.redesign.stops.mirrored_bounds`) while the others stay,
  plus every bound growing together. Exact: from each person's least single-group extension
  (:func:`~exodesign.redesign.stops.bound_needs`), so a curve is a weighted empirical
  distribution function; stepped axes grow in whole notches.
* :func:`pareto_front` — the least added travel for a series of targets
  (:func:`~exodesign.redesign.optimise.optimise_ranges`, each at the most accommodation its
  travel allows): the designs no other design beats on both travel and accommodation.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from exodesign.redesign.accommodation import TIE, Accommodator
from exodesign.redesign.optimise import Progress, RangeDesign, optimise_ranges
from exodesign.redesign.ranges import Ranges, snap
from exodesign.redesign.stops import BoundGroup, bound_needs, mirrored_bounds, unbounded
from exodesign.typing import FloatArray

ALL_BOUNDS = "all bounds"


@dataclass(frozen=True, eq=False)
class GrowthCurves:
    """Accommodation against the extension of bound groups.

    Attributes:
        extension: (K,) extension of the group's bounds, m (grid from 0).
        names: curve names: one per bound group, then ``all bounds``.
        fraction: (len(names), K) weighted fraction accommodated.
        base_fraction: accommodation by the unextended ranges.
    """

    extension: FloatArray
    names: tuple[str, ...]
    fraction: FloatArray
    base_fraction: float

    def curve(self, name: str) -> FloatArray:
        """The curve called ``name``."""
        return self.fraction[self.names.index(name)]


def growth_curves(acc: Accommodator, ranges: Ranges | None = None,
                  max_extension: float = 0.06, spacing: float = 1e-3,
                  groups: Sequence[BoundGroup] | None = None) -> GrowthCurves:
    """Accommodation as each bound group grows alone, and as all bounds grow together.

    Args:
        acc: the population against the device.
        ranges: the ranges to grow (default: the device's).
        max_extension: largest extension on the curves, m.
        spacing: grid spacing of the extensions, m.
        groups: bound groups (default: :func:`mirrored_bounds`).
    """
    r = snap(acc.kcf, ranges or acc.ranges())
    grp = tuple(groups) if groups is not None else mirrored_bounds(acc.kcf)
    ext = np.arange(0.0, max_extension + 0.5 * spacing, spacing)
    base = acc.evaluate(r)
    needs = bound_needs(acc, r, grp, base)
    total = float(acc.weight.sum())
    w = acc.weight
    curves = []
    for g in range(len(grp)):
        need = needs[:, g]
        order = np.argsort(need, kind="stable")
        cum = np.concatenate([[0.0], np.cumsum(w[order])])
        curves.append(cum[np.searchsorted(need[order], ext + TIE, side="right")] / total)
    step = acc.kcf.step
    together = []
    for e in ext:
        grow = np.where(step > 0, np.floor(e / np.where(step > 0, step, 1.0) + 1e-9) * step, e)
        together.append(acc.fraction(r.extended(grow, grow)))
    curves.append(np.asarray(together))
    return GrowthCurves(extension=ext, names=(*(g.name for g in grp), ALL_BOUNDS),
                        fraction=np.vstack(curves), base_fraction=base.fraction)


@dataclass(frozen=True, eq=False)
class ParetoFront:
    """Designs on the accommodation / added-travel front, by increasing travel.

    Attributes:
        designs: the non-dominated designs (the base ranges first, added travel 0).
        max_fraction: the most any ranges (within the reach) accommodate.
    """

    designs: tuple[RangeDesign, ...]
    max_fraction: float

    @property
    def travel(self) -> FloatArray:
        """Weighted added travel of each design, m."""
        return np.array([d.cost for d in self.designs])

    @property
    def fraction(self) -> FloatArray:
        """Accommodation of each design."""
        return np.array([d.fraction for d in self.designs])


def pareto_front(acc: Accommodator, targets: Sequence[float] | None = None, *,
                 base: Ranges | None = None, axis_weights: npt.ArrayLike | None = None,
                 symmetric: bool = False, max_extension: float | None = None,
                 time_limit: float = 60.0, progress: Progress | None = None) -> ParetoFront:
    """The least-travel designs for a series of targets, dominated ones removed.

    Args:
        acc: the population against the device.
        targets: accommodation targets (default: from the base accommodation to the most
            reachable in 12 steps, plus 0.9, 0.95 and 0.99 where reachable). The most reachable
            accommodation is always added: the front ends there.
        base: ranges to grow (default: the device's).
        axis_weights: as for :func:`optimise_ranges`.
        symmetric: as for :func:`optimise_ranges`.
        max_extension: as for :func:`optimise_ranges`; also bounds the reachable maximum.
        time_limit: as for :func:`optimise_ranges`.
        progress: called with (fraction done, what).
    """
    r = snap(acc.kcf, base or acc.ranges())
    f0 = acc.fraction(r)
    fmax = acc.fraction(unbounded(acc, r) if max_extension is None
                        else unbounded(acc, r, max_extension))
    if targets is None:
        grid = np.linspace(f0, fmax, 13)[1:]
        extra = [t for t in (0.9, 0.95, 0.99) if f0 < t <= fmax]
        targets = [*grid, *extra]
    # Targets are kept as given (no rounding: a rounded-up top target would fall above fmax and
    # be dropped) and the front always ends at the most the reach allows.
    chosen = sorted({float(t) for t in targets if f0 < t <= fmax + TIE}
                    | ({fmax} if fmax > f0 else set()))

    def design(target: float) -> RangeDesign:
        return optimise_ranges(acc, target, base=r, axis_weights=axis_weights,
                               symmetric=symmetric, max_extension=max_extension,
                               time_limit=time_limit)

    designs = [design(min(1.0, max(f0, TIE)))]        # the base ranges: nothing added
    for k, t in enumerate(chosen):
        if progress:
            progress(k / max(len(chosen), 1), f"front: target {t:.3f}")
        designs.append(design(min(t, fmax)))
    designs.sort(key=lambda d: (d.cost, -d.fraction))
    front: list[RangeDesign] = []
    for d in designs:
        if not front or d.fraction > front[-1].fraction + TIE:
            front.append(d)
    return ParetoFront(designs=tuple(front), max_fraction=fmax)
