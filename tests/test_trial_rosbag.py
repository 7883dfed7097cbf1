"""ROS 2 bags written by rosbags (sqlite3, mcap folder, bare .mcap) vs the simulator's truth."""

from __future__ import annotations

import json

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from exodesign.cli import main
from exodesign.cor import fit_trial
from exodesign.exceptions import TrialError
from exodesign.simulate import simulate_trial
from exodesign.trial.rosbag import write_joint_states_bag
from exodesign.trial.sources import read_trial

COR_MM = {"right": (10.0, -5.0, 8.0), "left": (-4.0, 6.0, 12.0)}
SETTING = {"width_right": 5e-3, "depth_left": -5e-3}


@pytest.fixture(scope="module")
def trials(device):
    return {s: simulate_trial(device, s, np.array(c) * 1e-3, seed=3, n_samples=250,
                              setting=SETTING) for s, c in COR_MM.items()}


@pytest.mark.parametrize("storage", ["sqlite3", "mcap", "mcap-file"])
def test_round_trip_against_truth_both_arms(tmp_path, device, trials, storage):
    path = write_joint_states_bag(tmp_path / "bag", trials, device=device, storage=storage,
                                  setting=SETTING, extra_joints=["elbow", "wrist"],
                                  reverse_order=True)
    assert path.is_dir() == (storage != "mcap-file")
    for side, sim in trials.items():
        trial = read_trial(path, side=side, device=device)
        np.testing.assert_array_equal(trial.phi, sim.phi)
        np.testing.assert_array_equal(trial.theta, sim.theta)
        np.testing.assert_array_equal(trial.d_l, sim.d_l)
        np.testing.assert_allclose(trial.time, sim.time, atol=1e-9)
        assert trial.setting == device.check_setting(SETTING)
        fit = fit_trial(trial, device)
        err = np.linalg.norm(fit.centre - np.array(COR_MM[side]) * 1e-3)
        assert err < max(4 * np.sqrt(np.trace(fit.covariance)), 0.5e-3)


def _bag(tmp_path, messages, storage=StoragePlugin.SQLITE3, topic="/joint_states",
         msgtype="sensor_msgs/msg/JointState"):
    store = get_typestore(Stores.ROS2_HUMBLE)
    JointState = store.types["sensor_msgs/msg/JointState"]
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    path = tmp_path / "hand"
    with Writer(path, version=9, storage_plugin=storage) as w:
        con = w.add_connection(topic, "sensor_msgs/msg/JointState", typestore=store)
        for k, (stamp_ns, names, pos) in enumerate(messages):
            sec, ns = divmod(stamp_ns, 10**9)
            msg = JointState(header=Header(stamp=Time(sec=sec, nanosec=ns), frame_id=""),
                             name=names, position=np.array(pos, float), velocity=np.zeros(0),
                             effort=np.zeros(0))
            w.write(con, 10**9 + k, store.serialize_cdr(msg, "sensor_msgs/msg/JointState"))
    return path


def _msgs(n=10, names=("phi_right", "theta_right", "slide_right"), step_ns=10_000_000):
    return [(5 * 10**9 + k * step_ns, list(names),
             [0.3 + 0.01 * k, 0.1 - 0.01 * k, 0.001 + 0.0001 * k]) for k in range(n)]


def test_time_comes_from_header_stamps(tmp_path, device):
    trial = read_trial(_bag(tmp_path, _msgs(step_ns=20_000_000)), side="right", device=device)
    np.testing.assert_allclose(np.diff(trial.time), 0.02, atol=1e-12)
    assert trial.setting is None


def test_missing_joint_is_named(tmp_path, device):
    path = _bag(tmp_path, _msgs(names=("phi_right", "theta_right", "elbow")))
    with pytest.raises(TrialError, match=r"message 1 on /joint_states has no joint "
                                         r"'slide_right'"):
        read_trial(path, side="right", device=device)


def test_left_arm_absent(tmp_path, device):
    with pytest.raises(TrialError, match="no joint 'phi_left'"):
        read_trial(_bag(tmp_path, _msgs()), side="left", device=device)


def test_moving_adjustment_joint_is_an_error(tmp_path, device):
    msgs = [(t, [*n, "width_right"], [*p, 0.001 * k]) for k, (t, n, p) in enumerate(_msgs())]
    with pytest.raises(TrialError, match="'width_right' moves during the trial"):
        read_trial(_bag(tmp_path, msgs), side="right", device=device)


def test_repeated_stamp_is_an_error(tmp_path, device):
    msgs = _msgs()
    msgs[4] = (msgs[3][0], msgs[4][1], msgs[4][2])
    with pytest.raises(TrialError, match=r"stamp .* repeats"):
        read_trial(_bag(tmp_path, msgs), side="right", device=device)


def test_cli_topic_and_errors(tmp_path, device, trials, capsys):
    path = write_joint_states_bag(tmp_path / "b", trials, device=device, topic="/exo/joints",
                                  setting=SETTING)
    assert main(["fit", str(path), "--side", "left"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no topic '/joint_states'" in err and "/exo/joints" in err
    assert main(["fit", str(path), "--side", "left", "--topic", "/exo/joints", "--shoulder",
                 "rigid", "--json"]) == 0  # simulated with a fixed centre
    out = json.loads(capsys.readouterr().out)
    assert out["side"] == "left" and out["setting_mm"]["depth_left"] == -5.0
    assert np.linalg.norm(np.array(out["cor_mm"]) - COR_MM["left"]) < 1.0
    assert main(["fit", str(path)]) == 2
    assert "--side" in capsys.readouterr().err


def test_cli_adjust_bag_uses_the_recorded_setting(tmp_path, device, trials, capsys):
    path = write_joint_states_bag(tmp_path / "b", trials, device=device, storage="mcap",
                                  setting=SETTING)
    # A bag does not say what turned the interface: a rigid mock-up must (taken as human, its
    # fit is refused: no migration at all is unlike the literature's shoulders).
    assert main(["adjust", "--trial-right", str(path), "--trial-left", str(path),
                 "--shoulder", "rigid", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    cors = {s: ",".join(str(v) for v in out["cors_mm"][s][0]) for s in ("right", "left")}
    assert main(["adjust", f"--cor-right-mm={cors['right']}", f"--cor-left-mm={cors['left']}",
                 "--setting-mm", "width_right=5,depth_left=-5", "--json"]) == 0
    same = json.loads(capsys.readouterr().out)
    assert same["setting_mm"] == out["setting_mm"]
    assert same["residual_mm"] == out["residual_mm"]


def test_adjustment_joints_outside_their_range_are_bad_input(tmp_path, device, trials):
    path = write_joint_states_bag(tmp_path / "b", trials, device=device,
                                  setting={"width_right": 0.5})  # 500 mm: beyond the slider
    with pytest.raises(TrialError, match=r"setting from the adjustment joints: .*outside its"):
        read_trial(path, side="right", device=device)
