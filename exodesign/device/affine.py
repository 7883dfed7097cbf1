"""The affine KCF model of a prismatic device: ``o_s(q) = o0_s + A_s q`` for each side.

Part of the device's KCF kinematics (:mod:`~exodesign.device.kinematics` is the owner). Redesign
needs the KCF origins as a function of the adjustment setting ``q`` (axis order,
SI). With prismatic adjustment axes only, Pinocchio's forward kinematics is affine in ``q``;
this module reads ``o0`` and ``A`` off the device once and checks that they really are
constant. It also detects the *separable* structure of axis-aligned sliders (every axis moves
one torso coordinate of each KCF it serves, no two axes of one side move the same coordinate,
at most one axis moves both KCFs), for which accommodation has a closed form.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from exodesign.device.kinematics import linearise
from exodesign.device.model import Device
from exodesign.device.spec import SIDES, AdjustmentAxis, Side
from exodesign.exceptions import DeviceError
from exodesign.typing import FloatArray, IntArray

_ZERO = 1e-12          # a Jacobian entry below this (m/m) is a structural zero
_AFFINE_TOL = 1e-9     # allowed change of A across the range (m/m)


@dataclass(frozen=True, eq=False)
class Separable:
    """The separable structure of an axis-aligned device.

    Attributes:
        coord: (2, n) torso coordinate (0 x, 1 y, 2 z) each axis moves on each side, -1 none.
        coef: (2, n) the Jacobian entry there (m of KCF motion per m of setting).
        shared: index of the one axis moving both KCFs, or ``None``.
    """

    coord: IntArray
    coef: FloatArray
    shared: int | None


@dataclass(frozen=True, eq=False)
class AffineKcf:
    """KCF origins affine in the setting: ``origin(q)[s] = origin0[s] + jacobian[s] @ q``.

    Attributes:
        axes: the device's adjustment axes (all prismatic), in setting-vector order.
        origin0: (2, 3) KCF origins at ``q = 0``, torso frame, m (SIDES order; zeros for the
            arm a one-arm device lacks).
        jacobian: (2, 3, n) ``dO_s/dq``.
        separable: the axis-aligned structure, or ``None`` for a general ``A``.
    """

    axes: tuple[AdjustmentAxis, ...]
    origin0: FloatArray
    jacobian: FloatArray
    separable: Separable | None

    @classmethod
    def from_device(cls, device: Device) -> AffineKcf:
        """Read ``o0`` and ``A`` off a device (Pinocchio FK and frame Jacobians).

        Raises:
            DeviceError: the device has a rotary adjustment axis, or its KCF origins are not
                affine in the setting.
        """
        rotary = [a.name for a in device.axes if a.kind != "prismatic"]
        if rotary:
            raise DeviceError(f"{device.path}: redesign needs prismatic adjustment axes only; "
                              f"{', '.join(rotary)} is rotary")
        centred = device.setting_vector()
        lin = linearise(device, centred)
        jac, origin = lin.jacobian, lin.origin
        A = _per_side(jac, (3, centred.size))
        for probe in (device.lower, device.upper):
            other = linearise(device, probe).jacobian
            if max(float(np.abs(other[s] - jac[s]).max(initial=0.0)) for s in device.sides) > \
                    _AFFINE_TOL:
                raise DeviceError(f"{device.path}: KCF origins are not affine in the setting "
                                  f"(the Jacobian changes across the ranges)")
        o0 = _per_side({s: origin[s] - jac[s] @ centred for s in device.sides}, (3,))
        return cls(axes=tuple(device.axes), origin0=o0, jacobian=A,
                   separable=_separable(A))

    @classmethod
    def linearised(cls, device: Device) -> AffineKcf:
        """The KCF origins' first-order model at the centred setting (any device, no check).

        For a device with rotary axes this is only an approximation (a redesign uses it to
        propose ranges, never to judge them).
        """
        lin = linearise(device, device.setting_vector())
        A = _per_side(lin.jacobian, (3, lin.q.size))
        o0 = _per_side({s: lin.origin[s] - lin.jacobian[s] @ lin.q for s in device.sides}, (3,))
        return cls(axes=tuple(device.axes), origin0=o0, jacobian=A, separable=None)

    @property
    def n_axes(self) -> int:
        """Number of adjustment axes."""
        return len(self.axes)

    @property
    def names(self) -> tuple[str, ...]:
        """Axis names in setting-vector order."""
        return tuple(a.name for a in self.axes)

    @property
    def step(self) -> FloatArray:
        """Scale step per axis, m (0 = continuous)."""
        return np.array([a.step for a in self.axes])

    @property
    def lower(self) -> FloatArray:
        """The device's lower bounds, m (also the anchor of every axis's notch grid)."""
        return np.array([a.lower for a in self.axes])

    @property
    def upper(self) -> FloatArray:
        """The device's upper bounds, m."""
        return np.array([a.upper for a in self.axes])

    def origin(self, q: npt.ArrayLike) -> FloatArray:
        """KCF origins (..., 2, 3) in the torso frame, m, for settings ``q`` (..., n)."""
        qa = np.asarray(q, dtype=float)
        return self.origin0 + np.einsum("sij,...j->...si", self.jacobian, qa)


def _per_side(values: dict[Side, FloatArray], shape: tuple[int, ...]) -> FloatArray:
    """Per-side arrays stacked in ``SIDES`` order; zeros for an arm a one-arm device lacks.

    (No axis moves a missing arm's KCF and no shoulder is judged there: a study keeps only
    the device's sides of a population.)
    """
    return np.stack([values[s] if s in values else np.zeros(shape) for s in SIDES])


def _separable(A: FloatArray) -> Separable | None:
    """The axis-aligned structure of ``A`` (2, 3, n), or ``None`` when ``A`` is general."""
    n = A.shape[2]
    nz = np.abs(A) > _ZERO * max(1.0, float(np.abs(A).max(initial=0.0)))
    coord = np.full((2, n), -1, dtype=np.int64)
    coef = np.zeros((2, n))
    for s in range(2):
        for j in range(n):
            rows = np.flatnonzero(nz[s, :, j])
            if rows.size > 1:
                return None
            if rows.size == 1:
                coord[s, j] = rows[0]
                coef[s, j] = A[s, rows[0], j]
        used = coord[s][coord[s] >= 0]
        if np.unique(used).size != used.size:
            return None
    both = np.flatnonzero((coord[0] >= 0) & (coord[1] >= 0))
    if both.size > 1:
        return None
    return Separable(coord=coord, coef=coef, shared=int(both[0]) if both.size else None)
