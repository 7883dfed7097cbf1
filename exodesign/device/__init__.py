"""The exoskeleton device model: Pinocchio kinematics, adjustment axes, measurement chains.

:mod:`~exodesign.device.kinematics` and :mod:`~exodesign.device.affine` are the one owner of the
KCF kinematics (origins, Jacobians, the affine form) that adjust, redesign and viz call.
"""

from exodesign.device.affine import AffineKcf, Separable
from exodesign.device.chain import ArmChain
from exodesign.device.kinematics import KcfKinematics, Linearisation, kinematics, linearise
from exodesign.device.model import Device, Setting
from exodesign.device.spec import SIDES, AdjustmentAxis, ArmSpec, Side

__all__ = ["SIDES", "AdjustmentAxis", "AffineKcf", "ArmChain", "ArmSpec", "Device",
           "KcfKinematics", "Linearisation", "Separable", "Setting", "Side", "kinematics",
           "linearise"]
