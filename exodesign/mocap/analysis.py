"""From a capture file to a functional joint centre in the proximal frame."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import numpy.typing as npt

from exodesign.exceptions import MocapError
from exodesign.mocap.frames import segment_frame
from exodesign.mocap.functional import JointCentre, joint_centre
from exodesign.mocap.markers import MarkerData
from exodesign.typing import FloatArray

MAX_MISSING_FRACTION = 0.5
"""Most frames that may lack a used marker (occlusions) before the capture is refused."""


def read_markers(path: str | Path) -> MarkerData:
    """A ``.trc`` or ``.c3d`` capture, by its suffix.

    Raises:
        MocapError: another suffix, or what the reader raises.
    """
    suffix = Path(path).suffix.lower()
    if suffix == ".trc":
        from exodesign.mocap.trc import read_trc

        return read_trc(path)
    if suffix == ".c3d":
        from exodesign.mocap.c3d import read_c3d

        return read_c3d(path)
    raise MocapError(f"{path}: expected a .trc or .c3d motion-capture file")


def to_proximal(points: FloatArray, frame: tuple[FloatArray, FloatArray]) -> FloatArray:
    """Trajectories (n, k, 3) in the capture → the proximal frame, per frame."""
    R, t = frame
    return np.einsum("nji,nkj->nki", R, points - t[:, None, :])


def complete_frames(data: MarkerData, names: Sequence[str]
                    ) -> tuple[npt.NDArray[np.intp], list[str]]:
    """Indices of the frames in which every named marker was seen, and a note on the others.

    Raises:
        MocapError: more than :data:`MAX_MISSING_FRACTION` of the frames lack a marker.
    """
    pts = data.select(names)
    ok = np.all(np.isfinite(pts), axis=(1, 2))
    notes = []
    missing = int(np.count_nonzero(~ok))
    if missing:
        per = {n: int(np.count_nonzero(~np.all(np.isfinite(pts[:, j]), axis=1)))
               for j, n in enumerate(names)}
        worst = ", ".join(f"{n} {c}" for n, c in per.items() if c)
        if missing > MAX_MISSING_FRACTION * data.n_frames:
            raise MocapError(f"{data.source}: {missing} of {data.n_frames} frames lack a used "
                             f"marker ({worst}); more than {MAX_MISSING_FRACTION:.0%}")
        notes.append(f"{data.source}: {missing} of {data.n_frames} frames lack a used marker "
                     f"({worst}) and were left out")
    return np.flatnonzero(ok), notes


def functional_centre(data: MarkerData, frame_markers: Sequence[str],
                      distal_markers: Sequence[str], method: str = "score") -> JointCentre:
    """The distal markers' functional joint centre in the proximal frame O, X, Y.

    Args:
        data: the capture.
        frame_markers: ``(O, X, Y)``: origin, x-axis target, a point on the xy-plane (+y side).
        distal_markers: markers on the distal segment (>= 3 for SCoRE/SARA, >= 1 for sphere).
        method: ``score`` (default), ``sara`` or ``sphere``.

    Raises:
        MocapError: unknown markers (listed), a marker used twice, too few markers or frames.
    """
    if len(frame_markers) != 3:
        raise MocapError(f"the frame needs three markers O,X,Y, got {len(frame_markers)}")
    both = [m for m in distal_markers if m in frame_markers]
    if both:
        raise MocapError(f"marker(s) {', '.join(both)} are in both the frame and the distal "
                         f"set")
    if len(set(distal_markers)) != len(distal_markers):
        raise MocapError("a distal marker is listed twice")
    need = 1 if method == "sphere" else 3
    if len(distal_markers) < need:
        raise MocapError(f"--method {method} needs at least {need} distal markers, got "
                         f"{len(distal_markers)}")
    names = list(frame_markers) + list(distal_markers)
    data.select(names)  # unknown names, all listed
    keep, notes = complete_frames(data, names)
    pts = data.points[keep]
    f = [pts[:, data.labels.index(m)] for m in frame_markers]
    frame = segment_frame(*f)
    distal = to_proximal(pts[:, [data.labels.index(m) for m in distal_markers]], frame)
    result = joint_centre(distal, tuple(distal_markers), method)
    if notes:
        from dataclasses import replace

        result = replace(result, warnings=tuple(notes) + result.warnings)
    return result
