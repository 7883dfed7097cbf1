"""Reading trial CSV and points CSV files (docs/formats.md), with validation.

A trial CSV has a header row with the columns ``time_s, phi_deg, theta_deg, dl_mm`` (any order,
extra columns ignored) and one row per sample; lines starting with ``#`` are comments. Comment
lines of the form ``# key: <JSON>`` before the header carry metadata as
:func:`~exodesign.trial.write.trial_csv_text` writes it (``side``, ``l_init_mm``, ``setting_si``,
``truth.<name>``). A points CSV has the columns ``x_mm, y_mm, z_mm``.

Everything that makes a file unusable raises :class:`~exodesign.exceptions.TrialError` with the
file, the 1-based line number and the column; what is merely suspicious (time gaps, readings
stuck at a value, readings at a joint limit) is reported as a :class:`TrialWarning` through
:mod:`warnings`, so callers decide whether to show it.
"""

from __future__ import annotations

import io
import json
import math
import warnings
from array import array
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from exodesign.device import SIDES, Side
from exodesign.exceptions import DeviceError, TrialError
from exodesign.limits import MAX_LENGTH_MM, check_trial_rows, check_trial_samples
from exodesign.reading import loads_json, read_input_bytes
from exodesign.trial.model import MAX_ZERO_SD, SHOULDERS, Trial
from exodesign.typing import FloatArray

if TYPE_CHECKING:
    from exodesign.device import Device


TRIAL_COLUMNS = ("time_s", "phi_deg", "theta_deg", "dl_mm")
POINT_COLUMNS = ("x_mm", "y_mm", "z_mm")
MIN_TRIAL_SAMPLES = 5
"""Fewest samples of a trial: a sphere has four parameters, one more gives a residual."""
MIN_POINTS = 4
"""Fewest points of a points file (a sphere through four points)."""
_LIMIT_TOL = 1e-9
_GAP_FACTOR = 10.0
_METRES_MM = 0.1   # a slide that moves but never beyond ±0.1 mm was likely logged in metres


class TrialWarning(UserWarning):
    """Something in a trial or points file looks suspicious but does not stop its use."""


class _Table:
    """The numeric columns of a CSV text, with the line number of every row."""

    def __init__(self, columns: dict[str, FloatArray], lines: Sequence[int],
                 meta: dict[str, Any]) -> None:
        self.columns = columns
        self.lines = lines
        self.meta = meta


def _read_text(path: str | Path) -> str:
    p = Path(path)
    try:
        raw = read_input_bytes(p)
    except OSError as exc:
        raise TrialError(f"cannot read the file ({exc.strerror or exc})", path=str(p)) from exc
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise TrialError(f"not UTF-8 text (byte {exc.start})", path=str(p)) from exc
    return text.replace("\r\n", "\n").replace("\r", "\n")   # Windows, classic-Mac lines


def _parse_meta(line: str, meta: dict[str, Any], source: str, row: int) -> None:
    body = line.lstrip("#").strip()
    key, sep, value = body.partition(":")
    key = key.strip()
    if not sep or not key or " " in key:
        return
    try:
        meta[key] = loads_json(value)
    except json.JSONDecodeError:
        warnings.warn(f"{source}, row {row}: comment {key!r} is not JSON; ignored",
                      TrialWarning, stacklevel=4)
    except ValueError as exc:        # nested too deeply, a number too long: not data
        raise TrialError(f"comment {key!r}: {exc}", path=source, row=row) from None


def _table(text: str, source: str, wanted: tuple[str, ...]) -> _Table:
    """Parse CSV text into the ``wanted`` numeric columns (strict, one error per problem)."""
    if "\x00" in text:
        raise TrialError("contains NUL bytes: not a CSV text file", path=source)
    fast = _table_fast(text, wanted)
    return fast if fast is not None else _table_strict(text, source, wanted)


def _table_fast(text: str, wanted: tuple[str, ...]) -> _Table | None:
    """The common case, a well-formed file, in linear time and 8 bytes per value.

    Returns ``None`` at the first thing out of the ordinary (a bad cell, a field count, a
    comment that is not JSON, a non-finite or huge value); :func:`_table_strict` then reads
    the file again and names the problem. Both accept exactly the same files.
    """
    stream = io.BytesIO(text.encode("utf-8"))     # bytes: 1 byte per character, not 4
    meta: dict[str, Any] = {}
    header: list[str] | None = None
    first = 0
    for number, raw_line in enumerate(stream, start=1):
        first = number
        line = raw_line.decode("utf-8").strip()
        if not line:
            continue
        if line.startswith("#"):
            body = line.lstrip("#").strip()
            key, sep, value = body.partition(":")
            key = key.strip()
            if sep and key and " " not in key:
                try:
                    meta[key] = loads_json(value)
                except ValueError:
                    return None
            continue
        header = [f.strip().strip('"').strip("'").strip().lower() for f in line.split(",")]
        break
    if header is None or len(set(header)) != len(header) or \
            any(c not in header for c in wanted):
        return None
    n_fields = len(header)
    cols = [header.index(c) for c in wanted]
    values = array("d")
    lines = array("q")
    for row, raw in enumerate(stream, start=first + 1):
        fields = raw.split(b",")
        if len(fields) != n_fields:
            stripped = raw.strip()
            if not stripped or stripped.startswith(b"#"):
                continue
            return None
        try:
            for c in cols:
                values.append(float(fields[c]))
        except ValueError:
            return None
        lines.append(row)
    data = np.frombuffer(values, dtype=float).reshape(-1, len(wanted)).copy()
    if not np.all(np.isfinite(data)):
        return None
    lengths = [k for k, n in enumerate(wanted) if not n.endswith("_s")]
    if np.any(np.abs(data[:, lengths]) > MAX_LENGTH_MM):
        return None
    return _Table({n: data[:, k].copy() for k, n in enumerate(wanted)}, lines, meta)


def _table_strict(text: str, source: str, wanted: tuple[str, ...]) -> _Table:
    """Parse CSV text line by line, raising at the first problem with its row and column."""
    header: list[str] | None = None
    index: dict[str, int] = {}
    values: list[list[float]] = []
    lines: list[int] = []
    meta: dict[str, Any] = {}
    for row, raw in enumerate(text.split("\n"), start=1):
        line = raw.rstrip("\r").strip()
        if not line:
            continue
        if line.startswith("#"):
            if header is None:
                _parse_meta(line, meta, source, row)
            continue
        fields = [f.strip() for f in line.split(",")]
        if header is None:
            header = [f.strip().strip('"').strip("'").strip().lower() for f in fields]
            for pos, name in enumerate(header):
                if name in index and name in wanted:
                    raise TrialError("column appears twice in the header", path=source,
                                     row=row, column=name)
                index.setdefault(name, pos)
            missing = [c for c in wanted if c not in index]
            if missing:
                raise TrialError(f"header lacks column(s) {', '.join(missing)}; expected "
                                 f"{', '.join(wanted)} (got {', '.join(header)})",
                                 path=source, row=row)
            continue
        if len(fields) != len(header):
            raise TrialError(f"has {len(fields)} fields, the header has {len(header)}",
                             path=source, row=row)
        parsed = []
        for name in wanted:
            cell = fields[index[name]]
            try:
                v = float(cell)
            except ValueError:
                raise TrialError(f"{cell[:40]!r} is not a number", path=source, row=row,
                                 column=name) from None
            if not math.isfinite(v):
                raise TrialError(f"{cell!r} is not a finite number", path=source, row=row,
                                 column=name)
            if abs(v) > MAX_LENGTH_MM and not name.endswith("_s"):
                raise TrialError(f"{cell[:40]!r} is beyond ±{MAX_LENGTH_MM:g} (mm or degrees); "
                                 f"a unit mistake?", path=source, row=row, column=name)
            parsed.append(v)
        values.append(parsed)
        lines.append(row)
    if header is None:
        raise TrialError(f"empty file: no header row (expected {', '.join(wanted)})",
                         path=source)
    data = np.array(values, dtype=float).reshape(-1, len(wanted))
    return _Table({n: data[:, k].copy() for k, n in enumerate(wanted)}, lines, meta)


def _side(side: str | None, meta: Mapping[str, Any], source: str) -> Side:
    from_file = meta.get("side")
    if side is None:
        if from_file is None:
            raise TrialError("the arm is not known: give the side (--side right|left)",
                             path=source)
        side = from_file
    elif from_file is not None and from_file != side:
        raise TrialError(f"the file is a trial of the {from_file} arm, not the {side} arm "
                         f"asked for", path=source)
    if side not in SIDES:
        raise TrialError(f"side must be 'right' or 'left', got {side!r}", path=source)
    return side


def _l_init(l_init: float | None, meta: Mapping[str, Any], source: str) -> float | None:
    if l_init is not None:
        if not (math.isfinite(l_init) and 0 < l_init <= MAX_LENGTH_MM * 1e-3):
            raise TrialError(f"l_init must be a positive length up to {MAX_LENGTH_MM:g} mm, "
                             f"got {l_init * 1e3:g} mm", path=source)
        return float(l_init)
    value = meta.get("l_init_mm")
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float) \
            or not math.isfinite(value) or not 0 < value <= MAX_LENGTH_MM:
        raise TrialError(f"comment l_init_mm must be a positive number up to "
                         f"{MAX_LENGTH_MM:g} mm, got {value!r}",
                         path=source)
    return float(value) * 1e-3


def _zero_sd(meta: Mapping[str, Any], source: str) -> float | None:
    value = meta.get("zero_sd_deg")
    if value is None:
        return None
    top = math.degrees(MAX_ZERO_SD)
    if isinstance(value, bool) or not isinstance(value, int | float) \
            or not 0 <= value <= top:
        raise TrialError(f"comment zero_sd_deg must be a number of degrees from 0 to {top:g} "
                         f"(the sensors' zero tolerance, an SD), got {value!r}"[:200], path=source)
    return math.radians(float(value))


def _shoulder(meta: Mapping[str, Any], source: str) -> str | None:
    value = meta.get("shoulder")
    if value is None:
        return None
    if value not in SHOULDERS:
        raise TrialError(f"comment shoulder must be one of {', '.join(SHOULDERS)} (what turned "
                         f"the interface), got {value!r}"[:200], path=source)
    return str(value)


def _setting(meta: Mapping[str, Any], device: Device, source: str) -> dict[str, float] | None:
    raw = meta.get("setting_si")
    if raw is None:
        return None
    if not isinstance(raw, dict) or not all(
            isinstance(v, int | float) and not isinstance(v, bool) for v in raw.values()):
        raise TrialError(f"comment setting_si must map axis names to numbers, got {raw!r}"[:200],
                         path=source)
    try:
        return device.check_setting({str(k): float(v) for k, v in raw.items()})
    except DeviceError as exc:
        raise TrialError(f"comment setting_si: {exc}", path=source) from exc


def _check_limits(table: _Table, device: Device, side: Side, source: str) -> None:
    limits = device.reading_limits(side)
    checks = (("phi_deg", "phi", math.pi / 180.0), ("theta_deg", "theta", math.pi / 180.0),
              ("dl_mm", "slide", 1e-3))
    for column, joint, scale in checks:
        lo, hi = limits[joint]
        v = table.columns[column] * scale
        bad = np.flatnonzero((v < lo - _LIMIT_TOL) | (v > hi + _LIMIT_TOL))
        if bad.size:
            i = int(bad[0])
            raise TrialError(f"{table.columns[column][i]:g} is outside the {side} {joint} joint "
                             f"range [{lo / scale:g}, {hi / scale:g}]", path=source,
                             row=table.lines[i], column=column)
        span = hi - lo
        at_limit = int(np.count_nonzero((v < lo + 1e-3 * span) | (v > hi - 1e-3 * span)))
        if at_limit:
            warnings.warn(f"{source}: column {column!r}: {at_limit} reading(s) at the joint "
                          f"limit (saturated sensor?)", TrialWarning, stacklevel=3)


def _suspicious(table: _Table, source: str) -> None:
    t = table.columns["time_s"]
    dt = np.diff(t)
    if dt.size >= 3:
        med = float(np.median(dt))
        gaps = np.flatnonzero(dt > _GAP_FACTOR * med)
        if gaps.size:
            warnings.warn(f"{source}, row {table.lines[int(gaps[0]) + 1]}: {gaps.size} time "
                          f"gap(s) longer than {_GAP_FACTOR:g}x the median sample interval",
                          TrialWarning, stacklevel=3)
    dl = table.columns["dl_mm"]
    if 0.0 < np.ptp(dl) and np.max(np.abs(dl)) < _METRES_MM:
        warnings.warn(f"{source}: column 'dl_mm' stays within ±{_METRES_MM:g} mm: slide "
                      f"readings in metres?", TrialWarning, stacklevel=3)
    angles = [table.columns[c] for c in ("phi_deg", "theta_deg")]
    if all(0.0 < np.ptp(a) and np.max(np.abs(a)) <= math.pi for a in angles):
        warnings.warn(f"{source}: columns 'phi_deg' and 'theta_deg' stay within ±π: angles "
                      f"in radians?", TrialWarning, stacklevel=3)
    for column in ("phi_deg", "theta_deg", "dl_mm"):
        if np.ptp(table.columns[column]) == 0.0:
            warnings.warn(f"{source}: column {column!r} never changes (sensor disconnected, "
                          f"or a planar trial)", TrialWarning, stacklevel=3)


def parse_trial_csv(text: str, *, source: str = "<trial>", side: str | None = None,
                    device: Device | None = None, l_init: float | None = None) -> Trial:
    """A :class:`Trial` from trial CSV text (see :func:`read_trial_csv`).

    Args:
        text: the file's text.
        source: the name used in messages (the file path).
        side: ``right`` or ``left``; ``None`` = the file's ``# side:`` comment.
        device: the device whose joint limits the readings must respect (default device).
        l_init: initial interface length, m; ``None`` = the file's ``# l_init_mm:`` comment,
            else the device's.

    Raises:
        TrialError: the text is not a valid trial (names the row and column).
    """
    if device is None:
        from exodesign.device import Device  # Pinocchio: loaded when a trial is read

        device = Device.default()
    dev = device
    check_trial_rows(text, source)
    table = _table(text, source, TRIAL_COLUMNS)
    n = len(table.lines)
    if n < MIN_TRIAL_SAMPLES:
        raise TrialError(f"too few samples: {n}, need at least {MIN_TRIAL_SAMPLES}", path=source)
    check_trial_samples(n, source)
    t = table.columns["time_s"]
    back = np.flatnonzero(np.diff(t) <= 0)
    if back.size:
        i = int(back[0]) + 1
        raise TrialError(f"time {t[i]:g} s does not increase (previous sample {t[i - 1]:g} s)",
                         path=source, row=table.lines[i], column="time_s")
    arm = _side(side, table.meta, source)
    _check_limits(table, dev, arm, source)
    _suspicious(table, source)
    truth = {k[len("truth."):]: v for k, v in table.meta.items() if k.startswith("truth.")}
    return Trial(side=arm, time=t, phi=np.radians(table.columns["phi_deg"]),
                 theta=np.radians(table.columns["theta_deg"]),
                 d_l=table.columns["dl_mm"] * 1e-3, l_init=_l_init(l_init, table.meta, source),
                 setting=_setting(table.meta, dev, source), truth=truth,
                 zero_sd=_zero_sd(table.meta, source), shoulder=_shoulder(table.meta, source))


def read_trial_csv(path: str | Path, *, side: str | None = None, device: Device | None = None,
                   l_init: float | None = None) -> Trial:
    """Read and validate a trial CSV file (docs/formats.md: ``time_s, phi_deg, theta_deg, dl_mm``).

    Args:
        path: the file.
        side: ``right`` or ``left``; ``None`` = the file's ``# side:`` comment.
        device: the device whose joint limits the readings must respect (default device).
        l_init: initial interface length, m; ``None`` = the file's comment, else the device's.

    Returns:
        The trial in SI (rad, m), with metadata and ground truth from the ``#`` comments.

    Raises:
        TrialError: unreadable file, missing or duplicate column, non-numeric or non-finite
            cell, too few samples, non-increasing time, a reading outside the joint limits.
    """
    return parse_trial_csv(_read_text(path), source=str(path), side=side, device=device,
                           l_init=l_init)


def parse_points_csv(text: str, *, source: str = "<points>") -> FloatArray:
    """Contact points (n, 3), m, from points CSV text (see :func:`read_points_csv`)."""
    table = _table(text, source, POINT_COLUMNS)
    n = len(table.lines)
    if n < MIN_POINTS:
        raise TrialError(f"too few points: {n}, need at least {MIN_POINTS}", path=source)
    pts = np.stack([table.columns[c] for c in POINT_COLUMNS], axis=1) * 1e-3
    unique = np.unique(pts, axis=0).shape[0]
    if unique < n:
        warnings.warn(f"{source}: {n - unique} duplicated point(s)", TrialWarning, stacklevel=3)
    return pts


def read_points_csv(path: str | Path) -> FloatArray:
    """Read and validate a points CSV file (``x_mm, y_mm, z_mm``) into an (n, 3) array in m.

    Raises:
        TrialError: unreadable file, missing or duplicate column, non-numeric or non-finite
            cell, fewer than four points.
    """
    return parse_points_csv(_read_text(path), source=str(path))


def sniff_csv_kind(path: str | Path) -> str:
    """``trial`` or ``points``: which kind of CSV a file is, from its header row.

    Raises:
        TrialError: unreadable file, or a header with neither set of columns.
    """
    text = _read_text(path)
    for row, raw in enumerate(text.split("\n"), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        names = {f.strip().strip('"').strip("'").strip().lower() for f in line.split(",")}
        if set(TRIAL_COLUMNS) <= names:
            return "trial"
        if set(POINT_COLUMNS) <= names:
            return "points"
        raise TrialError(f"header is neither a trial ({', '.join(TRIAL_COLUMNS)}) nor a points "
                         f"file ({', '.join(POINT_COLUMNS)})", path=str(path), row=row)
    raise TrialError("empty file: no header row", path=str(path))
