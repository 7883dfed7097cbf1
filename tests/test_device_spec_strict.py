"""A strict device spec: unknown keys refused by name with the nearest valid key; mm and degrees."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from devices import SPEC, URDF

from exodesign import Device
from exodesign.cli import main
from exodesign.device import AdjustmentAxis, AffineKcf
from exodesign.exceptions import DeviceError
from exodesign.redesign import export_device
from exodesign.redesign.ranges import Ranges


def write_spec(tmp_path: Path, edit) -> Path:
    (tmp_path / "lucy_like.urdf").write_text(URDF.read_text())
    path = tmp_path / "lucy_like.toml"
    path.write_text(edit(SPEC.read_text()))
    return path


TYPOS = {
    "axis step": (lambda s: s.replace("step_mm = 10.0", "setp_mm = 10.0", 1),
                  r"\[\[axis\]\] #1 \('height'\): unknown key 'setp_mm' \(did you mean "
                  r"'step_mm'\?\)"),
    "device l_init": (lambda s: s.replace("l_init_mm = 180.0", "l_init_mm = 180.0\nlinit_mm = 200",
                                          1),
                      r"\[device\]: unknown key 'linit_mm' \(did you mean 'l_init_mm'\?\)"),
    "axis positive": (lambda s: s.replace('positive = "up"', 'positiv = "up"', 1),
                      r"unknown key 'positiv' \(did you mean 'positive'\?\)"),
    "arm key": (lambda s: s.replace('kcf_frame = "kcf_left"',
                                    'kcf_frame = "kcf_left"\ninterface = "x"', 1),
                r"\[arm.left\]: unknown key 'interface' \(did you mean 'interface_frame'\?\)"),
    "arm side": (lambda s: s.replace("[arm.left]", "[arm.lefft]"),
                 r"\[arm\]: unknown key 'lefft' \(did you mean 'left'\?\)"),
    "top-level table": (lambda s: s + '\n[devise]\nname = "x"\n',
                        r"unknown key 'devise' \(did you mean 'device'\?\)"),
    "no near key": (lambda s: s.replace('label = "back height"',
                                        'label = "back height"\ncolour = "red"', 1),
                    r"unknown key 'colour'; this table takes name, joint, label"),
    "step of the other kind": (lambda s: s.replace("step_mm = 10.0", "step_deg = 10.0", 1),
                               r"joint 'height' is prismatic, so its scale step is step_mm, "
                               r"not step_deg"),
    "label not text": (lambda s: s.replace('label = "back height"', "label = 3", 1),
                       r"key 'label' must be a string, got 3"),
}


@pytest.mark.parametrize("kind", sorted(TYPOS))
def test_spec_typos_are_refused_by_name(tmp_path, kind, capsys):
    edit, pattern = TYPOS[kind]
    path = write_spec(tmp_path, edit)
    with pytest.raises(DeviceError, match=pattern):
        Device.load(path)
    assert main(["device", "--device", str(path)]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1 and "Traceback" not in err


def test_spec_messages_are_in_mm(tmp_path):
    neg = write_spec(tmp_path, lambda s: s.replace("step_mm = 5.0", "step_mm = -10.0", 1))
    with pytest.raises(DeviceError, match=r"'width_right': step must be >= 0 mm, got -10 mm"):
        Device.load(neg)
    bad = write_spec(tmp_path, lambda s: s.replace("l_init_mm = 180.0", "l_init_mm = -5", 1))
    with pytest.raises(DeviceError, match=r"l_init_mm must be > 0 mm, got -5"):
        Device.load(bad)


def test_axis_messages_are_in_the_axis_units():
    with pytest.raises(DeviceError, match=r"lower bound 30 mm is above upper bound -30 mm"):
        AdjustmentAxis("h", "h", "h", "up", "prismatic", 0.03, -0.03, 0.0, "shared", True)
    with pytest.raises(DeviceError, match=r"step must be >= 0 deg, got -5 deg"):
        AdjustmentAxis("t", "t", "t", "up", "revolute", -0.1, 0.1, -math.radians(5), "shared",
                       True)


def test_the_packaged_spec_and_an_export_pass_the_strict_reader(tmp_path):
    dev = Device.default()
    files = export_device(dev, Ranges.of(AffineKcf.from_device(dev)), tmp_path)
    assert Device.load(files.spec).axis_names == dev.axis_names
