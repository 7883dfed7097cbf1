"""The device spec file (TOML beside the URDF): what URDF cannot say; read and written here.

A spec names the adjustment axes (joint, label, scale step, scope, whether adjustable while
worn), the measurement joints of each arm and the design initial length ``l_init``
(``docs/formats.md``). :func:`read_spec` reads one; :func:`toml_text` writes a spec document
back as TOML (a redesign's export).
"""

from __future__ import annotations

import difflib
import json
import math
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from exodesign.exceptions import DeviceError
from exodesign.reading import MAX_DOCUMENT_BYTES, loads_toml, read_input_bytes

Side = Literal["right", "left"]
SIDES: tuple[Side, Side] = ("right", "left")
SCOPES = ("shared", "right", "left")
MAX_NOTCHES = 10_000
TOP_KEYS = ("device", "axis", "arm")
DEVICE_KEYS = ("name", "urdf", "l_init_mm")
AXIS_KEYS = ("name", "joint", "label", "positive", "step_mm", "step_deg", "scope", "on_body")
ARM_KEYS = ("theta", "phi", "slide", "kcf_frame", "interface_frame")
"""The keys a spec's tables take (``docs/formats.md``); any other key is refused by name."""
"""Most notches a stepped axis may have: the adjustment and the redesign enumerate notches, so
a finer scale (``step_mm = 1e-6``) is refused at load instead of exhausting the memory."""


@dataclass(frozen=True)
class AdjustmentAxis:
    """One adjustment axis of the device (a slider or a rotary adjustment with a scale).

    Attributes:
        name: the name settings use (``width_right``).
        joint: the URDF joint it drives.
        label: what a person reads on the device (``right width``).
        positive: the direction of a positive change in words (``outward``).
        kind: ``prismatic`` (values in m) or ``revolute`` (values in rad).
        lower: lower bound of the range, SI.
        upper: upper bound of the range, SI.
        step: scale step, SI; 0 for a continuous axis.
        scope: ``shared`` (moves both arms), ``right`` or ``left``.
        on_body: whether it can be adjusted while the device is worn.
    """

    name: str
    joint: str
    label: str
    positive: str
    kind: Literal["prismatic", "revolute"]
    lower: float
    upper: float
    step: float
    scope: Literal["shared", "right", "left"]
    on_body: bool

    def __post_init__(self) -> None:
        lo, hi, u = self.to_display(self.lower), self.to_display(self.upper), self.unit
        if not (math.isfinite(self.lower) and math.isfinite(self.upper)):
            raise DeviceError(f"axis {self.name!r}: range must be finite, got "
                              f"[{lo:g}, {hi:g}] {u}")
        if self.lower > self.upper:
            raise DeviceError(f"axis {self.name!r}: lower bound {lo:g} {u} is above "
                              f"upper bound {hi:g} {u}")
        if self.step < 0 or not math.isfinite(self.step):
            raise DeviceError(f"axis {self.name!r}: step must be >= 0 {u}, got "
                              f"{self.to_display(self.step):g} {u}")
        width = self.upper - self.lower
        if not math.isfinite(width):
            raise DeviceError(f"axis {self.name!r}: range [{lo:g}, {hi:g}] {u} is "
                              f"not a finite width")
        if self.step > 0:
            if width > 0 and self.step > width:
                raise DeviceError(
                    f"axis {self.name!r}: step {self.to_display(self.step):g} {self.unit} is "
                    f"larger than the range [{self.to_display(self.lower):g}, "
                    f"{self.to_display(self.upper):g}] {self.unit}")
            n = width / self.step
            if n > MAX_NOTCHES:
                raise DeviceError(
                    f"axis {self.name!r}: step {self.to_display(self.step):g} {self.unit} makes "
                    f"{n:.3g} notches over the range; at most {MAX_NOTCHES} (use step 0 for a "
                    f"continuous axis)")
            if abs(n - round(n)) > 1e-6:
                raise DeviceError(
                    f"axis {self.name!r}: step {self.to_display(self.step):g} {self.unit} does "
                    f"not divide the range [{self.to_display(self.lower):g}, "
                    f"{self.to_display(self.upper):g}] {self.unit}")

    @property
    def unit(self) -> str:
        """The unit of this axis at the boundary: ``mm`` or ``deg``."""
        return "mm" if self.kind == "prismatic" else "deg"

    @property
    def scale(self) -> float:
        """Factor from SI (m or rad) to the display unit (mm or deg)."""
        return 1e3 if self.kind == "prismatic" else 180.0 / math.pi

    def to_display(self, value: float) -> float:
        """SI value → mm (prismatic) or degrees (revolute)."""
        return value * self.scale

    def from_display(self, value: float) -> float:
        """Mm (prismatic) or degrees (revolute) → SI value."""
        return value / self.scale

    @property
    def centre(self) -> float:
        """The centred setting: the middle of the range, SI (on a notch when stepped)."""
        mid = 0.5 * (self.lower + self.upper)
        if self.step > 0:
            mid = self.lower + round((mid - self.lower) / self.step) * self.step
        return mid

    @property
    def n_notches(self) -> int:
        """Number of notches on the scale (0 for a continuous axis)."""
        return round((self.upper - self.lower) / self.step) + 1 if self.step > 0 else 0

    def notch(self, value: float) -> int | None:
        """Index of the notch at ``value`` (0 at the lower bound), ``None`` when continuous."""
        if self.step <= 0:
            return None
        return round((value - self.lower) / self.step)

    def serves(self, side: Side) -> bool:
        """Whether this axis moves the KCF of ``side``."""
        return self.scope in ("shared", side)


@dataclass(frozen=True)
class ArmSpec:
    """The measurement joints and frames of one arm (the RRP chain)."""

    side: Side
    theta: str
    phi: str
    slide: str
    kcf_frame: str
    interface_frame: str


@dataclass(frozen=True)
class DeviceSpec:
    """The parsed spec file, before it is checked against the URDF."""

    path: Path
    name: str
    urdf: Path
    l_init: float
    axes: tuple[dict[str, Any], ...]
    arms: Mapping[Side, ArmSpec]

    @property
    def sides(self) -> tuple[Side, ...]:
        """The arms the device has, in ``SIDES`` order (one or both)."""
        return tuple(s for s in SIDES if s in self.arms)


def _require(table: Mapping[str, Any], key: str, kind: type | tuple[type, ...], where: str) -> Any:
    if key not in table:
        raise DeviceError(f"{where}: missing key {key!r}")
    value = table[key]
    if not isinstance(value, kind) or (isinstance(value, bool) and kind is not bool):
        names = kind.__name__ if isinstance(kind, type) else " or ".join(k.__name__ for k in kind)
        raise DeviceError(f"{where}: key {key!r} must be {names}, got {value!r}")
    return value


def check_keys(table: Mapping[str, Any], allowed: Sequence[str], where: str) -> None:
    """Refuse any key of ``table`` not in ``allowed``, naming it and the nearest valid key.

    Raises:
        DeviceError: ``where: unknown key 'setp_mm' (did you mean 'step_mm'?); ... takes ...``.
    """
    for key in table:
        if key in allowed:
            continue
        near = difflib.get_close_matches(key, allowed, n=1, cutoff=0.6)
        hint = f" (did you mean {near[0]!r}?)" if near else ""
        raise DeviceError(f"{where}: unknown key {key!r}{hint}; this table takes "
                          f"{', '.join(allowed)}")


def read_spec(path: Path) -> DeviceSpec:
    """Parse a device spec file (TOML, UTF-8 with or without a byte-order mark).

    Raises:
        DeviceError: unreadable file, not UTF-8 text, bad TOML, missing or mistyped keys.
    """
    try:
        raw = read_input_bytes(path, max_bytes=MAX_DOCUMENT_BYTES)
    except OSError as exc:
        raise DeviceError(f"{path}: cannot read device spec ({exc.strerror})") from exc
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw[:exc.start].count(b"\n") + 1
        raise DeviceError(f"{path}: line {line}: byte 0x{raw[exc.start]:02x} is not UTF-8 text; "
                          f"a device spec is a UTF-8 TOML file") from None
    text = text.replace("\r\n", "\n").replace("\r", "\n")   # Windows and classic-Mac lines
    if "\x00" in text:
        raise DeviceError(f"{path}: holds NUL bytes; a device spec is a UTF-8 TOML text file")
    try:
        doc = loads_toml(text)
    except ValueError as exc:      # bad TOML, too deep a nesting, too long a number
        raise DeviceError(f"{path}: not valid TOML ({exc})") from None
    where = f"{path}"
    check_keys(doc, TOP_KEYS, where)
    device = _require(doc, "device", dict, where)
    check_keys(device, DEVICE_KEYS, f"{where} [device]")
    name = _require(device, "name", str, f"{where} [device]")
    urdf = path.parent / _require(device, "urdf", str, f"{where} [device]")
    l_init_mm = float(_require(device, "l_init_mm", (int, float), f"{where} [device]"))
    if not (math.isfinite(l_init_mm) and l_init_mm > 0):
        raise DeviceError(f"{where} [device]: l_init_mm must be > 0 mm, got {l_init_mm:g}")
    axes = _require(doc, "axis", list, where)
    if not axes:
        raise DeviceError(f"{where}: no [[axis]] defined")
    for i, axis in enumerate(axes):
        if not isinstance(axis, dict):
            raise DeviceError(f"{where} [[axis]] #{i + 1}: must be a table")
        label = f" ({axis['name']!r})" if isinstance(axis.get("name"), str) else ""
        check_keys(axis, AXIS_KEYS, f"{where} [[axis]] #{i + 1}{label}")
        for key in ("label", "positive"):
            if key in axis and not isinstance(axis[key], str):
                raise DeviceError(f"{where} [[axis]] #{i + 1}{label}: key {key!r} must be a "
                                  f"string, got {axis[key]!r}")
    arms_doc = _require(doc, "arm", dict, where)
    check_keys(arms_doc, SIDES, f"{where} [arm]")
    if not arms_doc:
        raise DeviceError(f"{where} [arm]: no [arm.right] or [arm.left] table; a device has "
                          f"one arm or both")
    arms: dict[Side, ArmSpec] = {}
    for side in SIDES:
        if side not in arms_doc:
            continue
        arm = _require(arms_doc, side, dict, f"{where} [arm]")
        w = f"{where} [arm.{side}]"
        check_keys(arm, ARM_KEYS, w)
        arms[side] = ArmSpec(
            side=side,
            theta=_require(arm, "theta", str, w),
            phi=_require(arm, "phi", str, w),
            slide=_require(arm, "slide", str, w),
            kcf_frame=_require(arm, "kcf_frame", str, w),
            interface_frame=_require(arm, "interface_frame", str, w),
        )
    return DeviceSpec(path=path, name=name, urdf=urdf, l_init=l_init_mm * 1e-3,
                      axes=tuple(axes), arms=arms)


def _toml_value(value: Any, where: str) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise DeviceError(f"spec {where}: {value!r} cannot be written to TOML")
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, list) and all(not isinstance(v, dict) for v in value):
        return "[" + ", ".join(_toml_value(v, where) for v in value) + "]"
    raise DeviceError(f"spec {where}: cannot write a value of type {type(value).__name__}")


def toml_text(doc: Mapping[str, Any], header: str = "") -> str:
    """A spec document (tables, arrays of tables, one level of sub-tables) as TOML text."""
    lines = [f"# {ln}" if ln else "#" for ln in header.splitlines()]

    def table(name: str, body: Mapping[str, Any], array: bool = False) -> None:
        lines.append("")
        lines.append(f"[[{name}]]" if array else f"[{name}]")
        subs = []
        for k, v in body.items():
            if isinstance(v, dict):
                subs.append((k, v))
            else:
                lines.append(f"{k} = {_toml_value(v, f'{name}.{k}')}")
        for k, v in subs:
            table(f"{name}.{k}", v)

    for key, value in doc.items():
        if not isinstance(value, dict) and not (
                isinstance(value, list) and value and all(isinstance(v, dict) for v in value)):
            lines.append(f"{key} = {_toml_value(value, key)}")
    for key, value in doc.items():
        if isinstance(value, dict):
            if value and all(isinstance(v, dict) for v in value.values()):
                for sub, body in value.items():
                    table(f"{key}.{sub}", body)
            else:
                table(key, value)
        elif isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            for body in value:
                table(key, body, array=True)
    text = "\n".join(lines).lstrip("\n") + "\n"
    if tomllib.loads(text) != dict(doc):
        raise DeviceError("spec could not be written to TOML faithfully")
    return text
