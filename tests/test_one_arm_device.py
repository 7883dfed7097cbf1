"""A one-arm device (a single ``[arm.left]`` or ``[arm.right]`` table) through every command."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from devices import one_arm_device

from exodesign import Device
from exodesign.cli import main
from exodesign.exceptions import DeviceError, PopulationError
from exodesign.population import ansur_population, write_population_csv
from exodesign.redesign import Accommodator


@pytest.fixture(scope="module")
def left_only(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("one_arm")
    one_arm_device(folder, "left")
    return folder / "one_arm.toml"


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_the_device_has_one_arm_and_names_the_missing_one(left_only: Path) -> None:
    dev = Device.load(left_only)
    assert dev.sides == ("left",) and not dev.is_bilateral
    assert set(dev.kcf_origin()) == {"left"}
    np.testing.assert_allclose(dev.kcf_origin()["left"], [0.1255, 0.2983, -0.202], atol=1e-12)
    with pytest.raises(DeviceError, match=r"the device has no right arm \(it has left only\)"):
        dev.kcf_origin()["right"]
    with pytest.raises(DeviceError, match="no right arm"):
        dev.chain("right")
    assert dev.to_json()["sides"] == ["left"]


def test_an_axis_scoped_to_the_missing_arm_is_refused(tmp_path: Path) -> None:
    one_arm_device(tmp_path, "right")
    spec = tmp_path / "one_arm.toml"
    spec.write_text(spec.read_text().replace('scope = "right"', 'scope = "left"', 1))
    with pytest.raises(DeviceError, match=r"scope 'left' but the device has no left arm"):
        Device.load(spec)


def test_a_spec_without_any_arm_is_refused(tmp_path: Path) -> None:
    one_arm_device(tmp_path, "right")
    spec = tmp_path / "one_arm.toml"
    spec.write_text(spec.read_text().split("[arm.right]")[0] + "[arm]\n")
    with pytest.raises(DeviceError, match=r"no \[arm.right\] or \[arm.left\] table"):
        Device.load(spec)


def test_simulate_fit_adjust_view(left_only: Path, tmp_path: Path,
                                  capsys: pytest.CaptureFixture[str]) -> None:
    dev = str(left_only)
    trial = tmp_path / "t.csv"
    code, _, err = run(capsys, "simulate", "--device", dev, "--side", "left", "--cor-mm",
                       "5,-3,4", "--out", str(trial), "--seed", "3")
    assert code == 0, err
    code, out, _ = run(capsys, "fit", str(trial), "--device", dev, "--json")
    assert code == 0
    fit = json.loads(out)
    assert np.allclose(fit["cor_mm"], [5, -3, 4], atol=0.6)
    code, out, _ = run(capsys, "adjust", "--device", dev, "--trial", str(trial), "--json")
    assert code == 0
    rec = json.loads(out)
    assert set(rec["setting_mm"]) == {"height", "width_left", "depth_left"}
    assert rec["residual_mm"] < np.linalg.norm([5, -3, 4])
    code, out, err = run(capsys, "simulate", "--device", dev, "--side", "right", "--cor-mm",
                         "0,0,0", "--out", str(tmp_path / "r.csv"))
    assert code == 2 and out == "" and "has no right arm" in err and err.count("\n") == 1
    code, _, err = run(capsys, "adjust", "--device", dev, "--cor-right-mm", "1,2,3")
    assert code == 2 and "has no right arm" in err and "Traceback" not in err
    html = tmp_path / "v.html"
    code, _, err = run(capsys, "view", str(trial), "--device", dev, "--html", str(html))
    assert code == 0, err
    assert html.stat().st_size > 1000


def test_study_uses_that_sides_rows_only_and_matches_the_bilateral_device(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Untilted, 5 mm notches: the left arm of the default device, so the same answers."""
    one_arm_device(tmp_path, "left", tilt_deg=0.0, step_mm=5.0)
    dev = Device.load(tmp_path / "one_arm.toml")
    pop = ansur_population(n=200, seed=4)
    left = pop.select_sides(("left",))
    assert left.n_shoulders == 200 and left.n_subjects == 200
    one = Accommodator(dev, left, 0.010).evaluate()
    both = Accommodator(Device.default(), left, 0.010).evaluate()
    np.testing.assert_allclose(one.misalignment, both.misalignment, atol=1e-12)
    with pytest.raises(PopulationError, match=r"lists right shoulders but .* has no right arm"):
        Accommodator(dev, pop, 0.010)
    csv = write_population_csv(pop, tmp_path / "pop.csv")
    out_dir = tmp_path / "export"
    code, out, err = run(capsys, "study", str(csv), "--device", str(dev.path), "--target",
                         "0.9", "--export", str(out_dir), "--json")
    assert code == 0, err
    s = json.loads(out)
    assert s["population"]["n_shoulders"] == 200
    assert s["accommodated_fraction"] == pytest.approx(one.fraction)
    assert any("left arm only: 200 shoulder row(s) of the other side left out" in w
               for w in s["warnings"])
    exported = Device.load(out_dir / "lucy-like-redesign.toml")
    assert exported.sides == ("left",)
    assert {a.name: (a.lower * 1e3, a.upper * 1e3) for a in exported.axes} == pytest.approx(
        {k: tuple(v) for k, v in s["ranges_mm"].items()})
    figures = tmp_path / "figs"
    code, _, err = run(capsys, "study", str(csv), "--device", str(dev.path), "--target", "0.9",
                       "--figures", str(figures))
    assert code == 0, err
    assert (figures / "cor_cloud.png").stat().st_size > 1000
