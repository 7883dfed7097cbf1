"""Motion-capture edge cases: SARA on a ball-joint motion, device markers that fix no frame."""

from __future__ import annotations

import numpy as np
import pytest

from exodesign.exceptions import MocapError
from exodesign.mocap import functional_centre, register_kcf, segment_frame
from exodesign.mocap.frames import check_fixes_a_frame
from exodesign.mocap.synthetic import synthetic_capture

FRAME = ("O", "X", "Y")
DISTAL = ("D1", "D2", "D3", "D4")


@pytest.mark.parametrize(("marker_sd", "skin"), [(0.0, 0.0), (0.5e-3, 8e-3)])
def test_sara_says_a_ball_joint_motion_is_not_hinge_like(marker_sd, skin):
    data, centre = synthetic_capture(n_frames=300, marker_sd=marker_sd, skin=skin, seed=1)
    sara = functional_centre(data, FRAME, DISTAL, "sara")
    assert any("not hinge-like" in w and "--method score" in w for w in sara.warnings)
    score = functional_centre(data, FRAME, DISTAL, "score")
    assert not any("hinge" in w for w in score.warnings)
    if skin == 0.0:     # without skin motion SCoRE is exact, SARA's centre is not
        assert np.linalg.norm(score.centre - centre) < 1e-6
        assert np.linalg.norm(sara.centre - centre) > 1e-3


def test_sara_on_a_hinge_has_no_such_warning():
    data, _ = synthetic_capture(n_frames=300, marker_sd=0.5e-3, hinge=True, seed=1)
    sara = functional_centre(data, FRAME, DISTAL, "sara")
    assert not any("hinge-like" in w for w in sara.warnings)


def test_marker_sets_that_cannot_fix_a_frame():
    line = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.2, 0.0, 0.0], [0.3, 0.001, 0.0]])
    with pytest.raises(MocapError, match=r"dev: the markers are \(nearly\) collinear"):
        check_fixes_a_frame(line, "dev")
    with pytest.raises(MocapError, match="coincident"):
        check_fixes_a_frame(np.zeros((3, 3)) + 1e-4 * np.eye(3), "dev")
    with pytest.raises(MocapError, match="at least 3"):
        check_fixes_a_frame(line[:2], "dev")
    check_fixes_a_frame(line + np.array([[0, 0, 0], [0, 0.05, 0], [0, 0, 0.04], [0, 0, 0]]),
                        "dev")


def test_register_kcf_refuses_collinear_device_markers(device):
    data, _ = synthetic_capture(n_frames=60)
    pts = data.points
    frame = segment_frame(*[pts[:, data.labels.index(m)] for m in FRAME])
    design = {"E1": (-0.14, 0.12, -0.10), "E2": (-0.14, 0.12, 0.0), "E3": (-0.14, 0.12, 0.10)}
    ref = np.array(list(design.values()))
    observed = np.broadcast_to(ref + np.array([0.4, 1.0, 0.2]), (60, 3, 3)).copy()
    with pytest.raises(MocapError, match=r"device markers E1, E2, E3 \(torso-frame positions\): "
                                         r"the markers are \(nearly\) collinear"):
        register_kcf(device, "right", design, observed, frame)
