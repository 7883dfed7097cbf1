"""The scene of one COR fit: device, contact points, fitted sphere, COR, misalignment, before/after.

Everything is drawn in the device's torso frame. The points and the fitted centre come in the
arm's KCF at the trial's setting (what a fit returns); the KCF pose at that setting (Pinocchio
forward kinematics) puts them in the torso frame. The human COR does not move when the device
is adjusted, so with a recommended setting the scene shows the device again there (a
translucent ghost), the KCF origin it reaches and the residual vector from it to the same COR.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

from exodesign.device import SIDES, Device, Setting, Side
from exodesign.exceptions import VisualisationError
from exodesign.typing import FloatArray
from exodesign.viz.palette import (
    AFTER,
    AFTER_OPACITY,
    COR,
    KCF,
    POINTS,
    SPHERE,
    SPHERE_OPACITY,
    LegendEntry,
)
from exodesign.viz.plumbing import primitives
from exodesign.viz.plumbing.framing import View, shoulder_direction
from exodesign.viz.scenes.device import Readings, device_configuration, draw_device, moved_joints
from exodesign.viz.scenes.scene import Scene

#: Sizes of the marks, m.
COR_RADIUS = 0.007
KCF_RADIUS = 0.0055
VECTOR_RADIUS = 0.0018
POINT_SIZE = 0.0045


def _points(points: npt.ArrayLike, what: str) -> FloatArray:
    P = np.asarray(points, dtype=float)
    if P.ndim != 2 or P.shape[1] != 3:
        raise VisualisationError(f"{what} must be an (n, 3) array of metres, got shape {P.shape}")
    if not np.all(np.isfinite(P)):
        raise VisualisationError(f"{what} has non-finite values")
    return P


class ArmFit(NamedTuple):
    """One arm's fit as a scene draws it (SI).

    Attributes:
        points_kcf: contact points (n, 3) in the arm's KCF at the trial setting, m.
        centre_kcf: the fitted COR (3,) in the same frame, m (NaN components: unobservable).
        radius: the fitted sphere radius, m (``None`` or NaN: no sphere).
    """

    points_kcf: npt.ArrayLike
    centre_kcf: npt.ArrayLike | None
    radius: float | None


def arm_fit(fit: Any) -> ArmFit:
    """An :class:`ArmFit` from a :class:`~exodesign.cor.CorFit` (its points, centre, radius)."""
    return ArmFit(fit.points, fit.centre, fit.radius)


class _Arm(NamedTuple):
    points: FloatArray          # torso frame, m
    cor: FloatArray | None      # torso frame, m (None: not fully observable)
    radius: float | None
    kcf: FloatArray             # KCF origin at the trial setting, torso frame
    after: FloatArray | None    # KCF origin at the recommended setting


def _arm(device: Device | None, side: Side | None, fit: ArmFit, setting: Setting | None,
         recommended: Setting | None) -> _Arm:
    P = _points(fit.points_kcf, f"contact points{'' if side is None else ' of the ' + side}")
    centre = None if fit.centre_kcf is None else np.asarray(fit.centre_kcf, float).reshape(3)
    r = None if fit.radius is None or not math.isfinite(float(fit.radius)) else float(fit.radius)
    if device is not None and side is not None:
        pose = device.kcf_pose(setting)[side]
        R, o = pose.rotation, pose.translation.copy()
    else:
        R, o = np.eye(3), np.zeros(3)
    cor = None
    if centre is not None and np.all(np.isfinite(centre)):
        cor = R @ centre + o
    after = None
    if device is not None and side is not None and recommended is not None:
        after = device.kcf_pose(recommended)[side].translation.copy()
    return _Arm(P @ R.T + o, cor, r, o, after)


def _extent(arm: _Arm) -> FloatArray:
    pts = [arm.points, arm.kcf[None, :]]
    if arm.cor is not None:
        pts.append(arm.cor[None, :])
        if arm.radius is not None:
            pts.append(arm.cor + arm.radius * np.vstack([np.eye(3), -np.eye(3)]))
    if arm.after is not None:
        pts.append(arm.after[None, :])
    return np.vstack(pts)


def _draw_arm(node: Any, arm: _Arm, with_device: bool) -> None:
    primitives.point_cloud(node["contact points"], arm.points, POINTS, POINT_SIZE)
    if with_device:
        primitives.marker(node["KCF origin (trial setting)"], arm.kcf, KCF_RADIUS, KCF)
    if arm.cor is None:
        return
    if arm.radius is not None:
        primitives.surface_sphere(node["fitted sphere"], arm.cor, arm.radius, SPHERE,
                                  SPHERE_OPACITY)
    primitives.marker(node["human COR"], arm.cor, COR_RADIUS, COR)
    if with_device:
        primitives.arrow(node["misalignment"], arm.kcf, arm.cor, COR, VECTOR_RADIUS)
        if arm.after is not None:
            primitives.marker(node["KCF origin (recommended)"], arm.after, KCF_RADIUS, AFTER)
            primitives.arrow(node["residual"], arm.after, arm.cor, AFTER, VECTOR_RADIUS)


def _draw_devices(scene: Scene, device: Device, setting: Setting | None,
                  recommended: Setting | None, readings: dict[Side, Readings]) -> None:
    draw_device(scene.root, "device (trial setting)", device,
                device_configuration(device, setting, readings))
    scene.legend.append(LegendEntry(f"device at the trial setting ({device.name})",
                                    (31, 89, 191), "square"))
    scene.legend.append(LegendEntry("KCF origin (the exo axes' meeting or closest point)", KCF))
    if recommended is not None:
        draw_device(scene.root, "device (recommended setting)", device,
                    device_configuration(device, recommended, readings),
                    colour=AFTER, opacity=AFTER_OPACITY,
                    joints=moved_joints(device, setting, recommended))
        scene.legend.append(LegendEntry("device at the recommended setting", AFTER, "square",
                                        AFTER_OPACITY))


def _finish(scene: Scene, extent: FloatArray, notes: Sequence[str]) -> Scene:
    lo = extent.min(axis=0)
    half = 0.5 * float(np.max(np.ptp(extent, axis=0)))
    scene.add_grid([scene.view.target[0], lo[1] - 0.01, scene.view.target[2]], half)
    scene.notes.extend(notes)
    return scene


def fit_scene(device: Device | None, side: Side | None, points_kcf: npt.ArrayLike,
              centre_kcf: npt.ArrayLike | None, radius: float | None, *,
              setting: Setting | None = None, recommended_setting: Setting | None = None,
              arm_readings: Readings | None = None, title: str | None = None,
              notes: Sequence[str] = ()) -> Scene:
    """A framed scene of one arm's COR fit.

    Args:
        device: the device; ``None`` draws the points and the fit alone, in the points' frame
            (taken as Y up), e.g. for a points file of unknown origin.
        side: the arm the points belong to (needed with a device).
        points_kcf: contact points (n, 3) in that arm's KCF at ``setting``, m.
        centre_kcf: the fitted COR (3,) in the same frame, m; components that are NaN
            (unobservable) or ``None`` leave the COR, sphere and vectors out, with a note.
        radius: the fitted sphere radius, m (``None``: no sphere).
        setting: the adjustment setting of the trial (SI; default: centred).
        recommended_setting: a recommended setting (SI): adds the "after" device, its KCF
            origin and the residual vector.
        arm_readings: ``(phi, theta, d_l)`` (rad, rad, m) to pose the drawn arm; default:
            at rest (link horizontal, pointing laterally), clear of the points.
        title: the legend's title (default: says which arm and how many points).
        notes: extra lines for the legend.

    Raises:
        VisualisationError: malformed arrays, or a device without a side.
        DeviceError: a setting the device rejects.
    """
    if device is not None and side is None:
        raise VisualisationError("a fit scene with a device needs the arm's side")
    arm = _arm(device, side, ArmFit(points_kcf, centre_kcf, radius), setting,
               recommended_setting)
    extent = _extent(arm)
    name = f"{side} arm" if side is not None else "points"
    scene = Scene.framed(View.fit(extent, shoulder_direction(side)),
                         title or f"COR fit — {name}, {len(arm.points)} contact points")
    if device is not None and side is not None:
        _draw_devices(scene, device, setting, recommended_setting,
                      {side: arm_readings} if arm_readings is not None else {})
    _draw_arm(scene.root, arm, device is not None)
    scene.legend.append(LegendEntry(f"contact points (n = {len(arm.points)})", POINTS))
    if arm.cor is None:
        scene.notes.append("COR not fully observable: no centre, sphere or vector drawn")
        return _finish(scene, extent, notes)
    if arm.radius is not None:
        scene.legend.append(LegendEntry(f"fitted sphere, r = {arm.radius * 1e3:.1f} mm", SPHERE,
                                        "square", 0.5))
    scene.legend.append(LegendEntry("human COR (fitted centre)", COR))
    if device is not None:
        mis = float(np.linalg.norm(arm.cor - arm.kcf))
        scene.legend.append(LegendEntry(f"misalignment KCF → COR: {mis * 1e3:.1f} mm", COR,
                                        "line"))
        if arm.after is not None:
            res = float(np.linalg.norm(arm.cor - arm.after))
            scene.legend.append(LegendEntry(
                f"after adjustment: KCF origin, residual {res * 1e3:.1f} mm", AFTER, "line"))
    return _finish(scene, extent, notes)


def bilateral_fit_scene(device: Device, fits: Mapping[Side, ArmFit | Any], *,
                        setting: Setting | None = None,
                        recommended_setting: Setting | None = None, title: str | None = None,
                        notes: Sequence[str] = ()) -> Scene:
    """A framed scene of both arms' fits on one device (a bilateral recommendation).

    Args:
        device: the device.
        fits: side → :class:`ArmFit` (or a :class:`~exodesign.cor.CorFit`), in that side's KCF
            at ``setting``.
        setting: the setting of the trials (SI; default: centred).
        recommended_setting: the recommended setting (the shared axes serve both sides).
        title: the legend's title.
        notes: extra lines for the legend.

    Raises:
        VisualisationError: no fit, an unknown side, malformed arrays.
        DeviceError: a setting the device rejects.
    """
    if not fits or any(s not in SIDES for s in fits):
        raise VisualisationError(f"fits must map 'right' and/or 'left' to fits, got "
                                 f"{sorted(map(str, fits))}")
    arms = {s: _arm(device, s, f if isinstance(f, ArmFit) else arm_fit(f), setting,
                    recommended_setting) for s, f in fits.items()}
    extent = np.vstack([_extent(a) for a in arms.values()])
    sides = " and ".join(arms)
    scene = Scene.framed(View.fit(extent, shoulder_direction(None)),
                         title or f"COR fits — {sides} arm{'s' if len(arms) > 1 else ''}")
    _draw_devices(scene, device, setting, recommended_setting, {})
    scene.legend.append(LegendEntry("contact points", POINTS))
    scene.legend.append(LegendEntry("fitted sphere", SPHERE, "square", 0.5))
    scene.legend.append(LegendEntry("human COR (fitted centre)", COR))
    for s, arm in arms.items():
        _draw_arm(scene.root[f"{s} arm"], arm, True)
        if arm.cor is None:
            scene.legend.append(LegendEntry(f"{s}: COR not fully observable "
                                            f"({len(arm.points)} points)", COR, "line"))
            continue
        text = f"{s}: misalignment {np.linalg.norm(arm.cor - arm.kcf) * 1e3:.1f} mm"
        if arm.after is not None:
            text += f" → {np.linalg.norm(arm.cor - arm.after) * 1e3:.1f} mm after adjustment"
        scene.legend.append(LegendEntry(text, COR if arm.after is None else AFTER, "line"))
    return _finish(scene, extent, notes)
