"""How exodesign reads an input file: regular files only, bounded, and parsed with guards.

The one reading discipline of every reader (trial CSV, points, device logs and their maps,
bags, TRC, C3D, fit JSON, population CSV, device URDF and spec, device markers; see
``docs/input-limits.md``):

* Only a *regular* file is read. A FIFO, a device node (``/dev/zero``), a socket or a folder
  is refused before it is opened for reading, so nothing blocks and nothing is read forever;
  the file is opened non-blocking and checked again on the open descriptor.
* What is read is bounded: a file's size is checked against the memory available (and, for
  small documents such as maps, specs and fit files, against :data:`MAX_DOCUMENT_BYTES`)
  before any byte is read.
* JSON and TOML are parsed after a linear scan that refuses nesting deeper than
  :data:`MAX_NESTING` and a number longer than :data:`MAX_NUMBER_CHARS` characters (the
  parsers would otherwise end in a ``RecursionError`` or Python's integer-length error).
* A text line longer than :data:`MAX_LINE_CHARS` characters is not a row of readings.

Refusals of the file itself are :class:`NotRegularFileError` (an ``OSError``, which every
reader already names in its own one-line error) or
:class:`~exodesign.exceptions.ResourceError`; refusals of the parsed text are ``ValueError``
with a one-line message that the reader wraps in its own error class.
"""

from __future__ import annotations

import errno
import json
import os
import re
import stat
import tomllib
from pathlib import Path
from typing import Any

from exodesign.exceptions import ResourceError
from exodesign.limits import BYTES_PER_INPUT_BYTE, check_memory, human_bytes

MAX_DOCUMENT_BYTES = 16 * 1024 * 1024
"""Largest small document (log map, device spec, URDF, fit JSON, device markers), bytes."""

MAX_NESTING = 64
"""Deepest nesting of JSON or TOML arrays and tables accepted (exodesign's own need 3)."""

MAX_NUMBER_CHARS = 100
"""Longest number accepted in JSON or TOML, characters (a double needs at most 24)."""

MAX_LINE_CHARS = 100_000
"""Longest line of a CSV, log or TRC text accepted, characters."""


class NotRegularFileError(OSError):
    """The input is not a regular file (a FIFO, a device node, a socket, a folder)."""

    def __str__(self) -> str:
        return str(self.strerror)


def _kind(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device file"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def _refuse(mode: int, path: Path) -> NotRegularFileError:
    code = errno.EISDIR if stat.S_ISDIR(mode) else errno.EINVAL
    return NotRegularFileError(code, f"is {_kind(mode)}, not a regular file", str(path))


def check_regular_file(path: str | Path) -> os.stat_result:
    """``os.stat`` of ``path`` (links followed), refusing anything but a regular file.

    Raises:
        NotRegularFileError: a FIFO, device node, socket or folder (nothing is opened).
        OSError: a missing or unreadable path.
    """
    p = Path(path)
    st = os.stat(p)
    if not stat.S_ISREG(st.st_mode):
        raise _refuse(st.st_mode, p)
    return st


def read_input_bytes(path: str | Path, *, max_bytes: int | None = None) -> bytes:
    """The bytes of a regular input file, refusing what cannot fit before reading it.

    Args:
        path: the file.
        max_bytes: the largest size accepted for this kind of file (``None``: the memory
            available decides, at :data:`~exodesign.limits.BYTES_PER_INPUT_BYTE` per byte).

    Raises:
        NotRegularFileError: not a regular file (refused without blocking).
        OSError: the file cannot be opened or read.
        ResourceError: the file is larger than ``max_bytes`` or than the memory allows.
    """
    p = Path(path)
    check_regular_file(p)
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0)
    fd = os.open(p, flags | getattr(os, "O_CLOEXEC", 0))
    with os.fdopen(fd, "rb") as f:
        st = os.fstat(f.fileno())     # swapped for a FIFO between stat and open?
        if not stat.S_ISREG(st.st_mode):
            raise _refuse(st.st_mode, p)
        size = int(st.st_size)
        if max_bytes is not None and size > max_bytes:
            raise ResourceError(f"{p}: {human_bytes(size)}, larger than the "
                                f"{human_bytes(max_bytes)} such a file may have")
        check_memory(float(size) * BYTES_PER_INPUT_BYTE, f"{p}: reading {human_bytes(size)}")
        cap = max_bytes if max_bytes is not None else max(size, 1 << 20)
        data = f.read(cap + 1)
    if len(data) > cap:
        raise ResourceError(f"{p}: grew past {human_bytes(cap)} while being read")
    return data


def read_input_text(path: str | Path, *, max_bytes: int | None = None) -> str:
    """A regular input file as text (UTF-8, a byte-order mark dropped, Unix line ends).

    Raises:
        NotRegularFileError, OSError, ResourceError: as :func:`read_input_bytes`.
        UnicodeDecodeError: not UTF-8 text.
    """
    text = read_input_bytes(path, max_bytes=max_bytes).decode("utf-8-sig")
    return text.replace("\r\n", "\n").replace("\r", "\n")


def check_line_lengths(lines: list[str], first_row: int = 1) -> None:
    """Refuse a line longer than :data:`MAX_LINE_CHARS` (names its 1-based row).

    Raises:
        ValueError: ``row N: a line of ... characters; at most ...``.
    """
    for row, line in enumerate(lines, start=first_row):
        if len(line) > MAX_LINE_CHARS:
            raise ValueError(f"row {row}: a line of {len(line)} characters; a row of readings "
                             f"has at most {MAX_LINE_CHARS}")


_JSON_TOKEN = re.compile(r'"(?:[^"\\]|\\.)*"|[\[\]{}]|[-+0-9.eE]+')
_TOML_TOKEN = re.compile(r'"""[\s\S]*?"""|\'\'\'[\s\S]*?\'\'\'|"(?:[^"\\\n]|\\.)*"|\'[^\'\n]*\''
                         r'|#[^\n]*|[\[\]{}]|[0-9_+\-.eExXoObB]+')
_DIGITS = re.compile(r"[0-9_]+")


def _line_of(text: str, pos: int) -> str:
    """``"line N: "`` for a text of several lines, else nothing."""
    return f"line {text.count(chr(10), 0, pos) + 1}: " if "\n" in text else ""


def _check_shape(text: str, token: re.Pattern[str]) -> None:
    depth = 0
    for m in token.finditer(text):
        tok = m.group()
        first = tok[0]
        if first in "[{":
            depth += 1
            if depth > MAX_NESTING:
                raise ValueError(f"{_line_of(text, m.start())}nested deeper than "
                                 f"{MAX_NESTING} levels")
        elif first in "]}":
            depth = max(depth - 1, 0)
        elif first not in "\"'#":
            longest = max((len(d) for d in _DIGITS.findall(tok)), default=0)
            if len(tok) > MAX_NUMBER_CHARS and longest > 0:
                raise ValueError(f"{_line_of(text, m.start())}a number of {len(tok)} "
                                 f"characters; at most {MAX_NUMBER_CHARS}")


def loads_json(text: str) -> Any:
    """``json.loads`` after refusing deep nesting and overlong numbers.

    Raises:
        ValueError: invalid JSON (``json.JSONDecodeError``), nesting deeper than
            :data:`MAX_NESTING`, a number longer than :data:`MAX_NUMBER_CHARS` characters.
    """
    _check_shape(text, _JSON_TOKEN)
    try:
        return json.loads(text)
    except RecursionError:          # the scan above makes this unreachable; kept as a guard
        raise ValueError(f"nested deeper than {MAX_NESTING} levels") from None


def loads_toml(text: str) -> dict[str, Any]:
    """``tomllib.loads`` after refusing deep nesting and overlong numbers.

    Raises:
        ValueError: invalid TOML (``tomllib.TOMLDecodeError``), nesting deeper than
            :data:`MAX_NESTING`, a number longer than :data:`MAX_NUMBER_CHARS` characters.
    """
    _check_shape(text, _TOML_TOKEN)
    try:
        return tomllib.loads(text)
    except RecursionError:
        raise ValueError(f"nested deeper than {MAX_NESTING} levels") from None
