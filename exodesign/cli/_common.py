"""Shared pieces of the command line: the parser, vector and setting flags, JSON output."""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from exodesign.device import Device
from exodesign.limits import MAX_LENGTH_MM


class CommandLineError(Exception):
    """A bad flag or flag value (exit status 2)."""


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors become one-line :class:`CommandLineError`."""

    def error(self, message: str) -> NoReturn:
        """Raise instead of printing usage and exiting."""
        raise CommandLineError(f"{self.prog}: {message}")


def vector_mm(text: str) -> np.ndarray:
    """Parse ``X,Y,Z`` millimetres into a (3,) array in metres (argparse ``type``)."""
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(
            f"expected three comma-separated millimetres X,Y,Z, got {text!r}")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected three comma-separated millimetres X,Y,Z, got {text!r}") from None
    if not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"vector {text!r} has a non-finite value")
    if not all(abs(v) <= MAX_LENGTH_MM for v in values):
        raise argparse.ArgumentTypeError(f"vector {text!r} is beyond ±{MAX_LENGTH_MM:g} mm "
                                         f"(1 km); a unit mistake?")
    return np.array(values) * 1e-3


def setting_display(text: str) -> dict[str, float]:
    """Parse ``NAME=V,NAME=V`` (mm for sliders, degrees for rotary axes) into a raw mapping."""
    out: dict[str, float] = {}
    if not text.strip():
        return out
    for item in text.split(","):
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise argparse.ArgumentTypeError(f"expected NAME=VALUE in the setting, got {item!r}")
        try:
            v = float(value)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"setting {name!r}: {value!r} is not a number") from None
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"setting {name!r}: {value!r} is not finite")
        if name in out:
            raise argparse.ArgumentTypeError(f"setting {name!r} given twice")
        out[name] = v
    return out


def setting_from_display(device: Device, raw: Mapping[str, float]) -> dict[str, float]:
    """A display-unit setting (mm/deg) as a validated SI setting of ``device``."""
    return device.check_setting({n: device.axis(n).from_display(v) for n, v in raw.items()})


def setting_to_display(device: Device, setting: Mapping[str, float]) -> dict[str, float]:
    """An SI setting as mm/deg per axis, rounded to 1e-6."""
    return {n: round(device.axis(n).to_display(v), 6) + 0.0 for n, v in setting.items()}


def add_device_flag(parser: argparse.ArgumentParser) -> None:
    """``--device PATH`` (a spec .toml or a .urdf with its spec beside it)."""
    parser.add_argument("--device", type=Path, default=None, metavar="PATH",
                        help="device spec (.toml) or URDF; default: the packaged Lucy-like device")


def add_json_flag(parser: argparse.ArgumentParser) -> None:
    """``--json``: print exactly one JSON object on stdout."""
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def add_force_flag(parser: argparse.ArgumentParser) -> None:
    """``--force``: replace existing output files (see the output policy in ``docs/``)."""
    parser.add_argument("--force", action="store_true",
                        help="replace existing outputs (never a read-only file, a non-regular "
                             "file, or a folder exodesign did not write)")


def load_device(args: argparse.Namespace) -> Device:
    """The device selected by ``--device`` (the default device when absent)."""
    path = getattr(args, "device", None)
    return Device.default() if path is None else Device.load(path)


def _clean(obj: Any) -> Any:
    if isinstance(obj, Mapping):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _clean(obj.tolist())
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    return obj


def emit_json(obj: Mapping[str, Any]) -> None:
    """Print one JSON object on stdout; NaN or infinity anywhere is a bug, not an answer."""
    text = json.dumps(_clean(obj), allow_nan=False, indent=2)
    sys.stdout.write(text + "\n")


def info(message: str) -> None:
    """Human text for the terminal goes to stderr."""
    print(message, file=sys.stderr)


def number(kind: type[int] | type[float] = float, *, low: float | None = None,
           high: float | None = None, low_open: bool = False, high_open: bool = False,
           unit: str = "", what: str | None = None) -> Callable[[str], Any]:
    """An argparse ``type`` for a finite number within bounds, with a one-line message.

    Example: ``number(float, low=0, low_open=True, unit="mm")`` accepts ``12.5`` and refuses
    ``0``, ``-1``, ``nan`` and ``abc`` with "expected a number > 0 (mm), got '0'".
    """
    parts = []
    if low is not None:
        parts.append(f"{'>' if low_open else '>='} {low:g}")
    if high is not None:
        parts.append(f"{'<' if high_open else '<='} {high:g}")
    if what is None:
        what = ("an integer" if kind is int else "a number") + (" " if parts else "") + \
            " and ".join(parts) + (f" ({unit})" if unit else "")

    def parse(text: str) -> Any:
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}") from None
        ok = math.isfinite(value)
        if low is not None:
            ok = ok and (value > low if low_open else value >= low)
        if high is not None:
            ok = ok and (value < high if high_open else value <= high)
        if not ok:
            raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
        return value

    return parse


seed = number(int, low=0)
"""``--seed``: a whole number >= 0."""
positive_mm = number(float, low=0, low_open=True, high=MAX_LENGTH_MM,
                     what=f"a positive length in mm (at most {MAX_LENGTH_MM:g})")
"""A length > 0, mm."""
non_negative_mm = number(float, low=0, high=MAX_LENGTH_MM,
                         what=f"millimetres >= 0 (at most {MAX_LENGTH_MM:g})")
"""A length >= 0, mm."""
probability = number(float, low=0, high=1, low_open=True, high_open=True,
                     what="a number in (0, 1)")
"""A probability in (0, 1)."""
