"""Exact, vectorised accommodation for a device with rotary axes: a grid over the rotary notches.

With the rotary axes held at one combination of notches, the KCF origins are exactly affine in
the sliders (they are prismatic), so each combination's slider map is precomputed once by
Pinocchio (:func:`~exodesign.device.kinematics.linearise`) and the sliders are searched
exactly by :class:`~exodesign.redesign.notch_grid.NotchGrid` for every person at once. Each
person's answer is the best over the rotary combinations within their bounds: an exhaustive,
exact search (no linearisation in the rotary angles), vectorised over people instead of one
enumeration per group of people with equal bounds.

People the slider search leaves open (window too large) and grids of more than
:data:`MAX_ROTARY_COMBINATIONS` rotary combinations are left to the caller (``solved`` false).
"""

from __future__ import annotations

import itertools

import numpy as np

from exodesign.device import SIDES, Device
from exodesign.device.affine import AffineKcf
from exodesign.device.kinematics import linearise
from exodesign.redesign.notch_grid import NotchGrid
from exodesign.typing import BoolArray, FloatArray

MAX_ROTARY_COMBINATIONS = 5_000
"""Most combinations of rotary notches searched (one slider search each)."""
_TOL = 1e-9


class RotaryGrid:
    """Best worse-shoulder misalignment over the notches of a device with rotary axes."""

    def __init__(self, device: Device) -> None:
        self.device = device
        self.rot = np.array([j for j, a in enumerate(device.axes) if a.kind == "revolute"])
        self.sl = np.array([j for j, a in enumerate(device.axes) if a.kind != "revolute"])
        self.step = np.array([a.step for a in device.axes])
        self.slider_axes = tuple(device.axes[j] for j in self.sl)
        self._maps: dict[bytes, AffineKcf] = {}

    def _slider_map(self, q_ref: FloatArray) -> AffineKcf:
        """The exact affine map of the sliders with the rotary axes at ``q_ref``'s values.

        Kept per combination of rotary values (the sliders' map does not depend on them).
        """
        key = q_ref[self.rot].tobytes()
        if key not in self._maps:
            self._maps[key] = self._compute_map(q_ref)
        return self._maps[key]

    def _compute_map(self, q_ref: FloatArray) -> AffineKcf:
        lin = linearise(self.device, q_ref)
        jac = np.stack([lin.jacobian[s][:, self.sl] if self.device.has_side(s)
                        else np.zeros((3, self.sl.size)) for s in SIDES])
        o0 = np.stack([lin.origin[s] - lin.jacobian[s][:, self.sl] @ q_ref[self.sl]
                       if self.device.has_side(s) else np.zeros(3) for s in SIDES])
        return AffineKcf(axes=self.slider_axes, origin0=o0, jacobian=jac, separable=None)

    def solve(self, cor: FloatArray, present: BoolArray, lo: FloatArray, hi: FloatArray,
              within: float | None = None) -> tuple[FloatArray, FloatArray, BoolArray]:
        """Misalignment (m',), best setting (m', n) and solved flags for torso CORs (m', 2, 3).

        ``lo``/``hi`` are (m', n) bounds on the device's notch grid. ``within`` (m): only
        notches better than it are searched; a person with none keeps ``within`` (solved).
        """
        m = cor.shape[0]
        mis = np.full(m, np.inf if within is None else float(within))
        q = np.tile(self.device.setting_vector(), (m, 1))
        ok = np.ones(m, dtype=bool)
        seen = np.zeros(m, dtype=bool)
        values = []
        for j in self.rot:
            k_max = int(np.rint((hi[:, j].max() - lo[:, j].min()) / self.step[j]))
            values.append(lo[:, j].min() + self.step[j] * np.arange(k_max + 1))
        if int(np.prod([v.size for v in values])) > MAX_ROTARY_COMBINATIONS:
            return mis, q, np.zeros(m, dtype=bool)
        if self.sl.size == 0:
            return mis, q, np.zeros(m, dtype=bool)
        # The centred rotary notch first: its answers bound the rest, whose searches then
        # shrink to what could beat them (or vanish).
        combos = sorted(itertools.product(*values), key=lambda c: float(np.sum(
            ((np.asarray(c) - 0.5 * (lo[:, self.rot].mean(axis=0) + hi[:, self.rot].mean(axis=0)))
             / self.step[self.rot]) ** 2)))
        for combo in combos:
            r = np.asarray(combo, dtype=float)
            inside = np.all((lo[:, self.rot] <= r + _TOL) & (hi[:, self.rot] >= r - _TOL),
                            axis=1)
            rows = np.flatnonzero(inside)
            if rows.size == 0:
                continue
            seen[rows] = True
            q_ref = self.device.setting_vector()
            q_ref[self.rot] = r
            kcf = self._slider_map(q_ref)
            target = np.where(present[rows, :, None],
                              np.nan_to_num(cor[rows]) - kcf.origin0, 0.0)
            grid = NotchGrid(kcf, target, present[rows])
            m_r, q_r, ok_r = grid.solve(np.arange(rows.size),
                                        np.ascontiguousarray(lo[rows][:, self.sl]),
                                        np.ascontiguousarray(hi[rows][:, self.sl]),
                                        bound=mis[rows])
            ok[rows[~ok_r]] = False
            better = ok_r & (m_r < mis[rows])
            sel = rows[better]
            mis[sel] = m_r[better]
            q[np.ix_(sel, self.sl)] = q_r[better]
            q[np.ix_(sel, self.rot)] = r
        return mis, q, ok & seen & np.isfinite(mis)
