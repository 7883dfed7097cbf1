"""Hostile input, second wave: every reader opens regular files only, bounded and guarded.

Nesting bombs, overlong numbers and fields, FIFOs, device nodes and folders as inputs, huge
coordinates, truncated C3D files and collinear registration markers: each through the command
line must be one line on stderr with exit status 2 (no traceback, no "internal error", nothing
blocking); see docs/input-limits.md.
"""

from __future__ import annotations

import json
import os
import signal
from pathlib import Path

import numpy as np
import pytest
from hostile import refused

from exodesign.cli import main
from exodesign.mocap.c3d import write_c3d
from exodesign.mocap.markers import MarkerData
from exodesign.mocap.synthetic import DEVICE_MARKERS_TORSO, mockup_capture
from exodesign.mocap.trc import write_trc
from exodesign.reading import MAX_NESTING, loads_json, loads_toml
from exodesign.simulate import simulate_trial

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "exodesign" / "data" / "examples"
MOCAP = ["--frame", "SJN,C7,PX", "--markers", "UA1,UA2,UA3,UA4"]


@pytest.fixture
def no_hang():
    """Fail (rather than hang the suite) if a reader blocks for more than 20 s."""
    def timeout(signum, frame):
        raise TimeoutError("a reader blocked")

    old = signal.signal(signal.SIGALRM, timeout)
    signal.alarm(20)
    yield
    signal.alarm(0)
    signal.signal(signal.SIGALRM, old)


@pytest.fixture(scope="module")
def capture(tmp_path_factory, device):
    folder = tmp_path_factory.mktemp("capture")
    trial = simulate_trial(device, "right", np.array([12.0, -8.0, 15.0]) * 1e-3, seed=5,
                           n_samples=300)
    data = mockup_capture(device, trial, skin=0.0, seed=1)
    write_c3d(folder / "cap.c3d", data)
    write_trc(folder / "cap.trc", data)
    return folder, data


def _device_markers(path: Path, rows: dict[str, tuple[float, float, float]]) -> Path:
    path.write_text("marker,x_mm,y_mm,z_mm\n" + "".join(
        f"{k},{float(x)!r},{float(y)!r},{float(z)!r}\n" for k, (x, y, z) in rows.items()))
    return path


# --- nesting, number lengths and field sizes ---------------------------------------------------

def test_the_guards_parse_what_exodesign_writes_and_refuse_bombs():
    assert loads_json('{"a": [[1, 2.5e-3], {"b": null}], "s": "[[[[{"}') == \
        {"a": [[1, 2.5e-3], {"b": None}], "s": "[[[[{"}
    assert loads_toml('x = "[[[["  # [[[[\n[t]\ny = [[1, 2], [3]]\n') == \
        {"x": "[[[[", "t": {"y": [[1, 2], [3]]}}
    deep = "[" * (MAX_NESTING + 1) + "]" * (MAX_NESTING + 1)
    for parse, text in ((loads_json, deep), (loads_toml, f"x = {deep}\n"),
                        (loads_json, "1" * 5000), (loads_toml, f"x = {'9' * 5000}\n")):
        with pytest.raises(ValueError, match=r"nested deeper|a number of"):
            parse(text)
    assert loads_json("[" * MAX_NESTING + "]" * MAX_NESTING) is not None


def test_nesting_bombs_in_every_json_and_toml_reader(tmp_path, capfd, trial_csv):
    deep_json = "[" * 100_000 + "]" * 100_000
    deep_toml = "[" * 50_000 + "]" * 50_000
    bomb = tmp_path / "bomb.csv"
    bomb.write_text(f"# deep: {deep_json}\n" + trial_csv.read_text())
    refused(capfd, ["fit", str(bomb)], tmp_path, words="nested deeper than")
    log_map = tmp_path / "map.toml"
    log_map.write_text((EXAMPLES / "daq_log_map.toml").read_text() + f"x = {deep_toml}\n")
    refused(capfd, ["fit", str(EXAMPLES / "daq_log.csv"), "--map", str(log_map), "--side",
                    "right"], tmp_path, words="nested deeper than")
    fit = tmp_path / "fit.json"
    fit.write_text('{"cor_mm": ' + deep_json + "}")
    refused(capfd, ["adjust", "--fit", str(fit), "--side", "right"], tmp_path,
            words="nested deeper than")
    spec = tmp_path / "dev.toml"
    spec.write_text((ROOT / "urdf" / "lucy_like.toml").read_text() + f"x = {deep_toml}\n")
    refused(capfd, ["device", "--device", str(spec)], tmp_path, words="nested deeper than")


def test_overlong_numbers_and_fields(tmp_path, capfd, trial_csv):
    assert main(["fit", str(trial_csv), "--json"]) == 0
    fit = json.loads(capfd.readouterr().out)
    text = json.dumps(fit).replace('"cor_mm": [', '"cor_mm": [' + "1" * 5000 + ", ", 1)
    (tmp_path / "fit.json").write_text(text)
    refused(capfd, ["adjust", "--fit", str(tmp_path / "fit.json")], tmp_path,
            words="a number of 5000 characters")
    log_map = tmp_path / "map.toml"
    log_map.write_text((EXAMPLES / "daq_log_map.toml").read_text()
                       .replace("scale = 2.0", "scale = " + "2" * 5000, 1))
    refused(capfd, ["fit", str(EXAMPLES / "daq_log.csv"), "--map", str(log_map), "--side",
                    "right"], tmp_path, words="a number of 5000")
    lines = (EXAMPLES / "daq_log.csv").read_text().split("\n")
    lines[6] = lines[6] + "9" * 200_000           # a field past the csv module's limit
    (tmp_path / "log.csv").write_text("\n".join(lines))
    refused(capfd, ["fit", str(tmp_path / "log.csv"), "--map",
                    str(EXAMPLES / "daq_log_map.toml"), "--side", "right"], tmp_path,
            words="row 7: a line of")
    pop = tmp_path / "pop.csv"
    pop.write_text("subject,side,x_mm,y_mm,z_mm,note\ns1,right,0,0,0," + "x" * 200_000 + "\n")
    refused(capfd, ["study", str(pop)], tmp_path, words="row 2")


# --- special files: refused up front, never read, never blocking -------------------------------

def test_fifos_devices_and_folders_are_refused_without_blocking(tmp_path, capfd, trial_csv,
                                                                  capture, no_hang):
    fifo = tmp_path / "in.fifo"
    os.mkfifo(fifo)
    for suffix in (".trc", ".c3d", ".csv"):
        (tmp_path / f"in{suffix}").symlink_to(fifo)
    folder, _ = capture
    log, log_map = str(EXAMPLES / "daq_log.csv"), str(EXAMPLES / "daq_log_map.toml")
    cases = [["fit", str(fifo)], ["fit", str(tmp_path / "in.csv")],
             ["fit", log, "--map", str(fifo), "--side", "right"],
             ["fit", str(fifo), "--map", log_map, "--side", "right"],
             ["adjust", "--fit", str(fifo)], ["adjust", "--trial", str(fifo), "--side", "right"],
             ["mocap", str(tmp_path / "in.trc"), *MOCAP],
             ["mocap", str(tmp_path / "in.c3d"), *MOCAP],
             ["mocap", str(folder / "cap.trc"), *MOCAP, "--device-markers", str(fifo),
              "--side", "right"],
             ["study", str(fifo)], ["device", "--device", str(tmp_path / "in.toml")],
             ["fit", str(tmp_path)]]
    (tmp_path / "in.toml").symlink_to(fifo)
    for argv in cases:
        refused(capfd, argv, trial_csv, words="not a regular file")
    if Path("/dev/zero").exists():
        for argv in (["adjust", "--fit", "/dev/zero"],
                     ["fit", log, "--map", "/dev/zero", "--side", "right"],
                     ["mocap", str(folder / "cap.trc"), *MOCAP, "--device-markers",
                      "/dev/zero", "--side", "right"],
                     ["study", "/dev/zero"]):
            refused(capfd, argv, trial_csv, words="device file")


def test_a_session_refuses_to_follow_a_fifo(tmp_path, capfd, no_hang):
    fifo = tmp_path / "log.fifo"
    os.mkfifo(fifo)
    refused(capfd, ["session", "--follow", str(fifo), "--map",
                    str(EXAMPLES / "daq_log_map.toml"), "--side", "right", "--idle", "1"],
            tmp_path, words="FIFO")


# --- motion capture: coordinates range-checked before arithmetic, degenerate markers -----------

@pytest.mark.parametrize("how", ["scaled", "one cell"])
def test_huge_marker_coordinates_are_refused_before_arithmetic(tmp_path, capfd, capture, how):
    _, data = capture
    pts = data.points * 1e299 if how == "scaled" else data.points.copy()
    if how == "one cell":
        pts[5, 0, 0] = 1e300
    write_trc(tmp_path / "big.trc", MarkerData(data.labels, data.time, pts, "x"), units="m")
    refused(capfd, ["mocap", str(tmp_path / "big.trc"), *MOCAP], tmp_path,
            words="beyond ±1000 m")


def test_huge_or_collinear_device_markers_are_refused(tmp_path, capfd, capture):
    folder, _ = capture
    names = list(DEVICE_MARKERS_TORSO)
    good = {k: tuple(np.asarray(v) * 1e3) for k, v in DEVICE_MARKERS_TORSO.items()}
    argv = ["mocap", str(folder / "cap.c3d"), *MOCAP, "--side", "right", "--json",
            "--device-markers"]
    huge = _device_markers(tmp_path / "huge.csv", {**good, names[0]: (1e300, 1e300, 1e300)})
    refused(capfd, [*argv, str(huge)], tmp_path, words="1 km")
    line = _device_markers(tmp_path / "line.csv", {names[0]: (0, 0, 0), names[1]: (1, 0, 0),
                                                   names[2]: (2, 0, 0)})
    refused(capfd, [*argv, str(line)], tmp_path, words="cannot fix a frame")
    assert main([*argv, str(_device_markers(tmp_path / "ok.csv", good))]) == 0
    assert "centre_kcf_mm" in json.loads(capfd.readouterr().out)


def test_a_truncated_c3d_is_read_with_both_frame_counts(tmp_path, capfd, capture):
    folder, _ = capture
    data = (folder / "cap.c3d").read_bytes()
    (tmp_path / "cut.c3d").write_bytes(data[: len(data) * 48 // 100])
    assert main(["mocap", str(tmp_path / "cut.c3d"), *MOCAP, "--json"]) == 0
    out = json.loads(capfd.readouterr().out)
    said = [w for w in out["warnings"] if "header says 300 frames" in w]
    assert len(said) == 1 and f"holds {out['n_frames']}" in said[0] and out["n_frames"] < 300
    assert main(["mocap", str(folder / "cap.c3d"), *MOCAP, "--json"]) == 0
    assert not any("header says" in w for w in json.loads(capfd.readouterr().out)["warnings"])


def test_a_saved_fit_with_absurd_numbers_is_refused_by_field(tmp_path, capfd, trial_csv):
    assert main(["fit", str(trial_csv), "--json"]) == 0
    fit = json.loads(capfd.readouterr().out)
    for key, value, words in (("cor_mm", [1e300, 0.0, 0.0], "'cor_mm[0]': 1e+300 mm"),
                              ("cor_cov_mm2", [[1e300, 0, 0], [0, 1, 0], [0, 0, 1]],
                               "'cor_cov_mm2[0][0]'")):
        path = tmp_path / f"{key}.json"
        path.write_text(json.dumps({**fit, key: value}))
        refused(capfd, ["adjust", "--fit", str(path)], tmp_path, words=words)
