"""Per-bound statistics: which end of which range stops how many people, and by how much.

Two exact views per bound (axis ``j``, ``lower`` or ``upper``), over the people the ranges do
not accommodate:

* **stopped**: the person's best setting *without* any range limit lies beyond this bound;
  ``beyond`` says how far (m). It is the bound that is active when you try to fit them.
* **freed alone**: extending this bound alone (by ``need`` m, the least that works) would
  accommodate them. Everybody's single-bound ``need`` per direction is computed exactly (a
  bisection on whole notches for stepped axes, to 1e-12 m for continuous ones; accommodation
  is monotone in every bound), and gives the growth curves of :mod:`exodesign.redesign.explore`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from exodesign.device.affine import AffineKcf
from exodesign.redesign.accommodation import TIE, Accommodation, Accommodator
from exodesign.redesign.ranges import Ranges, snap
from exodesign.typing import BoolArray, FloatArray

BOUNDS = ("lower", "upper")
REACH = 1.0          # m: farther than any range extension a shoulder device could need
_CONT_ITER = 42      # bisection steps on continuous axes: 1 m / 2^42 ≈ 2e-13 m
SCAN_NOTCHES = 20_000
"""Notches left to test (over all people and bounds) below which all are tested in one call."""


@dataclass(frozen=True)
class BoundStop:
    """What one bound does to the population (counts unweighted, fractions weighted).

    Attributes:
        axis: axis name.
        bound: ``lower`` or ``upper``.
        n_stopped: people not accommodated whose unlimited best setting lies beyond the bound.
        fraction_stopped: their weighted fraction of the population.
        beyond_median: median distance of those settings beyond the bound, m (0 if none).
        beyond_max: largest such distance, m.
        n_freed_alone: people accommodated if this bound alone moves out far enough.
        fraction_freed_alone: their weighted fraction.
        need_median: median extension those people need, m (0 if none).
        need_max: largest extension any of them needs, m.
        group: the mirrored group of the bound (e.g. ``width lower``; the bound alone when
            it has no mirror).
        n_freed_with_group: people accommodated if the group's bounds move out together.
        fraction_freed_with_group: their weighted fraction.
        group_need_median: median extension of the group those people need, m.
    """

    axis: str
    bound: Literal["lower", "upper"]
    n_stopped: int
    fraction_stopped: float
    beyond_median: float
    beyond_max: float
    n_freed_alone: int
    fraction_freed_alone: float
    need_median: float
    need_max: float
    group: str
    n_freed_with_group: int
    fraction_freed_with_group: float
    group_need_median: float


@dataclass(frozen=True, eq=False)
class BoundStops:
    """The per-bound statistics of some ranges.

    Attributes:
        base: accommodation by the ranges.
        needs: (m, 2 n) least extension of one bound alone that accommodates each person, m;
            column ``2 j`` is axis ``j``'s lower bound, ``2 j + 1`` its upper; 0 for people
            already accommodated, ``inf`` when no single bound can do it.
        groups: the mirrored bound groups (:func:`mirrored_bounds`).
        group_needs: (m, len(groups)) the same for each group moved out together.
        ideal: (m, n) best setting per person with no range limits (continuous), SI.
        reachable: (m,) people some (larger) ranges could accommodate.
        stops: one :class:`BoundStop` per bound, in the order of ``needs``' columns.
    """

    base: Accommodation
    needs: FloatArray
    groups: tuple[BoundGroup, ...]
    group_needs: FloatArray
    ideal: FloatArray
    reachable: BoolArray
    stops: tuple[BoundStop, ...]

    @property
    def n_need_several(self) -> int:
        """People not accommodated whom no single bound group can free (larger ranges could)."""
        single = np.isfinite(self.group_needs).any(axis=1)
        return int((~self.base.accommodated & ~single & self.reachable).sum())

    @property
    def n_unreachable(self) -> int:
        """People no ranges can accommodate (e.g. shoulders too uneven for a shared axis)."""
        return int((~self.reachable).sum())


def reach_of(acc: Accommodator, reach: float | None = None) -> FloatArray:
    """Per-axis growth of "unlimited" ranges, SI per axis.

    ``reach`` (default :data:`REACH`) on every axis, capped at the finite reach of a device with
    rotary axes.
    """
    if reach is None:
        return acc.reach
    if acc.reach.max() < REACH:
        return np.minimum(float(reach), acc.reach)
    return np.full(acc.kcf.n_axes, float(reach))


def unbounded(acc: Accommodator, ranges: Ranges, reach: float | None = None) -> Ranges:
    """``ranges`` grown by ``reach`` at both ends (whole notches on stepped axes).

    ``reach`` defaults to :data:`REACH`; on a device with rotary axes it is capped at the
    accommodator's finite reach (:attr:`Accommodator.reach`).
    """
    step = acc.kcf.step
    far = reach_of(acc, reach)
    grow = np.where(step > 0, np.ceil(far / np.where(step > 0, step, 1.0)) * step, far)
    return ranges.extended(grow, grow)


def ideal_settings(acc: Accommodator) -> FloatArray:
    """Each person's best setting with no range limits and no notches, SI, (m, n)."""
    if acc.reach.max() < REACH:                     # rotary axes: on notches, finite reach
        r = unbounded(acc, acc.ranges())
        return acc.best(r.lower, r.upper)[1]
    big = np.full(acc.kcf.n_axes, REACH * 10)
    return acc.best(-big, big, continuous=True)[1]


@dataclass(frozen=True)
class BoundGroup:
    """Bounds extended together by the same amount (one bound, or a mirrored pair).

    Attributes:
        name: e.g. ``height lower`` or ``width upper`` (both widths' upper bounds).
        members: ``(axis index, 0 lower | 1 upper)`` pairs; all must share one step.
    """

    name: str
    members: tuple[tuple[int, int], ...]


def single_bounds(kcf: AffineKcf) -> tuple[BoundGroup, ...]:
    """Every bound on its own: ``2 n`` groups, axis by axis, lower then upper."""
    return tuple(BoundGroup(f"{a.name} {b}", ((j, s),)) for j, a in enumerate(kcf.axes)
                 for s, b in enumerate(BOUNDS))


def mirrored_bounds(kcf: AffineKcf) -> tuple[BoundGroup, ...]:
    """Bounds with right/left mirror axes paired (``width_right`` + ``width_left``).

    Axes pair when their names differ only by the side word and their steps agree; a
    bilateral population needs both sides of a pair, so these are the directions to grow.
    """
    groups: dict[str, list[int]] = {}
    for j, a in enumerate(kcf.axes):
        groups.setdefault(_stem(a.name) if a.scope != "shared" else a.name, []).append(j)
    out: list[BoundGroup] = []
    for stem, idx in groups.items():
        steps = {kcf.axes[j].step for j in idx}
        if len(idx) == 2 and len(steps) == 1 and {kcf.axes[j].scope for j in idx} == {
                "right", "left"}:
            out.extend(BoundGroup(f"{stem} {b}", tuple((j, s) for j in idx))
                       for s, b in enumerate(BOUNDS))
        else:
            out.extend(g for j in idx for g in single_bounds(kcf)[2 * j:2 * j + 2])
    return tuple(out)


def _stem(name: str) -> str:
    for side in ("right", "left"):
        for pat in (f"_{side}", f"-{side}", f" {side}"):
            if name.endswith(pat):
                return name[: -len(pat)]
        for pat in (f"{side}_", f"{side}-", f"{side} "):
            if name.startswith(pat):
                return name[len(pat):]
    return name


def bound_needs(acc: Accommodator, ranges: Ranges, groups: tuple[BoundGroup, ...],
                base: Accommodation | None = None, reach: float | None = None) -> FloatArray:
    """Least extension of each group of bounds alone that accommodates each person, m.

    Returns an (m, len(groups)) array: 0 for people already accommodated, ``inf`` when the
    group cannot do it within ``reach``. On stepped axes the extensions are whole notches.
    Every (person, group) pair is bisected at once: one exact accommodation call per step,
    and once few notches are left (:data:`SCAN_NOTCHES`), one call tests them all.
    """
    r = snap(acc.kcf, ranges)
    base = base or acc.evaluate(r)
    needs = np.zeros((acc.n, len(groups)))
    rows = np.flatnonzero(~base.accommodated)
    if rows.size == 0 or not groups:
        return needs
    far = reach_of(acc, reach)
    first = np.array([g.members[0][0] for g in groups])
    step = acc.kcf.step[first]                                # per group
    stepped = step > 0
    top = np.where(stepped, np.ceil(far[first] / np.where(stepped, step, 1.0)), far[first])
    # every pair (group, person): group index, person index into rows
    col = np.repeat(np.arange(len(groups)), rows.size)
    who = np.tile(np.arange(rows.size), len(groups))
    shift = np.zeros((len(groups), 2, acc.kcf.n_axes))        # bounds a unit extension moves
    for g, group in enumerate(groups):
        for j, side in group.members:
            shift[g, side, j] = 1.0

    def ok(pairs: npt.NDArray[np.int64], amount: FloatArray) -> BoolArray:
        """Accommodated with each pair's group extended by ``amount`` (m or notches)."""
        c = col[pairs]
        ext = np.where(stepped[c], amount * step[c], amount)[:, None]
        lo = r.lower[None] - shift[c, 0] * ext
        hi = r.upper[None] + shift[c, 1] * ext
        if not by_group:
            return acc.accommodated(lo, hi, rows[who[pairs]])
        out = np.zeros(pairs.size, dtype=bool)
        for g in np.unique(c):
            m = np.flatnonzero(c == g)
            out[m] = acc.accommodated(lo[m], hi[m], rows[who[pairs[m]]])
        return out

    # the general notch search pads a batch's windows to its widest on every axis: one
    # group at a time there (each widens its own axes); elsewhere all pairs in one call
    by_group = acc.kcf.separable is None and not acc.has_rotary
    everyone = np.arange(col.size)
    k_lo = np.zeros(col.size)                                  # known: not accommodated
    k_hi = top[col].copy()
    fine = ok(everyone, k_hi)
    cont = ~stepped[col]
    live = fine & np.where(cont, True, k_hi - k_lo > 1)
    for it in range(10_000):
        live &= ~cont | (it < _CONT_ITER)
        sub = np.flatnonzero(live)
        if sub.size == 0:
            break
        ct, st = sub[cont[sub]], sub[~cont[sub]]
        between = (k_hi[st] - k_lo[st] - 1).astype(np.int64)
        # few notches left: every one at once (the least that fits is the need), else halve
        scan = int(between.sum()) <= SCAN_NOTCHES
        if scan:
            q_pair = np.repeat(st, between)
            first = np.cumsum(between) - between
            q_k = k_lo[q_pair] + 1 + (np.arange(q_pair.size) - np.repeat(first, between))
        else:
            q_pair, q_k = st, np.floor(0.5 * (k_lo[st] + k_hi[st]))
        c_mid = 0.5 * (k_lo[ct] + k_hi[ct])
        good = ok(np.concatenate([ct, q_pair]), np.concatenate([c_mid, q_k]))
        g_c, g_s = good[:ct.size], good[ct.size:]
        k_hi[ct[g_c]] = c_mid[g_c]
        k_lo[ct[~g_c]] = c_mid[~g_c]
        if scan and st.size:
            least = np.minimum.reduceat(np.where(g_s, q_k, np.inf), first)
            k_hi[st] = np.minimum(k_hi[st], least)
            k_lo[st] = k_hi[st] - 1
        elif st.size:
            k_hi[st[g_s]] = q_k[g_s]
            k_lo[st[~g_s]] = q_k[~g_s]
        live[sub] = cont[sub] | (k_hi[sub] - k_lo[sub] > 1)
    value = np.where(stepped[col], k_hi * step[col], k_hi)
    needs[rows[who], col] = np.where(fine, value, np.inf)
    return needs


def bound_stops(acc: Accommodator, ranges: Ranges | None = None) -> BoundStops:
    """Per-bound statistics of ``ranges`` (default: the device's) over the population."""
    r = snap(acc.kcf, ranges or acc.ranges())
    base = acc.evaluate(r)
    single = single_bounds(acc.kcf)
    mirrored = mirrored_bounds(acc.kcf)
    both = bound_needs(acc, r, single + mirrored, base)       # one bisection for all
    needs, paired = both[:, :len(single)], both[:, len(single):]
    ideal = ideal_settings(acc)
    reachable = acc.evaluate(unbounded(acc, r)).accommodated
    out = []
    miss = ~base.accommodated
    for j, name in enumerate(acc.kcf.names):
        for side, bound in ((0, "lower"), (1, "upper")):
            beyond = (r.lower[j] - ideal[:, j]) if side == 0 else (ideal[:, j] - r.upper[j])
            stopped = miss & (beyond > TIE)
            need = needs[:, 2 * j + side]
            freed = miss & np.isfinite(need)
            g = next(k for k, grp in enumerate(mirrored) if (j, side) in grp.members)
            freed_pair = miss & np.isfinite(paired[:, g])
            out.append(BoundStop(
                axis=name, bound=bound,  # type: ignore[arg-type]
                n_stopped=int(stopped.sum()),
                fraction_stopped=_frac(stopped, acc.weight),
                beyond_median=_median(beyond[stopped]), beyond_max=_max(beyond[stopped]),
                n_freed_alone=int(freed.sum()), fraction_freed_alone=_frac(freed, acc.weight),
                need_median=_median(need[freed]), need_max=_max(need[freed]),
                group=mirrored[g].name, n_freed_with_group=int(freed_pair.sum()),
                fraction_freed_with_group=_frac(freed_pair, acc.weight),
                group_need_median=_median(paired[freed_pair, g])))
    return BoundStops(base=base, needs=needs, groups=mirrored, group_needs=paired,
                      ideal=ideal, reachable=reachable,
                      stops=tuple(out))


def _frac(mask: BoolArray, w: FloatArray) -> float:
    return float(w[mask].sum() / w.sum())


def _median(v: FloatArray) -> float:
    return float(np.median(v)) if v.size else 0.0


def _max(v: FloatArray) -> float:
    return float(v.max()) if v.size else 0.0
