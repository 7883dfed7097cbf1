"""The checks a new :class:`~exodesign.device.model.Device` runs on its Pinocchio model.

Each arm's chain must be revolute–revolute–prismatic from the KCF frame to the interface, with
URDF limits on every measurement joint and ``l_init`` where the URDF puts the interface
(:func:`check_arm`, which also records what the device keeps: the KCF frame, the reading limits
and the arm's chain); each adjustment axis must drive the KCFs its scope says
(:func:`check_scopes`). Messages name the spec file and what was expected.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

from exodesign.device.chain import ArmChain
from exodesign.device.spec import Side
from exodesign.device.urdf import JointInfo, one_dof_axis
from exodesign.exceptions import DeviceError

if TYPE_CHECKING:
    from exodesign.device.model import Device


def check_arm(device: Device, side: Side, joints_doc: Mapping[str, JointInfo]) -> None:
    """Check one arm's RRP chain against the spec and record its KCF frame, limits and chain."""
    arm = device.spec.arms[side]
    m = device.model
    frames = [f.name for f in m.frames]
    for key in ("kcf_frame", "interface_frame"):
        fname = getattr(arm, key)
        if not m.existFrame(fname):
            raise DeviceError(f"{device.path}: [arm.{side}] {key}: frame {fname!r} is missing "
                              f"from the URDF; frames are {', '.join(frames[1:])}")
    kcf_id = m.getFrameId(arm.kcf_frame)
    iface_id = m.getFrameId(arm.interface_frame)
    device._kcf_frame_id[side] = kcf_id
    ids = {k: device._joint_id(getattr(arm, k), f"[arm.{side}] {k}")
           for k in ("theta", "phi", "slide")}
    kinds = {k: one_dof_axis(m, device.data, j) for k, j in ids.items()}
    expected = {"theta": "revolute", "phi": "revolute", "slide": "prismatic"}
    for k, want in expected.items():
        if kinds[k][0] != want:
            raise DeviceError(f"{device.path}: [arm.{side}] chain is not RRP: {k} joint "
                              f"{getattr(arm, k)!r} must be {want}, it is {kinds[k][0]}")
    parent = m.frames[kcf_id].parentJoint
    order = [("theta", parent), ("phi", ids["theta"]), ("slide", ids["phi"])]
    for k, want_parent in order:
        if m.parents[ids[k]] != want_parent:
            raise DeviceError(
                f"{device.path}: [arm.{side}] chain is not RRP: joint {getattr(arm, k)!r} must "
                f"follow {m.names[want_parent]!r} (kcf_frame → theta → phi → slide → "
                f"interface), it follows {m.names[m.parents[ids[k]]]!r}")
    if m.frames[iface_id].parentJoint != ids["slide"]:
        raise DeviceError(f"{device.path}: [arm.{side}] interface frame "
                          f"{arm.interface_frame!r} must be carried by the slide joint "
                          f"{arm.slide!r}")
    limits = {}
    for k in ("phi", "theta", "slide"):
        info = joints_doc.get(getattr(arm, k))
        if info is None or info.lower is None or info.upper is None:
            raise DeviceError(f"{device.path}: [arm.{side}] joint {getattr(arm, k)!r} has no "
                              f"<limit lower=… upper=…> in the URDF")
        limits[k] = (info.lower, info.upper)
    device._reading_limits[side] = limits
    A = m.frames[kcf_id].placement.inverse() * m.jointPlacements[ids["theta"]]
    B = m.jointPlacements[ids["phi"]]
    C = m.jointPlacements[ids["slide"]]
    D = m.frames[iface_id].placement
    axis_slide = kinds["slide"][1]
    l_init_urdf = float(axis_slide @ (C.translation + C.rotation @ D.translation))
    if abs(l_init_urdf - device.l_init) > 1e-6:
        raise DeviceError(f"{device.path}: [device] l_init_mm = {device.l_init * 1e3:g} but the "
                          f"URDF puts the {side} interface at {l_init_urdf * 1e3:.3f} mm "
                          f"along the slide")
    device._chains[side] = ArmChain(
        A_R=A.rotation.copy(), A_t=A.translation.copy(), axis_theta=kinds["theta"][1],
        B_R=B.rotation.copy(), B_t=B.translation.copy(), axis_phi=kinds["phi"][1],
        C_R=C.rotation.copy(), C_t=C.translation.copy(), axis_slide=axis_slide,
        D_t=D.translation.copy(), l_init=device.l_init)

def check_scopes(device: Device) -> None:
    """Each axis must drive the KCFs its scope says; every joint before a KCF is an axis."""
    upstream: dict[Side, set[int]] = {}
    for side in device.sides:
        j = device.model.frames[device._kcf_frame_id[side]].parentJoint
        chain = set()
        while j > 0:
            chain.add(j)
            j = device.model.parents[j]
        upstream[side] = chain
    axis_joints = {device.model.getJointId(a.joint) for a in device.axes}
    for side in device.sides:
        loose = upstream[side] - axis_joints
        if loose:
            names = sorted(device.model.names[j] for j in loose)
            raise DeviceError(f"{device.path}: joint(s) {', '.join(names)} move kcf_{side} but "
                              f"are not adjustment axes in the spec")
    for a in device.axes:
        jid = device.model.getJointId(a.joint)
        moves = {s for s in device.sides if jid in upstream[s]}
        want = set(device.sides) if a.scope == "shared" else {a.scope}
        if a.scope not in ("shared", *device.sides):
            raise DeviceError(f"{device.path}: axis {a.name!r} has scope {a.scope!r} but the "
                              f"device has no {a.scope} arm (it has {device._sides_text()})")
        if moves != want:
            raise DeviceError(
                f"{device.path}: axis {a.name!r} has scope {a.scope!r} but its joint "
                f"{a.joint!r} moves {' and '.join(sorted(moves)) or 'no'} KCF")
