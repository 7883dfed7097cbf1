"""Accommodation for a general (not axis-aligned) affine device: slower, still exact.

Stepped axes go first through the vectorised exact notch search of
:mod:`~exodesign.redesign.notch_grid` (every subject's best notch, exact misalignment); only
subjects whose search window is too large fall back to the per-subject route below. The
continuous optimum goes first through the certified vectorised minimax of
:mod:`~exodesign.redesign.minimax`; only subjects it cannot certify get the SOCP below.

Continuous axes: per subject, the small second-order cone program

    minimise  m  subject to  ||A_s q - d_s|| <= m  (listed sides s),  L <= q <= U,

compiled once per pattern of listed sides (cvxpy parameters, Clarabel) and re-solved per
subject; exact to the solver's tolerance. Stepped axes: the continuous optimum ``q*`` (value
``m*``) first; a person with ``m* > tol`` cannot be accommodated on notches either (their
reported misalignment is then ``m*``, a lower bound). Otherwise every notch within the ranges
and within ``||q - q*|| <= sqrt(2) (tol + m*) / sigma_min(A)`` — a window that holds every
notch that could fit them — is evaluated (vectorised), which decides exactly and gives the
exact best notch. A window above :data:`MAX_GRID` combinations is refused. Mixed stepped
and continuous axes on a general device are not supported.
"""

from __future__ import annotations

import itertools

import cvxpy as cp
import numpy as np
import numpy.typing as npt

from exodesign.convex import RESOLVE_ATTEMPTS, solve_clarabel
from exodesign.device.affine import AffineKcf
from exodesign.exceptions import DeviceError, SolverError
from exodesign.redesign.minimax import ContinuousMinimax
from exodesign.redesign.notch_grid import NotchGrid
from exodesign.typing import BoolArray, FloatArray

MAX_GRID = 200_000


class GeneralSolver:
    """Best worst-side misalignment for a general ``A`` (see the module docstring)."""

    def __init__(self, kcf: AffineKcf, target: FloatArray, present: BoolArray,
                 tolerance: float) -> None:
        self.kcf = kcf
        self.tolerance = tolerance
        self.target = target
        self.present = present
        stepped = kcf.step > 0
        if stepped.any() and not stepped.all():
            raise DeviceError("a device whose axes are not axis-aligned sliders must have all "
                              "axes stepped or all continuous for accommodation")
        self.stepped = bool(stepped.all())
        self._grid = NotchGrid(kcf, target, present)
        self._minimax = ContinuousMinimax(kcf, target, present)
        self._problems: dict[tuple[bool, bool], tuple[cp.Problem, dict[str, cp.Parameter],
                                                      cp.Variable, cp.Variable]] = {}

    def __call__(self, idx: npt.NDArray[np.int64], lo: FloatArray, hi: FloatArray,
                 continuous: bool = False, within: float | None = None
                 ) -> tuple[FloatArray, FloatArray]:
        """Misalignment (m',) and best setting (m', n) of subjects ``idx``.

        ``continuous`` ignores the notches (solves the SOCP even for stepped axes).
        ``within`` (m): on notches, only misalignments up to it are exact (a subject with
        no notch that good gets ``inf``); see :meth:`Accommodator.best`.
        """
        n = self.kcf.n_axes
        lo = np.broadcast_to(lo, (idx.size, n))
        hi = np.broadcast_to(hi, (idx.size, n))
        mis = np.empty(idx.size)
        q = np.empty((idx.size, n))
        if self.stepped and not continuous:     # the exact vectorised notch search first
            mis, q, done = self._grid.solve(idx, np.ascontiguousarray(lo),
                                            np.ascontiguousarray(hi),
                                            None if within is None else np.full(idx.size, within))
        else:                                   # the certified vectorised minimax first
            mis, q, done = self._minimax.solve(idx, np.array(lo, dtype=float),
                                               np.array(hi, dtype=float))
        rest = np.flatnonzero(~done)
        for r in rest:
            i = idx[r]
            mis[r], q[r] = self._socp(int(i), lo[r], hi[r])
            if self.stepped and not continuous:
                mis[r], q[r] = self._notches(int(i), lo[r], hi[r], mis[r], q[r])
        return mis, q

    # ------------------------------------------------------------------ stepped: enumerate
    def _notches(self, i: int, lo: FloatArray, hi: FloatArray, m_c: float, q_c: FloatArray
                 ) -> tuple[float, FloatArray]:
        step = self.kcf.step
        on = lo + np.clip(np.rint((q_c - lo) / step), 0, np.rint((hi - lo) / step)) * step
        if m_c > self.tolerance + 1e-12:
            return m_c, on                      # no notch can do better than q*
        sides = np.flatnonzero(self.present[i])
        A = np.concatenate([self.kcf.jacobian[s] for s in sides])          # (3 k, n)
        used = np.flatnonzero(np.abs(A).max(axis=0) > 0)
        sigma = np.linalg.svd(A[:, used], compute_uv=False).min() if used.size else 1.0
        radius = np.sqrt(2.0) * (self.tolerance + m_c) / sigma if sigma > 1e-12 else np.inf
        values = []
        for j in range(self.kcf.n_axes):
            if j not in used:
                values.append(np.array([on[j]]))
                continue
            k_lo = max(0.0, np.ceil((q_c[j] - radius - lo[j]) / step[j] - 1e-9))
            k_hi = min(np.rint((hi[j] - lo[j]) / step[j]),
                       np.floor((q_c[j] + radius - lo[j]) / step[j] + 1e-9))
            values.append(lo[j] + step[j] * np.arange(k_lo, max(k_lo, k_hi) + 1))
        size = int(np.prod([v.size for v in values]))
        if size > MAX_GRID:
            raise DeviceError(f"{size} notch combinations to search for subject #{i + 1}; a "
                              f"general (not axis-aligned) stepped device is limited to "
                              f"{MAX_GRID}")
        grid = np.array(list(itertools.product(*values)))                  # (K, n)
        diff = (self.kcf.jacobian @ grid.T).transpose(2, 0, 1) - self.target[i]  # (K, 2, 3)
        dist = np.where(self.present[i], np.sqrt(np.einsum("kse,kse->ks", diff, diff)),
                        -np.inf).max(axis=1)
        k = int(np.argmin(dist))
        return float(dist[k]), grid[k]

    # ------------------------------------------------------------------ continuous: SOCP
    def _problem(self, pattern: tuple[bool, bool]
                 ) -> tuple[cp.Problem, dict[str, cp.Parameter], cp.Variable, cp.Variable]:
        if pattern not in self._problems:
            n = self.kcf.n_axes
            q = cp.Variable(n)
            worst = cp.Variable()
            par = {"lo": cp.Parameter(n), "hi": cp.Parameter(n)}
            cons = [q >= par["lo"], q <= par["hi"]]
            for s, listed in enumerate(pattern):
                if listed:
                    par[f"d{s}"] = cp.Parameter(3)
                    cons.append(cp.norm(self.kcf.jacobian[s] @ q - par[f"d{s}"]) <= worst)
            self._problems[pattern] = (cp.Problem(cp.Minimize(worst), cons), par, q, worst)
        return self._problems[pattern]

    def _socp(self, i: int, lo: FloatArray, hi: FloatArray) -> tuple[float, FloatArray]:
        pattern = (bool(self.present[i, 0]), bool(self.present[i, 1]))
        prob, par, q, _ = self._problem(pattern)
        par["lo"].value = lo
        par["hi"].value = hi
        for s in range(2):
            if pattern[s]:
                par[f"d{s}"].value = self.target[i, s]
        solve_clarabel(prob, f"subject #{i + 1}: accommodation SOCP", RESOLVE_ATTEMPTS)
        if q.value is None:
            raise SolverError(f"subject #{i + 1}: accommodation SOCP returned no setting")
        qv = np.clip(np.asarray(q.value, dtype=float), lo, hi)
        d = self.kcf.jacobian @ qv - self.target[i]
        mis = max(float(np.linalg.norm(d[s])) for s in range(2) if pattern[s])
        return mis, qv
