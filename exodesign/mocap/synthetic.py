"""Synthetic motion capture with a known joint centre (tests, the validation study).

:func:`synthetic_capture` moves a distal marker cluster about a known centre in a proximal
frame that itself sways in the lab; :func:`mockup_capture` films the digital mock-up: the
simulator's arm (from a simulated trial's truth) with a marker cluster on the upper arm, the
thorax frame markers and markers on the device's back frame. Both add optional marker noise
(white, per coordinate) and skin motion (smooth, growing with the arm's rotation, per marker).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from exodesign.mocap.markers import MarkerData
from exodesign.typing import FloatArray

FRAME_MARKERS = {"O": (0.0, 0.0, 0.0), "X": (0.15, 0.0, 0.0), "Y": (0.05, 0.12, 0.0)}
"""Proximal frame markers in the proximal frame, m (the frame they define is the identity)."""
DISTAL_MARKERS = {"D1": (0.03, -0.12, 0.04), "D2": (-0.04, -0.17, 0.03),
                  "D3": (0.02, -0.24, -0.04), "D4": (0.05, -0.20, -0.02)}
"""Distal cluster markers relative to the joint centre, in the distal segment's frame, m."""


def _skin(rng: np.random.Generator, angle: FloatArray, n_markers: int, amplitude_m: float
          ) -> FloatArray:
    """Skin motion (n, k, 3), m: markers slide with a random mix of the rotation angles.

    Each marker slides along two fixed random directions (soft tissue follows the joint).
    """
    n = angle.shape[0]
    out = np.zeros((n, n_markers, 3))
    if amplitude_m <= 0:
        return out
    scale = angle / max(float(np.abs(angle).max()), 1e-12)
    for k in range(n_markers):
        for _ in range(2):
            direction = rng.normal(size=3)
            direction /= np.linalg.norm(direction)
            w = rng.normal(size=angle.shape[1])
            out[:, k, :] += amplitude_m * 0.5 * np.tanh(scale @ w)[:, None] * direction
    return out


def _film(rotations: FloatArray, origins: FloatArray, local: Mapping[str, Any]) -> FloatArray:
    pts = np.array([np.asarray(v, float) for v in local.values()])
    return np.einsum("nij,kj->nki", rotations, pts) + origins[:, None, :]


def synthetic_capture(centre: npt.ArrayLike = (0.02, -0.03, 0.05), *, n_frames: int = 400,
                      rate_hz: float = 100.0, marker_sd: float = 0.0, skin: float = 0.0,
                      seed: int = 0, hinge: bool = False, sway: bool = True
                      ) -> tuple[MarkerData, FloatArray]:
    """A capture of a distal cluster rotating about ``centre`` (3,) m in the proximal frame.

    Args:
        centre: the true joint centre in the proximal frame O, X, Y (:data:`FRAME_MARKERS`).
        n_frames: frames.
        rate_hz: frame rate.
        marker_sd: white marker noise SD, m.
        skin: skin-motion amplitude per distal marker, m (peak, at the largest rotation).
        seed: random seed.
        hinge: rotate about one axis only (proximal z) instead of three.
        sway: the proximal frame moves in the lab (5 deg, 20 mm).

    Returns:
        ``(data, centre)``: markers O, X, Y, D1..D4 in the lab frame, and the true centre.
    """
    rng = np.random.default_rng(seed)
    c = np.asarray(centre, dtype=float)
    s = np.linspace(0.0, 1.0, n_frames)
    ang = np.stack([np.radians(40) * np.sin(2 * np.pi * 2 * s),
                    np.radians(35) * np.sin(2 * np.pi * 3 * s + 0.7),
                    np.radians(30) * np.sin(2 * np.pi * 1 * s + 1.3)], axis=1)
    if hinge:
        ang[:, 1:] = 0.0
    R_dist = Rotation.from_euler("zxy", ang).as_matrix()
    sway_ang = np.radians(5) * np.stack([np.sin(2 * np.pi * 0.5 * s), np.cos(2 * np.pi * 0.3 * s),
                                         np.sin(2 * np.pi * 0.2 * s)], axis=1) * float(sway)
    R_lab = Rotation.from_euler("xyz", sway_ang).as_matrix() @ Rotation.from_euler(
        "xyz", [10, -20, 30], degrees=True).as_matrix()
    t_lab = np.array([0.4, 1.2, 0.3]) + 0.02 * float(sway) * np.stack(
        [np.sin(2 * np.pi * 0.4 * s), s, np.cos(2 * np.pi * 0.25 * s)], axis=1)
    prox = _film(np.broadcast_to(np.eye(3), (n_frames, 3, 3)), np.zeros((n_frames, 3)),
                 FRAME_MARKERS)
    dist = _film(R_dist, np.tile(c, (n_frames, 1)), DISTAL_MARKERS)
    dist += _skin(rng, ang, dist.shape[1], skin)
    local = np.concatenate([prox, dist], axis=1)
    lab = np.einsum("nij,nkj->nki", R_lab, local) + t_lab[:, None, :]
    lab += rng.normal(scale=marker_sd, size=lab.shape) if marker_sd > 0 else 0.0
    labels = tuple(FRAME_MARKERS) + tuple(DISTAL_MARKERS)
    return MarkerData(labels, np.arange(n_frames) / rate_hz, lab, "<synthetic>"), c


THORAX_MARKERS_TORSO = {"C7": (-0.08, 0.48, 0.0), "SJN": (0.10, 0.42, 0.0),
                        "PX": (0.12, 0.26, 0.0), "T8": (-0.10, 0.30, 0.0)}
"""Thorax markers in the device's torso frame, m (C7, sternal notch, xiphoid, T8)."""
DEVICE_MARKERS_TORSO = {"EXO1": (-0.14, 0.12, -0.10), "EXO2": (-0.14, 0.12, 0.10),
                        "EXO3": (-0.15, 0.40, -0.12), "EXO4": (-0.15, 0.40, 0.12)}
"""Markers on the device's back frame in the torso frame, m (known from the design)."""
ARM_MARKERS = {"UA1": (0.04, 0.10, 0.0), "UA2": (-0.035, 0.16, 0.02),
               "UA3": (0.0, 0.22, -0.045), "UA4": (0.03, 0.19, 0.035)}
"""Upper-arm cluster in the humerus frame (y along the arm from the COR), m."""


def _swing(u0: FloatArray, u: FloatArray) -> FloatArray:
    """Rotations (n, 3, 3) taking ``u0`` to each ``u`` (n, 3) by the shortest arc."""
    axis = np.cross(u0, u)
    s = np.linalg.norm(axis, axis=1)
    cth = np.clip(u @ u0, -1.0, 1.0)
    ang = np.arctan2(s, cth)
    safe = np.where(s > 1e-12, s, 1.0)
    rotvec = axis / safe[:, None] * ang[:, None]
    return Rotation.from_rotvec(rotvec).as_matrix()


def mockup_capture(device: Any, trial: Any, *, marker_sd: float = 0.5e-3, skin: float = 5e-3,
                   seed: int = 0, lab_pose: tuple[FloatArray, FloatArray] | None = None
                   ) -> MarkerData:
    """Simulated motion capture of the digital mock-up during a simulated ``trial``.

    The humerus is the simulator's arm: from the true COR path towards the true contact point,
    swung (no axial twist) from its start direction. Thorax markers (:data:`THORAX_MARKERS_TORSO`)
    and device markers (:data:`DEVICE_MARKERS_TORSO`) are fixed to the torso; the arm cluster
    (:data:`ARM_MARKERS`) carries skin motion. The lab frame is ``lab_pose`` (R, t) of the
    torso (default: a fixed tilted pose).

    Args:
        device: the :class:`~exodesign.device.Device` of the trial.
        trial: a trial from :func:`~exodesign.simulate.simulate_trial` (its ``truth`` arrays).
        marker_sd: marker noise SD, m.
        skin: skin-motion amplitude of the arm markers, m.
        seed: random seed.
        lab_pose: the torso's pose in the lab.

    Returns:
        Markers C7, SJN, PX, T8, EXO1..EXO4, UA1..UA4 in the lab frame.
    """
    rng = np.random.default_rng(seed)
    pose = device.kcf_pose(trial.setting)[trial.side]
    R_tk, t_tk = np.asarray(pose.rotation), np.asarray(pose.translation)
    P = np.asarray(trial.truth["contact_true_m"])
    C = np.asarray(trial.truth["cor_path_m"])
    u = P - C
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    R_arm = _swing(u[0], u)  # in the KCF
    # Humerus frame at the start: y along the arm, x anterior-ish.
    y0 = u[0]
    x0 = np.cross(y0, [0.0, 0.0, 1.0])
    x0 = x0 / np.linalg.norm(x0) if np.linalg.norm(x0) > 1e-6 else np.array([1.0, 0.0, 0.0])
    z0 = np.cross(x0, y0)
    H0 = np.stack([x0, y0, z0], axis=1)
    R_h = np.einsum("nij,jk->nik", R_arm, H0)  # humerus axes in the KCF
    arm_kcf = _film(R_h, C, ARM_MARKERS)
    angles = np.stack([np.arcsin(np.clip(u[:, 1], -1, 1)), np.arctan2(u[:, 0], np.abs(u[:, 2]))],
                      axis=1)
    arm_kcf += _skin(rng, angles - angles[0], arm_kcf.shape[1], skin)
    arm_torso = np.einsum("ij,nkj->nki", R_tk, arm_kcf) + t_tk
    n = P.shape[0]
    fixed = np.array([np.asarray(v, float) for v in
                      (*THORAX_MARKERS_TORSO.values(), *DEVICE_MARKERS_TORSO.values())])
    torso = np.concatenate([np.broadcast_to(fixed, (n, *fixed.shape)), arm_torso], axis=1)
    if lab_pose is None:
        R_lab = Rotation.from_euler("xyz", [3, 25, -4], degrees=True).as_matrix()
        t_lab = np.array([1.1, 0.85, -0.4])
    else:
        R_lab, t_lab = lab_pose
    lab = torso @ R_lab.T + t_lab
    if marker_sd > 0:
        lab = lab + rng.normal(scale=marker_sd, size=lab.shape)
    labels = (*THORAX_MARKERS_TORSO, *DEVICE_MARKERS_TORSO, *ARM_MARKERS)
    return MarkerData(labels, np.asarray(trial.time, float), lab, "<mock-up>")
