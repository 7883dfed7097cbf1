"""Population CSV files (docs/formats.md): ``subject, side, x_mm, y_mm, z_mm`` + optional columns.

One row per shoulder, COR in the ``torso`` frame in millimetres. A header row is required
(columns in any order, names case-insensitive); lines starting with ``#`` and blank lines are
ignored. Optional columns (``sex``, ``weight``, ...) are kept as text; ``weight`` must be a
positive number. Every error names the file, the 1-based line number and the column.
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np

from exodesign.device import SIDES
from exodesign.exceptions import PopulationError
from exodesign.files import write_text_atomic
from exodesign.limits import MAX_STUDY_SUBJECTS, check_study_subjects
from exodesign.population.model import MAX_COR_MM, WEIGHT_COLUMN, Population
from exodesign.reading import MAX_LINE_CHARS, read_input_bytes

REQUIRED = ("subject", "side", "x_mm", "y_mm", "z_mm")
_COORDS = ("x_mm", "y_mm", "z_mm")


def _error(path: str, message: str, row: int | None = None, column: str | None = None
           ) -> PopulationError:
    where = [path]
    if row is not None:
        where.append(f"row {row}")
    if column is not None:
        where.append(f"column {column!r}")
    return PopulationError(f"{', '.join(where)}: {message}")


def _read_text(path: Path) -> str:
    try:
        raw = read_input_bytes(path)
    except OSError as exc:
        raise _error(str(path), f"cannot read population file ({exc.strerror})") from exc
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise _error(str(path), f"not UTF-8 text (byte {exc.start})") from exc


def _fields(name: str, line: str, row: int) -> list[str]:
    try:
        return next(csv.reader([line]))
    except csv.Error as exc:       # the csv module's field limit, a stray quote
        raise _error(name, f"not a CSV row ({exc})", row) from None


def read_population_csv(path: str | Path) -> Population:
    """Read and validate a population CSV (COR in mm → :class:`Population` in m).

    Raises:
        PopulationError: unreadable file, missing or duplicate columns, a row with the wrong
            number of fields, a non-numeric or non-finite coordinate, a side other than
            ``right``/``left``, an empty subject id, a subject listed twice for one side,
            a bad weight, or an optional column that differs between a subject's shoulders.
    """
    p = Path(path)
    name = str(p)
    lines = [(i + 1, line) for i, line in enumerate(_read_text(p).splitlines())
             if line.strip() and not line.lstrip().startswith("#")]
    if not lines:
        raise _error(name, f"no header row; expected columns {', '.join(REQUIRED)}")
    header_row, header_line = lines[0]
    if len(lines) - 1 > 2 * MAX_STUDY_SUBJECTS:      # two shoulders a subject at most
        check_study_subjects((len(lines) - 1 + 1) // 2, name)
    for row, line in lines:
        if len(line) > MAX_LINE_CHARS:
            raise _error(name, f"a line of {len(line)} characters; a row has at most "
                         f"{MAX_LINE_CHARS}", row)
    header = [h.strip().lower() for h in _fields(name, header_line, header_row)]
    seen: dict[str, int] = {}
    for h in header:
        if h in seen:
            raise _error(name, "column appears twice in the header", header_row, h)
        seen[h] = len(seen)
    missing = [c for c in REQUIRED if c not in seen]
    if missing:
        raise _error(name, f"missing column(s) {', '.join(missing)} in the header; expected "
                     f"{', '.join(REQUIRED)} (got {', '.join(header)})", header_row)
    if "" in seen:
        raise _error(name, f"empty column name in the header (column {seen[''] + 1})",
                     header_row)
    extra = [h for h in header if h not in REQUIRED]
    subjects: list[str] = []
    sides: list[str] = []
    cors: list[list[float]] = []
    columns: dict[str, list[str]] = {h: [] for h in extra}
    where_listed: dict[tuple[str, str], int] = {}
    subject_values: dict[str, tuple[int, dict[str, str]]] = {}
    for row, line in lines[1:]:
        fields = _fields(name, line, row)
        if len(fields) != len(header):
            raise _error(name, f"expected {len(header)} fields ({', '.join(header)}), got "
                         f"{len(fields)}", row)
        rec = {h: f.strip() for h, f in zip(header, fields, strict=True)}
        subject = rec["subject"]
        if not subject:
            raise _error(name, "empty subject id", row, "subject")
        side = rec["side"].lower()
        if side not in SIDES:
            raise _error(name, f"expected 'right' or 'left', got {rec['side']!r}", row, "side")
        xyz = []
        for c in _COORDS:
            try:
                v = float(rec[c])
            except ValueError:
                raise _error(name, f"{rec[c]!r} is not a number (mm)", row, c) from None
            if not math.isfinite(v):
                raise _error(name, f"{rec[c]!r} is not a finite number (mm)", row, c)
            if abs(v) > MAX_COR_MM:
                raise _error(name, f"{rec[c]!r} mm is beyond ±{MAX_COR_MM:g} mm of the torso "
                             f"origin; coordinates are mm in the torso frame", row, c)
            xyz.append(v * 1e-3)
        if (subject, side) in where_listed:
            raise _error(name, f"subject {subject!r} already has a {side} shoulder (row "
                         f"{where_listed[subject, side]})", row, "side")
        where_listed[subject, side] = row
        if WEIGHT_COLUMN in rec:
            try:
                w = float(rec[WEIGHT_COLUMN])
            except ValueError:
                raise _error(name, f"{rec[WEIGHT_COLUMN]!r} is not a number", row,
                             WEIGHT_COLUMN) from None
            if not (math.isfinite(w) and w > 0):
                raise _error(name, f"weight must be finite and > 0, got "
                             f"{rec[WEIGHT_COLUMN]!r}", row, WEIGHT_COLUMN)
        values = {h: rec[h] for h in extra}
        first = subject_values.setdefault(subject, (row, values))
        for h in extra:
            if first[1][h] != values[h]:
                raise _error(name, f"subject {subject!r} has {h} {first[1][h]!r} on row "
                             f"{first[0]} and {values[h]!r} here", row, h)
        subjects.append(subject)
        sides.append(side)
        cors.append(xyz)
        for h in extra:
            columns[h].append(values[h])
    if not subjects:
        raise _error(name, "no shoulders: the file has a header but no data rows")
    return Population(subject=np.array(subjects), side=np.array(sides),
                      cor=np.array(cors, dtype=float).reshape(-1, 3),
                      columns={h: np.array(v) for h, v in columns.items()}, source=name)


def population_csv_text(population: Population, comments: list[str] | None = None) -> str:
    """The population as CSV text (mm with 6 decimals, optional columns after the required)."""
    buf = io.StringIO()
    for c in comments or []:
        buf.write(f"# {c}\n")
    w = csv.writer(buf, lineterminator="\n")
    extra = list(population.columns)
    w.writerow([*REQUIRED, *extra])
    mm = population.cor * 1e3
    for i in range(population.n_shoulders):
        w.writerow([population.subject[i], population.side[i],
                    *(f"{v:.6f}" for v in mm[i]), *(population.columns[h][i] for h in extra)])
    return buf.getvalue()


def write_population_csv(population: Population, path: str | Path,
                         comments: list[str] | None = None) -> Path:
    """Write a population CSV atomically (a temporary file renamed into place)."""
    return write_text_atomic(path, population_csv_text(population, comments))
