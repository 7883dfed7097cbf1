"""Drawing primitives on a meshcat node: markers, point clouds, arrows, tubes, surfaces, grids.

Every function takes a meshcat ``Visualizer`` node and coordinates in the frame of that node
(the scenes draw under a root node whose frame is the device's ``torso`` frame), in metres.
Markers, arrows and tubes are unlit (``MeshBasicMaterial``): their on-screen colour is exactly
their palette colour, whatever the light.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from exodesign.typing import FloatArray
from exodesign.viz.palette import RGB, hex_int, unit
from exodesign.viz.plumbing._meshcat import meshcat, mg


def _flat(colour: RGB, opacity: float = 1.0, *, on_top: bool = False) -> mg.MeshBasicMaterial:
    """An unlit material; ``on_top`` draws it over everything (no depth test).

    On-top marks are flagged transparent so three.js draws them after every opaque object.
    """
    if on_top:
        return mg.MeshBasicMaterial(color=hex_int(colour), opacity=float(opacity),
                                    transparent=True, depthTest=False, depthWrite=False)
    return mg.MeshBasicMaterial(color=hex_int(colour), opacity=float(opacity))


def translation(p: npt.ArrayLike) -> FloatArray:
    """The 4×4 homogeneous translation by ``p`` (3,)."""
    T = np.eye(4)
    T[:3, 3] = np.asarray(p, dtype=float).reshape(3)
    return T


def y_to(direction: npt.ArrayLike) -> FloatArray:
    """A rotation (3, 3) taking the unit Y axis to the unit vector along ``direction``.

    meshcat (three.js) cylinders and cones stand along their local Y axis.
    """
    d = np.asarray(direction, dtype=float).reshape(3)
    d = d / np.linalg.norm(d)
    y = np.array([0.0, 1.0, 0.0])
    c = float(y @ d)
    if c < -1.0 + 1e-12:
        return np.diag([1.0, -1.0, -1.0])
    k = np.cross(y, d)
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + K + K @ K / (1.0 + c)


def marker(node: meshcat.Visualizer, centre: npt.ArrayLike, radius: float, colour: RGB,
           opacity: float = 1.0, *, on_top: bool = True) -> None:
    """An unlit sphere of ``radius`` (m) at ``centre``.

    By default it shows through anything in front of it: a marker inside the device's joint
    housing stays in sight.
    """
    node.set_object(mg.Sphere(float(radius)), _flat(colour, opacity, on_top=on_top))
    node.set_transform(translation(centre))


def surface_sphere(node: meshcat.Visualizer, centre: npt.ArrayLike, radius: float,
                   colour: RGB, opacity: float) -> None:
    """A translucent, lit sphere surface (front faces only, so what is inside stays clear)."""
    material = mg.MeshLambertMaterial(color=hex_int(colour), opacity=float(opacity), side=0,
                                      depthWrite=False)
    node.set_object(mg.Sphere(float(radius)), material)
    node.set_transform(translation(centre))


def point_cloud(node: meshcat.Visualizer, points: npt.ArrayLike, colour: RGB,
                size: float) -> None:
    """Points (n, 3) drawn as squares of ``size`` (m, shrinking with distance)."""
    P = np.asarray(points, dtype=np.float32).reshape(-1, 3)
    # meshcat's points material always takes per-vertex colours (0..1 floats).
    C = np.tile(np.asarray(unit(colour), dtype=np.float32), (len(P), 1))
    node.set_object(mg.Points(mg.PointsGeometry(P.T, C.T), mg.PointsMaterial(size=float(size))))
    node.set_transform(np.eye(4))


def arrow(node: meshcat.Visualizer, start: npt.ArrayLike, end: npt.ArrayLike, colour: RGB,
          radius: float, *, on_top: bool = True) -> None:
    """An arrow from ``start`` to ``end``: a shaft of ``radius`` (m) and a cone head.

    By default it shows through anything in front of it. Arrows shorter than their head are
    drawn as a head only.
    """
    a = np.asarray(start, dtype=float).reshape(3)
    b = np.asarray(end, dtype=float).reshape(3)
    v = b - a
    length = float(np.linalg.norm(v))
    if length < 1e-9:
        return
    head = min(6.0 * radius, length)
    shaft = length - head
    R = y_to(v)
    if shaft > 1e-9:
        T = translation(a + v * (0.5 * shaft / length))
        T[:3, :3] = R
        node["shaft"].set_object(mg.Cylinder(shaft, radius), _flat(colour, on_top=on_top))
        node["shaft"].set_transform(T)
    T = translation(a + v * ((shaft + 0.5 * head) / length))
    T[:3, :3] = R
    node["head"].set_object(mg.Cylinder(head, radius=0.0, radiusTop=0.0,
                                        radiusBottom=2.5 * radius),
                           _flat(colour, on_top=on_top))
    node["head"].set_transform(T)


def tube_mesh(segments: npt.ArrayLike, radius: float) -> mg.TriangularMeshGeometry:
    """One triangle mesh of square-section tubes along ``segments`` (m, 2, 3).

    WebGL draws lines one pixel wide whatever the requested width; tubes keep box edges
    readable at any zoom.
    """
    S = np.asarray(segments, dtype=float).reshape(-1, 2, 3)
    vertices: list[FloatArray] = []
    faces: list[npt.NDArray[np.int64]] = []
    for a, b in S:
        d = b - a
        n = float(np.linalg.norm(d))
        if n < 1e-12:
            continue
        d = d / n
        helper = np.array([1.0, 0.0, 0.0]) if abs(d[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        u = np.cross(d, helper)
        u /= np.linalg.norm(u)
        w = np.cross(d, u)
        ring = [radius * (u + w), radius * (u - w), radius * (-u - w), radius * (-u + w)]
        base = 8 * len(vertices)
        vertices.append(np.array([a + r for r in ring] + [b + r for r in ring]))
        for k in range(4):
            k1 = (k + 1) % 4
            faces.append(np.array([[k, k1, k1 + 4], [k, k1 + 4, k + 4]]) + base)
    V = np.concatenate(vertices) if vertices else np.zeros((0, 3))
    F = np.concatenate(faces) if faces else np.zeros((0, 3), dtype=np.int64)
    return mg.TriangularMeshGeometry(V, F)


def tubes(node: meshcat.Visualizer, segments: npt.ArrayLike, colour: RGB, radius: float,
          opacity: float = 1.0) -> None:
    """Unlit tubes along ``segments`` (m, 2, 3), one meshcat object."""
    node.set_object(tube_mesh(segments, radius), _flat(colour, opacity))
    node.set_transform(np.eye(4))


def faces(node: meshcat.Visualizer, vertices: npt.ArrayLike, quads: Sequence[Sequence[int]],
          colour: RGB, opacity: float) -> None:
    """Translucent, unlit quadrilaterals (indices into ``vertices`` (n, 3), in order)."""
    V = np.asarray(vertices, dtype=float).reshape(-1, 3)
    tris = [(q[0], q[1], q[2]) for q in quads] + [(q[0], q[2], q[3]) for q in quads]
    material = mg.MeshBasicMaterial(color=hex_int(colour), opacity=float(opacity), side=2,
                                    depthWrite=False)
    node.set_object(mg.TriangularMeshGeometry(V, np.array(tris, dtype=np.int64)), material)
    node.set_transform(np.eye(4))


def grid(node: meshcat.Visualizer, centre: npt.ArrayLike, half_extent: float, spacing: float,
         colour: RGB, axis_colour: RGB) -> None:
    """A square grid in the horizontal (torso X–Z) plane through ``centre``.

    Lines every ``spacing`` (m) out to ``half_extent`` (m) either side of ``centre``, snapped
    to multiples of ``spacing`` in torso coordinates so the lines mark round numbers; the two
    lines through ``centre``'s snapped position are drawn in ``axis_colour``.
    """
    c = np.asarray(centre, dtype=float).reshape(3)
    n = int(np.ceil(half_extent / spacing))
    x0 = round(c[0] / spacing) * spacing
    z0 = round(c[2] / spacing) * spacing
    ticks = np.arange(-n, n + 1) * spacing
    lo, hi = -n * spacing, n * spacing
    minor: list[list[list[float]]] = []
    major: list[list[list[float]]] = []
    for t in ticks:
        target = major if abs(t) < 1e-12 else minor
        target.append([[x0 + t, c[1], z0 + lo], [x0 + t, c[1], z0 + hi]])
        target.append([[x0 + lo, c[1], z0 + t], [x0 + hi, c[1], z0 + t]])
    for name, lines, col in (("lines", minor, colour), ("axes", major, axis_colour)):
        P = np.asarray(lines, dtype=np.float32).reshape(-1, 3)
        node[name].set_object(mg.LineSegments(mg.PointsGeometry(P.T),
                                              mg.LineBasicMaterial(color=hex_int(col))))
        node[name].set_transform(np.eye(4))
