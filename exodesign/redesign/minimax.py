"""Continuous accommodation of a general affine device, vectorised and certified.

For a subject the best continuous setting minimises the worse side's misalignment,
``min_{L<=q<=U} max_s g_s(q)`` with ``g_s(q) = ||A_s q - d_s||^2``. For any weight
``lam`` in [0, 1], ``min_q max_s g_s >= min_q [lam g_r + (1 - lam) g_l]`` (weak duality), with
equality at the best weight. So, for all subjects at once:

1. a golden-section search over ``lam`` maximises the box-constrained minimum of the weighted
   quadratic, each minimum found by coordinate descent (exact one-dimensional steps, clipped to
   the box), warm-started;
2. the setting found gives an **upper** bound (it is a setting in the box), and convexity gives
   a **lower** bound: ``Q(q) + sum_j min(dQ/dq_j (L_j - q_j), dQ/dq_j (U_j - q_j))`` (the
   least the quadratic can drop over the box).

A subject whose bounds meet (within :data:`GAP_M` in misalignment) is solved; the others are
left to the caller's exact solver (``None``). Nothing is reported that is not certified.
"""

from __future__ import annotations

import numpy as np

from exodesign.device.affine import AffineKcf
from exodesign.typing import BoolArray, FloatArray, IntArray

GOLDEN_STEPS = 48
"""Golden-section steps over the side weight (interval 0.618^48 ~ 1e-10)."""
SWEEPS = 6
"""Coordinate-descent sweeps per weight (warm-started), and 10x that at the end."""
GAP_M = 1e-9
"""Largest gap between the certified lower and upper misalignment of a solved subject, m."""
_INV_PHI = (np.sqrt(5.0) - 1.0) / 2.0


class ContinuousMinimax:
    """Certified vectorised continuous accommodation (see the module docstring)."""

    def __init__(self, kcf: AffineKcf, target: FloatArray, present: BoolArray) -> None:
        self.H = np.einsum("sci,scj->sij", kcf.jacobian, kcf.jacobian)      # (2, n, n)
        self.b = np.einsum("sci,msc->msi", kcf.jacobian, target)            # (m, 2, n)
        self.c = np.einsum("msc,msc->ms", target, target)                   # (m, 2)
        self.present = present

    def _parts(self, idx: IntArray, lam: FloatArray
               ) -> tuple[FloatArray, FloatArray, FloatArray]:
        w = np.stack([lam, 1.0 - lam], axis=1)                              # (m', 2)
        H = np.einsum("ms,sij->mij", w, self.H)
        b = np.einsum("ms,msi->mi", w, self.b[idx])
        c = np.einsum("ms,ms->m", w, self.c[idx])
        return H, b, c

    @staticmethod
    def _descend(H: FloatArray, b: FloatArray, q: FloatArray, lo: FloatArray, hi: FloatArray,
                 sweeps: int) -> FloatArray:
        """Coordinate descent on ``q'Hq - 2b'q`` over the box (exact steps, clipped)."""
        q = q.copy()
        diag = np.einsum("mii->mi", H)
        for _ in range(sweeps):
            for j in range(q.shape[1]):
                hj = diag[:, j]
                g = np.einsum("mk,mk->m", H[:, j, :], q) - b[:, j]
                step = np.where(hj > 0, g / np.where(hj > 0, hj, 1.0), 0.0)
                q[:, j] = np.clip(q[:, j] - step, lo[:, j], hi[:, j])
        return q

    def _value(self, idx: IntArray, lam: FloatArray, q: FloatArray, lo: FloatArray,
               hi: FloatArray, sweeps: int) -> tuple[FloatArray, FloatArray]:
        H, b, c = self._parts(idx, lam)
        q = self._descend(H, b, q, lo, hi, sweeps)
        return np.einsum("mi,mij,mj->m", q, H, q) - 2 * np.einsum("mi,mi->m", b, q) + c, q

    def solve(self, idx: IntArray, lo: FloatArray, hi: FloatArray
              ) -> tuple[FloatArray, FloatArray, BoolArray]:
        """Misalignment (m',), setting (m', n), solved flags (m',) for bounds (m', n)."""
        pres = self.present[idx]
        both = pres.all(axis=1)
        fixed = np.where(pres[:, 0], 1.0, 0.0)            # one listed side: its own weight
        q = 0.5 * (lo + hi)
        a, z = np.zeros(idx.size), np.ones(idx.size)
        x1 = z - _INV_PHI * (z - a)
        x2 = a + _INV_PHI * (z - a)
        f1, q1 = self._value(idx, np.where(both, x1, fixed), q, lo, hi, SWEEPS)
        f2, q2 = self._value(idx, np.where(both, x2, fixed), q, lo, hi, SWEEPS)
        for _ in range(GOLDEN_STEPS):                     # maximise the concave dual
            left = f1 > f2                                # the maximum lies left of x2
            z = np.where(left, x2, z)
            a = np.where(left, a, x1)
            nx1, nx2 = z - _INV_PHI * (z - a), a + _INV_PHI * (z - a)
            probe = np.where(left, nx1, nx2)
            start = np.where(left[:, None], q1, q2)
            fp, qp = self._value(idx, np.where(both, probe, fixed), start, lo, hi, SWEEPS)
            # left: (x1, x2) <- (probe, old x1); right: (x1, x2) <- (old x2, probe)
            x1, x2 = np.where(left, nx1, x2), np.where(left, x1, nx2)
            f1, f2 = np.where(left, fp, f2), np.where(left, f1, fp)
            q1, q2 = (np.where(left[:, None], qp, q2), np.where(left[:, None], q1, qp))
        lam = np.where(both, 0.5 * (a + z), fixed)
        _, q = self._value(idx, lam, q1, lo, hi, 10 * SWEEPS)
        H, b, c = self._parts(idx, lam)
        grad = 2 * (np.einsum("mij,mj->mi", H, q) - b)
        quad = np.einsum("mi,mij,mj->m", q, H, q) - 2 * np.einsum("mi,mi->m", b, q) + c
        lower = quad + np.minimum(grad * (lo - q), grad * (hi - q)).sum(axis=1)
        g = (np.einsum("mi,sij,mj->ms", q, self.H, q)
             - 2 * np.einsum("msi,mi->ms", self.b[idx], q) + self.c[idx])
        upper = np.where(pres, g, -np.inf).max(axis=1)
        mis = np.sqrt(np.maximum(upper, 0.0))
        ok = mis - np.sqrt(np.maximum(lower, 0.0)) <= GAP_M
        return mis, q, ok
