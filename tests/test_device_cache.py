"""The packaged device's cached Pinocchio geometry: current, exact, used only while current."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from exodesign._resources import urdf_dir
from exodesign.device import Device
from exodesign.device.cache import cache_path, geometry_json, read_cache
from exodesign.device.model import DEFAULT_DEVICE
from exodesign.device.spec import SIDES, read_spec

SPEC = urdf_dir() / DEFAULT_DEVICE


def test_the_committed_cache_is_what_pinocchio_builds_now() -> None:
    spec = read_spec(SPEC)
    built = geometry_json(Device(spec, use_cache=False), spec)
    committed = json.loads(cache_path(SPEC).read_text(encoding="utf-8"))
    assert committed == built, "stale cache: run python -m exodesign.device.cache"


def test_a_cached_device_computes_what_the_pinocchio_built_one_does() -> None:
    cached, built = Device.default(), Device(read_spec(SPEC), use_cache=False)
    assert cached._model is None  # nothing asked for the Pinocchio model yet
    assert cached.axes == built.axes
    rng = np.random.default_rng(4)
    phi, theta, dl = rng.uniform(-1, 1, 50), rng.uniform(-1, 1, 50), rng.uniform(-.05, .05, 50)
    for side in SIDES:
        assert cached.reading_limits(side) == built.reading_limits(side)
        p_c, j_c = cached.contact_jacobian(side, phi, theta, dl)
        p_b, j_b = built.contact_jacobian(side, phi, theta, dl)
        assert np.array_equal(p_c, p_b) and np.array_equal(j_c, j_b)
    setting = {"height": 0.01, "width_right": -0.005}
    for side in SIDES:  # the model is built on demand, and is the same model
        assert np.array_equal(cached.kcf_origin(setting)[side], built.kcf_origin(setting)[side])
    assert cached._model is not None


def test_a_changed_urdf_is_built_by_pinocchio(tmp_path: Path) -> None:
    for name in (SPEC.name, "lucy_like.urdf", cache_path(SPEC).name):
        shutil.copy(urdf_dir() / name, tmp_path / name)
    spec = read_spec(tmp_path / SPEC.name)
    assert read_cache(spec) is not None
    urdf = tmp_path / "lucy_like.urdf"
    urdf.write_text(urdf.read_text(encoding="utf-8") + "<!-- edited -->\n", encoding="utf-8")
    assert read_cache(read_spec(tmp_path / SPEC.name)) is None
    assert Device.load(tmp_path / SPEC.name)._model is not None  # built, not taken


@pytest.mark.parametrize("content", ["", "{", '{"format": 1}', '{"format": 99}'])
def test_an_unusable_cache_is_ignored(tmp_path: Path, content: str) -> None:
    for name in (SPEC.name, "lucy_like.urdf"):
        shutil.copy(urdf_dir() / name, tmp_path / name)
    cache_path(tmp_path / SPEC.name).write_text(content, encoding="utf-8")
    device = Device.load(tmp_path / SPEC.name)
    assert device._model is not None and device.axis_names == Device.default().axis_names


def test_a_trial_fit_of_the_default_device_does_not_load_pinocchio(tmp_path: Path) -> None:
    from exodesign.simulate import simulate_trial
    from exodesign.trial import write_trial_csv

    trial = simulate_trial(Device.default(), "right", np.array([0.01, -0.02, 0.005]), seed=3)
    path = tmp_path / "trial.csv"
    write_trial_csv(trial, path)
    code = ("import sys, contextlib, io\nfrom exodesign.cli import main\n"
            f"with contextlib.redirect_stdout(io.StringIO()):\n    main(['fit', {str(path)!r}, "
            "'--json'])\nprint(sorted(m for m in ('pinocchio', 'scipy.signal', 'scipy.stats', "
            "'cvxpy') if m in sys.modules))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True)
    assert done.stdout.strip() == "[]"
