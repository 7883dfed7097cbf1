"""``--map MAP.toml`` on ROS 2 bags: the lab's joint names and units, SI when no unit is given."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from exodesign._resources import data_dir
from exodesign.cli import main
from exodesign.exceptions import TrialError
from exodesign.simulate import simulate_trial
from exodesign.trial.logmap import load_log_map, parse_log_map, read_log
from exodesign.trial.sources import read_trial

MAP = data_dir() / "examples" / "bag_map.toml"
COR_MM = {"right": (10.0, -5.0, 8.0), "left": (-4.0, 6.0, 12.0)}


def lab_positions(trial) -> dict[str, np.ndarray]:
    """What the lab's driver publishes for a trial, per the packaged map (its inverse)."""
    p = "r" if trial.side == "right" else "l"
    pot = (trial.d_l * 1e3 + 1600.0) / 2.0
    if trial.side == "right":
        return {f"{p}_shoulder_elevation": trial.phi, f"{p}_shoulder_swing": trial.theta - 0.05,
                f"{p}_cuff_pot": pot}
    return {f"{p}_shoulder_elevation": np.degrees(trial.phi),
            f"{p}_shoulder_swing": np.degrees(trial.theta), f"{p}_cuff_pot": pot}


def write_lab_bag(path: Path, trials, drop: str | None = None) -> Path:
    store = get_typestore(Stores.ROS2_HUMBLE)
    JointState = store.types["sensor_msgs/msg/JointState"]
    Header = store.types["std_msgs/msg/Header"]
    Time = store.types["builtin_interfaces/msg/Time"]
    columns: dict[str, np.ndarray] = {}
    for tr in trials.values():
        columns.update(lab_positions(tr))
    columns["elbow"] = np.zeros(next(iter(trials.values())).time.size)
    names = [n for n in columns if n != drop]
    time = next(iter(trials.values())).time
    with Writer(path, version=9, storage_plugin=StoragePlugin.SQLITE3) as w:
        con = w.add_connection("/lab/joints", "sensor_msgs/msg/JointState", typestore=store)
        for k, t in enumerate(time):
            ns = 1_700_000_000 * 10**9 + round(float(t) * 1e9)
            sec, nsec = divmod(ns, 10**9)
            msg = JointState(header=Header(stamp=Time(sec=sec, nanosec=nsec), frame_id=""),
                             name=names, position=np.array([columns[n][k] for n in names]),
                             velocity=np.zeros(0), effort=np.zeros(0))
            w.write(con, ns, store.serialize_cdr(msg, "sensor_msgs/msg/JointState"))
    return path


@pytest.fixture(scope="module")
def trials(device):
    return {s: simulate_trial(device, s, np.array(c) * 1e-3, seed=5, n_samples=240)
            for s, c in COR_MM.items()}


@pytest.fixture(scope="module")
def lab_bag(tmp_path_factory, trials) -> Path:
    return write_lab_bag(tmp_path_factory.mktemp("bag") / "lab", trials)


@pytest.mark.parametrize("side", ["right", "left"])
def test_the_packaged_map_reads_the_labs_names_and_units(device, trials, lab_bag, side):
    trial = read_trial(lab_bag, side=side, device=device, log_map=MAP, topic="/lab/joints")
    sim = trials[side]
    np.testing.assert_allclose(trial.phi, sim.phi, atol=1e-12)
    np.testing.assert_allclose(trial.theta, sim.theta, atol=1e-12)
    np.testing.assert_allclose(trial.d_l, sim.d_l, atol=1e-12)
    np.testing.assert_allclose(trial.time, sim.time, atol=1e-9)


def test_fit_on_a_mapped_bag_through_the_cli(lab_bag, capsys):
    code = main(["fit", str(lab_bag), "--map", str(MAP), "--side", "left", "--topic",
                 "/lab/joints", "--shoulder", "rigid", "--json"])  # a fixed-centre mock-up
    out, err = capsys.readouterr()
    assert code == 0, err
    fit = json.loads(out)
    assert np.linalg.norm(np.array(fit["cor_mm"]) - COR_MM["left"]) < 1.0


def test_without_the_map_the_bag_names_what_is_missing(lab_bag, capsys):
    assert main(["fit", str(lab_bag), "--side", "right", "--topic", "/lab/joints"]) == 2
    err = capsys.readouterr().err
    assert "no joint 'phi_right'" in err and "r_shoulder_elevation" in err


def test_a_joint_the_map_names_but_the_bag_lacks(tmp_path, trials, device):
    bag = write_lab_bag(tmp_path / "lab", trials, drop="r_cuff_pot")
    with pytest.raises(TrialError, match=r"no joint 'r_cuff_pot' \(the right arm's dl, as the "
                                         r"map says"):
        read_trial(bag, side="right", device=device, log_map=MAP, topic="/lab/joints")


def test_a_bag_map_refuses_csv_keys_and_a_log_map_needs_time(tmp_path):
    text = MAP.read_text()
    with pytest.raises(TrialError, match=r"field log.time: a ROS 2 bag's map takes no time"):
        parse_log_map('[log]\ntime = { column = "t", unit = "s" }\n' + text, for_bag=True)
    with pytest.raises(TrialError, match=r"field log.decimal"):
        parse_log_map('[log]\ndecimal = ","\n' + text, for_bag=True)
    with pytest.raises(TrialError, match=r"lacks time"):
        parse_log_map(text)                      # read as a device log's map
    with pytest.raises(TrialError, match=r"missing key 'unit'"):
        parse_log_map('[log]\ntime = { column = "t", unit = "s" }\n' + text)
    lm = load_log_map(MAP, for_bag=True)
    assert lm.time is None and lm.arms["right"]["phi"].unit == "rad"
    assert lm.arms["right"]["dl"].unit == "mm" and lm.arms["left"]["theta"].unit == "deg"
    log = tmp_path / "log.csv"
    log.write_text("t,a,b,c\n" + "".join(f"{k},0,0,0\n" for k in range(30)))
    with pytest.raises(TrialError, match=r"has no time"):
        read_log(log, lm, side="right")


def test_unit_scale_and_offset_apply_as_for_logs():
    lm = parse_log_map('[log.right]\nphi = { column = "a", unit = "deg", scale = 2.0, '
                       'offset = 1.0 }\ntheta = { column = "b" }\ndl = { column = "c", '
                       'unit = "mm" }\n', for_bag=True)
    phi = lm.arms["right"]["phi"]
    assert phi.to_si(np.array([10.0]), math.pi / 180)[0] == pytest.approx(math.radians(21.0))
