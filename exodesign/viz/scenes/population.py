"""The scene of a population: shoulder CORs around the KCF, the adjustment box, a redesign.

Each shoulder COR of the population (torso frame) is a point; the adjustment box of an arm
(:mod:`exodesign.viz.boxes`) is every KCF origin its ranges reach. A shoulder is accommodated
when the box comes within the tolerance of it, so the picture shows at a glance which
shoulders a range leaves out and how a redesigned box changes that.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from exodesign.device import SIDES, Device, Setting, Side
from exodesign.exceptions import VisualisationError
from exodesign.viz.boxes import AdjustmentBox, adjustment_box
from exodesign.viz.palette import (
    ACCOMMODATED,
    BOX,
    CONTEXT_OPACITY,
    KCF,
    LEFT,
    NOT_ACCOMMODATED,
    REDESIGN,
    RGB,
    RIGHT,
    LegendEntry,
)
from exodesign.viz.plumbing import primitives
from exodesign.viz.plumbing.framing import View, shoulder_direction
from exodesign.viz.scenes.device import device_configuration, draw_device
from exodesign.viz.scenes.scene import Scene

POINT_SIZE = 0.0045
EDGE_RADIUS = 0.0009
FACE_OPACITY = 0.07
KCF_RADIUS = 0.004


def _draw_box(scene: Scene, name: str, box: AdjustmentBox, colour: RGB) -> None:
    node = scene.root[name]
    if len(box.edges):
        primitives.tubes(node["edges"], box.segments, colour, EDGE_RADIUS)
    if len(box.quads):
        primitives.faces(node["faces"], box.corners, box.quads, colour, FACE_OPACITY)


def _extent_mm(box: AdjustmentBox) -> str:
    size = (box.upper - box.lower) * 1e3
    return " × ".join(f"{v:.0f}" for v in size) + " mm"


def population_scene(device: Device, cors_torso: npt.ArrayLike, sides: Sequence[str], *,
                     ranges: Mapping[str, tuple[float, float]] | Any = None,
                     accommodated: npt.ArrayLike | None = None, side: Side | None = None,
                     setting: Setting | None = None, title: str | None = None,
                     notes: Sequence[str] = ()) -> Scene:
    """A framed scene of a population's shoulder CORs and the adjustment boxes.

    Args:
        device: the device.
        cors_torso: shoulder CORs (n, 3) in the torso frame, m.
        sides: the side of each COR, ``right`` or ``left`` (n,).
        ranges: redesigned ranges ``{axis: (lo, hi)}`` (SI) or a redesign's ``Ranges``; adds
            the redesigned boxes.
        accommodated: (n,) booleans, whether each shoulder is accommodated with the device's
            current ranges; colours the points by it (else by side).
        side: show one arm only (camera on that shoulder); ``None`` shows both.
        setting: the setting the device is drawn at (default: centred).
        title: the legend's title.
        notes: extra lines for the legend.

    Raises:
        VisualisationError: malformed arrays or sides; no COR of the shown side.
        DeviceError: an unknown axis in ``ranges`` or a bad setting.
    """
    C = np.asarray(cors_torso, dtype=float)
    if C.ndim != 2 or C.shape[1] != 3 or not np.all(np.isfinite(C)):
        raise VisualisationError(f"population CORs must be a finite (n, 3) array of metres, "
                                 f"got shape {C.shape}")
    S = np.asarray([str(s) for s in sides])
    if S.shape != (len(C),) or not np.all(np.isin(S, SIDES)):
        raise VisualisationError(f"sides must be {len(C)} values 'right' or 'left'")
    acc = None
    if accommodated is not None:
        acc = np.asarray(accommodated, dtype=bool).reshape(-1)
        if acc.shape != (len(C),):
            raise VisualisationError(f"accommodated must have {len(C)} entries, got {acc.size}")
    shown: tuple[Side, ...] = device.sides if side is None else (device.require_side(side),)
    keep = np.isin(S, shown)
    if not keep.any():
        raise VisualisationError(f"no COR of the {' or '.join(shown)} side to show")

    boxes = {s: adjustment_box(device, s) for s in shown}
    new_boxes = {s: adjustment_box(device, s, ranges) for s in shown} if ranges else {}
    origins = device.kcf_origin(setting)
    frame_pts = [C[keep]] + [b.corners for b in (*boxes.values(), *new_boxes.values())]
    view = View.fit(np.vstack(frame_pts), shoulder_direction(side), min_radius=0.04)
    n_sub = int(keep.sum())
    scene = Scene.framed(view, title or f"Population — {n_sub} shoulders "
                         f"({' and '.join(shown)})")
    root = scene.root

    draw_device(root, "device (context)", device, device_configuration(device, setting),
                opacity=CONTEXT_OPACITY)
    for s in shown:
        pick = keep & (S == s)
        if acc is not None:
            for flag, colour, word in ((True, ACCOMMODATED, "accommodated"),
                                       (False, NOT_ACCOMMODATED, "not accommodated")):
                sel = pick & (acc == flag)
                if sel.any():
                    primitives.point_cloud(root[f"{s} shoulders {word}"], C[sel], colour,
                                           POINT_SIZE)
        elif pick.any():
            primitives.point_cloud(root[f"{s} shoulders"], C[pick], RIGHT if s == "right"
                                   else LEFT, POINT_SIZE)
        _draw_box(scene, f"{s} adjustment box", boxes[s], BOX)
        if s in new_boxes:
            _draw_box(scene, f"{s} redesigned box", new_boxes[s], REDESIGN)
        primitives.marker(root[f"{s} KCF origin"], origins[s], KCF_RADIUS, KCF)

    if acc is not None:
        k = int((acc & keep).sum())
        scene.legend.append(LegendEntry(f"accommodated shoulders ({k} of {n_sub})",
                                        ACCOMMODATED))
        scene.legend.append(LegendEntry(f"not accommodated ({n_sub - k})", NOT_ACCOMMODATED))
    else:
        for s, colour in (("right", RIGHT), ("left", LEFT)):
            if s in shown and (keep & (S == s)).any():
                scene.legend.append(LegendEntry(f"{s} shoulder CORs "
                                                f"(n = {int((keep & (S == s)).sum())})", colour))
    first = boxes[shown[0]]
    scene.legend.append(LegendEntry(f"adjustment box (current ranges) {_extent_mm(first)}",
                                    BOX, "line"))
    if new_boxes:
        scene.legend.append(LegendEntry(
            f"redesigned box {_extent_mm(new_boxes[shown[0]])}", REDESIGN, "line"))
    scene.legend.append(LegendEntry("KCF origin at the device's setting", KCF))
    scene.legend.append(LegendEntry("device (translucent, for context)", (31, 89, 191),
                                    "square", CONTEXT_OPACITY))
    lo = np.vstack(frame_pts).min(axis=0)
    half = 0.6 * float(np.max(np.ptp(np.vstack(frame_pts), axis=0)))
    scene.add_grid([view.target[0], lo[1] - 0.005, view.target[2]], half)
    scene.notes.append("box sizes: anterior × up × lateral (torso X × Y × Z)")
    scene.notes.extend(notes)
    return scene
