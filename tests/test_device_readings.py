"""``Device.readings`` over random device geometries: the branch inside the joint limits.

Rotated DOF II frames, DOF I offset from DOF II, non-orthogonal axes and a cuff off the link
axis; Hypothesis draws the geometry (derandomised: the same examples every run).
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import numpy as np
import pytest
from devices import general_geometry_device
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from exodesign import Device
from exodesign.exceptions import DeviceError

angle = st.floats(-25.0, 25.0)
offset = st.floats(-10.0, 10.0)


def check_round_trip(dev: Device, side: str, seed: int, n: int = 300) -> None:
    """Readings in the limits → points → readings: in the limits, the same points, and the
    drawn readings back unless another branch within the limits has a smaller |phi|."""
    lim = dev.reading_limits(side)
    rng = np.random.default_rng(seed)
    x = np.stack([rng.uniform(*lim["phi"], n), rng.uniform(*lim["theta"], n),
                  rng.uniform(*lim["slide"], n)], axis=1)
    P = dev.contact_points(side, *x.T)
    r = np.stack(dev.readings(side, P), axis=1)
    tol = 1e-9
    assert np.all((r[:, 0] >= lim["phi"][0] - tol) & (r[:, 0] <= lim["phi"][1] + tol))
    assert np.all((r[:, 1] >= lim["theta"][0] - tol) & (r[:, 1] <= lim["theta"][1] + tol))
    np.testing.assert_allclose(dev.contact_points(side, *r.T), P, atol=1e-10)
    same = np.abs(r - x).max(axis=1) < 1e-7
    assert np.all(same | (np.abs(r[:, 0]) < np.abs(x[:, 0]) - 1e-9))
    assert np.all(same[np.abs(x[:, 0]) < math.radians(45.0)])


@settings(derandomize=True, max_examples=30, deadline=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(roll=angle, pitch=angle, yaw=angle, axes=st.floats(70.0, 110.0),
       ox=offset, oy=offset, oz=offset, cuff=st.floats(0.0, 15.0),
       side=st.sampled_from(["right", "left"]), seed=st.integers(0, 2**16))
def test_readings_round_trip_over_random_geometries(roll, pitch, yaw, axes, ox, oy, oz, cuff,
                                                     side, seed):
    with tempfile.TemporaryDirectory() as folder:
        dev = general_geometry_device(Path(folder), rpy_deg=(roll, pitch, yaw), axes_deg=axes,
                                      dof_offset_mm=(ox, oy, oz), cuff_offset_mm=cuff)
        check_round_trip(dev, side, seed)


@pytest.mark.parametrize("side", ["right", "left"])
def test_the_80_degree_device_of_the_issue(tmp_path, side):
    """DOF I and DOF II 80° apart: above ~85° of phi the angles came back unwrapped."""
    dev = general_geometry_device(tmp_path, axes_deg=80.0)
    check_round_trip(dev, side, seed=1, n=2000)


def test_a_point_reached_only_outside_the_limits_names_the_sample(device):
    lim = device.reading_limits("right")
    phi = np.radians([10.0, 20.0, 30.0])
    theta = np.array([0.0, lim["theta"][0] - 0.3, 0.0])          # below the theta limit
    P = device.chain("right").points(phi, theta, np.zeros(3))
    with pytest.raises(DeviceError, match=r"right arm: point #1 \[.*\] mm is reached only at "
                                          r"readings outside the joint limits \(phi .* deg"):
        device.readings("right", P)
    r = device.readings("right", P, within_limits=False)        # the caller reports it
    np.testing.assert_allclose(device.contact_points("right", *r), P, atol=1e-12)
