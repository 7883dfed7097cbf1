"""Whole-notch range design: greedy growth and notch repair (exact accommodation throughout).

:func:`greedy_notches` grows a device's ranges notch by notch where accommodation gains most per
added travel (the redesign of devices with rotary axes); :func:`notch_repair` rounds a
continuous design out to notches, adds notches until the target holds and prunes notch by
notch. Growing ranges by whole notches keeps every old notch, so it never loses anyone and
shrinking never gains anyone: each trial step re-evaluates only the people whose answer it can
change.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from exodesign.exceptions import PopulationError
from exodesign.redesign.accommodation import TIE, Accommodator
from exodesign.redesign.ranges import Ranges
from exodesign.typing import BoolArray, FloatArray, IntArray

_ON = 1e-9
"""m (rad): a setting this close outside a bound still lies on its notch."""


def group_ext(acc: Accommodator, base: Ranges, ranges: Ranges, groups: IntArray
              ) -> FloatArray:
    """Per bound group: the most any of its bounds extends ``base`` in ``ranges``, SI."""
    down, up = ranges.added(base)
    ext = np.stack([down, up], axis=1).reshape(-1)
    return np.array([ext[groups == g].max() for g in range(int(groups.max()) + 1)])


def with_ext(base: Ranges, ext_g: FloatArray, groups: IntArray) -> Ranges:
    """``base`` with each bound group extended by its ``ext_g`` (negative: none), SI."""
    ext = np.maximum(ext_g[groups], 0.0)
    return base.extended(ext[0::2], ext[1::2])


class _Trials:
    """Exact fitted flags of people on one-notch changes of a design, evaluated together.

    A person fitted on a notch that a shrunk design still holds stays fitted (the notch is
    still a setting); everyone else is solved exactly, all trial designs in one call where
    the accommodator batches per-person bounds well (rotary and axis-aligned devices), one
    call per trial on a general affine device (its notch search pads a batch's windows).
    """

    def __init__(self, acc: Accommodator, make: Callable[[FloatArray], Ranges]) -> None:
        self.acc, self.make = acc, make
        self.batch = acc.kcf.separable is not None or acc.has_rotary

    def at(self, kk: FloatArray, rows: IntArray) -> tuple[BoolArray, FloatArray]:
        """Fitted flags and best settings of ``rows`` on the design ``kk``."""
        r = self.make(kk)
        mis, q = self.acc.best(r.lower, r.upper, rows, within=self.acc.within)
        return mis <= self.acc.tolerance + TIE, q

    def kept(self, kk: FloatArray, rows: IntArray, setting: FloatArray
             ) -> tuple[BoolArray, FloatArray]:
        """The same for fitted people ``rows`` (``setting`` theirs) on a smaller ``kk``."""
        r = self.make(kk)
        ok = np.all((setting >= r.lower - _ON) & (setting <= r.upper + _ON), axis=1)
        q = setting.copy()
        redo = np.flatnonzero(~ok)
        if redo.size:
            ok[redo], q[redo] = self.at(kk, rows[redo])
        return ok, q

    def each(self, k: FloatArray, trial: IntArray, delta: float, rows: IntArray,
             setting: FloatArray | None = None) -> BoolArray:
        """(len(trial), rows) fitted flags with each trial group moved by ``delta`` notches.

        ``setting``: the people's fitting settings (all fitted) when ``delta`` shrinks.
        """
        designs = []
        for g in trial:
            kk = k.copy()
            kk[g] += delta
            designs.append(self.make(kk))
        flags = np.zeros((len(designs), rows.size), dtype=bool)
        todo = []
        for t, r in enumerate(designs):
            if setting is None:
                todo.append(np.arange(rows.size))
                continue
            flags[t] = np.all((setting >= r.lower - _ON) & (setting <= r.upper + _ON), axis=1)
            todo.append(np.flatnonzero(~flags[t]))
        if not self.batch:
            for t, r in enumerate(designs):
                if todo[t].size:
                    flags[t, todo[t]] = self.acc.accommodated(r.lower, r.upper, rows[todo[t]])
            return flags
        t_of = np.concatenate([np.full(p.size, t) for t, p in enumerate(todo)]).astype(int)
        p_of = np.concatenate(todo).astype(int)
        if p_of.size:
            lo = np.stack([r.lower for r in designs])[t_of]
            hi = np.stack([r.upper for r in designs])[t_of]
            flags[t_of, p_of] = self.acc.accommodated(lo, hi, rows[p_of])
        return flags


def greedy_notches(acc: Accommodator, base: Ranges, target: float, w: FloatArray,
                   groups: IntArray, reach: FloatArray) -> Ranges:
    """Add the notch with the best accommodation gain per cost until the target holds.

    When no single notch gains, every group that can still grow (within ``reach``) gets one
    (the target is known to be reachable there); then notches are pruned one by one while the
    target holds. Exact accommodation at every step; not proven least-travel.
    """
    step_d = np.repeat(acc.kcf.step, 2)
    n_g = int(groups.max()) + 1
    step_g = np.array([step_d[groups == g].max() for g in range(n_g)])
    cost_g = np.array([float(np.sum(np.repeat(w, 2)[groups == g] * step_d[groups == g]))
                       for g in range(n_g)])
    reach_d = np.repeat(reach, 2)
    top = np.array([np.floor(reach_d[groups == g].min() / step_g[g] + 1e-9)
                    for g in range(n_g)])
    k = np.zeros(n_g)

    def make(kk: FloatArray) -> Ranges:
        return with_ext(base, kk * step_g, groups)

    # Whole notches added keep every old notch, so growing never loses anyone and shrinking
    # never gains anyone: each step evaluates only the people whose answer can change.
    total = float(acc.weight.sum())
    trials = _Trials(acc, make)
    start = acc.evaluate(make(k))
    fit, setting = start.accommodated.copy(), start.setting.copy()
    cur = float(acc.weight[fit].sum()) / total
    while cur < target - TIE:
        open_g = np.flatnonzero(k < top)
        if open_g.size == 0:
            raise PopulationError(f"target {target:g} cannot be reached within the reach")
        out = np.flatnonzero(~fit)
        flags = trials.each(k, open_g, 1.0, out)
        gains = [(float(acc.weight[out[flags[t]]].sum()) / total / cost_g[g], -g)
                 for t, g in enumerate(open_g)]
        gain, g_best = max(gains)
        if gain > 0:
            k[-g_best] += 1
        else:
            k[open_g] += 1
        fit[out], setting[out] = trials.at(k, out)
        cur = float(acc.weight[fit].sum()) / total
    while True:
        inside = np.flatnonzero(fit)
        shrink = np.flatnonzero(k > 0)
        flags = trials.each(k, shrink, -1.0, inside, setting[inside])
        options = [(cost_g[g], -g) for t, g in enumerate(shrink)
                   if float(acc.weight[inside[flags[t]]].sum()) / total >= target - TIE]
        if not options:
            break
        k[-max(options)[1]] -= 1
        fit[inside], setting[inside] = trials.kept(k, inside, setting[inside])
    return make(k)


def notch_repair(acc: Accommodator, base: Ranges, ranges: Ranges, target: float,
                 w: FloatArray, groups: IntArray, rows: IntArray | None = None) -> Ranges:
    """Round out to notches, add notches until the target holds, then prune notch by notch."""
    step_d = np.repeat(acc.kcf.step, 2)
    step_g = np.array([step_d[groups == g].max() for g in range(int(groups.max()) + 1)])
    cost_g = np.array([float(np.sum(np.repeat(w, 2)[groups == g] * step_d[groups == g]))
                       for g in range(step_g.size)])
    ext = group_ext(acc, base, ranges, groups)
    k = np.where(step_g > 0, np.ceil(ext / np.where(step_g > 0, step_g, 1) - 1e-9), 0)

    def make(kk: FloatArray) -> Ranges:
        return with_ext(base, np.where(step_g > 0, kk * step_g, ext), groups)

    # Growing by whole notches never loses anyone, shrinking never gains anyone: each trial
    # step re-evaluates only the people whose answer it can change (see _Trials).
    who = np.arange(acc.n) if rows is None else np.asarray(rows)
    wt = acc.weight[who] if rows is None else np.ones(who.size)
    total = float(wt.sum())
    trials = _Trials(acc, make)
    goal = target if rows is None else 1.0
    fit, setting = trials.at(k, who)
    stepped = np.flatnonzero(step_g > 0)
    for _ in range(1000):
        cur = float(wt[fit].sum()) / total
        if cur >= goal - TIE:
            break
        out = np.flatnonzero(~fit)
        flags = trials.each(k, stepped, 1.0, who[out])
        gains = [(float(wt[out[flags[t]]].sum()) / total / cost_g[g], g)
                 for t, g in enumerate(stepped)]
        k[max(gains)[1]] += 1
        fit[out], setting[out] = trials.at(k, who[out])
    while True:
        inside = np.flatnonzero(fit)
        shrink = np.flatnonzero((step_g > 0) & (k > 0))
        flags = trials.each(k, shrink, -1.0, who[inside], setting[inside])
        options = [(cost_g[g], g) for t, g in enumerate(shrink)
                   if float(wt[inside[flags[t]]].sum()) / total >= goal - TIE]
        if not options:
            break
        k[max(options)[1]] -= 1
        fit[inside], setting[inside] = trials.kept(k, who[inside], setting[inside])
    return make(k)
