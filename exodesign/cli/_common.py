"""Shared pieces of the command line: parser, common flags, number and vector types, JSON.

A flag that several commands take (``--side``, ``--method``, ``--protocol``, ``--errors``,
``--n-samples``, ``--seed``, ``--device``, ``--json``) is added here, once, so it has the same
choices, default and validation everywhere. Nothing here imports the library's heavy modules:
``--help`` and ``import exodesign.cli`` stay fast, and a command loads what it uses in ``run``.
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import re
import sys
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn

import numpy as np

from exodesign.limits import MAX_LENGTH_MM

if TYPE_CHECKING:
    from exodesign.device import Device


class CommandLineError(Exception):
    """A bad flag or flag value (exit status 2)."""


# A value that starts with "-" and is a number or a comma-separated list of numbers
# ("-5", "-5,0,0", "-.5,1e-3,2"): what a vector or number flag takes, never a flag itself.
_NEGATIVE_VALUE = re.compile(r"^-\.?\d[\d.eE+-]*(,\s*[+-]?\.?\d[\d.eE+-]*)*$")


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors become one-line :class:`CommandLineError`.

    A flag that takes a value may be followed by a negative number or vector directly
    (``--cor-mm -5,0,0``), not only in the ``=`` form: argparse alone reads ``-5,0,0`` as a
    flag and fails with "expected one argument".
    """

    def parse_known_args(self, args: Sequence[str] | None = None,  # type: ignore[override]
                         namespace: argparse.Namespace | None = None
                         ) -> tuple[argparse.Namespace, list[str]]:
        """Parse, after joining ``--flag -5,0,0`` into ``--flag=-5,0,0``."""
        if args is not None:
            args = self._join_negative_values(list(args))
        return super().parse_known_args(args, namespace)

    def _join_negative_values(self, args: list[str]) -> list[str]:
        out: list[str] = []
        i = 0
        while i < len(args):
            token = args[i]
            if token == "--":
                out.extend(args[i:])
                break
            action = self._option_string_actions.get(token)
            if action is not None and action.nargs is None and i + 1 < len(args) \
                    and _NEGATIVE_VALUE.match(args[i + 1]):
                out.append(f"{token}={args[i + 1]}")
                i += 2
                continue
            out.append(token)
            i += 1
        return out

    def error(self, message: str) -> NoReturn:
        """Raise instead of printing usage and exiting.

        The message names the subcommand (``simulate: argument --n-samples: ...``); the
        ``exodesign: error:`` prefix is added once, by :func:`exodesign.cli.main`.
        """
        command = self.prog.partition(" ")[2]
        raise CommandLineError(f"{command}: {message}" if command else message)


class LazyChoices(Sequence[str]):
    """The names of a library registry, loaded when argparse first checks or lists them.

    ``choices=LazyChoices("exodesign.cor.fit", "METHODS")`` validates ``--method`` against the
    estimators without importing the estimators to build the parser (``--help`` stays fast).
    """

    def __init__(self, module: str, name: str) -> None:
        self._where = (module, name)
        self._names: tuple[str, ...] | None = None

    def _load(self) -> tuple[str, ...]:
        if self._names is None:
            module, name = self._where
            self._names = tuple(getattr(importlib.import_module(module), name))
        return self._names

    def __getitem__(self, index: Any) -> Any:
        return self._load()[index]

    def __len__(self) -> int:
        return len(self._load())

    def __contains__(self, value: object) -> bool:
        return value in self._load()

    def __iter__(self) -> Iterator[str]:
        return iter(self._load())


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


def elevation_range_deg(text: str) -> tuple[float, float]:
    """Parse ``LO:HI`` degrees of arm elevation, ``0 <= LO < HI <= 180`` (argparse ``type``)."""
    lo_text, sep, hi_text = text.partition(":")
    try:
        lo, hi = float(lo_text), float(hi_text)
    except ValueError:
        lo = hi = math.nan
    if not sep or not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo < hi <= 180.0):
        raise argparse.ArgumentTypeError(
            f"expected LO:HI degrees of arm elevation with 0 <= LO < HI <= 180, got {text!r}")
    return lo, hi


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


def add_side_flag(parser: argparse.ArgumentParser, help: str, *, flag: str = "--side",
                  default: str | None = None) -> None:
    """``--side right|left`` (the same choices in every command)."""
    from exodesign.device.spec import SIDES

    parser.add_argument(flag, choices=SIDES, default=default, help=help)


METHODS = LazyChoices("exodesign.cor.fit", "METHODS")
"""The COR estimators (``exodesign.cor.METHODS``), for ``--method`` and ``--fit-method``."""


def add_method_flag(parser: argparse.ArgumentParser, *, flag: str = "--method",
                    help: str = "estimator") -> None:
    """``--method NAME``: a COR estimator (default: the most accurate for the file's kind)."""
    parser.add_argument(flag, choices=METHODS, default=None, metavar="NAME",
                        help=f"{help}: %(choices)s (default: ml for trials, geometric for "
                        f"points)")


def add_fit_file_flags(parser: argparse.ArgumentParser, *, side_help: str) -> None:
    """``FILE``, ``--side``, ``--l-init-mm`` and ``--method``: what :func:`fit_file_of` reads.

    The flags of ``exodesign.cor.fit_file``, defined once for every command that fits a file
    (``fit``, ``view``).
    """
    parser.add_argument("file", type=Path, metavar="FILE", help="trial CSV (time_s, phi_deg, "
                        "theta_deg, dl_mm) or points CSV (x_mm, y_mm, z_mm)")
    add_side_flag(parser, side_help)
    parser.add_argument("--l-init-mm", type=positive_mm, default=None, metavar="MM",
                        help="initial interface length of a trial, mm (default: the file's, "
                        "else the device's)")
    add_method_flag(parser)
    add_trial_fit_flags(parser)
    add_trial_source_flags(parser)


def add_trial_fit_flags(parser: argparse.ArgumentParser, prefix: str = "") -> None:
    """The trial fit's flags: zero and lag tolerances, blocks, shoulder, migration.

    Read back by :func:`trial_fit_options`; ``prefix`` starts each help text.
    """
    parser.add_argument("--zero-sd-deg", type=non_negative_deg, default=None, metavar="DEG",
                        help=f"{prefix}how well the angle sensors' zeros are known (SD, "
                        "degrees): an undetectable zero offset's effect on the COR enters its "
                        "covariance (default: the trial's '# zero_sd_deg:' comment, else 0, "
                        "the zeros trusted; docs/cor.md)")
    parser.add_argument("--lag-sd-ms", type=non_negative_ms, default=0.0, metavar="MS",
                        help=f"{prefix}how well the slide's timing is known (SD, ms): a lag of "
                        "the slide behind the arm that the motion cannot show enters the COR "
                        "covariance (default 0: the timing is trusted; docs/cor.md)")
    parser.add_argument("--lag-form", choices=("either", "first-order", "delay"),
                        default="either",
                        help=f"{prefix}what a slide lag is: 'either' (the default: a "
                        "first-order lag or a delay, not known which: half a delay's "
                        "second-order correction, ± half in the covariance), 'first-order' (a "
                        "compliant cuff, an RC filter: exact for the fit's lag term) or "
                        "'delay' (a skewed channel read late: its second-order part "
                        "corrected; docs/cor.md)")
    parser.add_argument("--keep-all-blocks", action="store_true",
                        help=f"{prefix}keep a time block whose COR disagrees with the rest of "
                        "the trial (default: leave it out and say so; docs/cor.md)")
    parser.add_argument("--shoulder", choices=("human", "rigid"), default=None,
                        help=f"{prefix}what turned the interface: a human shoulder, whose "
                        "centre migrates with the arm (its unknown form enters the COR "
                        "covariance), or a rigid mock-up (default: the trial's '# shoulder:' "
                        "comment, else human; docs/cor.md)")
    parser.add_argument("--migration", choices=("nominal", "fit"), default="nominal",
                        help=f"{prefix}a human shoulder's migration: 'nominal' takes the "
                        "literature's middle migration out and its person-to-person spread "
                        "into the covariance; 'fit' estimates a linear rate from the trial "
                        "(for a migration known to be linear; docs/cor.md)")


def trial_fit_options(args: argparse.Namespace) -> Any:
    """The ``exodesign.cor.options.TrialFitOptions`` of the :func:`add_trial_fit_flags` flags."""
    from exodesign.cor.options import TrialFitOptions

    zero = getattr(args, "zero_sd_deg", None)
    return TrialFitOptions(zero_sd_deg=None if zero is None else float(zero),
                           lag_sd_ms=float(getattr(args, "lag_sd_ms", 0.0)),
                           lag_form=getattr(args, "lag_form", "either"),
                           reject_blocks=not bool(getattr(args, "keep_all_blocks", False)),
                           shoulder=getattr(args, "shoulder", None),
                           migration=getattr(args, "migration", "nominal"))


def fit_file_of(args: argparse.Namespace, device: Device | None) -> Any:
    """``exodesign.cor.fit_file`` of the flags :func:`add_fit_file_flags` added."""
    from exodesign.cor.fit_file import fit_file

    return fit_file(args.file, device=device, side=args.side,
                    l_init=None if args.l_init_mm is None else args.l_init_mm * 1e-3,
                    method=args.method, log_map=getattr(args, "map", None),
                    topic=getattr(args, "topic", None),
                    drop_invalid=bool(getattr(args, "drop_invalid", False)),
                    options=trial_fit_options(args))


def add_protocol_flags(parser: argparse.ArgumentParser) -> None:
    """``--protocol NAME``, ``--errors NAME`` and ``--n-samples N`` of a simulated trial."""
    from exodesign.simulate.presets import DEFAULT_ERRORS, ERROR_PRESETS
    from exodesign.simulate.protocols import DEFAULT_PROTOCOL, PROTOCOLS
    from exodesign.simulate.simulator import DEFAULT_N_SAMPLES

    parser.add_argument("--protocol", choices=tuple(PROTOCOLS), default=DEFAULT_PROTOCOL,
                        metavar="NAME", help=f"motion protocol (default {DEFAULT_PROTOCOL}): "
                        f"{', '.join(PROTOCOLS)}")
    parser.add_argument("--errors", choices=tuple(ERROR_PRESETS), default=DEFAULT_ERRORS,
                        metavar="NAME", help=f"sensor error model (default {DEFAULT_ERRORS}): "
                        f"{', '.join(ERROR_PRESETS)}")
    parser.add_argument("--n-samples", type=n_samples, default=DEFAULT_N_SAMPLES, metavar="N",
                        help=f"number of samples (default {DEFAULT_N_SAMPLES})")


def add_force_flag(parser: argparse.ArgumentParser) -> None:
    """``--force``: replace existing output files (see the output policy in ``docs/``)."""
    parser.add_argument("--force", action="store_true",
                        help="replace existing outputs (never a read-only file, a non-regular "
                             "file, or a folder exodesign did not write)")


def load_device(args: argparse.Namespace) -> Device:
    """The device selected by ``--device`` (the default device when absent)."""
    from exodesign.device import Device

    path = getattr(args, "device", None)
    return Device.default() if path is None else Device.load(path)


def device_or_none(args: argparse.Namespace) -> Device | None:
    """The device ``--device`` names, or ``None`` (the library loads the default on demand)."""
    from exodesign.device import Device

    path = getattr(args, "device", None)
    return None if path is None else Device.load(path)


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
non_negative_deg = number(float, low=0, high=90, what="degrees in [0, 90]")
"""An angle SD in degrees, 0..90."""
non_negative_ms = number(float, low=0, high=1000, what="milliseconds in [0, 1000]")
"""A time SD in ms, 0..1000."""
probability = number(float, low=0, high=1, low_open=True, high_open=True,
                     what="a number in (0, 1)")
"""A probability in (0, 1)."""
chance = number(float, low=0, high=1, high_open=True, what="a probability in [0, 1)")
"""A probability in [0, 1) (0: no requirement)."""
n_samples = number(int, low=5)
"""``--n-samples``: a whole number >= 5 (the fewest samples a trial may have)."""
port = number(int, low=0, high=65535, what="a port number 0..65535")
"""``--port``: a TCP port, 0 = any free one."""


def add_trial_source_flags(parser: argparse.ArgumentParser) -> None:
    """``--map MAP.toml``, ``--drop-invalid`` and ``--topic``: trials from logs and ROS 2 bags."""
    parser.add_argument("--map", type=Path, default=None, metavar="MAP.toml",
                        help="read the trial from a device log through this log map, or "
                        "map a ROS 2 bag's joint names and units (docs/formats.md)")
    parser.add_argument("--drop-invalid", action="store_true",
                        help="device logs: drop rows with an empty or non-numeric cell (warns "
                        "with the count; refuses when more than 10%% would go)")
    parser.add_argument("--topic", default=None, metavar="TOPIC",
                        help="ROS 2 bags: the sensor_msgs/JointState topic (default "
                        "/joint_states)")
