"""Bounds on what an input may ask for: magnitudes of lengths, and memory, checked up front.

A length of ``1e300`` mm or a sample count of ``1e14`` is not data, it is a typo or an attack;
refusing it before any arithmetic keeps the answer finite and the process inside the memory
the machine has. The per-item costs below are measured peaks (tracemalloc) with a margin.
"""

from __future__ import annotations

import math
import os
import stat
from pathlib import Path

from exodesign.exceptions import ResourceError

MAX_LENGTH_MM = 1e6
"""Largest length accepted anywhere (a coordinate, a COR, an interface length), mm: 1 km."""

BYTES_PER_SAMPLE = 1024
"""Peak memory of simulating one sample of a trial (measured about 560 B), bytes."""

BYTES_PER_SUBJECT = 4096
"""Peak memory of one resampled ANSUR subject through a study (measured about 2.5 kB), bytes."""


def available_memory() -> int:
    """Memory available to this process now, bytes (``MemAvailable``; else physical memory)."""
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (OSError, ValueError, AttributeError):
        return 1 << 40


def human_bytes(n: float) -> str:
    """``n`` bytes as a short text (``'7.5 GB'``)."""
    if not math.isfinite(n):
        return "unbounded memory"
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if abs(n) < 1000 or unit == "PB":
            return f"{n:.3g} {unit}" if unit != "B" else f"{n:.0f} B"
        n /= 1000
    return f"{n:.3g} PB"


def check_memory(n_bytes: float, what: str) -> None:
    """Refuse ``what`` when its estimated ``n_bytes`` exceed 80 % of the available memory.

    Raises:
        ResourceError: one line naming what was asked, the estimate and what is available.
    """
    avail = available_memory()
    if not (n_bytes <= 0.8 * avail):
        raise ResourceError(f"{what} needs about {human_bytes(n_bytes)} of memory; "
                            f"{human_bytes(avail)} is available")


MAX_STREAM_BYTES = 256 * 1024 * 1024
"""Most bytes read from an input that is not a regular file (a pipe, ``/dev/zero``...)."""

BYTES_PER_INPUT_BYTE = 8
"""Peak memory of reading a text input, per byte of it (raw, decoded, parsed), bytes."""


def read_input_bytes(path: str | Path) -> bytes:
    """The bytes of an input file, refusing what cannot fit before reading it.

    A regular file's size is checked against the memory available; a pipe or device (which
    has no size: ``/dev/zero`` never ends) is read up to :data:`MAX_STREAM_BYTES`.

    Raises:
        OSError: the file cannot be opened or read (callers name it in their own error).
        ResourceError: the input is too large.
    """
    p = Path(path)
    with open(p, "rb") as f:
        st = os.fstat(f.fileno())
        if stat.S_ISDIR(st.st_mode):
            raise IsADirectoryError(21, "is a folder", str(p))
        if stat.S_ISREG(st.st_mode):
            check_memory(float(st.st_size) * BYTES_PER_INPUT_BYTE,
                         f"{p}: reading {human_bytes(st.st_size)}")
            return f.read()
        data = f.read(MAX_STREAM_BYTES + 1)
    if len(data) > MAX_STREAM_BYTES:
        raise ResourceError(f"{p}: not a regular file and longer than "
                            f"{human_bytes(MAX_STREAM_BYTES)}; give a file")
    return data
