"""Accommodation for a device with rotary adjustment axes, by adjust's exact notch search.

With a rotary axis the KCF origins are no longer affine in the setting, so the closed form and
the per-subject SOCP of the affine devices do not apply. Adjust's stepped solver does
(:func:`exodesign.adjust.discrete.solve_stepped`, objective ``worst``): it enumerates every notch
combination exactly, with Pinocchio forward kinematics once per combination of rotary notches
and the (then exact) affine map of the sliders in between, and the bilateral decomposition over
the shared axis. Accommodation on a rotary device is therefore always on the notches (every
axis must be stepped), and "unlimited" ranges mean within :data:`ROTARY_REACH_M` /
:data:`ROTARY_REACH_RAD` of each bound (the enumeration has to stay finite).

People are first solved all at once by :mod:`~exodesign.redesign.rotary_grid` (every
combination of rotary notches, each with its exact slider map, the sliders by the vectorised
notch search); what it leaves open is solved in groups of equal bounds and listed sides.
"""

from __future__ import annotations

import math

import numpy as np

from exodesign.adjust.discrete import candidate_origins, solve_stepped
from exodesign.adjust.objective import Objective
from exodesign.adjust.targets import SideTargets
from exodesign.device import SIDES, Device
from exodesign.exceptions import DeviceError
from exodesign.redesign.rotary_grid import RotaryGrid
from exodesign.typing import BoolArray, FloatArray

ROTARY_REACH_M = 0.05
"""Most a slider's bound grows on a device with rotary axes, when "unlimited", m."""
ROTARY_REACH_RAD = math.radians(15.0)
"""Most a rotary axis's bound grows on such a device, when "unlimited", rad."""
_WORST = Objective("worst")


class RotarySolver:
    """Best worse-shoulder misalignment on the notches of a device with rotary axes."""

    def __init__(self, device: Device) -> None:
        loose = [a.name for a in device.axes if a.step <= 0]
        if loose:
            raise DeviceError(f"{device.path}: accommodation on a device with rotary axes needs "
                              f"every axis stepped; {', '.join(loose)} is continuous")
        self.device = device
        self._grid = RotaryGrid(device)
        self.reach = np.array([ROTARY_REACH_RAD if a.kind == "revolute" else ROTARY_REACH_M
                               for a in device.axes])

    def __call__(self, cor: FloatArray, present: BoolArray, lo: FloatArray, hi: FloatArray,
                 within: float | None = None) -> tuple[FloatArray, FloatArray]:
        """Misalignment (m',) and best setting (m', n) for torso CORs (m', 2, 3).

        ``lo``/``hi`` are (m', n) bounds on the device's notch grid; ``within`` (m): only
        misalignments up to it are exact (see :meth:`Accommodator.best`).
        """
        mis, q, done = self._grid.solve(cor, present, np.ascontiguousarray(lo),
                                        np.ascontiguousarray(hi), within)
        rest = np.flatnonzero(~done)
        if rest.size:                       # what the grid left open: adjust's search
            mis[rest], q[rest] = self._by_groups(cor[rest], present[rest], lo[rest], hi[rest])
        return mis, q

    def _by_groups(self, cor: FloatArray, present: BoolArray, lo: FloatArray, hi: FloatArray
                   ) -> tuple[FloatArray, FloatArray]:
        """Adjust's exact notch search per group of people with equal bounds and sides."""
        m, n = cor.shape[0], len(self.device.axes)
        mis = np.zeros(m)
        q = np.zeros((m, n))
        bounds = np.concatenate([lo, hi], axis=1)
        keys = np.concatenate([bounds, present.astype(float)], axis=1)
        uniq, inverse = np.unique(keys, axis=0, return_inverse=True)
        inverse = inverse.reshape(-1)
        movable = [True] * n
        for u, key in enumerate(uniq):
            rows = np.flatnonzero(inverse == u)
            l_u, h_u = key[:n], key[n:2 * n]
            sides = [s for k, s in enumerate(SIDES) if key[2 * n + k] > 0.5]
            centre = self._centre(l_u, h_u)
            if not sides:
                q[rows] = centre
                continue
            targets = {s: SideTargets.from_torso(s, cor[rows, SIDES.index(s)]) for s in sides}
            sol = solve_stepped(self.device, targets, _WORST, centre, l_u, h_u, movable)
            mis[rows], q[rows] = sol.value, sol.q
        return mis, q

    def _centre(self, lo: FloatArray, hi: FloatArray) -> FloatArray:
        step = np.array([a.step for a in self.device.axes])
        k = np.round((0.5 * (lo + hi) - lo) / step)
        return np.asarray(lo + k * step)

    def origins(self, q: FloatArray) -> FloatArray:
        """Exact KCF origins (m', 2, 3), torso frame, for settings (m', n)."""
        ref = self.device.setting_vector()
        return np.stack([candidate_origins(self.device, s, q, ref) if self.device.has_side(s)
                         else np.zeros((q.shape[0], 3)) for s in SIDES], axis=1)
