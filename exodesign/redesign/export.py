"""Writing a redesigned device: its URDF with the new joint limits (yourdfpy) and its spec.

The adjustment ranges *are* the URDF joint limits, so a redesign is the device's URDF with
new ``<limit lower upper>`` on the adjustment joints, plus a copy of its spec file (TOML) that
names the new URDF. Both are written into a fresh folder, checked by loading them back with
:meth:`Device.load`, and only then moved into place: never half-written.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import tomllib
from pathlib import Path
from typing import NamedTuple

import yourdfpy

from exodesign.device import Device
from exodesign.device.spec import toml_text
from exodesign.exceptions import DeviceError
from exodesign.files import check_output_file
from exodesign.redesign.ranges import Ranges


class ExportedDevice(NamedTuple):
    """The files written: the URDF and the spec (load the device with ``Device.load(spec)``)."""

    urdf: Path
    spec: Path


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
    by_name = {a.name: a for a in device.axes}
    for entry in doc.get("axis", []):         # a what-if device: its scales, not the file's
        a = by_name.get(entry.get("name"))
        if a is not None:
            key = "step_mm" if a.kind == "prismatic" else "step_deg"
            entry[key] = round(a.to_display(a.step), 9) + 0.0
            entry["on_body"] = a.on_body
    spec_text = toml_text(doc, header=f"exodesign device spec for {stem}.urdf.\n{comment}")
    staging = Path(tempfile.mkdtemp(dir=out, prefix=f".{stem}."))
    try:
        (staging / f"{stem}.urdf").write_text(xml, encoding="utf-8")
        (staging / f"{stem}.toml").write_text(spec_text, encoding="utf-8")
        check = Device.load(staging / f"{stem}.toml")
        if any(abs(a.lower - lo) > 1e-12 or abs(a.upper - hi) > 1e-12
               for a, lo, hi in zip(check.axes, ranges.lower, ranges.upper, strict=True)):
            raise DeviceError(f"{stem}: the written URDF does not carry the new ranges")
        if any(abs(a.step - b.step) > 1e-12 or a.on_body != b.on_body
               for a, b in zip(check.axes, device.axes, strict=True)):
            raise DeviceError(f"{stem}: the written spec does not carry the device's scales")
        for target in (out / f"{stem}.urdf", out / f"{stem}.toml"):
            check_output_file(target, force=True)    # never onto a FIFO, device, folder
        os.replace(staging / f"{stem}.urdf", out / f"{stem}.urdf")
        os.replace(staging / f"{stem}.toml", out / f"{stem}.toml")
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return ExportedDevice(urdf=out / f"{stem}.urdf", spec=out / f"{stem}.toml")
