"""meshcat scenes: the in-process window, framing, fit and population scenes, static HTML."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
import umsgpack

from exodesign.exceptions import DeviceError, VisualisationError
from exodesign.viz import View, adjustment_box, fit_scene, population_scene
from exodesign.viz.plumbing.framing import TORSO_TO_MESHCAT, shoulder_direction
from exodesign.viz.plumbing.primitives import tube_mesh, y_to
from exodesign.viz.plumbing.window import visualizer
from exodesign.viz.scenes.device import moved_joints

COR = np.array([0.030, -0.025, 0.025])        # human COR in the right KCF, m
RADIUS = 0.17


def _sphere_points(device, cor=COR, n=12):
    phi, theta = np.meshgrid(np.linspace(-0.2, 1.0, n), np.linspace(-0.2, 1.0, n))
    u = np.stack([np.cos(phi) * np.sin(theta), np.sin(phi), np.cos(phi) * np.cos(theta)], -1)
    sphere = cor + RADIUS * u.reshape(-1, 3)
    return device.contact_points("right", *device.readings("right", sphere))


def _tree(scene):
    return scene.vis.window.bridge.tree


def _has(scene, path):
    node = _tree(scene)
    for part in ("meshcat", *path.split("/")):
        if part not in node:
            return False
        node = node[part]
    return True


def _node(scene, path, absolute=False):
    node = _tree(scene)
    for part in (() if absolute else ("meshcat",)) + tuple(path.strip("/").split("/")):
        assert part in node, f"no node {path!r} (missing {part!r})"
        node = node[part]
    return node


def _matrix(node):
    return np.array(umsgpack.unpackb(node.transform)["matrix"]).reshape(4, 4).T


def _properties(node):
    return {d["property"]: d["value"] for d in map(umsgpack.unpackb, node.properties)}


def _object(node):
    """The three.js JSON of a node's object: ``geometries``, ``materials``, ``object``."""
    return umsgpack.unpackb(node.object)["object"]


@pytest.fixture(scope="module")
def scene(device):
    return fit_scene(device, "right", _sphere_points(device), COR, RADIUS)


# ------------------------------------------------------------------------------ window
def test_same_scene_gives_the_same_bytes(device):
    a = fit_scene(device, "right", _sphere_points(device), COR, RADIUS).static_html()
    b = fit_scene(device, "right", _sphere_points(device), COR, RADIUS).static_html()
    assert a == b


def test_static_html_is_self_contained(scene):
    html = scene.static_html()
    assert "<script src" not in html and 'fetch("http' not in html
    assert html.count('fetch("data:application/octet-binary;base64,') > 20
    assert "new MeshCat.Viewer" in html


def test_window_rejects_what_meshcat_rejects():
    vis = visualizer()

    class Bogus:
        def lower(self):
            return {"type": "bogus", "path": "/x"}

    with pytest.raises(RuntimeError, match="bogus"):
        vis.window.send(Bogus())


# ------------------------------------------------------------------------------ framing
def test_root_maps_torso_y_to_meshcat_z_and_target_to_the_origin(scene):
    T = _matrix(_node(scene, "exodesign"))
    assert np.allclose(T[:3, :3] @ [0, 1, 0], [0, 0, 1])       # torso up → meshcat up
    assert np.allclose(T[:3, :3] @ [1, 0, 0], [1, 0, 0])       # anterior stays X
    assert np.isclose(np.linalg.det(T[:3, :3]), 1.0)
    assert np.allclose(T[:3, :3] @ scene.view.target + T[:3, 3], 0.0)


def test_camera_is_at_the_eye_relative_to_the_target(scene):
    props = _properties(_node(scene, "/Cameras/default/rotated/<object>", absolute=True))
    position = np.array(props["position"])
    assert props["fov"] == pytest.approx(scene.view.fov_deg)
    # the camera frame 'rotated' is meshcat's world turned +90° about X
    rot = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]])
    world = rot @ position
    assert np.allclose(world, TORSO_TO_MESHCAT @ (scene.view.eye - scene.view.target))
    assert np.linalg.norm(position) == pytest.approx(scene.view.distance)
    background = _properties(_node(scene, "/Background", absolute=True))
    assert all(0.8 < c <= 1.0 for c in background["top_color"])
    assert _properties(_node(scene, "/Grid", absolute=True)) == {"visible": False}


def test_view_fit_keeps_every_point_in_the_field_of_view():
    rng = np.random.default_rng(3)
    P = rng.normal(size=(200, 3)) * [0.1, 0.05, 0.2] + [0.1, 0.3, 0.2]
    view = View.fit(P, shoulder_direction("left"), shift=0.0)
    rays = P - view.eye
    axis = view.target - view.eye
    angle = np.degrees(np.arccos(rays @ axis / np.linalg.norm(rays, axis=1)
                                 / np.linalg.norm(axis)))
    assert angle.max() < view.fov_deg / 2
    assert shoulder_direction("left")[2] < 0 < shoulder_direction("right")[2]
    with pytest.raises(VisualisationError):
        View.fit(np.full((3, 3), np.nan), [1, 0, 0])


def test_y_to_rotates_the_y_axis_onto_any_direction():
    for d in ([1, 2, 3], [0, -1, 0], [0, 1, 0], [-1, 0, 1e-9]):
        R = y_to(d)
        assert np.allclose(R @ [0, 1, 0], np.asarray(d) / np.linalg.norm(d))
        assert np.allclose(R.T @ R, np.eye(3)) and np.isclose(np.linalg.det(R), 1)


def test_tube_mesh_has_eight_vertices_and_faces_per_segment():
    seg = np.array([[[0, 0, 0], [0.1, 0, 0]], [[0, 0, 0], [0, 0, 0.05]], [[1, 1, 1], [1, 1, 1]]])
    mesh = tube_mesh(seg, 0.002)
    assert mesh.vertices.shape == (16, 3) and mesh.faces.shape == (16, 3)
    d = np.linalg.norm(mesh.vertices[:8, 1:], axis=1)       # first tube lies along X
    assert np.allclose(d, 0.002 * math.sqrt(2))


# ------------------------------------------------------------------------------ fit scene
def test_fit_scene_places_cor_points_and_vector_in_the_torso_frame(device, scene):
    kcf = device.kcf_origin()["right"]
    assert np.allclose(_matrix(_node(scene, "exodesign/human COR"))[:3, 3], kcf + COR)
    assert np.allclose(_matrix(_node(scene, "exodesign/KCF origin (trial setting)"))[:3, 3], kcf)
    pts = _object(_node(scene, "exodesign/contact points"))
    assert pts["object"]["type"] == "Points"
    geom = pts["geometries"][0]
    xyz = np.frombuffer(geom["data"]["attributes"]["position"]["array"].data, np.float32)
    assert np.allclose(xyz.reshape(-1, 3), _sphere_points(device) + kcf, atol=1e-6)
    shaft = _matrix(_node(scene, "exodesign/misalignment/shaft"))
    direction = shaft[:3, :3] @ [0, 1, 0]
    assert np.allclose(direction, COR / np.linalg.norm(COR))
    sphere = _object(_node(scene, "exodesign/fitted sphere"))
    assert sphere["geometries"][0]["radius"] == pytest.approx(RADIUS)
    assert sphere["materials"][0]["transparent"] is True
    assert _has(scene, "exodesign/device (trial setting)/visuals/interface_right_0")
    assert _has(scene, "exodesign/grid/lines")


def test_fit_scene_legend_names_what_is_drawn_with_values(scene):
    labels = [e.label for e in scene.legend]
    assert f"misalignment KCF → COR: {np.linalg.norm(COR) * 1e3:.1f} mm" in labels
    assert f"fitted sphere, r = {RADIUS * 1e3:.1f} mm" in labels
    assert "contact points (n = 144)" in labels
    html = scene.static_html()
    assert "exodesign-legend" in html and "misalignment KCF → COR" in html
    assert f"<title>{scene.title}</title>" in html
    assert "exodesign-legend" not in scene.static_html(legend=False)


def test_recommended_setting_adds_a_ghost_of_what_moves_and_the_residual(device):
    rec = {"width_right": 0.02, "depth_right": 0.02}
    s = fit_scene(device, "right", _sphere_points(device), COR, RADIUS, recommended_setting=rec)
    after = device.kcf_origin(rec)["right"]
    assert np.allclose(_matrix(_node(s, "exodesign/KCF origin (recommended)"))[:3, 3], after)
    assert _has(s, "exodesign/device (recommended setting)/visuals/interface_right_0")
    assert not _has(s, "exodesign/device (recommended setting)/visuals/torso_0")
    assert not _has(s, "exodesign/device (recommended setting)/visuals/interface_left_0")
    res = np.linalg.norm(device.kcf_origin()["right"] + COR - after) * 1e3
    assert any(f"residual {res:.1f} mm" in e.label for e in s.legend)
    ghost = _object(_node(s, "exodesign/device (recommended setting)/visuals/interface_right_0"))
    assert ghost["materials"][0]["opacity"] == pytest.approx(0.35)


def test_moved_joints_are_the_changed_axes_and_what_they_carry(device):
    m = device.model
    moved = {m.names[j] for j in moved_joints(device, None, {"width_left": 0.01})}
    assert moved == {"width_left", "depth_left", "theta_left", "phi_left", "slide_left"}
    assert moved_joints(device, None, None) == set()
    assert len(moved_joints(device, None, {"height": 0.01})) == m.njoints - 1


def test_bilateral_scene_draws_both_arms_and_one_device(device):
    from exodesign.viz import ArmFit, bilateral_fit_scene

    left_cor = np.array([0.02, -0.03, -0.03])
    phi, theta = np.meshgrid(np.linspace(-0.2, 1.0, 8), np.linspace(-0.2, 1.0, 8))
    u = np.stack([np.cos(phi) * np.sin(theta), np.sin(phi), -np.cos(phi) * np.cos(theta)], -1)
    sphere = left_cor + RADIUS * u.reshape(-1, 3)
    left = device.contact_points("left", *device.readings("left", sphere))
    rec = {"width_right": 0.02, "width_left": -0.01}
    s = bilateral_fit_scene(device, {"right": ArmFit(_sphere_points(device), COR, RADIUS),
                                     "left": ArmFit(left, left_cor, RADIUS)},
                            recommended_setting=rec)
    o = device.kcf_origin()
    for side, cor in (("right", COR), ("left", left_cor)):
        assert np.allclose(_matrix(_node(s, f"exodesign/{side} arm/human COR"))[:3, 3],
                           o[side] + cor)
        after = device.kcf_origin(rec)[side]
        res = np.linalg.norm(o[side] + cor - after) * 1e3
        assert any(e.label == f"{side}: misalignment {np.linalg.norm(cor) * 1e3:.1f} mm → "
                   f"{res:.1f} mm after adjustment" for e in s.legend)
    assert _has(s, "exodesign/device (recommended setting)/visuals/interface_left_0")
    assert not _has(s, "exodesign/device (recommended setting)/visuals/torso_0")
    with pytest.raises(VisualisationError, match="fits must map"):
        bilateral_fit_scene(device, {"up": ArmFit(left, left_cor, RADIUS)})


def test_unobservable_centre_leaves_the_cor_out_with_a_note(device):
    s = fit_scene(device, "right", _sphere_points(device), [0.03, np.nan, 0.02], RADIUS)
    assert not _has(s, "exodesign/human COR") and not _has(s, "exodesign/misalignment")
    assert any("not fully observable" in n for n in s.notes)


def test_points_without_device_are_drawn_in_their_own_frame(device):
    P = _sphere_points(device)
    s = fit_scene(None, None, P, COR, RADIUS)
    assert np.allclose(_matrix(_node(s, "exodesign/human COR"))[:3, 3], COR)
    assert not _has(s, "exodesign/device (trial setting)")


@pytest.mark.parametrize(("points", "side", "message"), [
    (np.zeros((4, 2)), "right", r"\(n, 3\)"),
    (np.full((4, 3), np.nan), "right", "non-finite"),
    (np.zeros((4, 3)), None, "side"),
])
def test_fit_scene_rejects_bad_input(device, points, side, message):
    with pytest.raises(VisualisationError, match=message):
        fit_scene(device, side, points, COR, RADIUS)


# ------------------------------------------------------------------------------ boxes
def test_adjustment_box_of_the_default_device_is_its_slider_ranges(device):
    o = device.kcf_origin()["right"]
    box = adjustment_box(device, "right")
    assert box.axes == ("height", "width_right", "depth_right")
    half = np.array([0.020, 0.030, 0.020])
    assert np.allclose(box.lower, o - half) and np.allclose(box.upper, o + half)
    assert len(box.corners) == 8 and len(box.edges) == 12 and len(box.quads) == 6
    for i, j in box.edges:                            # an edge moves along one axis only
        assert np.count_nonzero(np.abs(box.corners[i] - box.corners[j]) > 1e-12) == 1
    # affine: corners are o(q0) + J (q - q0)
    J = device.kcf_jacobian()["right"]
    q0 = device.setting_vector()
    for k, corner in enumerate(box.corners):
        q = q0.copy()
        for bit, name in enumerate(box.axes):
            a = device.axis(name)
            q[device.axis_names.index(name)] = a.upper if k >> bit & 1 else a.lower
        assert np.allclose(corner, o + J @ (q - q0))


def test_redesigned_box_may_exceed_the_urdf_limits(device):
    o = device.kcf_origin()["left"]
    box = adjustment_box(device, "left", {"height": (-0.06, 0.07), "width_left": (0.0, 0.0)})
    assert box.axes == ("height", "depth_left")            # the empty range drops out
    assert np.allclose(box.lower[1], o[1] - 0.06) and np.allclose(box.upper[1], o[1] + 0.07)
    assert len(box.corners) == 4 and len(box.quads) == 1
    with pytest.raises(DeviceError, match="unknown adjustment axis"):
        adjustment_box(device, "left", {"nope": (0, 1)})
    with pytest.raises(DeviceError, match="lo <= hi"):
        adjustment_box(device, "left", {"height": (0.1, -0.1)})


# ------------------------------------------------------------------------------ population
def test_population_scene_shows_clouds_boxes_and_counts(device):
    rng = np.random.default_rng(0)
    o = device.kcf_origin()
    C = np.vstack([o["right"] + rng.normal(0, 0.02, (50, 3)),
                   o["left"] + rng.normal(0, 0.02, (40, 3))])
    sides = ["right"] * 50 + ["left"] * 40
    acc = np.arange(90) % 3 == 0
    ranges = {"height": (-0.05, 0.05), "width_right": (-0.03, 0.03)}
    s = population_scene(device, C, sides, ranges=ranges, accommodated=acc)
    assert _has(s, "exodesign/right adjustment box/edges")
    assert _has(s, "exodesign/left redesigned box/faces")
    assert _has(s, "exodesign/right shoulders accommodated")
    labels = " | ".join(e.label for e in s.legend)
    assert f"accommodated shoulders ({acc.sum()} of 90)" in labels
    assert "adjustment box (current ranges) 40 × 60 × 40 mm" in labels
    assert "redesigned box 40 × 100 × 60 mm" in labels
    one = population_scene(device, C, sides, side="left")
    assert "left shoulder CORs (n = 40)" in [e.label for e in one.legend]
    assert not _has(one, "exodesign/right adjustment box")


@pytest.mark.parametrize(("sides", "acc", "message"), [
    (["right"] * 3, None, "sides must be 4"),
    (["right", "left", "up", "left"], None, "sides must be"),
    (["right"] * 4, [True], "accommodated must have 4"),
])
def test_population_scene_rejects_bad_input(device, sides, acc, message):
    with pytest.raises(VisualisationError, match=message):
        population_scene(device, np.zeros((4, 3)), sides, accommodated=acc)


# ------------------------------------------------------------------------------ laziness
def test_importing_exodesign_and_viz_does_not_import_meshcat_or_matplotlib():
    code = ("import sys, exodesign, exodesign.viz, exodesign.cli; exodesign.cli.build_parser(); "
            "bad = [m for m in ('meshcat', 'matplotlib', 'pinocchio.visualize') "
            "if m in sys.modules]; print(bad); sys.exit(1 if bad else 0)")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert run.returncode == 0, run.stdout + run.stderr
