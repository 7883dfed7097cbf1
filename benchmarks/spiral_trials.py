"""The seeded field of trials the COR benchmarks share: 50° spirals, 2000 samples, right arm.

``spiral_trials(device, errors, rng_seed, protocol="spiral", first_seed=1)`` yields
``(trial, truth)`` without end: each misalignment is drawn uniformly within ±25 mm per axis
from ``numpy.random.default_rng(rng_seed)``, the trial is simulated with seed ``first_seed``,
``first_seed + 1``, ... (one per draw: its noise and, where the model draws one, its person),
and a draw whose misalignment takes the slide out of range is skipped. Two fields with the
same ``first_seed`` share their people and noise at other misalignments: a held-out field
needs its own. ``truth`` is the
trial's time-averaged true COR (m, in the KCF).
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from exodesign import Device
from exodesign.exceptions import SimulationError
from exodesign.simulate import simulate_trial
from exodesign.trial import Trial
from exodesign.typing import FloatArray

HALF_MISALIGNMENT_M = 0.025
N_SAMPLES = 2000
HALF_ANGLE_DEG = 50.0


def spiral_trials(device: Device, errors: str, rng_seed: int, protocol: str = "spiral",
                  first_seed: int = 1) -> Iterator[tuple[Trial, FloatArray]]:
    rng = np.random.default_rng(rng_seed)
    seed = first_seed - 1
    while True:
        cor = rng.uniform(-HALF_MISALIGNMENT_M, HALF_MISALIGNMENT_M, 3)
        seed += 1
        try:
            trial = simulate_trial(device, "right", cor, protocol=protocol, errors=errors,
                                   seed=seed, n_samples=N_SAMPLES,
                                   half_angle_deg=HALF_ANGLE_DEG)
        except SimulationError:
            continue  # the misalignment took the slide out of range: draw again
        yield trial, trial.truth["cor_path_m"].mean(axis=0)
