"""Marker trajectories from optical motion capture: labels, sample times and positions (SI)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from exodesign.exceptions import MocapError
from exodesign.limits import MAX_LENGTH_MM
from exodesign.typing import FloatArray

MAX_COORDINATE_M = MAX_LENGTH_MM * 1e-3
"""Largest marker coordinate accepted, m (1 km from the lab or torso origin): more is a unit
mistake or garbage, refused before any arithmetic (which would overflow)."""

LENGTH_UNITS = {"mm": 1e-3, "cm": 1e-2, "m": 1.0}
"""Length units a TRC header or a C3D ``POINT:UNITS`` may name, to metres."""


def length_scale(unit: str, source: str, field: str) -> float:
    """Metres per ``unit`` (``mm``, ``cm``, ``m``; case and spaces ignored).

    Raises:
        MocapError: an unknown unit (names the file and the field).
    """
    key = unit.strip().lower()
    if key not in LENGTH_UNITS:
        raise MocapError(f"{source}: {field} {unit!r} is not a length unit; expected "
                         f"{', '.join(LENGTH_UNITS)}")
    return LENGTH_UNITS[key]


@dataclass(frozen=True)
class MarkerData:
    """Marker trajectories of one capture.

    Attributes:
        labels: marker names, in file order.
        time: sample times, s, shape (n,).
        points: positions, m, shape (n, m, 3), in the capture's (lab) frame; NaN where a
            marker was not seen.
        source: the file (for messages).
    """

    labels: tuple[str, ...]
    time: FloatArray
    points: FloatArray
    source: str = "<markers>"

    def __post_init__(self) -> None:
        p = np.asarray(self.points, dtype=float)
        if p.ndim != 3 or p.shape[2] != 3 or p.shape[1] != len(self.labels):
            raise MocapError(f"{self.source}: points must be (frames, {len(self.labels)}, 3), "
                             f"got {p.shape}")
        t = np.asarray(self.time, dtype=float).reshape(-1)
        if t.size != p.shape[0]:
            raise MocapError(f"{self.source}: {t.size} times for {p.shape[0]} frames")
        dup = sorted({x for x in self.labels if self.labels.count(x) > 1})
        if dup:
            raise MocapError(f"{self.source}: marker label(s) {', '.join(dup)} appear twice")
        object.__setattr__(self, "points", p)
        object.__setattr__(self, "time", t)
        object.__setattr__(self, "labels", tuple(self.labels))

    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return int(self.time.size)

    def select(self, names: Sequence[str], what: str = "marker") -> FloatArray:
        """Trajectories (n, k, 3), m, of the named markers, in the order asked.

        Raises:
            MocapError: a name the capture does not have (all such names are listed).
        """
        missing = [n for n in names if n not in self.labels]
        if missing:
            raise MocapError(f"{self.source}: no {what}(s) {', '.join(repr(m) for m in missing)}"
                             f" in the capture (it has {', '.join(self.labels)})"[:400])
        idx = [self.labels.index(n) for n in names]
        return self.points[:, idx, :]
