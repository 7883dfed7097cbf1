"""Framing a scene for a person: upright, camera on the content, light background.

meshcat's world has +Z up and its default camera sits 3 m away looking at the world origin,
so a 40 cm shoulder exoskeleton is a speck lying on its back. Every exodesign scene is drawn
under one root node whose transform maps the device's ``torso`` frame (X anterior, Y superior,
Z to the right) into meshcat's world, ``torso Y → meshcat Z``:

    meshcat = R · torso,   R = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]   (+90° about X)

The camera is then aimed at the content. meshcat's orbit controls look at, and turn about,
meshcat's world origin (three.js ``lookAt`` takes a world point), so the root transform also
moves the view's target to the world origin, and the camera
(``/Cameras/default/rotated/<object>``, whose frame is meshcat's world turned +90° about X,
Y up) is placed at the eye relative to it. Everything is scene state, so the framing holds in
the live viewer and in the static HTML alike.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from exodesign.device import Side
from exodesign.exceptions import VisualisationError
from exodesign.typing import FloatArray
from exodesign.viz.palette import BACKGROUND_BOTTOM, BACKGROUND_TOP, unit
from exodesign.viz.plumbing._meshcat import meshcat

#: Rotation (3, 3) from torso coordinates to meshcat world coordinates.
TORSO_TO_MESHCAT = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
#: meshcat's camera frame ``rotated`` relative to ``/Cameras/default``: +90° about X.
_CAMERA_ROTATED = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
#: The name of the root node under which every scene draws (torso frame).
ROOT = "exodesign"
#: Up in the torso frame.
_UP = np.array([0.0, 1.0, 0.0])
#: How far left of the view's centre the content is moved, in half-heights of the view.
LEGEND_SHIFT = 0.3


def shoulder_direction(side: Side | None) -> FloatArray:
    """Unit direction (torso frame) from the content to the eye for one arm's shoulder.

    In front of the wearer, above, and out to the side of the arm (both arms: in front,
    a little to the right).
    """
    lateral = {"right": 0.5, "left": -0.5, None: 0.3}[side]
    d = np.array([1.0, 0.7, lateral])
    return d / np.linalg.norm(d)


@dataclass(frozen=True)
class View:
    """Where the camera looks from and at, in the torso frame (m, degrees).

    Attributes:
        target: the point the camera looks at and orbits about, (3,) m.
        direction: unit vector from the target towards the eye, (3,).
        distance: eye-to-target distance, m.
        fov_deg: vertical field of view, degrees.
    """

    target: FloatArray
    direction: FloatArray
    distance: float
    fov_deg: float = 30.0

    def __post_init__(self) -> None:
        t = np.asarray(self.target, dtype=float).reshape(3)
        d = np.asarray(self.direction, dtype=float).reshape(3)
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(d)) and np.linalg.norm(d) > 0):
            raise VisualisationError(f"camera target {t} and direction {d} must be finite, "
                                     f"the direction non-zero")
        if not (math.isfinite(self.distance) and self.distance > 0):
            raise VisualisationError(f"camera distance must be > 0, got {self.distance}")
        # Rounded (1 nm, 1e-12) so that the last bits of the arithmetic that framed the view,
        # which may differ between runs, never change the scene's bytes.
        object.__setattr__(self, "target", np.round(t, 9) + 0.0)
        object.__setattr__(self, "direction", np.round(d / np.linalg.norm(d), 12) + 0.0)
        object.__setattr__(self, "distance", round(float(self.distance), 9))

    @property
    def eye(self) -> FloatArray:
        """The camera position in the torso frame, m."""
        return self.target + self.distance * self.direction

    @classmethod
    def fit(cls, points: npt.ArrayLike, direction: npt.ArrayLike, *, fov_deg: float = 30.0,
            margin: float = 1.6, min_radius: float = 0.05, shift: float = LEGEND_SHIFT) -> View:
        """A view that keeps every point (n, 3, torso frame, m) in the picture.

        The distance puts the sphere around the points' bounding box (radius at least
        ``min_radius``) inside the vertical field of view, with ``margin``. The target is the
        box's centre, moved left on screen by ``shift`` of the half-height of the view, so the
        content sits right of the legend panel (top left).

        Raises:
            VisualisationError: no finite point.
        """
        P = np.asarray(points, dtype=float).reshape(-1, 3)
        P = P[np.all(np.isfinite(P), axis=1)]
        if P.size == 0:
            raise VisualisationError("no finite point to frame the camera on")
        lo, hi = P.min(axis=0), P.max(axis=0)
        centre = 0.5 * (lo + hi)
        radius = max(float(np.max(np.linalg.norm(P - centre, axis=1))), min_radius)
        distance = margin * radius / math.sin(math.radians(fov_deg) / 2.0)
        d = np.asarray(direction, dtype=float)
        right = np.cross(-d, _UP)
        if np.linalg.norm(right) > 1e-9:
            half_height = distance * math.tan(math.radians(fov_deg) / 2.0)
            centre = centre - shift * half_height * right / np.linalg.norm(right)
        return cls(centre, d, distance, fov_deg)


def frame(vis: meshcat.Visualizer, view: View) -> meshcat.Visualizer:
    """Set up a scene: light background, meshcat's own grid and axes off, camera on ``view``.

    Returns:
        The root node (torso frame) to draw the content under.
    """
    # meshcat's viewer takes the background colours as 0..1 floats.
    vis["/Background"].set_property("top_color", list(unit(BACKGROUND_TOP)))
    vis["/Background"].set_property("bottom_color", list(unit(BACKGROUND_BOTTOM)))
    vis["/Grid"].set_property("visible", False)
    vis["/Axes"].set_property("visible", False)
    root = vis[ROOT]
    T = np.eye(4)
    T[:3, :3] = TORSO_TO_MESHCAT
    T[:3, 3] = -TORSO_TO_MESHCAT @ view.target
    root.set_transform(T)
    offset = TORSO_TO_MESHCAT @ (view.eye - view.target)
    camera = vis["/Cameras/default/rotated/<object>"]
    camera.set_property("position", [float(v) for v in _CAMERA_ROTATED.T @ offset])
    camera.set_property("fov", float(view.fov_deg))
    return root
