"""C3D marker files through ezc3d: reading (units from ``POINT:UNITS``) and writing."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from exodesign.exceptions import MocapError
from exodesign.mocap.markers import MarkerData, length_scale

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


def read_c3d(path: str | Path) -> MarkerData:
    """Read the 3D points of a C3D file (metres, from ``POINT:UNITS``; missing points NaN).

    Raises:
        MocapError: ezc3d missing (with the install hint), an unreadable file, a missing
            ``POINT:LABELS``/``POINT:RATE``/``POINT:UNITS`` parameter or an unknown unit.
    """
    ez = _ezc3d()
    p = Path(path)
    src = str(p)
    if not p.is_file():
        raise MocapError(f"{src}: no such file")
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
