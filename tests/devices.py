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
