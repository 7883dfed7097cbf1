"""The exoskeleton device model: Pinocchio kinematics, adjustment axes, measurement chains.

:mod:`~exodesign.device.kinematics` and :mod:`~exodesign.device.affine` are the one owner of the
KCF kinematics (origins, Jacobians, the affine form) that adjust, redesign and viz call.
The spec names (sides, axes) load at once; the rest load Pinocchio when first used.
"""

from typing import TYPE_CHECKING

from exodesign._lazy import lazy_exports
from exodesign.device.spec import SIDES, AdjustmentAxis, ArmSpec, Side

if TYPE_CHECKING:
    from exodesign.device.affine import AffineKcf, Separable
    from exodesign.device.chain import ArmChain
    from exodesign.device.kinematics import KcfKinematics, Linearisation, linearise
    from exodesign.device.model import Device, Setting

__getattr__, __dir__ = lazy_exports(__name__, {
    "affine": ("AffineKcf", "Separable"),
    "chain": ("ArmChain",),
    # not the function ``kinematics``: the submodule of that name would shadow it
    "kinematics": ("KcfKinematics", "Linearisation", "linearise"),
    "model": ("Device", "Setting")})

__all__ = ["SIDES", "AdjustmentAxis", "AffineKcf", "ArmChain", "ArmSpec", "Device",
           "KcfKinematics", "Linearisation", "Separable", "Setting", "Side", "linearise"]
