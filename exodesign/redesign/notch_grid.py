"""Exact, vectorised accommodation on the notches of a general (not axis-aligned) stepped device.

For subject ``i`` with listed sides ``P`` the best notch ``q`` minimises the worse side's
misalignment ``max_s ||A_s q - d_s||``. Two facts make an exhaustive search small:

* **A window that holds the optimum.** Let ``U`` be the misalignment at some notch (the one
  nearest the least-squares setting, clipped to the ranges). Every notch at least as good has
  ``||A_P q - d_P||^2 <= k U^2`` (``k`` sides), so with ``q0`` the least-squares setting and
  ``r0`` its residual, ``||A_P (q - q0)||^2 <= k U^2 - r0^2``: an ellipsoid whose extent along
  axis ``j`` is ``sqrt((k U^2 - r0^2) [(A_P' A_P)^-1]_jj)``. Only the notches within it (and
  within the ranges) are searched: the optimum is among them.
* **The shared axes decouple the sides.** For each combination ``t`` of the axes that move both
  KCFs, each side's own axes are searched alone (``min_g ||B_s g + A_s^sh t - d_s||``) and the
  worse side is taken: ``|T| (|G_right| + |G_left|)`` distances instead of ``|T| |G_right|
  |G_left|``.

Everything is numpy over subjects (windows padded to the batch's widest, in chunks that bound
the memory). Subjects whose window would still be larger than :data:`MAX_WINDOW` (or whose
listed sides leave an axis's direction undetermined) are left to the caller (``None`` rows).
"""

from __future__ import annotations

import itertools

import numpy as np

from exodesign.device.affine import AffineKcf
from exodesign.typing import BoolArray, FloatArray, IntArray

MAX_WINDOW = 20_000
"""Most notch evaluations per subject (shared combinations × the sides' own grids)."""
CHUNK_ELEMENTS = 4_000_000
"""Rough cap on the elements of one batch's distance array (memory)."""
PAD_FACTOR = 2.0
"""Most a batch's padded work may exceed the sum of its rows' own work."""
SMALL_BATCH = 500_000
"""Padded work of a batch allowed whatever its rows' own (small batches cost their overhead)."""
MAX_BATCH_ROWS = 50_000
"""Rows looked ahead when forming one batch."""
_SLACK = 1e-9


class NotchGrid:
    """The exact notch search of a stepped general-affine device (see the module docstring)."""

    def __init__(self, kcf: AffineKcf, target: FloatArray, present: BoolArray) -> None:
        self.kcf = kcf
        self.target = target
        self.present = present
        J = kcf.jacobian                                          # (2, 3, n)
        moves = np.abs(J).max(axis=1) > 1e-12 * max(1.0, float(np.abs(J).max()))  # (2, n)
        self.shared = np.flatnonzero(moves[0] & moves[1])
        self.own = [np.flatnonzero(moves[s] & ~moves[1 - s]) for s in range(2)]
        self.step = kcf.step

    def solve(self, idx: IntArray, lo: FloatArray, hi: FloatArray,
              bound: FloatArray | None = None) -> tuple[FloatArray, FloatArray, BoolArray]:
        """Misalignment (m',), best notch (m', n) and solved flags (m',) of subjects ``idx``.

        ``lo``/``hi`` are (m', n) bounds on the notch grid. ``bound`` (m',), m: only notches
        better than this matter (a best already found elsewhere); a subject with none gets
        ``inf``. Rows not solved (window too large or undetermined) hold NaN.
        """
        m = idx.size
        n = self.kcf.n_axes
        step = self.step
        top = np.rint((hi - lo) / step)                           # last notch index per axis
        centre = lo + np.clip(np.rint((0.5 * (lo + hi) - lo) / step), 0, top) * step
        pres = self.present[idx]
        k_lo, k_hi, ok, hopeless = self._windows(idx, pres, lo, hi, top, bound)
        sizes = self._work(k_lo, k_hi, pres)
        ok &= (sizes <= MAX_WINDOW) | hopeless
        mis = np.full(m, np.nan)
        q = np.full((m, n), np.nan)
        mis[ok & hopeless] = np.inf
        rows = np.flatnonzero(ok & ~hopeless)
        for batch in self._batches(rows, k_hi - k_lo + 1, pres, sizes):
            mis[batch], q[batch] = self._search(idx[batch], pres[batch], lo[batch], step,
                                                k_lo[batch], k_hi[batch], centre[batch])
        return mis, q, ok

    def _batches(self, rows: IntArray, width: FloatArray, pres: BoolArray, sizes: FloatArray
                 ) -> list[IntArray]:
        """Rows in batches of alike windows: a batch is padded to its widest on every axis.

        Rows are ordered by their window shape; a batch grows while its padded work stays
        within :data:`CHUNK_ELEMENTS` and within :data:`PAD_FACTOR` of its rows' own work
        (or below :data:`SMALL_BATCH`).
        """
        order = np.lexsort(np.concatenate([width[rows], pres[rows]], axis=1).T[::-1])
        rows = rows[order]
        out = []
        start = 0
        while start < rows.size:
            ahead = rows[start:start + MAX_BATCH_ROWS]
            wmax = np.maximum.accumulate(width[ahead], axis=0)
            listed = np.logical_or.accumulate(pres[ahead], axis=0)
            t = np.prod(wmax[:, self.shared], axis=1) if self.shared.size else 1.0
            g = sum(np.where(listed[:, s], np.prod(wmax[:, self.own[s]], axis=1)
                             if self.own[s].size else 1.0, 0.0) for s in range(2))
            count = np.arange(1, ahead.size + 1)
            padded = count * t * np.maximum(g, 1.0)
            fits = (padded <= CHUNK_ELEMENTS) & (
                padded <= np.maximum(PAD_FACTOR * np.cumsum(sizes[ahead]), SMALL_BATCH))
            per = max(1, int(np.argmin(fits)) if not fits.all() else ahead.size)
            out.append(ahead[:per])
            start += per
        return out

    # ------------------------------------------------------------------ window
    def _windows(self, idx: IntArray, pres: BoolArray, lo: FloatArray, hi: FloatArray,
                 top: FloatArray, bound: FloatArray | None
                 ) -> tuple[FloatArray, FloatArray, BoolArray, BoolArray]:
        """Per subject: notch index bounds (m', n) holding the optimum, and two flags.

        The flags: the window is determined; no notch can beat ``bound`` (hopeless).
        """
        mid = np.clip(np.rint((0.5 * (hi - lo)) / self.step), 0, top)  # unused: the centre
        k_lo, k_hi = mid.copy(), mid.copy()
        ok = np.ones(idx.size, dtype=bool)
        hopeless = np.zeros(idx.size, dtype=bool)
        for pattern in {(bool(a), bool(b)) for a, b in np.unique(pres, axis=0)}:
            rows = np.flatnonzero((pres[:, 0] == pattern[0]) & (pres[:, 1] == pattern[1]))
            sides = [s for s in range(2) if pattern[s]]
            used = np.union1d(self.shared, np.concatenate([self.own[s] for s in sides]))
            if used.size == 0:
                continue
            A = np.concatenate([self.kcf.jacobian[s][:, used] for s in sides])   # (3k, u)
            gram = A.T @ A
            if np.linalg.cond(gram) > 1e12:
                ok[rows] = False
                continue
            inv = np.linalg.inv(gram)
            d = np.concatenate([self.target[idx[rows], s] for s in sides], axis=1)  # (r, 3k)
            q0 = d @ (inv @ A.T).T                                                # (r, u)
            r0sq = np.sum((q0 @ A.T - d) ** 2, axis=1)
            step = self.step[used]
            lo_u, top_u = lo[rows][:, used], top[rows][:, used]
            near = lo_u + np.clip(np.rint((q0 - lo_u) / step), 0, top_u) * step
            upper = np.max([np.linalg.norm(near @ self.kcf.jacobian[s][:, used].T
                                           - self.target[idx[rows], s], axis=1)
                            for s in sides], axis=0)
            if bound is not None:                # only notches better than the bound matter
                tighter = bound[rows] < upper
                upper = np.where(tighter, bound[rows], upper)
                # even the least-squares setting is worse than the bound: nothing to search
                hopeless[rows] = tighter & (len(sides) * upper ** 2 < r0sq)
            room = np.maximum(len(sides) * upper ** 2 - r0sq, 0.0)
            half = (np.sqrt(room[:, None] * np.clip(np.diag(inv), 0.0, None)[None])
                    * (1 + _SLACK) + _SLACK)
            a = np.clip(np.ceil((q0 - half - lo_u) / step - _SLACK), 0, top_u)
            b = np.clip(np.floor((q0 + half - lo_u) / step + _SLACK), 0, top_u)
            k_lo[np.ix_(rows, used)] = a
            k_hi[np.ix_(rows, used)] = np.maximum(a, b)
        return k_lo, k_hi, ok, hopeless

    def _work(self, k_lo: FloatArray, k_hi: FloatArray, pres: BoolArray) -> FloatArray:
        """Distance evaluations per subject: |T| (sum over listed sides of |G_s|)."""
        width = k_hi - k_lo + 1
        t = np.prod(width[:, self.shared], axis=1) if self.shared.size else np.ones(len(width))
        g = sum(np.where(pres[:, s], np.prod(width[:, self.own[s]], axis=1)
                         if self.own[s].size else 1.0, 0.0) for s in range(2))
        return t * np.maximum(g, 1.0)

    # ------------------------------------------------------------------ search
    @staticmethod
    def _offsets(width: FloatArray, axes: IntArray) -> FloatArray:
        """All index offsets (W, len(axes)) of a padded window of ``width`` per axis."""
        if axes.size == 0:
            return np.zeros((1, 0))
        w = [int(width[j]) for j in axes]
        return np.array(list(itertools.product(*(range(k) for k in w))), dtype=float)

    def _search(self, idx: IntArray, pres: BoolArray, lo: FloatArray, step: FloatArray,
                k_lo: FloatArray, k_hi: FloatArray, centre: FloatArray
                ) -> tuple[FloatArray, FloatArray]:
        m = idx.size
        J = self.kcf.jacobian
        width = (k_hi - k_lo + 1).max(axis=0)
        sh = self.shared
        off_t = self._offsets(width, sh)                          # (Wt, |sh|)
        kt = k_lo[:, None, sh] + off_t[None]                      # (m, Wt, |sh|)
        t_ok = np.all(kt <= k_hi[:, None, sh] + 0.5, axis=2)      # (m, Wt)
        t_val = lo[:, None, sh] + kt * step[sh]
        worst = np.zeros((m, off_t.shape[0]))
        best_g: list[IntArray | None] = [None, None]
        own_vals: list[FloatArray | None] = [None, None]
        for s in range(2):
            own = self.own[s]
            off_g = self._offsets(width, own)                     # (Wg, |own|)
            kg = k_lo[:, None, own] + off_g[None]                 # (m, Wg, |own|)
            g_ok = np.all(kg <= k_hi[:, None, own] + 0.5, axis=2)  # (m, Wg)
            g_val = lo[:, None, own] + kg * step[own]
            e = self.target[idx, s][:, None, :] - t_val @ J[s][:, sh].T   # (m, Wt, 3)
            b = g_val @ J[s][:, own].T                                     # (m, Wg, 3)
            # |b - e|^2 = |b|^2 - 2 b.e + |e|^2, as one batched matrix product
            sq = (np.einsum("mgc,mgc->mg", b, b)[:, None, :] - 2.0 * (e @ b.transpose(0, 2, 1))
                  + np.einsum("mtc,mtc->mt", e, e)[:, :, None])            # (m, Wt, Wg)
            sq = np.where(g_ok[:, None, :], sq, np.inf)
            arg = np.argmin(sq, axis=2)                                    # (m, Wt)
            # the chosen notch's distance recomputed directly (no cancellation error)
            pick = np.take_along_axis(b, arg[:, :, None].repeat(3, axis=2), axis=1)
            best = np.linalg.norm(pick - e, axis=2)
            worst = np.where(pres[:, s][:, None], np.maximum(worst, best), worst)
            best_g[s], own_vals[s] = arg, g_val
        worst = np.where(t_ok, worst, np.inf)
        t_best = np.argmin(worst, axis=1)                         # (m,)
        rows = np.arange(m)
        q = centre.copy()
        q[:, sh] = t_val[rows, t_best]
        for s in range(2):
            own = self.own[s]
            arg_s, vals_s = best_g[s], own_vals[s]
            assert arg_s is not None and vals_s is not None
            pick = vals_s[rows, arg_s[rows, t_best]]              # (m, |own|)
            q[:, own] = np.where(pres[:, s][:, None], pick, q[:, own])
        return worst[rows, t_best], q
