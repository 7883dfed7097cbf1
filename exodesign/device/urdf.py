"""Reading a URDF as a document (joint types, limits) and 1-DOF joint axes from Pinocchio."""

from __future__ import annotations

import math
import os
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from exodesign.exceptions import DeviceError
from exodesign.reading import MAX_DOCUMENT_BYTES, read_input_bytes
from exodesign.typing import FloatArray

if TYPE_CHECKING:
    import pinocchio as pin


@dataclass(frozen=True)
class JointInfo:
    """What the URDF document says of one joint: its type and limits (SI)."""

    name: str
    type: str
    lower: float | None
    upper: float | None


MAX_LIMIT = 1e3
"""Largest joint limit accepted, SI (m or rad): a kilometre of travel is a typo, not a device."""


def urdf_joints(path: Path) -> dict[str, JointInfo]:
    """Joint types and limits as written in the URDF (Pinocchio fills absent limits in).

    Checks first what the URDF parser would otherwise report on its own (on stderr, several
    lines): the ``<robot>`` root, unique link and joint names, finite ``lower <= upper`` limits.
    """
    try:
        root = ET.fromstring(read_input_bytes(path, max_bytes=MAX_DOCUMENT_BYTES))
    except (OSError, ET.ParseError) as exc:
        raise DeviceError(f"{path}: cannot read URDF ({exc})") from None
    if root.tag != "robot":
        raise DeviceError(f"{path}: not a URDF: the root element is <{root.tag}>, expected "
                          f"<robot>")
    for kind in ("link", "joint"):
        seen: set[str] = set()
        for el in root.findall(kind):
            name = el.get("name")
            if not name:
                raise DeviceError(f"{path}: a <{kind}> has no name")
            if name in seen:
                raise DeviceError(f"{path}: {kind} {name!r} is defined twice")
            seen.add(name)
    joints = {}
    for j in root.iter("joint"):
        limit = j.find("limit")
        lo = hi = None
        if limit is not None and "lower" in limit.attrib and "upper" in limit.attrib:
            try:
                lo, hi = float(limit.attrib["lower"]), float(limit.attrib["upper"])
            except ValueError as exc:
                raise DeviceError(
                    f"{path}: joint {j.get('name')!r}: limit is not a number") from exc
            if not all(math.isfinite(v) and abs(v) <= MAX_LIMIT for v in (lo, hi)):
                raise DeviceError(f"{path}: joint {j.get('name')!r}: limits [{lo:g}, {hi:g}] "
                                  f"must be finite and within ±{MAX_LIMIT:g} (m or rad)")
            if lo > hi:
                raise DeviceError(f"{path}: joint {j.get('name')!r}: lower limit {lo:g} is above "
                                  f"the upper limit {hi:g}")
        info = JointInfo(str(j.get("name")), str(j.get("type")), lo, hi)
        if info.type in ("revolute", "prismatic") and (lo is None or hi is None):
            raise DeviceError(f"{path}: joint {info.name!r} has no <limit lower=… upper=…>; "
                              f"every {info.type} joint needs one (adjustment axes: the range)")
        joints[info.name] = info
    return joints


@contextmanager
def captured_stderr_fd() -> Iterator[list[str]]:
    """Send what C code writes on file descriptor 2 (urdfdom's own errors) to a list of lines.

    exodesign's errors are one line; the URDF parser prints several on the process's stderr
    before Pinocchio raises. The lines are collected, so a message can quote the first.
    """
    lines: list[str] = []
    try:
        saved = os.dup(2)
    except OSError:         # no fd 2 at all: nothing to capture
        yield lines
        return
    with tempfile.TemporaryFile(mode="w+b") as sink:
        os.dup2(sink.fileno(), 2)
        try:
            yield lines
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            text = sink.read().decode("utf-8", errors="replace")
            lines.extend(ln.strip() for ln in text.splitlines() if ln.strip())


def one_dof_axis(model: pin.Model, data: pin.Data, jid: int) -> tuple[str, FloatArray]:
    """Kind (``revolute``/``prismatic``) and unit axis of a 1-DOF joint, in its joint frame."""
    if model.joints[jid].nq != 1 or model.joints[jid].nv != 1:
        return "other", np.zeros(3)
    S = np.asarray(data.joints[jid].S).reshape(6)
    lin, ang = S[:3], S[3:]
    if np.linalg.norm(lin) < 1e-12 and abs(np.linalg.norm(ang) - 1) < 1e-9:
        return "revolute", ang / np.linalg.norm(ang)
    if np.linalg.norm(ang) < 1e-12 and abs(np.linalg.norm(lin) - 1) < 1e-9:
        return "prismatic", lin / np.linalg.norm(lin)
    return "other", np.zeros(3)
