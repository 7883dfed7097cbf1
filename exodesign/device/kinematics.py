"""KCF kinematics, the one owner: origins and Jacobians as functions of the setting vector.

Everything that needs the KCF origin as a function of the adjustment setting (adjust, redesign,
viz) goes through this package: :func:`linearise` / :class:`KcfKinematics` here (Pinocchio FK and
frame Jacobians, via :meth:`Device.kcf_origin_at` and :meth:`Device.kcf_linearisation_at`) and
the affine form :class:`~exodesign.device.affine.AffineKcf` of a prismatic device. Both skip the
range check: the unconstrained optimum (how far beyond a bound the best setting would lie) and a
redesign's longer ranges need kinematics outside the device's ranges.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from exodesign.device.model import Device
from exodesign.device.spec import Side
from exodesign.typing import FloatArray


@dataclass(frozen=True)
class Linearisation:
    """KCF origins and their Jacobians at a setting (torso frame, SI).

    Attributes:
        q: (n,) the setting vector, SI.
        origin: side → (3,) KCF origin, m.
        jacobian: side → (3, n) ∂origin/∂q (m per m, m per rad).
    """

    q: FloatArray
    origin: dict[Side, FloatArray]
    jacobian: dict[Side, FloatArray]


class KcfKinematics:
    """Forward kinematics of the KCF origins of one device, for setting vectors in axis order."""

    def __init__(self, device: Device) -> None:
        self._device = device

    def origins(self, q: npt.ArrayLike) -> dict[Side, FloatArray]:
        """KCF origins (3,) m in the torso frame at the setting vector ``q`` (SI)."""
        return self._device.kcf_origin_at(q)

    def linearise(self, q: npt.ArrayLike) -> Linearisation:
        """Origins and Jacobians (3, n) at the setting vector ``q`` (SI)."""
        qa = np.asarray(q, dtype=float)
        origin, jac = self._device.kcf_linearisation_at(qa)
        return Linearisation(q=qa.copy(), origin=origin, jacobian=jac)


_CACHE: weakref.WeakKeyDictionary[Device, KcfKinematics] = weakref.WeakKeyDictionary()


def kinematics(device: Device) -> KcfKinematics:
    """The (cached) :class:`KcfKinematics` of ``device``."""
    kin = _CACHE.get(device)
    if kin is None:
        kin = KcfKinematics(device)
        _CACHE[device] = kin
    return kin


def linearise(device: Device, q: npt.ArrayLike) -> Linearisation:
    """The KCF origins and Jacobians of ``device`` at the setting vector ``q`` (SI)."""
    return kinematics(device).linearise(q)
