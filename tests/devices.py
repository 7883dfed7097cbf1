"""Device variants written into a temporary folder, as a lab would write them (test helper)."""

from __future__ import annotations

import math
import re
from pathlib import Path

from exodesign import Device
from exodesign._resources import urdf_dir

URDF = urdf_dir() / "lucy_like.urdf"
SPEC = urdf_dir() / "lucy_like.toml"


def one_arm_device(folder: Path, side: str = "right", tilt_deg: float = 20.0,
                   step_mm: float = 2.0) -> Device:
    """The default device cut down to one arm, its width slider tilted ``tilt_deg`` forward.

    The URDF keeps only ``side``'s arm; the spec has a single ``[arm.<side>]`` table and the
    height, width and depth axes of that arm, the arm's sliders in ``step_mm`` notches.
    """
    other = "left" if side == "right" else "right"
    urdf = URDF.read_text()
    start = urdf.index(f"<!-- ===================== {other} arm")
    end = (urdf.index("<!-- ===================== left arm") if other == "right"
           else urdf.index("</robot>"))
    urdf = urdf[:start] + urdf[end:]
    sign = 1.0 if side == "right" else -1.0
    t = math.radians(tilt_deg)
    urdf = re.sub(rf'(<joint name="width_{side}" type="prismatic">.*?<axis xyz=")[^"]*"',
                  rf'\g<1>{math.sin(t):.12f} 0 {sign * math.cos(t):.12f}"', urdf, flags=re.S)
    (folder / "one_arm.urdf").write_text(urdf)
    spec = SPEC.read_text().replace('urdf = "lucy_like.urdf"', 'urdf = "one_arm.urdf"')
    body, arms = spec.split("# Measurement joints")
    head, *tables = body.split("[[axis]]")
    text = head + "".join("[[axis]]" + t for t in tables if f'scope = "{other}"' not in t)
    right, left = arms.split("[arm.left]")
    text += "[arm.right]" + right.split("[arm.right]")[1] if side == "right" else \
        "[arm.left]" + left
    text = text.replace("step_mm = 5.0", f"step_mm = {step_mm}")
    (folder / "one_arm.toml").write_text(text)
    return Device.load(folder / "one_arm.toml")


def general_geometry_device(folder: Path, *, rpy_deg: tuple[float, float, float] = (0, 0, 0),
                            axes_deg: float = 90.0, dof_offset_mm: tuple[float, float, float]
                            = (0, 0, 0), cuff_offset_mm: float = 0.0) -> Device:
    """The default device with each arm's measurement chain re-shaped.

    Args:
        folder: where to write ``general.urdf`` + ``general.toml``.
        rpy_deg: rotation of the DOF II joint frame in its KCF (roll, pitch, yaw), degrees.
        axes_deg: angle between DOF I and DOF II (90 on the default device), degrees.
        dof_offset_mm: DOF I's joint origin off DOF II's (in DOF II's frame), mm.
        cuff_offset_mm: the interface off the link axis (perpendicular to the slide), mm.
    """
    urdf = URDF.read_text()
    tilt = math.radians(90.0 - axes_deg)
    rpy = " ".join(f"{math.radians(a):.12f}" for a in rpy_deg)
    off = " ".join(f"{v * 1e-3:.9f}" for v in dof_offset_mm)
    for side, s in (("right", 1.0), ("left", -1.0)):
        urdf = re.sub(rf'(<joint name="theta_{side}" type="revolute">.*?<origin xyz="0 0 0" '
                      rf'rpy=")[^"]*"', rf'\g<1>{rpy}"', urdf, flags=re.S)
        urdf = re.sub(rf'(<joint name="phi_{side}" type="revolute">.*?<origin xyz=")[^"]*"',
                      rf'\g<1>{off}"', urdf, flags=re.S)
        urdf = re.sub(rf'(<joint name="phi_{side}" type="revolute">.*?<axis xyz=")[^"]*"',
                      rf'\g<1>{-s * math.cos(tilt):.12f} {math.sin(tilt):.12f} 0"', urdf,
                      flags=re.S)
        urdf = re.sub(rf'(<joint name="slide_{side}" type="prismatic">.*?<origin xyz=")'
                      rf'0 0 {s * 0.18:.3f}', rf"\g<1>{cuff_offset_mm * 1e-3:.9f} 0 "
                      rf"{s * 0.18:.3f}", urdf, flags=re.S)
    (folder / "general.urdf").write_text(urdf)
    (folder / "general.toml").write_text(
        SPEC.read_text().replace('urdf = "lucy_like.urdf"', 'urdf = "general.urdf"'))
    return Device.load(folder / "general.toml")


def no_depth_device(folder: Path) -> Device:
    """The default device with its depth sliders fixed (no axis moves a KCF forward)."""
    urdf = URDF.read_text()
    for side in ("right", "left"):
        urdf = re.sub(rf'<joint name="depth_{side}" type="prismatic">(.*?)<axis xyz="1 0 0"/>'
                      r'\s*<limit [^>]*/>', rf'<joint name="depth_{side}" type="fixed">\1',
                      urdf, flags=re.S)
    (folder / "no_depth.urdf").write_text(urdf)
    spec = SPEC.read_text().replace('urdf = "lucy_like.urdf"', 'urdf = "no_depth.urdf"')
    body, arms = spec.split("# Measurement joints")
    head, *tables = body.split("[[axis]]")
    spec = head + "".join("[[axis]]" + t for t in tables if 'name = "depth_' not in t)
    (folder / "no_depth.toml").write_text(spec + "# Measurement joints" + arms)
    return Device.load(folder / "no_depth.toml")
