"""Is a population what its columns say? Shoulder CORs in mm, each on its own side.

Two mistakes pass every format check and spoil a study: coordinates written in metres in the
``x_mm``/``y_mm``/``z_mm`` columns (every shoulder within a few tenths of a millimetre of the
torso origin), and right and left swapped, or the Z axis pointing left (a right shoulder at
negative Z). :func:`check_plausible` names the rows concerned (by subject and side): the first is
a warning (the study runs, and says so), the second an error (a redesign for mirrored shoulders
adds hundreds of millimetres of travel and means nothing).
"""

from __future__ import annotations

import numpy as np

from exodesign.exceptions import PopulationError
from exodesign.population.model import Population
from exodesign.typing import BoolArray

NEAR_ORIGIN_MM = 50.0
"""A shoulder COR closer than this to the torso origin (at hip-belt level, some 300 mm below
and 200 mm beside any glenohumeral centre) is taken for coordinates in metres, mm."""
WRONG_SIDE_MM = 50.0
"""A shoulder further than this across the midline, on the other side's half (torso Z points
to the right), is on the wrong side, mm."""
NAMED_ROWS = 5
"""How many rows a message names before it counts the rest."""


def rows_named(population: Population, mask: BoolArray) -> str:
    """``subject 'a' (right), subject 'b' (left), ... and N more`` for the rows in ``mask``."""
    idx = np.flatnonzero(mask)
    names = [f"subject {str(population.subject[i])!r} ({population.side[i]})"
             for i in idx[:NAMED_ROWS]]
    more = f" and {idx.size - NAMED_ROWS} more" if idx.size > NAMED_ROWS else ""
    return ", ".join(names) + more


def check_plausible(population: Population) -> list[str]:
    """Warnings about rows that look like metres; an error for shoulders on the wrong side.

    Raises:
        PopulationError: a shoulder more than :data:`WRONG_SIDE_MM` on the other side's half
            of the torso frame (names the rows).
    """
    where = f"{population.source}: " if population.source else ""
    mm = population.cor * 1e3
    z = mm[:, 2]
    sign = np.where(population.side == "right", 1.0, -1.0)
    wrong = sign * z < -WRONG_SIDE_MM
    if wrong.any():
        raise PopulationError(
            f"{where}{int(wrong.sum())} shoulder(s) on the other side of the torso midline "
            f"(torso Z points to the right; a right shoulder has z > 0): "
            f"{rows_named(population, wrong)}, e.g. z = {z[np.argmax(wrong)]:.1f} mm; right "
            f"and left swapped, or Z pointing left?")
    out = []
    near = np.linalg.norm(mm, axis=1) < NEAR_ORIGIN_MM
    if near.any():
        out.append(f"{int(near.sum())} of {population.n_shoulders} shoulder(s) lie within "
                   f"{NEAR_ORIGIN_MM:g} mm of the torso origin: coordinates in metres? "
                   f"(population files are in mm): {rows_named(population, near)}")
    return out
