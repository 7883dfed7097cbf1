"""Device logs with their own layout, read through a log map (a small TOML file).

A lab's DAQ log has its own column names, delimiter, decimal mark, time unit and raw sensor
units (encoder counts, potentiometer volts), often both arms in one file. A *log map* says how
to turn it into a :class:`~exodesign.trial.Trial` (schema in ``docs/formats.md``)::

    [log]
    delimiter = ";"                                  # optional: sniffed from the header
    decimal = ","                                    # optional: "." by default
    time = { column = "t [ms]", unit = "ms" }        # s, ms, us
    [log.right]
    phi   = { column = "enc_r1", unit = "deg", scale = 0.087890625, offset = -10.5 }
    theta = { column = "enc_r2", unit = "deg", scale = 0.087890625, offset = 3.25 }
    dl    = { column = "pot_r",  unit = "mm",  scale = 2.0, offset = -1600.0 }
    [log.left]
    # the same keys

Each reading is ``raw * scale + offset`` in ``unit`` (``deg``/``rad`` for ``phi`` and ``theta``,
``mm``/``m`` for ``dl``); ``scale`` defaults to 1 and ``offset`` to 0.

The same format maps a ROS 2 bag (:func:`parse_log_map` with ``for_bag=True``): ``column`` then
names a ``sensor_msgs/msg/JointState`` joint, ``unit`` may be left out (the reading is then SI,
rad or m, as ROS sends it), and ``[log]`` needs no ``time`` (a bag's time is its message stamps),
nor ``delimiter`` or ``decimal`` (which a bag's map refuses, as it refuses ``time``).

Dropouts: a row with an empty or non-numeric cell in a column the chosen arm uses (or in the
time column) is an error naming its line; with ``drop_invalid=True`` such rows are dropped and a
:class:`~exodesign.trial.TrialWarning` gives their count, unless more than
:data:`MAX_DROPPED_FRACTION` of the rows would go (then it is an error). Nothing is interpolated.
"""

from __future__ import annotations

import csv
import math
import re
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from exodesign.device import SIDES, Device, Side
from exodesign.exceptions import TrialError
from exodesign.limits import check_trial_rows
from exodesign.reading import MAX_DOCUMENT_BYTES, MAX_LINE_CHARS, loads_toml, read_input_text
from exodesign.trial.model import Trial
from exodesign.trial.read import (
    MIN_TRIAL_SAMPLES,
    TrialWarning,
    _check_limits,
    _read_text,
    _suspicious,
    _Table,
)

MAX_DROPPED_FRACTION = 0.10
"""Most rows ``drop_invalid`` may drop (fraction of the data rows); more is an error: a log
with that many dropouts is a sensor or cable fault, not the odd glitch."""

TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6}
"""Time units of a log map, to seconds."""
CHANNEL_UNITS = {"phi": {"deg": math.pi / 180.0, "rad": 1.0},
                 "theta": {"deg": math.pi / 180.0, "rad": 1.0},
                 "dl": {"mm": 1e-3, "m": 1.0}}
"""Units each reading may be given in, to SI (rad, m)."""
SI_UNITS = {"phi": "rad", "theta": "rad", "dl": "m"}
"""The unit of a bag's reading whose map gives none (REP 103: ROS sends SI)."""
DELIMITERS = (";", ",", "\t", "|")
"""Delimiters the sniffer chooses from."""

_LOG_KEYS = {"delimiter", "decimal", "time", "right", "left", "shoulder"}
_CHANNEL_KEYS = {"column", "unit", "scale", "offset"}
_TIME_KEYS = {"column", "unit"}


@dataclass(frozen=True)
class Channel:
    """One reading's source: ``value = raw * scale + offset`` in ``unit``.

    Attributes:
        column: the log's column name.
        unit: ``deg``/``rad`` (angles), ``mm``/``m`` (slide), or ``s``/``ms``/``us`` (time).
        scale: gain applied to the raw value (unit per count).
        offset: added after the gain, in ``unit``.
    """

    column: str
    unit: str
    scale: float = 1.0
    offset: float = 0.0

    def to_si(self, raw: np.ndarray, factor: float) -> np.ndarray:
        """Raw values → SI, with ``factor`` the unit's size in SI."""
        return (raw * self.scale + self.offset) * factor


@dataclass(frozen=True)
class LogMap:
    """A validated log map (see the module docstring).

    Attributes:
        path: the map file (for messages).
        delimiter: the field delimiter, or ``None`` to sniff it from the header line.
        decimal: the decimal mark, ``.`` or ``,``.
        time: the time column (``None`` in a bag's map: time from the message stamps).
        arms: side → {``phi``, ``theta``, ``dl``} → :class:`Channel`, for the sides the map has.
        for_bag: whether it maps a ROS 2 bag (no text columns, no time).
        shoulder: what turned the interface in the recordings it maps (``human``, ``rigid``
            for a mock-up; :attr:`~exodesign.trial.Trial.shoulder`), or ``None`` (unstated).
    """

    path: str
    delimiter: str | None
    decimal: str
    time: Channel | None
    arms: dict[Side, dict[str, Channel]]
    for_bag: bool = False
    shoulder: str | None = None

    def columns(self, side: Side) -> dict[str, Channel]:
        """``time``, ``phi``, ``theta``, ``dl`` channels of one arm.

        Raises:
            TrialError: the map has no table for that arm.
        """
        if side not in self.arms:
            have = ", ".join(f"[log.{s}]" for s in self.arms) or "no arm"
            raise TrialError(f"no [log.{side}] table for the {side} arm (the map has {have})",
                             path=self.path)
        if self.time is None:
            raise TrialError("this map (for a ROS 2 bag) has no time = {column = ..., unit = "
                             "...} in [log]; a device log needs one", path=self.path)
        return {"time": self.time, **self.arms[side]}


def _line_of(text: str, field: str) -> str:
    """``line N`` where the TOML text sets ``field`` (``log.right.phi.unit``), else ``''``."""
    parts = field.split(".")[1:]
    lines = text.splitlines()
    table = "log"
    if parts and parts[0] in SIDES:
        table, parts = f"log.{parts[0]}", parts[1:]
    start = 0
    for n, line in enumerate(lines):
        if line.split("#", 1)[0].strip().replace(" ", "") == f"[{table}]":
            start = n + 1
            break
    if not parts:
        return f"line {start}" if start else ""
    for n, line in enumerate(lines[start:], start=start + 1):
        body = line.split("#", 1)[0].strip()
        if body.startswith("["):
            break
        if re.match(rf"{re.escape(parts[0])}\s*=", body):
            return f"line {n}"
    return ""


def _fail(path: str, text: str, field: str, message: str) -> TrialError:
    where = _line_of(text, field)
    return TrialError(f"{where + ', ' if where else ''}field {field}: {message}", path=path)


def _number(value: Any, path: str, text: str, field: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise _fail(path, text, field, f"expected a finite number, got {value!r}")
    return float(value)


def _channel(raw: Any, path: str, text: str, field: str, units: dict[str, float] | set[str],
             keys: set[str], si_unit: str | None = None) -> Channel:
    if not isinstance(raw, dict):
        raise _fail(path, text, field, "expected an inline table {column = \"...\", unit = "
                    "\"...\"}")
    unknown = sorted(set(raw) - keys)
    if unknown:
        raise _fail(path, text, field, f"unknown key(s) {', '.join(unknown)}; expected "
                    f"{', '.join(sorted(keys))}")
    for key in ("column", "unit"):
        if key not in raw and not (key == "unit" and si_unit is not None):
            raise _fail(path, text, field, f"missing key {key!r}")
    column = raw["column"]
    if not isinstance(column, str) or not column.strip():
        raise _fail(path, text, f"{field}.column", f"expected a column name, got {column!r}")
    unit = raw.get("unit", si_unit)
    if not isinstance(unit, str) or unit not in units:
        raise _fail(path, text, f"{field}.unit", f"expected one of {', '.join(units)}, got "
                    f"{unit!r}")
    scale = _number(raw.get("scale", 1.0), path, text, f"{field}.scale")
    if scale == 0.0:
        raise _fail(path, text, f"{field}.scale", "must not be 0")
    offset = _number(raw.get("offset", 0.0), path, text, f"{field}.offset")
    return Channel(column.strip(), unit, scale, offset)


def parse_log_map(text: str, *, source: str = "<map>", for_bag: bool = False) -> LogMap:
    """A :class:`LogMap` from TOML text (see :func:`load_log_map`).

    ``for_bag``: the map of a ROS 2 bag (``column`` names a JointState joint, no ``time``,
    ``unit`` optional and then SI; see the module docstring).
    """
    try:
        doc = loads_toml(text)
    except ValueError as exc:      # bad TOML, too deep a nesting, too long a number
        raise TrialError(f"not valid TOML ({exc})", path=source) from None
    unknown_top = sorted(set(doc) - {"log"})
    if unknown_top:
        raise TrialError(f"unknown table(s) {', '.join(unknown_top)}; a log map has one [log] "
                         f"table", path=source)
    log = doc.get("log")
    if not isinstance(log, dict):
        raise TrialError("no [log] table", path=source)
    unknown = sorted(set(log) - _LOG_KEYS)
    if unknown:
        raise _fail(source, text, f"log.{unknown[0]}", f"unknown key(s) {', '.join(unknown)}; "
                    f"[log] takes {', '.join(sorted(_LOG_KEYS))}")
    delimiter = log.get("delimiter")
    if delimiter is not None and (not isinstance(delimiter, str) or len(delimiter) != 1
                                  or delimiter in ".\"'#\n\r"):
        raise _fail(source, text, "log.delimiter", f"expected one character such as \";\", "
                    f"\",\" or \"\\t\", got {delimiter!r}")
    decimal = log.get("decimal", ".")
    if decimal not in (".", ","):
        raise _fail(source, text, "log.decimal", f"expected \".\" or \",\", got {decimal!r}")
    if delimiter is not None and delimiter == decimal:
        raise _fail(source, text, "log.decimal", "the decimal mark cannot be the delimiter")
    if for_bag:
        csv_only = [k for k in ("time", "delimiter", "decimal") if k in log]
        if csv_only:
            raise _fail(source, text, f"log.{csv_only[0]}", "a ROS 2 bag's map takes no "
                        f"{', '.join(csv_only)}: its time is the message stamps and it has no "
                        f"text columns")
    elif "time" not in log:
        raise TrialError("[log] lacks time = {column = \"...\", unit = \"s|ms|us\"}",
                         path=source)
    time = None if for_bag else _channel(log["time"], source, text, "log.time", TIME_UNITS,
                                         _TIME_KEYS)
    arms: dict[Side, dict[str, Channel]] = {}
    for side in SIDES:
        if side not in log:
            continue
        table = log[side]
        if not isinstance(table, dict):
            raise _fail(source, text, f"log.{side}", "expected a table [log." + side + "]")
        extra = sorted(set(table) - set(CHANNEL_UNITS))
        if extra:
            raise _fail(source, text, f"log.{side}.{extra[0]}", f"unknown key(s) "
                        f"{', '.join(extra)}; [log.{side}] takes phi, theta, dl")
        missing = [k for k in CHANNEL_UNITS if k not in table]
        if missing:
            raise TrialError(f"[log.{side}] lacks {', '.join(missing)}", path=source)
        arms[side] = {k: _channel(table[k], source, text, f"log.{side}.{k}", CHANNEL_UNITS[k],
                                  _CHANNEL_KEYS, SI_UNITS[k] if for_bag else None)
                      for k in CHANNEL_UNITS}
        used = ([] if time is None else [time.column]) + [c.column for c in arms[side].values()]
        twice = sorted({c for c in used if used.count(c) > 1})
        if twice:
            raise TrialError(f"[log.{side}]: column(s) {', '.join(repr(c) for c in twice)} "
                             f"used for two readings (time, phi, theta, dl need their own)",
                             path=source)
    if not arms:
        raise TrialError("no [log.right] or [log.left] table: the map names no arm", path=source)
    shoulder = log.get("shoulder")
    if shoulder is not None and shoulder not in ("human", "rigid"):
        raise _fail(source, text, "log.shoulder", f"expected \"human\" or \"rigid\" (a "
                    f"mock-up), got {shoulder!r}"[:200])
    return LogMap(source, delimiter, decimal, time, arms, for_bag, shoulder)


def load_log_map(path: str | Path, *, for_bag: bool = False) -> LogMap:
    """Read and validate a log map file (``for_bag``: the map of a ROS 2 bag).

    Raises:
        TrialError: unreadable file, bad TOML, unknown or missing key, bad unit or number
            (names the file, the field and, where it can, the line).
    """
    p = Path(path)
    try:
        text = read_input_text(p, max_bytes=MAX_DOCUMENT_BYTES)
    except (OSError, UnicodeDecodeError) as exc:
        raise TrialError(f"cannot read the log map ({exc})", path=str(p)) from None
    return parse_log_map(text, source=str(p), for_bag=for_bag)


def sniff_delimiter(header: str) -> str:
    """The delimiter of a header line: the candidate that splits it into the most fields."""
    counts = {d: header.count(d) for d in DELIMITERS}
    best = max(DELIMITERS, key=lambda d: counts[d])
    return best if counts[best] > 0 else ","


def _cell(text: str, decimal: str) -> float | None:
    s = text.strip()
    if decimal == ",":
        if "." in s and "," in s:
            return None
        s = s.replace(",", ".")
    try:
        v = float(s)
    except ValueError:
        return None
    return v if math.isfinite(v) else None


def parse_log(text: str, log_map: LogMap, *, source: str = "<log>", side: str,
              device: Device | None = None, l_init: float | None = None,
              drop_invalid: bool = False) -> Trial:
    """One arm's :class:`Trial` from a device log's text (see :func:`read_log`)."""
    if side not in SIDES:
        raise TrialError(f"side must be 'right' or 'left', got {side!r}", path=source)
    arm: Side = side
    dev = device if device is not None else Device.default()
    channels = log_map.columns(arm)
    if "\x00" in text:
        raise TrialError("contains NUL bytes: not a text log", path=source)
    check_trial_rows(text, source)
    rows = [(n, line.rstrip("\r")) for n, line in enumerate(text.split("\n"), start=1)]
    rows = [(n, line) for n, line in rows if line.strip() and not line.lstrip().startswith("#")]
    if not rows:
        raise TrialError("empty log: no header line", path=source)
    head_line, head = rows[0]
    delimiter = log_map.delimiter or sniff_delimiter(head)
    if delimiter == log_map.decimal:
        raise TrialError(f"the delimiter is sniffed as {delimiter!r}, the map's decimal mark; "
                         f"set delimiter in [log]", path=source, row=head_line)
    for n, line in rows:
        if len(line) > MAX_LINE_CHARS:
            raise TrialError(f"a line of {len(line)} characters; a row of readings has at most "
                             f"{MAX_LINE_CHARS}", path=source, row=n)
    reader = csv.reader([line for _, line in rows], delimiter=delimiter)
    try:
        parsed = list(reader)
    except csv.Error as exc:       # e.g. the csv module's own field limit
        raise TrialError(f"not a delimited text row ({exc})", path=source,
                         row=rows[min(reader.line_num, len(rows)) - 1][0]) from None
    header = [h.strip() for h in parsed[0]]
    index: dict[str, int] = {}
    wanted = {c.column for c in channels.values()}
    for pos, name in enumerate(header):
        if name in index and name in wanted:
            raise TrialError(f"column {name!r} appears twice in the header", path=source,
                             row=head_line)
        index.setdefault(name, pos)
    absent = [c.column for c in channels.values() if c.column not in index]
    if absent:
        raise TrialError(f"column(s) {', '.join(repr(c) for c in absent)} of the map "
                         f"{log_map.path} not in the header (the log has "
                         f"{', '.join(repr(h) for h in header)})", path=source, row=head_line)
    used = {k: index[c.column] for k, c in channels.items()}
    values: list[list[float]] = []
    lines: list[int] = []
    bad: list[tuple[int, str, str]] = []
    for (line_no, _), fields in zip(rows[1:], parsed[1:], strict=True):
        if len(fields) != len(header):
            raise TrialError(f"has {len(fields)} fields, the header has {len(header)} "
                             f"(delimiter {delimiter!r})", path=source, row=line_no)
        row = []
        for key, pos in used.items():
            v = _cell(fields[pos], log_map.decimal)
            if v is None:
                bad.append((line_no, channels[key].column, fields[pos].strip()))
                break
            row.append(v)
        else:
            values.append(row)
            lines.append(line_no)
    n_rows = len(parsed) - 1
    if bad and not drop_invalid:
        line_no, column, cell = bad[0]
        hint = ""
        if log_map.decimal == "." and "," in cell:
            hint = "; the log uses decimal commas? set decimal = \",\" in [log]"
        what = "empty cell" if not cell else f"{cell[:40]!r} is not a number"
        raise TrialError(f"{what} (a dropout? --drop-invalid drops such rows){hint}",
                         path=source, row=line_no, column=column)
    if bad:
        if len(bad) > MAX_DROPPED_FRACTION * n_rows:
            raise TrialError(f"{len(bad)} of {n_rows} rows have an empty or non-numeric cell "
                             f"(first at line {bad[0][0]}, column {bad[0][1]!r}): more than "
                             f"{MAX_DROPPED_FRACTION:.0%}, refusing to drop them", path=source)
        warnings.warn(f"{source}: dropped {len(bad)} of {n_rows} rows with an empty or "
                      f"non-numeric cell (first at line {bad[0][0]}, column {bad[0][1]!r})",
                      TrialWarning, stacklevel=3)
    if len(values) < MIN_TRIAL_SAMPLES:
        raise TrialError(f"too few samples: {len(values)}, need at least {MIN_TRIAL_SAMPLES}",
                         path=source)
    data = np.array(values, dtype=float)
    si = {k: channels[k].to_si(data[:, j], TIME_UNITS[channels[k].unit] if k == "time"
                               else CHANNEL_UNITS[k][channels[k].unit])
          for j, k in enumerate(used)}
    t = si["time"]
    back = np.flatnonzero(np.diff(t) <= 0)
    if back.size:
        i = int(back[0]) + 1
        raise TrialError(f"time {t[i]:g} s does not increase (previous sample {t[i - 1]:g} s)",
                         path=source, row=lines[i], column=channels["time"].column)
    table = _Table({"time_s": t, "phi_deg": np.degrees(si["phi"]),
                    "theta_deg": np.degrees(si["theta"]), "dl_mm": si["dl"] * 1e3}, lines, {})
    _check_limits(table, dev, arm, source)
    _suspicious(table, source)
    return Trial(side=arm, time=t - t[0], phi=si["phi"], theta=si["theta"], d_l=si["dl"],
                 l_init=None if l_init is None else float(l_init), shoulder=log_map.shoulder)


def read_log(path: str | Path, log_map: LogMap | str | Path, *, side: str,
             device: Device | None = None, l_init: float | None = None,
             drop_invalid: bool = False) -> Trial:
    """Read one arm of a device log through its log map.

    Args:
        path: the log file (text).
        log_map: a :class:`LogMap` or the path of its TOML file.
        side: ``right`` or ``left`` (the map's ``[log.<side>]`` table).
        device: the device whose joint limits the readings must respect (default device).
        l_init: initial interface length, m (``None``: the device's).
        drop_invalid: drop rows with an empty or non-numeric used cell (see the module).

    Returns:
        The trial in SI; its time starts at 0 s.

    Raises:
        TrialError: a bad map, a map column missing from the log (listed by name), a bad row
            (names the line and column), too many dropouts, non-increasing time, readings
            outside the joint limits.
    """
    lm = log_map if isinstance(log_map, LogMap) else load_log_map(log_map)
    return parse_log(_read_text(path), lm, source=str(path), side=side, device=device,
                     l_init=l_init, drop_invalid=drop_invalid)
