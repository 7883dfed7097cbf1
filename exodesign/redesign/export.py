"""Writing a redesigned device: its URDF with the new joint limits (yourdfpy) and its spec.

The adjustment ranges *are* the URDF joint limits, so a redesign is the device's URDF with
new ``<limit lower upper>`` on the adjustment joints, plus a copy of its spec file (TOML) that
names the new URDF. Both are written into a fresh folder, checked by loading them back with
:meth:`Device.load`, and only then moved into place: never half-written.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any, NamedTuple

import yourdfpy

from exodesign.device import Device
from exodesign.exceptions import DeviceError
from exodesign.files import check_output_file
from exodesign.redesign.ranges import Ranges


class ExportedDevice(NamedTuple):
    """The files written: the URDF and the spec (load the device with ``Device.load(spec)``)."""

    urdf: Path
    spec: Path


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


def export_device(device: Device, ranges: Ranges, out_dir: str | Path, name: str | None = None,
                  note: str = "") -> ExportedDevice:
    """Write ``device`` with ``ranges`` as ``<name>.urdf`` + ``<name>.toml`` into ``out_dir``.

    Args:
        device: the device redesigned.
        ranges: its new adjustment ranges (SI, the device's axis order).
        out_dir: folder to write into (created if missing).
        name: file stem and device name (default: ``<device name>-redesign``).
        note: a line of provenance for the files' header comments.

    Raises:
        DeviceError: ranges for other axes, or a written device that does not load back.
    """
    if ranges.names != device.axis_names:
        raise DeviceError(f"ranges are for axes {', '.join(ranges.names)}, the device has "
                          f"{', '.join(device.axis_names)}")
    stem = name or f"{device.name}-redesign"
    if not stem or any(c in stem for c in '/\\:*?"<>|') or stem.startswith("."):
        raise DeviceError(f"export name {stem!r} is not a plain file name")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    urdf = yourdfpy.URDF.load(str(device.urdf_path), build_scene_graph=False,
                              load_meshes=False, load_collision_meshes=False)
    joints = {j.name: j for j in urdf.robot.joints}
    for axis, lo, hi in zip(device.axes, ranges.lower, ranges.upper, strict=True):
        joint = joints.get(axis.joint)
        if joint is None or joint.limit is None:
            raise DeviceError(f"{device.urdf_path}: joint {axis.joint!r} has no limit to set")
        joint.limit.lower = float(lo)
        joint.limit.upper = float(hi)
    for link in urdf.robot.links:                 # meshes stay where they are
        for geo in [*(v.geometry for v in link.visuals), *(c.geometry for c in link.collisions)]:
            mesh = getattr(geo, "mesh", None)
            if mesh is not None and mesh.filename and "://" not in mesh.filename \
                    and not os.path.isabs(mesh.filename):
                mesh.filename = str((device.urdf_path.parent / mesh.filename).resolve())
    ranges_mm = ", ".join(f"{n} [{a:g}, {b:g}]" for n, (a, b) in ranges.to_mm().items())
    comment = (f"{stem}: {device.name} ({device.urdf_path.name}) with redesigned adjustment "
               f"ranges, written by exodesign. Ranges (mm): {ranges_mm}. {note}").strip()
    xml = urdf.write_xml_string().decode("ascii").replace("encoding='ASCII'",
                                                          "encoding='UTF-8'", 1)
    decl_end = xml.find("?>") + 2 if xml.startswith("<?xml") else 0
    xml = (xml[:decl_end] + "\n<!-- " + comment.replace("--", "- -") + " -->\n"
           + xml[decl_end:].lstrip("\n"))
    doc = tomllib.loads(device.path.read_text(encoding="utf-8"))
    doc["device"]["name"] = stem
    doc["device"]["urdf"] = f"{stem}.urdf"
    spec_text = toml_text(doc, header=f"exodesign device spec for {stem}.urdf.\n{comment}")
    staging = Path(tempfile.mkdtemp(dir=out, prefix=f".{stem}."))
    try:
        (staging / f"{stem}.urdf").write_text(xml, encoding="utf-8")
        (staging / f"{stem}.toml").write_text(spec_text, encoding="utf-8")
        check = Device.load(staging / f"{stem}.toml")
        if any(abs(a.lower - lo) > 1e-12 or abs(a.upper - hi) > 1e-12
               for a, lo, hi in zip(check.axes, ranges.lower, ranges.upper, strict=True)):
            raise DeviceError(f"{stem}: the written URDF does not carry the new ranges")
        for target in (out / f"{stem}.urdf", out / f"{stem}.toml"):
            check_output_file(target, force=True)    # never onto a FIFO, device, folder
        os.replace(staging / f"{stem}.urdf", out / f"{stem}.urdf")
        os.replace(staging / f"{stem}.toml", out / f"{stem}.toml")
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return ExportedDevice(urdf=out / f"{stem}.urdf", spec=out / f"{stem}.toml")
