"""C3D marker files through ezc3d: reading (units from ``POINT:UNITS``) and writing."""

from __future__ import annotations

import struct
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from exodesign.exceptions import MocapError
from exodesign.limits import BYTES_PER_INPUT_BYTE, check_memory, human_bytes
from exodesign.mocap.markers import MAX_COORDINATE_M, MarkerData, length_scale
from exodesign.mocap.trc import MocapWarning
from exodesign.reading import check_regular_file

INSTALL_HINT = "reading C3D files needs ezc3d: pip install ezc3d (or exodesign[mocap])"


def _ezc3d() -> Any:
    try:
        import ezc3d
    except ImportError:
        raise MocapError(INSTALL_HINT) from None
    return ezc3d


def _param(c3d: Any, group: str, name: str, src: str) -> Any:
    try:
        return c3d["parameters"][group][name]["value"]
    except (KeyError, TypeError):
        raise MocapError(f"{src}: the C3D file has no {group}:{name} parameter") from None


def header_frames(path: Path) -> int | None:
    """The number of 3D frames a C3D file's header announces (``None``: unknown or capped).

    Words 4 and 5 of the 512-byte header are the first and last frame (1-based); their byte
    order is the processor's (byte 4 of the parameter section: 84 Intel, 85 DEC, 86 MIPS).
    """
    with open(path, "rb") as f:
        head = f.read(512)
        if len(head) < 10:
            return None
        f.seek(512 * max(head[0] - 1, 0) + 3)
        proc = f.read(1)
    order = ">" if proc == b"\x56" else "<"
    first, last = struct.unpack(f"{order}HH", head[6:10])
    if last == 0xFFFF or last < first:
        return None                 # more than 65535 frames: the header cannot say
    return last - first + 1


def read_c3d(path: str | Path) -> MarkerData:
    """Read the 3D points of a C3D file (metres, from ``POINT:UNITS``; missing points NaN).

    Raises:
        MocapError: ezc3d missing (with the install hint), an unreadable file, a missing
            ``POINT:LABELS``/``POINT:RATE``/``POINT:UNITS`` parameter or an unknown unit.
    """
    ez = _ezc3d()
    p = Path(path)
    src = str(p)
    try:
        size = check_regular_file(p).st_size
        check_memory(float(size) * BYTES_PER_INPUT_BYTE, f"{src}: reading {human_bytes(size)}")
        announced = header_frames(p)
    except OSError as exc:
        raise MocapError(f"{src}: cannot read the C3D file ({exc.strerror or exc})") from None
    try:
        c3d = ez.c3d(src)
    except Exception as exc:  # ezc3d raises RuntimeError/IOError with its own text
        raise MocapError(f"{src}: cannot read the C3D file ({exc})"[:300]) from None
    labels = [str(x).strip() for x in _param(c3d, "POINT", "LABELS", src)]
    units = _param(c3d, "POINT", "UNITS", src)
    unit = units[0] if isinstance(units, list | tuple) and units else str(units)
    scale = length_scale(str(unit), src, "POINT:UNITS")
    rate = float(np.asarray(_param(c3d, "POINT", "RATE", src)).reshape(-1)[0])
    if not rate > 0:
        raise MocapError(f"{src}: POINT:RATE {rate!r} must be > 0")
    pts = np.asarray(c3d["data"]["points"], dtype=float)  # (4, markers, frames)
    if pts.ndim != 3 or pts.shape[0] < 3 or pts.shape[1] != len(labels):
        raise MocapError(f"{src}: {pts.shape[1] if pts.ndim == 3 else '?'} points for "
                         f"{len(labels)} labels")
    xyz = np.transpose(pts[:3], (2, 1, 0)) * scale
    if xyz.shape[0] == 0:
        raise MocapError(f"{src}: no frames of 3D points")
    if announced is not None and xyz.shape[0] < announced:
        warnings.warn(f"{src}: the header says {announced} frames, the file holds "
                      f"{xyz.shape[0]} (cut short?); reading those", MocapWarning, stacklevel=2)
    with np.errstate(invalid="ignore"):
        far = np.isfinite(xyz) & (np.abs(xyz) > MAX_COORDINATE_M)
    if np.any(far):
        n, k, _ = np.argwhere(far)[0]
        raise MocapError(f"{src}: frame {n + 1}: point {labels[k]!r} is beyond "
                         f"±{MAX_COORDINATE_M:g} m of the lab origin; a unit mistake?")
    resid = c3d["data"]["meta_points"]["residuals"] if "meta_points" in c3d["data"] else None
    if resid is not None:
        r = np.asarray(resid, dtype=float).reshape(-1, *xyz.shape[1::-1])[0].T
        xyz[r < 0] = np.nan  # C3D: a negative residual marks an invalid point
    first = int(np.asarray(c3d["header"]["points"]["first_frame"]).reshape(-1)[0])
    time = (first + np.arange(xyz.shape[0])) / rate
    return MarkerData(tuple(labels), time - time[0], xyz, src)


def write_c3d(path: str | Path, data: MarkerData, *, units: str = "mm") -> Path:
    """Write :class:`MarkerData` as a C3D file with ezc3d (``POINT:UNITS`` = ``units``).

    Returns:
        The path written.
    """
    ez = _ezc3d()
    p = Path(path)
    scale = length_scale(units, str(p), "units")
    rate = 1.0 / float(np.median(np.diff(data.time))) if data.n_frames > 1 else 1.0
    c3d = ez.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [rate]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = list(data.labels)
    c3d["parameters"]["POINT"]["UNITS"]["value"] = [units]
    pts = np.ones((4, len(data.labels), data.n_frames))
    pts[:3] = np.transpose(data.points / scale, (2, 1, 0))
    c3d["data"]["points"] = pts
    c3d.write(str(p))
    return p
