"""The paper's mock-up preset grids (Ott et al. 2025, Sect. 4.2), as COR misalignments.

A preset is the human COR in the KCF, i.e. the misalignment, in metres.

2D mock-up: X ∈ {0, ±2, ±4, ±8, ±15, ±25} mm × Y ∈ {0, ±2, ±4, ±7} mm, 77 presets, each
measured three times (n = 231). The paper's 2D plane has X along the link at zero angle and Y
up; here it is the KCF's X-Y plane, the plane of motion of the
:class:`~exodesign.simulate.protocols.Planar` protocol at its default start (arm pointing
forward, ``theta = 90°``), and Z = 0.

3D mock-up: X, Z ∈ {0, ±7, ±16, ±24} mm × Y ∈ {0, 5} mm, 98 presets (the text says Y = 0 and
5 mm; the caption of the paper's Fig. 6 says [0, −5]: pass ``y_mm=(0, -5)`` for that reading).
The paper reports n = 159 measurements for them, not a fixed number of repetitions.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator, Sequence
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from exodesign.exceptions import SimulationError
from exodesign.typing import FloatArray

PAPER_2D_X_MM = (0.0, 2.0, 4.0, 8.0, 15.0, 25.0)
PAPER_2D_Y_MM = (0.0, 2.0, 4.0, 7.0)
PAPER_3D_XZ_MM = (0.0, 7.0, 16.0, 24.0)
PAPER_3D_Y_MM = (0.0, 5.0)
PAPER_2D_REPETITIONS = 3


def _symmetric(values: Sequence[float]) -> list[float]:
    """``0, ±v...`` in increasing order, without a duplicated zero."""
    return sorted({float(s * v) for v in values for s in (-1, 1)})


def paper_grid_2d() -> FloatArray:
    """The 77 presets of the 2D mock-up, (77, 3) in metres: (x, y, 0), x outer, y inner."""
    xs, ys = _symmetric(PAPER_2D_X_MM), _symmetric(PAPER_2D_Y_MM)
    return np.array([[x, y, 0.0] for x, y in itertools.product(xs, ys)]) * 1e-3


def paper_grid_3d(y_mm: Sequence[float] = PAPER_3D_Y_MM) -> FloatArray:
    """The 98 presets of the 3D mock-up, (98, 3) in metres: y outer, then x, then z."""
    xz = _symmetric(PAPER_3D_XZ_MM)
    return np.array([[x, float(y), z] for y, x, z in itertools.product(y_mm, xz, xz)]) * 1e-3


class GridRun(NamedTuple):
    """One run over a grid: which preset, which repetition, the COR (m) and the seed."""

    preset: int
    repetition: int
    cor_kcf: FloatArray
    seed: int


def grid_runs(grid: npt.ArrayLike, repetitions: int = PAPER_2D_REPETITIONS, *,
              base_seed: int = 0) -> Iterator[GridRun]:
    """Every preset of ``grid`` repeated, each run with its own seed ``base_seed + index``.

    ``grid_runs(paper_grid_2d())`` gives the paper's 231 runs of the 2D mock-up.
    """
    g = np.asarray(grid, dtype=float).reshape(-1, 3)
    if not isinstance(repetitions, int) or repetitions < 1:
        raise SimulationError(f"repetitions must be an integer >= 1, got {repetitions!r}")
    k = 0
    for i, cor in enumerate(g):
        for rep in range(repetitions):
            yield GridRun(i, rep, cor.copy(), int(base_seed) + k)
            k += 1
