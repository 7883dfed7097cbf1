"""Digital mock-up: simulated trials with known truth (human shoulder, protocols, errors).

``simulate_trial(device, side, cor_kcf, protocol=..., errors=..., seed=...)`` returns a
:class:`~exodesign.trial.Trial` whose ``truth`` holds the ground truth. Protocols
(:data:`PROTOCOLS`) and error presets (:data:`ERROR_PRESETS`) are named registries; both
accept objects too, so a study can set its own half-angles and magnitudes.
"""

from typing import TYPE_CHECKING

from exodesign._lazy import lazy_exports

if TYPE_CHECKING:
    from exodesign.simulate.errors import (
        AngleNoise,
        Backlash,
        CorrelatedNoise,
        JointPlay,
        LInitError,
        Quantisation,
        SlideDelay,
        SlideLag,
        SlideNoise,
        ZeroOffset,
        play_operator,
    )
    from exodesign.simulate.grids import (
        PAPER_2D_REPETITIONS,
        GridRun,
        grid_runs,
        paper_grid_2d,
        paper_grid_3d,
    )
    from exodesign.simulate.motion import ArmFrame, Motion
    from exodesign.simulate.presets import DEFAULT_ERRORS, ERROR_PRESETS, error_model
    from exodesign.simulate.protocols import (
        DEFAULT_PROTOCOL,
        PAPER_MOCKUPS,
        PROTOCOLS,
        Cap,
        Cone,
        FigureEight,
        PaperCircle,
        Planar,
        Protocol,
        Segments,
        Spiral,
        SpiralReturn,
        make_protocol,
    )
    from exodesign.simulate.rhythm import ShoulderRhythm
    from exodesign.simulate.shoulder import CuffSlip, Migration, SoftTissue, StartPose
    from exodesign.simulate.simulator import (
        DEFAULT_N_SAMPLES,
        DEFAULT_RATE_HZ,
        csv_truth,
        simulate_trial,
    )
    from exodesign.simulate.sources import ErrorModel, ErrorSource, HumanMotion, Readings

__getattr__, __dir__ = lazy_exports(__name__, {
    "errors": ("AngleNoise", "Backlash", "CorrelatedNoise", "JointPlay", "LInitError",
        "Quantisation", "SlideDelay", "SlideLag",
        "SlideNoise", "ZeroOffset", "play_operator"),
    "grids": ("PAPER_2D_REPETITIONS", "GridRun", "grid_runs", "paper_grid_2d",
        "paper_grid_3d"),
    "motion": ("ArmFrame", "Motion"),
    "presets": ("DEFAULT_ERRORS", "ERROR_PRESETS", "error_model"),
    "protocols": ("DEFAULT_PROTOCOL", "PAPER_MOCKUPS", "PROTOCOLS", "Cap", "Cone",
        "FigureEight", "PaperCircle", "Planar", "Protocol", "Segments", "Spiral",
        "SpiralReturn", "make_protocol"),
    "rhythm": ("ShoulderRhythm",),
    "shoulder": ("CuffSlip", "Migration", "SoftTissue", "StartPose"),
    "simulator": ("DEFAULT_N_SAMPLES", "DEFAULT_RATE_HZ", "csv_truth", "simulate_trial"),
    "sources": ("ErrorModel", "ErrorSource", "HumanMotion", "Readings"),
})

__all__ = [
    "DEFAULT_ERRORS",
    "DEFAULT_N_SAMPLES",
    "DEFAULT_PROTOCOL",
    "DEFAULT_RATE_HZ",
    "ERROR_PRESETS",
    "PAPER_2D_REPETITIONS",
    "PAPER_MOCKUPS",
    "PROTOCOLS",
    "AngleNoise",
    "ArmFrame",
    "Backlash",
    "Cap",
    "Cone",
    "CorrelatedNoise",
    "CuffSlip",
    "ErrorModel",
    "ErrorSource",
    "FigureEight",
    "GridRun",
    "HumanMotion",
    "JointPlay",
    "LInitError",
    "Migration",
    "Motion",
    "PaperCircle",
    "Planar",
    "Protocol",
    "Quantisation",
    "Readings",
    "Segments",
    "ShoulderRhythm",
    "SlideDelay",
    "SlideLag",
    "SlideNoise",
    "SoftTissue",
    "Spiral",
    "SpiralReturn",
    "StartPose",
    "ZeroOffset",
    "csv_truth",
    "error_model",
    "grid_runs",
    "make_protocol",
    "paper_grid_2d",
    "paper_grid_3d",
    "play_operator",
    "simulate_trial",
]
