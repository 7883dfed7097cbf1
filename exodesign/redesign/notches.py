"""Whole-notch range design: greedy growth and notch repair (exact accommodation throughout).

:func:`greedy_notches` grows a device's ranges notch by notch where accommodation gains most per
added travel (the redesign of devices with rotary axes); :func:`notch_repair` rounds a
continuous design out to notches, adds notches until the target holds and prunes notch by
notch. Growing ranges by whole notches keeps every old notch, so it never loses anyone and
shrinking never gains anyone: each trial step re-evaluates only the people whose answer it can
change.
"""

from __future__ import annotations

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

    def fitted(kk: FloatArray, rows: IntArray) -> BoolArray:
        r = make(kk)
        return acc.accommodated(r.lower, r.upper, rows)

    fit = acc.evaluate(make(k)).accommodated
    cur = float(acc.weight[fit].sum()) / total
    while cur < target - TIE:
        open_g = np.flatnonzero(k < top)
        if open_g.size == 0:
            raise PopulationError(f"target {target:g} cannot be reached within the reach")
        out = np.flatnonzero(~fit)
        gains = []
        for g in open_g:
            kk = k.copy()
            kk[g] += 1
            gain = float(acc.weight[out[fitted(kk, out)]].sum()) / total
            gains.append((gain / cost_g[g], -g))
        gain, g_best = max(gains)
        if gain > 0:
            k[-g_best] += 1
        else:
            k[open_g] += 1
        fit[out] = fitted(k, out)
        cur = float(acc.weight[fit].sum()) / total
    while True:
        options = []
        inside = np.flatnonzero(fit)
        for g in np.flatnonzero(k > 0):
            kk = k.copy()
            kk[g] -= 1
            keep = float(acc.weight[inside[fitted(kk, inside)]].sum()) / total
            if keep >= target - TIE:
                options.append((cost_g[g], -g))
        if not options:
            break
        k[-max(options)[1]] -= 1
        fit[inside] = fitted(k, inside)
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
    # step re-evaluates only the people whose answer it can change. A person fitted on a
    # notch that a shrunk design still holds stays fitted (that notch is still a setting):
    # only the others are re-evaluated.
    who = np.arange(acc.n) if rows is None else np.asarray(rows)
    wt = acc.weight[who] if rows is None else np.ones(who.size)
    total = float(wt.sum())

    def fitted(kk: FloatArray, sub: IntArray) -> BoolArray:
        r = make(kk)
        return acc.accommodated(r.lower, r.upper, who[sub])

    def fitted_at(kk: FloatArray, sub: IntArray) -> tuple[BoolArray, FloatArray]:
        r = make(kk)
        mis, q = acc.best(r.lower, r.upper, who[sub])
        return mis <= acc.tolerance + TIE, q

    def kept(kk: FloatArray, sub: IntArray) -> tuple[BoolArray, FloatArray]:
        """Fitted flags and settings of fitted people ``sub`` on the (smaller) ``kk``."""
        r = make(kk)
        ok = np.all((setting[sub] >= r.lower - _ON) & (setting[sub] <= r.upper + _ON), axis=1)
        q = setting[sub].copy()
        redo = np.flatnonzero(~ok)
        if redo.size:
            ok[redo], q[redo] = fitted_at(kk, sub[redo])
        return ok, q

    goal = target if rows is None else 1.0
    fit, setting = fitted_at(k, np.arange(who.size))
    for _ in range(1000):
        cur = float(wt[fit].sum()) / total
        if cur >= goal - TIE:
            break
        out = np.flatnonzero(~fit)
        gains = []
        for g in np.flatnonzero(step_g > 0):
            kk = k.copy()
            kk[g] += 1
            gains.append((float(wt[out[fitted(kk, out)]].sum()) / total / cost_g[g], g))
        k[max(gains)[1]] += 1
        fit[out], setting[out] = fitted_at(k, out)
    while True:
        options = []
        inside = np.flatnonzero(fit)
        for g in np.flatnonzero((step_g > 0) & (k > 0)):
            kk = k.copy()
            kk[g] -= 1
            if float(wt[inside[kept(kk, inside)[0]]].sum()) / total >= goal - TIE:
                options.append((cost_g[g], g))
        if not options:
            break
        k[max(options)[1]] -= 1
        fit[inside], setting[inside] = kept(k, inside)
    return make(k)
