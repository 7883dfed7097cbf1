"""The exoskeleton device model: Pinocchio kinematics, adjustment axes, measurement chains.

The spec names (sides, axes) load at once; ``Device``, ``Setting`` and ``ArmChain`` load
Pinocchio when first used.
"""

from typing import TYPE_CHECKING

from exodesign._lazy import lazy_exports
from exodesign.device.spec import SIDES, AdjustmentAxis, ArmSpec, Side

if TYPE_CHECKING:
    from exodesign.device.chain import ArmChain
    from exodesign.device.model import Device, Setting

__getattr__, __dir__ = lazy_exports(__name__, {
    "chain": ("ArmChain",), "model": ("Device", "Setting")})

__all__ = ["SIDES", "AdjustmentAxis", "ArmChain", "ArmSpec", "Device", "Setting", "Side"]
