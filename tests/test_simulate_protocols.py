"""Motion protocols and the paper's preset grids."""

from __future__ import annotations

import math

import numpy as np
import pytest

from exodesign import SimulationError
from exodesign.simulate import (
    PAPER_2D_REPETITIONS,
    PROTOCOLS,
    ArmFrame,
    Cap,
    PaperCircle,
    Segments,
    grid_runs,
    make_protocol,
    paper_grid_2d,
    paper_grid_3d,
)
from exodesign.simulate.motion import slerp_path

FRAME = ArmFrame.from_tangents(start=[0, 0, 1], d_phi=[0, 2, 0.3], d_theta=[1, 0, 0],
                               phi_axis=[-1, 0, 0])
S = np.linspace(0.0, 1.0, 2001)


def angle_from_start(w: np.ndarray) -> np.ndarray:
    return np.degrees(np.arccos(np.clip(w @ FRAME.start, -1, 1)))


def test_frame_is_orthonormal_and_oriented():
    E = np.stack([FRAME.start, FRAME.up, FRAME.forward])
    np.testing.assert_allclose(E @ E.T, np.eye(3), atol=1e-15)
    np.testing.assert_allclose(FRAME.up, [0, 1, 0], atol=1e-15)  # d_phi projected
    np.testing.assert_allclose(FRAME.forward, [1, 0, 0], atol=1e-15)  # sign of d_theta
    np.testing.assert_allclose(FRAME.polar([math.radians(30)], [math.pi / 2]),
                               [[0.5, 0, math.sqrt(3) / 2]], atol=1e-15)


def test_registry_has_described_protocols_and_builds_by_name():
    assert set(PROTOCOLS) == {"paper-circle", "cap", "spiral", "spiral-return",
                              "figure-eight", "planar", "segments", "cone"}
    assert all(cls.description for cls in PROTOCOLS.values())
    p = make_protocol("cap", half_angle_deg=25.0)
    assert isinstance(p, Cap) and p.params()["half_angle_deg"] == 25.0
    for name in PROTOCOLS:
        m = make_protocol(name).motion(S, FRAME)
        np.testing.assert_allclose(np.linalg.norm(m.directions, axis=1), 1.0, atol=1e-12)
        assert m.segment.shape == S.shape


@pytest.mark.parametrize("name", ["spiral", "figure-eight", "planar", "segments",
                                  "paper-circle"])
def test_continuous_protocols_start_at_the_calibration_pose_and_move_smoothly(name):
    w = make_protocol(name).motion(S, FRAME).directions
    np.testing.assert_allclose(w[0], FRAME.start, atol=1e-12)
    step = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", w[1:], w[:-1]), -1, 1)))
    assert step.max() < 2.0  # no jumps at 2001 samples


def test_cap_is_uniform_by_area():
    w = Cap(half_angle_deg=40).motion(S, FRAME).directions
    a = angle_from_start(w)
    assert a.max() < 40.0
    # the inner cap with half the area holds half the points
    half = math.degrees(math.acos(1 - (1 - math.cos(math.radians(40))) / 2))
    assert np.mean(a < half) == pytest.approx(0.5, abs=0.01)


def test_spiral_reaches_the_rim_and_cone_stays_on_it():
    a = angle_from_start(make_protocol("spiral", half_angle_deg=45).motion(S, FRAME).directions)
    assert a.max() == pytest.approx(45.0) and a[0] == pytest.approx(0.0, abs=1e-6)
    c = angle_from_start(make_protocol("cone", half_angle_deg=25).motion(S, FRAME).directions)
    np.testing.assert_allclose(c, 25.0, atol=1e-9)


def test_paper_circle_visits_the_markers_and_dips_between_them():
    p = PaperCircle(n_markers=8, laps=2)
    m = p.motion(S, FRAME)
    a = angle_from_start(m.directions)
    assert a.max() == pytest.approx(50.0, abs=1e-6)
    ring = m.segment >= 0
    # between markers the great-circle chord dips inside the 50° rim, by about 2.3°
    dip = 50.0 - math.degrees(math.atan(math.tan(math.radians(50)) * math.cos(math.pi / 8)))
    assert a[ring].min() == pytest.approx(50.0 - dip, abs=0.05)
    assert set(np.unique(m.segment)) == {-1, 0, 1}  # radial legs, lap 0, lap 1
    assert m.segment[0] == -1 and m.segment[-1] == -1


def test_segments_are_small_spirals_around_their_centres():
    p = Segments(n_segments=5, sector_half_angle_deg=30, segment_half_angle_deg=8)
    m = p.motion(S, FRAME)
    labels = np.unique(m.segment)
    assert list(labels) == [-1, 0, 1, 2, 3, 4]
    for j in range(5):
        w = m.directions[m.segment == j]
        centre = w[0]
        spread = np.degrees(np.arccos(np.clip(w @ centre, -1, 1)))
        assert 7.0 < spread.max() < 9.0
    assert np.mean(m.segment == -1) == pytest.approx(0.2, abs=0.01)


def test_slerp_path_constant_speed_and_antipodes():
    way = np.array([[1.0, 0, 0], [0, 1, 0], [0, 0, 1]])
    w, arc = slerp_path(way, np.linspace(0, 1, 5))
    np.testing.assert_allclose(w[2], [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(w[1], [math.sqrt(0.5), math.sqrt(0.5), 0], atol=1e-12)
    assert list(arc) == [0, 0, 1, 1, 1]
    with pytest.raises(SimulationError, match="antipodal"):
        slerp_path(np.array([[1.0, 0, 0], [-1.0, 0, 0]]), np.linspace(0, 1, 3))


@pytest.mark.parametrize(("name", "params", "message"), [
    ("paper-circle", {"n_markers": 2.5}, r"'paper-circle': n_markers must be an integer in"),
    ("cone", {"half_angle_deg": 0}, r"'cone': half_angle_deg must be a number in \[1, 89\]"),
    ("planar", {"start_theta_deg": float("inf")}, r"'planar': start_theta_deg must be"),
    ("segments", {"transit_fraction": 1.0}, r"'segments': transit_fraction"),
])
def test_bad_protocol_parameters_name_the_field(name, params, message):
    with pytest.raises(SimulationError, match=message):
        make_protocol(name, **params)


# --------------------------------------------------------------------------- grids
def test_paper_grid_2d():
    g = paper_grid_2d()
    assert g.shape == (77, 3)
    assert sorted(set(np.round(g[:, 0] * 1e3, 9))) == [-25, -15, -8, -4, -2, 0, 2, 4, 8, 15, 25]
    assert sorted(set(np.round(g[:, 1] * 1e3, 9))) == [-7, -4, -2, 0, 2, 4, 7]
    assert np.all(g[:, 2] == 0)
    assert len({tuple(r) for r in g}) == 77
    runs = list(grid_runs(g))
    assert PAPER_2D_REPETITIONS == 3 and len(runs) == 231  # the paper's n
    assert len({r.seed for r in runs}) == 231
    assert [r.repetition for r in runs[:4]] == [0, 1, 2, 0]
    np.testing.assert_array_equal(runs[4].cor_kcf, g[1])


def test_paper_grid_3d():
    g = paper_grid_3d()
    assert g.shape == (98, 3)
    for col, values in ((0, [-24, -16, -7, 0, 7, 16, 24]), (1, [0, 5]),
                        (2, [-24, -16, -7, 0, 7, 16, 24])):
        assert sorted(set(np.round(g[:, col] * 1e3, 9))) == values
    assert len({tuple(r) for r in g}) == 98
    assert sorted(set(np.round(paper_grid_3d(y_mm=(0, -5))[:, 1] * 1e3, 9))) == [-5, 0]
    with pytest.raises(SimulationError, match="repetitions must be an integer >= 1"):
        list(grid_runs(g, 0))


def test_spiral_return_retraces_the_spiral_turning_the_other_way():
    m = make_protocol("spiral-return", half_angle_deg=40.0, turns=2.0).motion(S, FRAME)
    w = m.directions
    np.testing.assert_allclose(w, w[::-1], atol=1e-12)  # out and back along the same path
    assert angle_from_start(w).max() == pytest.approx(40.0, abs=0.05)
    assert angle_from_start(w[[0, -1]]).max() < 1e-6
    # Turning sense (about the start direction): one way out, the other way back.
    cross = np.einsum("ij,j->i", np.cross(w[:-1] - FRAME.start, w[1:] - FRAME.start),
                      FRAME.start)
    half = S.size // 2
    assert np.sign(np.median(cross[10:half - 10])) == -np.sign(np.median(cross[half + 10:-10]))
    # From rest, to a stop at the rim, back to rest: no kink for a cuff to miss.
    step = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", w[1:], w[:-1]), -1, 1)))
    assert step[0] < 0.01 * step.max() and step[half - 1] < 0.05 * step.max()
    assert step[-1] < 0.01 * step.max()
