"""exodesign: optimisation-based design of shoulder-exoskeleton adjustment.

Estimate the wearer's shoulder centre of rotation (COR) from the exoskeleton's own sensors,
compute the best reachable adjustment settings, and study range redesigns over a population.

Importing the package is cheap: the device model (Pinocchio) loads when ``Device`` is first
used; the exceptions load at once.
"""

from typing import TYPE_CHECKING

from exodesign._lazy import lazy_exports
from exodesign.exceptions import (
    AdjustmentError,
    DeviceError,
    ExodesignError,
    FitError,
    OutputError,
    PopulationError,
    SimulationError,
    SolverError,
    TrialError,
    VisualisationError,
)

if TYPE_CHECKING:
    from exodesign.device import SIDES, AdjustmentAxis, Device, Side

__version__ = "0.1.0"

__getattr__, __dir__ = lazy_exports(__name__, {
    "device": ("SIDES", "AdjustmentAxis", "Device", "Side")})

__all__ = [
    "SIDES",
    "AdjustmentAxis",
    "AdjustmentError",
    "Device",
    "DeviceError",
    "ExodesignError",
    "FitError",
    "OutputError",
    "PopulationError",
    "Side",
    "SimulationError",
    "SolverError",
    "TrialError",
    "VisualisationError",
    "__version__",
]
