"""The default device: URDF, spec, Pinocchio kinematics, settings, validation."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy

from exodesign import Device, DeviceError
from exodesign._resources import urdf_dir
from exodesign.cli import main

URDF = urdf_dir() / "lucy_like.urdf"
SPEC = urdf_dir() / "lucy_like.toml"


def contract_points(side: str, phi, theta, d_l, l_init=0.18):
    """The link-direction formula of docs/frames.md, written out independently of the device."""
    s = 1.0 if side == "right" else -1.0
    u = np.stack([np.cos(phi) * np.sin(theta), np.sin(phi), s * np.cos(phi) * np.cos(theta)], 1)
    return (l_init + d_l)[:, None] * u


def random_readings(rng, n):
    return (rng.uniform(-1.2, 1.8, n), rng.uniform(-0.9, 2.2, n), rng.uniform(-0.04, 0.04, n))


# --------------------------------------------------------------------------- the files
def test_urdf_loads_in_pinocchio_and_yourdfpy():
    model = pin.buildModelFromUrdf(str(URDF))
    assert model.nq == 11
    robot = yourdfpy.URDF.load(str(URDF), build_scene_graph=True, load_meshes=False)
    assert robot.base_link == "torso"
    assert set(robot.actuated_joint_names) == {n for n in model.names[1:]}
    # Visuals are primitives only: no mesh files to ship.
    for link in robot.robot.links:
        for visual in link.visuals:
            assert visual.geometry.mesh is None


def test_chain_structure(device):
    m = device.model
    parent = {m.names[j]: m.names[m.parents[j]] for j in range(1, m.njoints)}
    assert parent["height"] == "universe"
    for side in ("right", "left"):
        assert parent[f"width_{side}"] == "height"
        assert parent[f"depth_{side}"] == f"width_{side}"
        assert parent[f"theta_{side}"] == f"depth_{side}"
        assert parent[f"phi_{side}"] == f"theta_{side}"
        assert parent[f"slide_{side}"] == f"phi_{side}"
        assert m.existFrame(f"kcf_{side}") and m.existFrame(f"interface_{side}")
    assert device.axis_names == ("height", "width_right", "depth_right", "width_left",
                                 "depth_left")
    assert device.axis("height").scope == "shared" and not device.axis("height").on_body
    assert device.l_init == pytest.approx(0.18)


def test_ranges_and_steps(device):
    mm = {a.name: (a.to_display(a.lower), a.to_display(a.upper), a.to_display(a.step))
          for a in device.axes}
    assert mm["height"] == pytest.approx((-30, 30, 10))
    for name in ("width_right", "depth_right", "width_left", "depth_left"):
        assert mm[name] == pytest.approx((-20, 20, 5))
    assert device.axis("width_right").n_notches == 9
    assert device.axis("width_right").notch(0.0) == 4
    lo, hi = device.reading_limits("right")["slide"]
    assert (lo, hi) == pytest.approx((-0.04, 0.04))


def test_centred_kcf_origins_are_the_median_ansur_shoulder(device):
    o = device.kcf_origin()
    np.testing.assert_allclose(o["right"], [0.1255, 0.2983, 0.2020], atol=1e-12)
    np.testing.assert_allclose(o["left"], [0.1255, 0.2983, -0.2020], atol=1e-12)


# --------------------------------------------------------------------------- kinematics
@pytest.mark.parametrize("side", ["right", "left"])
def test_contact_points_match_contract_formula(device, side):
    rng = np.random.default_rng(1)
    phi, theta, d_l = random_readings(rng, 500)
    P = device.contact_points(side, phi, theta, d_l)
    np.testing.assert_allclose(P, contract_points(side, phi, theta, d_l), rtol=0, atol=1e-12)
    P2 = device.contact_points(side, phi, theta, d_l, l_init=0.2)
    np.testing.assert_allclose(P2, contract_points(side, phi, theta, d_l, 0.2), atol=1e-12)


@pytest.mark.parametrize("side", ["right", "left"])
def test_contact_points_match_pinocchio_forward_kinematics(device, side):
    rng = np.random.default_rng(2)
    m, d = device.model, device.model.createData()
    arm = device.arms[side]
    iface, kcf = m.getFrameId(arm.interface_frame), m.getFrameId(arm.kcf_frame)
    for _ in range(20):
        setting = {a.name: rng.uniform(a.lower, a.upper) for a in device.axes}
        q = device.configuration(setting)
        ph, th, dl = (float(v[0]) for v in random_readings(rng, 1))
        for joint, value in ((arm.phi, ph), (arm.theta, th), (arm.slide, dl)):
            q[m.joints[m.getJointId(joint)].idx_q] = value
        pin.framesForwardKinematics(m, d, q)
        expected = (d.oMf[kcf].inverse() * d.oMf[iface]).translation
        got = device.contact_points(side, [ph], [th], [dl])[0]
        np.testing.assert_allclose(got, expected, atol=1e-12)


@pytest.mark.parametrize("side", ["right", "left"])
def test_readings_invert_contact_points(device, side):
    rng = np.random.default_rng(3)
    phi, theta, d_l = random_readings(rng, 1000)
    phi = np.clip(phi, -1.4, 1.4)  # away from the gimbal poles, where theta is undefined
    r = device.readings(side, device.contact_points(side, phi, theta, d_l))
    np.testing.assert_allclose(r[0], phi, atol=1e-12)
    np.testing.assert_allclose(r[1], theta, atol=1e-12)
    np.testing.assert_allclose(r[2], d_l, atol=1e-12)
    r2 = device.readings(side, device.contact_points(side, phi, theta, d_l, l_init=0.17),
                         l_init=0.17)
    np.testing.assert_allclose(r2[2], d_l, atol=1e-12)


@pytest.mark.parametrize("side", ["right", "left"])
def test_contact_jacobian_matches_finite_differences(device, side):
    rng = np.random.default_rng(4)
    x = np.stack(random_readings(rng, 50), axis=1)
    _, J = device.contact_jacobian(side, x[:, 0], x[:, 1], x[:, 2])
    h = 1e-6
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        fp = device.contact_points(side, *(x + e).T)
        fm = device.contact_points(side, *(x - e).T)
        np.testing.assert_allclose(J[:, :, k], (fp - fm) / (2 * h), atol=1e-8)


def offset_device(tmp_path: Path) -> Device:
    """A variant whose DOF I axis sits 8 mm above DOF II and whose cuff is 15 mm off the link."""
    urdf = URDF.read_text()
    for side, s in (("right", 1), ("left", -1)):
        urdf = re.sub(rf'(<joint name="phi_{side}" type="revolute">.*?<origin xyz=")0 0 0',
                      r"\g<1>0 0.008 0", urdf, flags=re.S)
        urdf = re.sub(rf'(<joint name="slide_{side}" type="prismatic">.*?<origin xyz=")'
                      rf'0 0 {s * 0.18:.3f}', rf"\g<1>0.015 0 {s * 0.18:.3f}", urdf, flags=re.S)
    (tmp_path / "offset.urdf").write_text(urdf)
    spec = SPEC.read_text().replace('urdf = "lucy_like.urdf"', 'urdf = "offset.urdf"')
    (tmp_path / "offset.toml").write_text(spec)
    return Device.load(tmp_path / "offset.toml")


@pytest.mark.parametrize("side", ["right", "left"])
def test_offset_axes_device_forward_and_inverse(tmp_path, side):
    dev = offset_device(tmp_path)
    rng = np.random.default_rng(5)
    phi, theta, d_l = random_readings(rng, 300)
    phi = np.clip(phi, -1.2, 1.2)
    P = dev.contact_points(side, phi, theta, d_l)
    assert np.abs(P - contract_points(side, phi, theta, d_l)).max() > 5e-3  # really different
    m, d = dev.model, dev.model.createData()
    arm = dev.arms[side]
    q = dev.configuration()
    for joint, value in ((arm.phi, phi[0]), (arm.theta, theta[0]), (arm.slide, d_l[0])):
        q[m.joints[m.getJointId(joint)].idx_q] = value
    pin.framesForwardKinematics(m, d, q)
    ref = (d.oMf[m.getFrameId(arm.kcf_frame)].inverse() * d.oMf[m.getFrameId(arm.interface_frame)])
    np.testing.assert_allclose(P[0], ref.translation, atol=1e-12)
    r = dev.readings(side, P)
    np.testing.assert_allclose(np.stack(r, 1), np.stack([phi, theta, d_l], 1), atol=1e-10)


# --------------------------------------------------------------------------- settings
@pytest.mark.parametrize("axis", ["height", "width_right", "depth_right", "width_left",
                                  "depth_left"])
def test_each_axis_moves_its_kcf_along_its_direction(device, axis):
    direction = {
        "height": {"right": [0, 1, 0], "left": [0, 1, 0]},
        "width_right": {"right": [0, 0, 1], "left": [0, 0, 0]},
        "depth_right": {"right": [1, 0, 0], "left": [0, 0, 0]},
        "width_left": {"right": [0, 0, 0], "left": [0, 0, -1]},  # outward on the left is -Z
        "depth_left": {"right": [0, 0, 0], "left": [1, 0, 0]},
    }[axis]
    base = device.kcf_origin()
    amount = device.axis(axis).upper * 0.75
    moved = device.kcf_origin({axis: amount})
    for side in ("right", "left"):
        np.testing.assert_allclose(moved[side] - base[side], amount * np.array(direction[side]),
                                   atol=1e-12)


def test_kcf_jacobian_matches_finite_differences(device):
    rng = np.random.default_rng(6)
    h = 1e-7
    for _ in range(10):
        q = np.array([rng.uniform(a.lower + h, a.upper - h) for a in device.axes])
        J = device.kcf_jacobian(device.setting_from_vector(q))
        for k in range(q.size):
            e = np.zeros(q.size)
            e[k] = h
            op = device.kcf_origin(device.setting_from_vector(q + e))
            om = device.kcf_origin(device.setting_from_vector(q - e))
            for side in ("right", "left"):
                np.testing.assert_allclose(J[side][:, k], (op[side] - om[side]) / (2 * h),
                                           atol=1e-7)


def test_setting_validation(device):
    with pytest.raises(DeviceError, match=r"unknown adjustment axis 'wdth'.*width_right"):
        device.check_setting({"wdth": 0.0})
    with pytest.raises(DeviceError, match=r"'height' = 40 mm is outside its range \[-30, 30\]"):
        device.check_setting({"height": 0.04})
    with pytest.raises(DeviceError, match="not a finite number"):
        device.check_setting({"height": float("nan")})
    full = device.check_setting({"depth_left": 0.01})
    assert full["depth_left"] == 0.01 and full["height"] == 0.0 and len(full) == 5


# --------------------------------------------------------------------------- bad devices
def write_variant(tmp_path: Path, urdf_edit=None, spec_edit=None) -> Path:
    urdf, spec = URDF.read_text(), SPEC.read_text()
    if urdf_edit:
        urdf = urdf_edit(urdf)
    if spec_edit:
        spec = spec_edit(spec)
    (tmp_path / "lucy_like.urdf").write_text(urdf)
    (tmp_path / "lucy_like.toml").write_text(spec)
    return tmp_path / "lucy_like.toml"


BAD_DEVICES = {
    "unknown joint": (None, lambda s: s.replace('joint = "depth_left"', 'joint = "depth_lft"'),
                      r"unknown joint 'depth_lft'; URDF joints are .*depth_left"),
    "missing limit": (lambda u: re.sub(r'(<joint name="width_right".*?)<limit [^>]*/>',
                                       r"\1", u, flags=re.S), None,
                      r"joint 'width_right' has no <limit"),
    "not RRP": (None, lambda s: s.replace('phi = "phi_right"', 'phi = "slide_right"')
                .replace('slide = "slide_right"', 'slide = "phi_right"'),
                r"chain is not RRP: phi joint 'slide_right' must be revolute"),
    "missing KCF frame": (None, lambda s: s.replace('kcf_frame = "kcf_left"',
                                                    'kcf_frame = "kcf_lft"'),
                          r"frame 'kcf_lft' is missing from the URDF; frames are .*kcf_left"),
    "wrong scope": (None, lambda s: s.replace('scope = "shared"', 'scope = "right"'),
                    r"axis 'height' has scope 'right' but its joint 'height' moves left and right"),
    "step does not divide range": (None, lambda s: s.replace("step_mm = 10.0", "step_mm = 7.0"),
                                   r"step 7 mm does not divide the range \[-30, 30\] mm"),
    "l_init mismatch": (None, lambda s: s.replace("l_init_mm = 180.0", "l_init_mm = 150.0"),
                        r"l_init_mm = 150 but the URDF puts the right interface at 180.000 mm"),
    "axis missing from spec": (None, lambda s: s.split("[[axis]]\nname = \"depth_left\"")[0]
                               + s.split("scope = \"left\"\non_body = true\n", 2)[-1],
                               r"joint\(s\) depth_left move kcf_left but are not adjustment axes"),
    "bad TOML": (None, lambda s: s + "\n[[axis\n", r"not valid TOML"),
    "missing key": (None, lambda s: s.replace('l_init_mm = 180.0', ''),
                    r"\[device\]: missing key 'l_init_mm'"),
    "broken URDF": (lambda u: u.replace("</robot>", ""), None, r"cannot read URDF"),
}


@pytest.mark.parametrize("kind", sorted(BAD_DEVICES))
def test_malformed_devices_are_refused_with_a_precise_message(tmp_path, kind, capsys):
    urdf_edit, spec_edit, pattern = BAD_DEVICES[kind]
    path = write_variant(tmp_path, urdf_edit, spec_edit)
    with pytest.raises(DeviceError, match=pattern):
        Device.load(path)
    capsys.readouterr()
    assert main(["device", "--device", str(path), "--json"]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert err.count("\n") == 1 and err.startswith("exodesign: error: ")
    assert "Traceback" not in err


def test_load_by_urdf_path_finds_its_spec(tmp_path):
    shutil.copy(URDF, tmp_path / "lucy_like.urdf")
    shutil.copy(SPEC, tmp_path / "lucy_like.toml")
    assert Device.load(tmp_path / "lucy_like.urdf").axis_names == Device.default().axis_names
    (tmp_path / "lucy_like.toml").unlink()
    with pytest.raises(DeviceError, match="no device spec file"):
        Device.load(tmp_path / "lucy_like.urdf")


@pytest.mark.parametrize("side", ["right", "left"])
def test_readings_over_the_top_take_the_branch_within_the_limits(device, side):
    phi = np.radians([100.0, 115.0, 60.0])
    theta = np.radians([30.0, 80.0, 10.0])
    d_l = np.array([0.01, -0.02, 0.0])
    r = device.readings(side, device.contact_points(side, phi, theta, d_l))
    np.testing.assert_allclose(np.stack(r, 1), np.stack([phi, theta, d_l], 1), atol=1e-12)
