"""``fit_file``: sniff, read, fit — the one path from a file to a COR for every command."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from exodesign import Device
from exodesign.cor import fit_file, fit_points, fit_trial
from exodesign.exceptions import TrialError
from exodesign.simulate import simulate_trial
from exodesign.trial import read_trial, read_trial_csv, write_trial_csv

COR = np.array([12.0, -20.0, 30.0]) * 1e-3


@pytest.fixture(scope="module")
def trial_csv(tmp_path_factory: pytest.TempPathFactory) -> Path:
    device = Device.default()
    setting = {"width_right": 0.01}
    trial = simulate_trial(device, "right", COR, seed=4, n_samples=300, setting=setting)
    return write_trial_csv(trial, tmp_path_factory.mktemp("ff") / "trial.csv")


@pytest.fixture()
def points_csv(tmp_path: Path) -> Path:
    rng = np.random.default_rng(7)
    d = rng.normal(size=(60, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    pts = np.array([5.0, 1.0, -2.0]) + 150.0 * d
    rows = "\n".join(",".join(f"{v:.6f}" for v in p) for p in np.vstack([pts, pts[:1]]))
    path = tmp_path / "points.csv"
    path.write_text("x_mm,y_mm,z_mm\n" + rows + "\n")
    return path


def test_trial_is_what_the_reader_and_fitter_give(trial_csv: Path, device: Device) -> None:
    result = fit_file(trial_csv, device=device)
    trial = read_trial_csv(trial_csv, device=device)
    alone = fit_trial(trial, device)
    assert result.kind == "trial" and result.side == "right"
    assert np.array_equal(result.fit.centre, alone.centre)
    assert np.array_equal(result.trial.phi, trial.phi)  # type: ignore[union-attr]
    assert result.setting is not None and result.setting["width_right"] == pytest.approx(0.01)
    assert result.to_json()["cor_mm"] == alone.to_json()["cor_mm"]


def test_points_with_reader_warnings(points_csv: Path) -> None:
    result = fit_file(points_csv, side="left")
    assert result.kind == "points" and result.trial is None and result.side == "left"
    assert result.setting is None
    assert result.fit.centre * 1e3 == pytest.approx([5.0, 1.0, -2.0], abs=1e-3)
    # The duplicated last row: a reader warning, kept in front of the fit's warnings.
    assert len(result.reader_warnings) == 1 and "duplicated" in result.reader_warnings[0]
    assert result.to_json()["warnings"][: 1] == list(result.reader_warnings)
    from exodesign.trial import read_points_csv

    with pytest.warns(UserWarning):
        assert np.array_equal(result.fit.centre, fit_points(read_points_csv(points_csv)).centre)


def test_points_refuse_trial_options(points_csv: Path) -> None:
    with pytest.raises(TrialError, match="points file"):
        fit_file(points_csv, l_init=0.18)
    with pytest.raises(TrialError, match="side must be"):
        fit_file(points_csv, side="up")


def test_a_side_that_contradicts_the_file_is_an_error(trial_csv: Path, device: Device) -> None:
    with pytest.raises(TrialError, match="trial of the right arm, not the left"):
        fit_file(trial_csv, device=device, side="left")


def test_read_trial_sources(trial_csv: Path, device: Device) -> None:
    trial = read_trial(trial_csv, side=None, device=device, l_init=0.2)
    assert trial.l_init == 0.2 and trial.side == "right"
    # options that belong to other sources are refused, naming the file
    for kwargs, needle in (({"log_map": "map.toml"}, "arm is not known"),
                           ({"topic": "/js"}, "--topic applies to ROS 2 bags"),
                           ({"drop_invalid": True}, "--drop-invalid applies to device logs")):
        with pytest.raises(TrialError, match=needle) as info:
            read_trial(trial_csv, side=None, device=device, **kwargs)  # type: ignore[arg-type]
        assert str(trial_csv) in str(info.value)
