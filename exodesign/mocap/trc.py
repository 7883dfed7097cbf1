"""TRC marker files (the tab-separated layout OpenSim documents): reading and writing.

Layout::

    PathFileType  4  (X/Y/Z)  name.trc
    DataRate  CameraRate  NumFrames  NumMarkers  Units  OrigDataRate  OrigDataStartFrame  ...
    100  100  500  6  mm  100  1  ...
    Frame#  Time  M1  <tab>  <tab>  M2 ...
    <tab>  <tab>  X1  Y1  Z1  X2  Y2  Z2 ...
    (a blank line)
    1  0.000  x  y  z  x  y  z ...

Positions are in the header's ``Units`` (``mm``, ``cm`` or ``m``); an empty cell is a marker
not seen in that frame (kept as NaN).
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np

from exodesign.exceptions import MocapError
from exodesign.mocap.markers import MAX_COORDINATE_M, MarkerData, length_scale
from exodesign.reading import check_line_lengths, read_input_text

_HEADER_KEYS = ("DataRate", "CameraRate", "NumFrames", "NumMarkers", "Units", "OrigDataRate",
                "OrigDataStartFrame", "OrigNumFrames")


class MocapWarning(UserWarning):
    """Something in a capture looks suspicious but does not stop its use."""


def read_trc(path: str | Path) -> MarkerData:
    """Read a TRC file into :class:`MarkerData` (metres, from the header's ``Units``).

    Raises:
        MocapError: unreadable file, a header without ``Units``/``NumMarkers``, a row with a
            wrong number of fields or a non-numeric cell (names the line).
    """
    p = Path(path)
    src = str(p)
    try:
        lines = read_input_text(p).split("\n")
        check_line_lengths(lines)
    except (OSError, ValueError) as exc:     # not a regular file, not UTF-8, a huge line
        raise MocapError(f"{src}: cannot read the TRC file ({exc})") from None
    if len(lines) < 5 or not lines[0].startswith("PathFileType"):
        raise MocapError(f"{src}: line 1: not a TRC file (expected 'PathFileType' first)")
    keys = [k.strip() for k in lines[1].split("\t")]
    vals = [v.strip() for v in lines[2].split("\t")]
    head = dict(zip(keys, vals, strict=False))
    for key in ("Units", "NumMarkers", "DataRate"):
        if key not in head:
            raise MocapError(f"{src}: line 2: the header lacks {key!r}")
    scale = length_scale(head["Units"], src, "line 3: Units")
    try:
        n_markers = int(head["NumMarkers"])
        rate = float(head["DataRate"])
    except ValueError:
        raise MocapError(f"{src}: line 3: NumMarkers {head['NumMarkers']!r} / DataRate "
                         f"{head['DataRate']!r} are not numbers") from None
    if not (math.isfinite(rate) and 0 < rate <= 1e6):
        raise MocapError(f"{src}: line 3: DataRate {head['DataRate']!r} must be a rate in "
                         f"(0, 1e6] Hz")
    names = lines[3].split("\t")
    labels = [n.strip() for n in names[2::3]][:n_markers]
    labels = [n for n in labels if n]
    if len(labels) != n_markers:
        raise MocapError(f"{src}: line 4: {len(labels)} marker names, the header says "
                         f"NumMarkers {n_markers}")
    times: list[float] = []
    rows: list[list[float]] = []
    for row_no, line in enumerate(lines[5:], start=6):
        if not line.strip():
            continue
        fields = line.split("\t")
        if len(fields) < 2 + 3 * n_markers:
            fields += [""] * (2 + 3 * n_markers - len(fields))
        try:
            t = float(fields[1])
        except ValueError:
            raise MocapError(f"{src}: line {row_no}: time {fields[1]!r} is not a number"
                             ) from None
        vals_row: list[float] = []
        for k, cell in enumerate(fields[2:2 + 3 * n_markers]):
            cell = cell.strip()
            if not cell:
                vals_row.append(math.nan)
                continue
            try:
                v = float(cell)
            except ValueError:
                raise MocapError(f"{src}: line {row_no}: marker {labels[k // 3]!r} "
                                 f"{'XYZ'[k % 3]} {cell[:30]!r} is not a number") from None
            if math.isfinite(v) and abs(v * scale) > MAX_COORDINATE_M:
                raise MocapError(f"{src}: line {row_no}: marker {labels[k // 3]!r} "
                                 f"{'XYZ'[k % 3]} {cell[:30]} {head['Units']} is beyond "
                                 f"±{MAX_COORDINATE_M:g} m of the lab origin; a unit mistake?")
            vals_row.append(v if math.isfinite(v) else math.nan)
        times.append(t)
        rows.append(vals_row)
    if not rows:
        raise MocapError(f"{src}: no data rows")
    if "NumFrames" in head and head["NumFrames"].isdigit() and int(head["NumFrames"]) != len(rows):
        warnings.warn(f"{src}: the header says NumFrames {head['NumFrames']}, the file has "
                      f"{len(rows)} rows", MocapWarning, stacklevel=2)
    pts = np.array(rows, dtype=float).reshape(len(rows), n_markers, 3) * scale
    time = np.array(times)
    if not np.all(np.isfinite(time)) or np.any(np.diff(time) <= 0):
        time = np.arange(len(rows)) / rate
        warnings.warn(f"{src}: the Time column does not increase; using DataRate {rate:g} Hz",
                      MocapWarning, stacklevel=2)
    return MarkerData(tuple(labels), time, pts, src)


def write_trc(path: str | Path, data: MarkerData, *, units: str = "mm") -> Path:
    """Write :class:`MarkerData` as a TRC file in ``units`` (NaN → empty cell).

    Returns:
        The path written.
    """
    p = Path(path)
    scale = length_scale(units, str(p), "units")
    n, m = data.n_frames, len(data.labels)
    rate = 1.0 / float(np.median(np.diff(data.time))) if n > 1 else 1.0
    out = [f"PathFileType\t4\t(X/Y/Z)\t{p.name}",
           "\t".join(_HEADER_KEYS),
           "\t".join([f"{rate:g}", f"{rate:g}", str(n), str(m), units, f"{rate:g}", "1", str(n)]),
           "\t".join(["Frame#", "Time"] + [f"{name}\t\t" for name in data.labels]).rstrip("\t"),
           "\t".join(["", ""] + [f"X{k + 1}\tY{k + 1}\tZ{k + 1}" for k in range(m)]),
           ""]
    for i in range(n):
        cells = [str(i + 1), f"{data.time[i]:.6f}"]
        for v in (data.points[i] / scale).reshape(-1):
            cells.append("" if not math.isfinite(v) else f"{v:.10g}")
        out.append("\t".join(cells))
    p.write_text("\n".join(out) + "\n", encoding="utf-8")
    return p
