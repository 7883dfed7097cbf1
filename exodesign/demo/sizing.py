"""Sizing the device from body measurements before it is put on (the demo's first step).

A wearer whose shoulders are so far from the centred KCF origins that the ±40 mm interface
slide cannot follow the recommended 50° spiral would have to be measured on a small cap, whose
fit is far less certain (SDs of 10–20 mm on the ``field`` errors, up to ``unusable``). A fitter
first sets the device from the wearer's body size: here the ANSUR II model's shoulder centres
for the wearer's four body dimensions (:class:`~exodesign.population.ansur.AnsurShoulderModel`,
without the per-person scatter it cannot know), and the full plan (every axis: the device is
not on yet) that aligns the KCF origins with them.
"""

from __future__ import annotations

import numpy as np

from exodesign.adjust import recommend
from exodesign.device import SIDES, Device, Side
from exodesign.exceptions import PopulationError
from exodesign.population.ansur import AnsurShoulderModel, ansur_table


def model_cors(ansur_subject: str) -> dict[Side, np.ndarray]:
    """The ANSUR model's shoulder centres (torso frame, m) of one ANSUR II person.

    Raises:
        PopulationError: the subject is not in the packaged ANSUR II table.
    """
    table = ansur_table()
    rows = np.flatnonzero(table.subject == ansur_subject)
    if rows.size != 1:
        raise PopulationError(f"ANSUR II subject {ansur_subject!r} is not in the packaged table")
    cors = AnsurShoulderModel().cors(table.take(rows))[0]
    return {side: cors[j] for j, side in enumerate(SIDES)}


def sizing_setting(device: Device, ansur_subject: str) -> dict[str, float]:
    """The setting (SI) that aligns the device with the model's centres of a person."""
    centred = device.centred_setting()
    poses = device.kcf_pose(centred)
    in_kcf: dict[str, np.ndarray] = {side: np.asarray(poses[side].rotation).T @ (c - np.asarray(
        poses[side].translation)) for side, c in model_cors(ansur_subject).items()}
    return dict(recommend(device, in_kcf, centred).full.setting)
