"""The device in a meshcat scene, from its URDF visuals, through Pinocchio's meshcat visualiser.

``pinocchio.buildGeomFromUrdf(model, urdf, GeometryType.VISUAL)`` reads the URDF's visual
primitives and colours; ``pinocchio.visualize.MeshcatVisualizer`` turns them into meshcat
objects under a node of our choosing and places them by forward kinematics of a configuration:
the device's adjustment setting plus, per arm, the measurement joints (DOF II, DOF I, DOF A).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from exodesign.device import Device, Setting, Side
from exodesign.typing import FloatArray
from exodesign.viz.palette import RGB, unit
from exodesign.viz.plumbing._meshcat import meshcat

#: Readings of one arm: ``(phi, theta, d_l)`` in rad, rad, m.
Readings = tuple[float, float, float]
#: Scale of translucent copies of the device (see :func:`draw_device`).
GHOST_SCALE = 1.01


def device_configuration(device: Device, setting: Setting | None = None,
                         readings: Mapping[Side, Readings] | None = None) -> FloatArray:
    """Pinocchio configuration for a setting (SI) and per-arm readings (missing arms at zero).

    Readings are clipped to the URDF joint limits, so a pose can always be drawn.
    """
    q = device.configuration(setting)
    for side, (phi, theta, d_l) in (readings or {}).items():
        arm = device.arms[side]
        limits = device.reading_limits(side)
        for joint, key, value in ((arm.phi, "phi", phi), (arm.theta, "theta", theta),
                                  (arm.slide, "slide", d_l)):
            lo, hi = limits[key]
            idx = device.model.joints[device.model.getJointId(joint)].idx_q
            q[idx] = float(np.clip(value, lo, hi))
    return q


def moved_joints(device: Device, before: Setting | None, after: Setting | None) -> set[int]:
    """Pinocchio joint ids that move when the setting goes from ``before`` to ``after``.

    The joints of the axes whose value changes, and every joint downstream of them.
    """
    a, b = device.check_setting(before), device.check_setting(after)
    changed = {device.model.getJointId(device.axis(n).joint) for n in a if abs(a[n] - b[n]) > 0}
    moved = set()
    for j in range(1, device.model.njoints):
        k = j
        while k > 0 and k not in changed:
            k = device.model.parents[k]
        if k > 0:
            moved.add(j)
    return moved


def draw_device(parent: meshcat.Visualizer, name: str, device: Device, q: npt.ArrayLike, *,
                colour: RGB | None = None, opacity: float = 1.0,
                joints: set[int] | None = None) -> Any:
    """Draw ``device`` at configuration ``q`` as ``parent/name`` (parent frame: torso).

    Args:
        parent: the meshcat node whose frame is the torso frame.
        name: the node the device goes to; its visuals are ``name/visuals/<geometry>``.
        device: the device (its Pinocchio model and URDF).
        q: Pinocchio configuration (see :func:`device_configuration`).
        colour: one colour for every part (a ghost); ``None`` keeps the URDF colours.
        opacity: opacity of every part, 0..1.
        joints: draw only the parts carried by these Pinocchio joints (``None``: all).

    Returns:
        The Pinocchio visualiser (``pinocchio.visualize.MeshcatVisualizer``), to re-pose the
        drawing with ``display(q)``.
    """
    # imported here, once exodesign.viz.plumbing._meshcat has loaded meshcat without its warning
    from pinocchio.visualize import MeshcatVisualizer

    visual = pin.buildGeomFromUrdf(device.model, str(device.urdf_path), pin.GeometryType.VISUAL)
    if joints is not None:
        for dropped in [g.name for g in visual.geometryObjects if g.parentJoint not in joints]:
            visual.removeGeometryObject(dropped)
    if colour is not None or opacity < 1.0:
        for g in visual.geometryObjects:
            rgb = unit(colour) if colour is not None else tuple(float(c) for c in g.meshColor[:3])
            g.meshColor = np.array([*rgb, float(opacity)])
            # 1 % larger about each part's own origin: a ghost's faces never lie in the plane
            # of the solid device's faces, so the two do not flicker (z-fighting).
            g.meshScale = np.asarray(g.meshScale, dtype=float) * GHOST_SCALE
    viz = MeshcatVisualizer(device.model, None, visual)
    viz.initViewer(viewer=parent)
    viz.loadViewerModel(rootNodeName=name)
    viz.display(np.asarray(q, dtype=float))
    return viz
