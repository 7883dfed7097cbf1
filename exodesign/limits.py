"""Bounds on what an input may ask for: magnitudes of lengths, and memory, checked up front.

A length of ``1e300`` mm or a sample count of ``1e14`` is not data, it is a typo or an attack;
refusing it before any arithmetic keeps the answer finite and the process inside the memory
the machine has. The per-item costs below are measured peaks (tracemalloc) with a margin.
"""

from __future__ import annotations

import math
import os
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


def check_length_mm(value: float, what: str) -> None:
    """Refuse a length (mm) that is not finite or beyond :data:`MAX_LENGTH_MM`.

    Raises:
        ValueError: with a one-line message (callers wrap it in their own error class).
    """
    if not (math.isfinite(value) and abs(value) <= MAX_LENGTH_MM):
        raise ValueError(f"{what}: {value:g} mm is beyond ±{MAX_LENGTH_MM:g} mm (1 km); "
                         f"a unit mistake?")


BYTES_PER_INPUT_BYTE = 8
"""Peak memory of reading a text input, per byte of it (raw, decoded, parsed), bytes."""


def read_input_bytes(path: str | Path) -> bytes:
    """The bytes of a regular input file (see :func:`exodesign.reading.read_input_bytes`)."""
    from exodesign.reading import read_input_bytes as read

    return read(path)
