"""Export of a redesigned device: URDF (yourdfpy) + spec, loaded back identically."""

from __future__ import annotations

import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from exodesign import Device
from exodesign.device.spec import toml_text
from exodesign.exceptions import DeviceError
from exodesign.population import ansur_population
from exodesign.redesign import Accommodator, Ranges
from exodesign.redesign.export import export_device
from exodesign.redesign.optimise import optimise_ranges

DEVICE = Device.default()
TOL = 0.010


@pytest.fixture(scope="module")
def design():  # type: ignore[no-untyped-def]
    pop = ansur_population(n=1500, seed=3)
    acc = Accommodator(DEVICE, pop, TOL)
    return pop, acc, optimise_ranges(acc, 0.95)


def test_round_trip_gives_identical_accommodation(tmp_path: Path, design) -> None:  # type: ignore[no-untyped-def]
    pop, acc, d = design
    files = export_device(DEVICE, d.ranges, tmp_path / "out", name="lucy-95", note="test")
    assert files.urdf.name == "lucy-95.urdf" and files.spec.name == "lucy-95.toml"
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["lucy-95.toml",
                                                                    "lucy-95.urdf"]
    back = Device.load(files.spec)
    assert back.name == "lucy-95" and back.axis_names == DEVICE.axis_names
    np.testing.assert_allclose(back.lower, d.ranges.lower, atol=1e-15)
    np.testing.assert_allclose(back.upper, d.ranges.upper, atol=1e-15)
    assert [a.step for a in back.axes] == [a.step for a in DEVICE.axes]
    assert [a.on_body for a in back.axes] == [a.on_body for a in DEVICE.axes]
    # Same kinematics: the KCF origin at any setting and the contact points.
    q = DEVICE.setting_from_vector(np.array([0.01, -0.015, 0.005, 0.02, -0.02]))
    for side in ("right", "left"):
        np.testing.assert_allclose(back.kcf_origin(q)[side], DEVICE.kcf_origin(q)[side],
                                   atol=1e-12)
        np.testing.assert_allclose(back.contact_points(side, [0.3], [0.2], [0.01]),
                                   DEVICE.contact_points(side, [0.3], [0.2], [0.01]),
                                   atol=1e-12)
    again = Accommodator(back, pop, TOL).evaluate()
    mine = acc.evaluate(d.ranges)
    np.testing.assert_array_equal(again.accommodated, mine.accommodated)
    np.testing.assert_allclose(again.misalignment, mine.misalignment, atol=1e-12)
    assert again.fraction == d.fraction >= 0.95


def test_urdf_is_valid_and_carries_the_limits(tmp_path: Path, design) -> None:  # type: ignore[no-untyped-def]
    _, _, d = design
    files = export_device(DEVICE, d.ranges, tmp_path)
    model = pin.buildModelFromUrdf(str(files.urdf))
    assert model.nq == pin.buildModelFromUrdf(str(DEVICE.urdf_path)).nq
    root = ET.parse(files.urdf).getroot()
    limits = {j.get("name"): j.find("limit") for j in root.iter("joint")}
    for axis, lo, hi in zip(DEVICE.axes, d.ranges.lower, d.ranges.upper, strict=True):
        lim = limits[axis.joint]
        assert lim is not None
        assert float(lim.get("lower", "nan")) == pytest.approx(lo, abs=1e-15)
        assert float(lim.get("upper", "nan")) == pytest.approx(hi, abs=1e-15)
    assert "redesigned adjustment ranges" in files.urdf.read_text()
    spec = tomllib.loads(files.spec.read_text())
    assert spec["device"]["urdf"] == files.urdf.name and len(spec["axis"]) == 5


def test_toml_writer_round_trips_the_spec() -> None:
    doc = tomllib.loads(DEVICE.path.read_text())
    assert tomllib.loads(toml_text(doc, header="a\nb")) == doc


def test_bad_exports_write_nothing(tmp_path: Path) -> None:
    r = Ranges(("a",), np.zeros(1), np.ones(1))
    with pytest.raises(DeviceError, match="ranges are for axes a"):
        export_device(DEVICE, r, tmp_path / "x")
    ok = Ranges(DEVICE.axis_names, DEVICE.lower, DEVICE.upper)
    with pytest.raises(DeviceError, match="not a plain file name"):
        export_device(DEVICE, ok, tmp_path / "y", name="../evil")
    odd = Ranges(DEVICE.axis_names, DEVICE.lower - 0.001, DEVICE.upper)  # off the notches
    with pytest.raises(DeviceError, match="does not divide the range"):
        export_device(DEVICE, odd, tmp_path / "z")
    assert not any((tmp_path / "z").iterdir())           # staging removed, nothing left
