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


def _meminfo_available() -> int:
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


def _cgroup_available() -> int | None:
    """What the cgroup (v2) memory limit leaves, bytes; ``None`` without a limit."""
    try:
        with open("/sys/fs/cgroup/memory.max", encoding="ascii") as f:
            top = f.read().strip()
        if top == "max":
            return None
        with open("/sys/fs/cgroup/memory.current", encoding="ascii") as f:
            used = int(f.read().strip())
        return max(int(top) - used, 0)
    except (OSError, ValueError):
        return None


def _address_space_available() -> int | None:
    """What ``ulimit -v`` (RLIMIT_AS) leaves of the address space, bytes; ``None``: no limit."""
    try:
        import resource

        soft, _hard = resource.getrlimit(resource.RLIMIT_AS)
        if soft == resource.RLIM_INFINITY:
            return None
        with open("/proc/self/status", encoding="ascii") as f:
            size = next(int(ln.split()[1]) * 1024 for ln in f if ln.startswith("VmSize:"))
        return max(int(soft) - size, 0)
    except (OSError, ValueError, StopIteration, ImportError):
        return None


def available_memory() -> int:
    """Memory available to this process now, bytes.

    The least of ``MemAvailable`` (else physical memory), what a cgroup memory limit leaves
    and what ``ulimit -v`` leaves of the address space.
    """
    found = [_meminfo_available(), _cgroup_available(), _address_space_available()]
    return min(v for v in found if v is not None)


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


MAX_TRIAL_SAMPLES = 1_000_000
"""Most samples of one trial that a fit takes: about 30 s and 1.5 GB (measured 26 µs and
1.3-1.7 kB per sample, 2 cores; 2 000 000 took 102 s and 3.6 GB); more is refused with how far
to decimate. 1 000 000 samples are 2.8 h at 100 Hz."""

BYTES_PER_FITTED_SAMPLE = 2048
"""Peak memory of reading and fitting one trial sample (measured about 1.7 kB), bytes."""

MAX_STUDY_SUBJECTS = 200_000
"""Most subjects a study (accommodation, stops and redesign) takes: about 20 s and 0.5 GB
(measured); more is refused with how to sample fewer."""

MAX_LATTICE_NOTCHES = 20_000
"""Most notch variables (notches a bound may gain, summed over the bounds) in the redesign's
mixed-integer program: its size and build time grow with them (about 3.6 variables and 0.6 ms
of building per notch, measured), so a grid finer than this is refused up front."""


def check_trial_samples(n_samples: int, what: str) -> None:
    """Refuse a trial of more than :data:`MAX_TRIAL_SAMPLES` samples, or one memory lacks.

    Raises:
        ResourceError: one line with the count, the limit and the decimation that fits.
    """
    if n_samples > MAX_TRIAL_SAMPLES:
        keep = math.ceil(n_samples / MAX_TRIAL_SAMPLES)
        raise ResourceError(f"{what}: {n_samples} samples; a fit takes at most "
                            f"{MAX_TRIAL_SAMPLES} (about 30 s and 1.5 GB): decimate the trial "
                            f"(keep every {keep}th sample) or cut it shorter")
    check_memory(float(n_samples) * BYTES_PER_FITTED_SAMPLE, f"{what}: {n_samples} samples")


def check_study_subjects(n_subjects: int, what: str) -> None:
    """Refuse a study of more than :data:`MAX_STUDY_SUBJECTS` subjects.

    Raises:
        ResourceError: one line with the count, the limit and how to ask for fewer.
    """
    if n_subjects > MAX_STUDY_SUBJECTS:
        raise ResourceError(f"{what}: {n_subjects} subjects; a study takes at most "
                            f"{MAX_STUDY_SUBJECTS} (about 20 s): sample fewer (--n, or a "
                            f"random subset of the file)")


def check_trial_rows(text: str, what: str) -> None:
    """Refuse, before parsing, a trial text with more rows than a fit takes.

    Counts the lines that are neither ``#`` comments nor blank, less the header (the exact
    sample count is checked again once parsed, by :func:`check_trial_samples`).

    Raises:
        ResourceError: more than :data:`MAX_TRIAL_SAMPLES` rows.
    """
    lines = text.count("\n") + 1 - text.endswith("\n")
    if lines <= MAX_TRIAL_SAMPLES:
        return
    rows = lines - text.count("\n#") - text.startswith("#") - text.count("\n\n") - 1
    if rows > MAX_TRIAL_SAMPLES:
        check_trial_samples(rows, what)
