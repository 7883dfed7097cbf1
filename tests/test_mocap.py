"""Motion capture: SCoRE/SARA/sphere against known centres, TRC/C3D round trips, the mock-up."""

from __future__ import annotations

import json

import ezc3d
import numpy as np
import pytest
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from exodesign.cli import main
from exodesign.cor import fit_trial
from exodesign.exceptions import MocapError
from exodesign.mocap import functional_centre, read_markers, register_kcf, segment_frame
from exodesign.mocap.analysis import to_proximal
from exodesign.mocap.c3d import write_c3d
from exodesign.mocap.markers import MarkerData
from exodesign.mocap.synthetic import (
    DEVICE_MARKERS_TORSO,
    DISTAL_MARKERS,
    mockup_capture,
    synthetic_capture,
)
from exodesign.mocap.trc import write_trc
from exodesign.simulate import simulate_trial

FRAME = ("O", "X", "Y")
DISTAL = tuple(DISTAL_MARKERS)


@pytest.mark.parametrize("method", ["score", "sphere"])
def test_noise_free_cluster_gives_the_centre_exactly(method):
    data, centre = synthetic_capture(n_frames=300)
    result = functional_centre(data, FRAME, DISTAL, method)
    assert np.linalg.norm(result.centre - centre) < 1e-9
    assert result.rms_residual < 1e-9


def _independent_score(data: MarkerData) -> np.ndarray:
    """SCoRE's cost minimised by a general solver, with poses from scipy's align_vectors."""
    pts = data.points
    o, px, py = (pts[:, data.labels.index(m)] for m in FRAME)
    x = (px - o) / np.linalg.norm(px - o, axis=1, keepdims=True)
    z = np.cross(x, py - o)
    z /= np.linalg.norm(z, axis=1, keepdims=True)
    R_p = np.stack([x, np.cross(z, x), z], axis=2)
    dist = np.stack([np.einsum("nji,nj->ni", R_p, pts[:, data.labels.index(m)] - o)
                     for m in DISTAL], axis=1)
    ref = dist[0] - dist[0].mean(axis=0)
    poses = []
    for frame in dist:
        rot, _ = Rotation.align_vectors(frame - frame.mean(axis=0), ref)
        poses.append((rot.as_matrix(), frame.mean(axis=0)))

    def residual(p):
        return np.concatenate([p[:3] - (R @ p[3:] + t) for R, t in poses])

    sol = least_squares(residual, np.zeros(6), xtol=1e-15, ftol=1e-15, gtol=1e-15).x
    distal = np.array([R @ sol[3:] + t for R, t in poses])
    return 0.5 * (sol[:3] + distal.mean(axis=0))


def test_score_matches_an_independent_computation_and_the_truth_with_noise():
    data, centre = synthetic_capture(n_frames=300, marker_sd=0.5e-3, seed=4)
    result = functional_centre(data, FRAME, DISTAL, "score")
    other = _independent_score(data)
    # Same estimator, other code: the two differ only through the cluster's reference shape
    # (first frame here, the mean shape in exodesign), by a few µm with 0.5 mm noise.
    assert np.linalg.norm(result.centre - other) < 1e-5
    err = np.linalg.norm(result.centre - centre)
    assert err < 1e-3  # sub-millimetre
    sd = np.sqrt(np.trace(result.covariance))
    assert 0 < sd < 1e-3 and err < 5 * sd


def test_skin_motion_error_is_bounded_and_sphere_reports_scatter():
    data, centre = synthetic_capture(n_frames=400, marker_sd=0.5e-3, skin=8e-3, seed=2)
    score = functional_centre(data, FRAME, DISTAL, "score")
    err = np.linalg.norm(score.centre - centre)
    assert 0.5e-3 < err < 6e-3  # skin motion biases SCoRE by millimetres, not centimetres
    sphere = functional_centre(data, FRAME, DISTAL, "sphere")
    out = sphere.to_json()
    assert set(out["marker_centres_mm"]) == set(DISTAL)
    cs = np.array(list(out["marker_centres_mm"].values()))
    np.testing.assert_allclose(out["marker_scatter_mm"], cs.std(axis=0, ddof=1), atol=1e-5)
    np.testing.assert_allclose(out["centre_mm"], cs.mean(axis=0), atol=1e-5)


def test_hinge_sara_gives_the_axis_and_score_refuses():
    data, centre = synthetic_capture(n_frames=300, hinge=True)
    with pytest.raises(MocapError, match="pure hinge"):
        functional_centre(data, FRAME, DISTAL, "score")
    with pytest.raises(MocapError, match="moves on a plane"):
        functional_centre(data, FRAME, DISTAL, "sphere")
    sara = functional_centre(data, FRAME, DISTAL, "sara")
    assert abs(abs(sara.axis[2]) - 1.0) < 1e-9  # the hinge turns about the proximal z-axis
    np.testing.assert_allclose(sara.centre[:2], centre[:2], atol=1e-9)


def test_too_little_motion_and_bad_markers():
    data, _ = synthetic_capture(n_frames=60)
    still = MarkerData(data.labels, data.time, np.repeat(data.points[:1], 60, axis=0))
    with pytest.raises(MocapError, match=r"rotate by at most 0\.0 deg"):
        functional_centre(still, FRAME, DISTAL, "score")
    with pytest.raises(MocapError, match=r"no marker\(s\) 'Q1', 'Q2'"):
        functional_centre(data, FRAME, ("D1", "Q1", "Q2"), "score")
    with pytest.raises(MocapError, match="both the frame and the distal"):
        functional_centre(data, FRAME, ("O", "D1", "D2"), "score")
    collinear = data.points.copy()
    collinear[:, 2] = 2 * collinear[:, 1] - collinear[:, 0]
    with pytest.raises(MocapError, match="collinear"):
        functional_centre(MarkerData(data.labels, data.time, collinear), FRAME, DISTAL)


@pytest.mark.parametrize("suffix,units", [(".trc", "mm"), (".trc", "m"), (".c3d", "mm"),
                                          (".c3d", "m")])
def test_file_round_trips_keep_positions_in_metres(tmp_path, suffix, units):
    data, _ = synthetic_capture(n_frames=120, marker_sd=0.3e-3)
    pts = data.points.copy()
    pts[7, 4] = np.nan  # an occluded marker
    data = MarkerData(data.labels, data.time, pts)
    path = tmp_path / f"cap{suffix}"
    (write_trc if suffix == ".trc" else write_c3d)(path, data, units=units)
    back = read_markers(path)
    assert back.labels == data.labels
    np.testing.assert_allclose(back.points, data.points, atol=2e-8, equal_nan=True)
    np.testing.assert_allclose(back.time, data.time, atol=1e-9)
    res = functional_centre(back, FRAME, DISTAL)
    assert res.n_frames == 119 and any("1 of 120 frames" in w for w in res.warnings)


def test_c3d_units_come_from_point_units(tmp_path):
    """A C3D written directly with ezc3d, in metres, reads back in metres."""
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [50.0]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = ["A", "B"]
    c3d["parameters"]["POINT"]["UNITS"]["value"] = ["m"]
    pts = np.ones((4, 2, 5))
    pts[:3] = np.arange(30, dtype=float).reshape(3, 2, 5) * 0.01
    c3d["data"]["points"] = pts
    c3d.write(str(tmp_path / "m.c3d"))
    back = read_markers(tmp_path / "m.c3d")
    np.testing.assert_allclose(back.points[2, 1], pts[:3, 1, 2], atol=1e-7)
    np.testing.assert_allclose(back.time, np.arange(5) / 50.0)
    c3d["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    c3d.write(str(tmp_path / "mm.c3d"))
    np.testing.assert_allclose(read_markers(tmp_path / "mm.c3d").points,
                               back.points * 1e-3, atol=1e-10)


def test_trc_in_its_documented_layout(tmp_path):
    text = ("PathFileType\t4\t(X/Y/Z)\tdemo.trc\n"
            "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\t"
            "OrigDataStartFrame\tOrigNumFrames\n"
            "100.00\t100.00\t3\t2\tcm\t100.00\t1\t3\n"
            "Frame#\tTime\tRSHO\t\t\tRELB\t\t\n"
            "\t\tX1\tY1\tZ1\tX2\tY2\tZ2\n"
            "\n"
            "1\t0.000\t1.0\t2.0\t3.0\t4.0\t5.0\t6.0\n"
            "2\t0.010\t1.5\t2.5\t3.5\t\t\t\n"
            "3\t0.020\t2.0\t3.0\t4.0\t5.0\t6.0\t7.0\n")
    (tmp_path / "demo.trc").write_text(text)
    data = read_markers(tmp_path / "demo.trc")
    assert data.labels == ("RSHO", "RELB")
    np.testing.assert_allclose(data.points[0, 1], [0.04, 0.05, 0.06])
    assert np.isnan(data.points[1, 1]).all()
    (tmp_path / "bad.trc").write_text(text.replace("\t2.5\t", "\tx\t"))
    with pytest.raises(MocapError, match=r"line 8: marker 'RSHO' Y 'x' is not a number"):
        read_markers(tmp_path / "bad.trc")
    (tmp_path / "u.trc").write_text(text.replace("\tcm\t", "\tinch\t"))
    with pytest.raises(MocapError, match="'inch' is not a length unit"):
        read_markers(tmp_path / "u.trc")


@pytest.mark.parametrize("side,cor_mm,suffix", [("right", (12.0, -8.0, 15.0), ".c3d"),
                                                ("left", (-6.0, 10.0, -9.0), ".trc")])
def test_mockup_centre_in_the_kcf_matches_truth_and_fit(tmp_path, device, side, cor_mm, suffix):
    trial = simulate_trial(device, side, np.array(cor_mm) * 1e-3, seed=5, n_samples=400)
    capture = mockup_capture(device, trial, marker_sd=0.3e-3, skin=0.0, seed=1)
    path = tmp_path / f"cap{suffix}"
    (write_c3d if suffix == ".c3d" else write_trc)(path, capture)
    data = read_markers(path)
    frame_names = ("SJN", "C7", "PX")
    arm = ("UA1", "UA2", "UA3", "UA4")
    centre = functional_centre(data, frame_names, arm)
    frame = segment_frame(*(data.points[:, data.labels.index(m)] for m in frame_names))
    reg = register_kcf(device, side, DEVICE_MARKERS_TORSO,
                       data.select(list(DEVICE_MARKERS_TORSO)), frame, trial.setting)
    in_kcf = reg.to_kcf(centre.centre)
    assert np.linalg.norm(in_kcf * 1e3 - cor_mm) < 1.0
    fit = fit_trial(trial, device)
    assert np.linalg.norm(in_kcf - fit.centre) < 1.0e-3
    assert reg.rms_marker_mm < 0.6 and reg.spread_mm < 2.5  # per-frame noise, not slip
    # the same centre, frame by frame, is where the simulator put the COR
    cor_prox = to_proximal((np.asarray(trial.truth["cor_path_m"]) @ reg.rotation.T
                            + reg.origin)[:, None, :],
                           (np.broadcast_to(np.eye(3), (trial.n_samples, 3, 3)),
                            np.zeros((trial.n_samples, 3))))[:, 0]
    assert np.linalg.norm(cor_prox.mean(axis=0) - centre.centre) < 1.0e-3


def test_cli_mocap_json_and_kcf(tmp_path, device, capsys):
    trial = simulate_trial(device, "right", np.array([12.0, -8.0, 15.0]) * 1e-3, seed=5,
                           n_samples=300)
    write_c3d(tmp_path / "cap.c3d", mockup_capture(device, trial, skin=0.0, seed=1))
    dm = tmp_path / "dm.csv"
    dm.write_text("marker,x_mm,y_mm,z_mm\n" + "".join(
        f"{k},{v[0] * 1e3},{v[1] * 1e3},{v[2] * 1e3}\n" for k, v in DEVICE_MARKERS_TORSO.items()))
    argv = ["mocap", str(tmp_path / "cap.c3d"), "--frame", "SJN,C7,PX", "--markers",
            "UA1,UA2,UA3,UA4"]
    assert main([*argv, "--json", "--device-markers", str(dm), "--side", "right"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["method"] == "score" and len(out["centre_mm"]) == 3
    assert np.linalg.norm(np.array(out["centre_kcf_mm"]) - [12.0, -8.0, 15.0]) < 1.0
    assert main([*argv, "--method", "sphere", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out["marker_centres_mm"]) == {"UA1", "UA2", "UA3", "UA4"}
    for bad, message in (([*argv[:3], "SJN,C7", *argv[4:]], "three markers"),
                         ([*argv[:5], "UA1,UA2,NOPE"], "'NOPE'"),
                         (["mocap", str(dm), *argv[2:]], "expected a .trc or .c3d"),
                         ([*argv, "--device-markers", str(dm)], "needs --side")):
        assert main(bad) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and message in err, err


def test_c3d_point_with_negative_residual_is_occluded(tmp_path):
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [50.0]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = ["A", "B"]
    c3d["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    pts = np.ones((4, 2, 5))
    pts[:3] = np.arange(30, dtype=float).reshape(3, 2, 5)
    c3d["data"]["points"] = pts
    residuals = np.zeros((1, 2, 5))
    residuals[0, 1, 3] = -1.0
    c3d["data"]["meta_points"] = {"residuals": residuals,
                                  "camera_masks": np.zeros((7, 2, 5), dtype=bool)}
    c3d.write(str(tmp_path / "r.c3d"))
    data = read_markers(tmp_path / "r.c3d")
    assert np.isnan(data.points[3, 1]).all()
    assert np.isfinite(np.delete(data.points.reshape(10, 3), 3 * 2 + 1, axis=0)).all()


def test_score_covariance_coverage_catches_half_and_double():
    # 300 seeded captures with 0.5 mm white marker noise: the 95 % ellipsoid of the
    # Hotelling-scaled block jackknife holds the true centre in 90-98.5 % of them, a band that
    # the same covariance halved (≈ 85 % here) or doubled (≈ 99 % here) falls out of.
    q = []
    for seed in range(300):
        data, centre = synthetic_capture(n_frames=200, marker_sd=0.5e-3, seed=1000 + seed)
        result = functional_centre(data, FRAME, DISTAL, "score")
        e = result.centre - centre
        q.append(float(e @ np.linalg.solve(result.covariance, e)))
    m2 = np.asarray(q)
    band = (0.90, 0.985)
    assert band[0] <= float(np.mean(m2 <= 7.815)) <= band[1]
    assert not band[0] <= float(np.mean(m2 / 0.5 <= 7.815)) <= band[1]
    assert not band[0] <= float(np.mean(m2 / 2.0 <= 7.815)) <= band[1]
