"""Segment frames from markers, rigid poses of marker clusters, the device's KCF in a capture.

The KCF is registered from markers fixed on the device (:func:`register_kcf`).

Conventions: a pose ``(R, t)`` maps local coordinates to the capture's coordinates,
``p_lab = R @ p_local + t``; arrays over frames have a leading frame axis.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from exodesign.exceptions import MocapError
from exodesign.typing import FloatArray


def segment_frame(origin: FloatArray, x_marker: FloatArray, y_marker: FloatArray
                  ) -> tuple[FloatArray, FloatArray]:
    """The frame with its origin at O, x towards X, and the xy-plane through Y (Y on +y).

    Args:
        origin: the origin marker O, (n, 3), m.
        x_marker: the marker X the x-axis points to, (n, 3), m.
        y_marker: a marker Y on the xy-plane, +y side, (n, 3), m.

    Returns:
        ``(R, t)``: rotations (n, 3, 3) (columns = axes in the capture) and origins (n, 3).

    Raises:
        MocapError: O, X and Y (nearly) collinear in some frame.
    """
    x = x_marker - origin
    x_len = np.linalg.norm(x, axis=1, keepdims=True)
    w = y_marker - origin
    z = np.cross(x, w)
    z_len = np.linalg.norm(z, axis=1, keepdims=True)
    bad = (x_len[:, 0] < 1e-6) | (z_len[:, 0] < 1e-3 * x_len[:, 0] * np.linalg.norm(w, axis=1))
    if np.any(bad):
        raise MocapError(f"frame markers O, X, Y are (nearly) collinear or coincide in frame "
                         f"{int(np.argmax(bad)) + 1}: no frame can be built")
    x = x / x_len
    z = z / z_len
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=2), origin.copy()


def kabsch(reference: FloatArray, current: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The rigid pose that best maps ``reference`` (k, 3) onto ``current`` (n, k, 3).

    Least squares over the k points (Söderkvist & Wedin 1993, via the SVD).

    Returns:
        ``(R, t)`` with ``current ≈ R @ reference + t``: (n, 3, 3) and (n, 3).
    """
    ref_c = reference.mean(axis=0)
    cur_c = current.mean(axis=1)
    H = np.einsum("ki,nkj->nij", reference - ref_c, current - cur_c[:, None, :])
    U, _, Vt = np.linalg.svd(H)
    d = np.sign(np.linalg.det(np.einsum("nij,njk->nik", U, Vt)))
    D = np.zeros((len(d), 3, 3))
    D[:, 0, 0] = 1.0
    D[:, 1, 1] = 1.0
    D[:, 2, 2] = d
    R = np.einsum("nji,njk,nlk->nil", Vt, D, U)
    t = cur_c - np.einsum("nij,j->ni", R, ref_c)
    return R, t


def cluster_poses(points: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Poses of a marker cluster (n, k, 3) relative to its mean shape (two passes).

    Returns:
        ``(R, t, shape)``: poses (n, 3, 3), (n, 3) and the reference shape (k, 3).

    Raises:
        MocapError: fewer than 3 markers, or markers (nearly) collinear.
    """
    if points.shape[1] < 3:
        raise MocapError(f"a rigid cluster needs at least 3 markers, got {points.shape[1]}")
    shape = points[0] - points[0].mean(axis=0)
    sv = np.linalg.svd(shape, compute_uv=False)
    if sv[1] < 1e-3 * sv[0] or sv[0] < 1e-6:
        raise MocapError("the cluster's markers are (nearly) collinear: no rigid pose")
    for _ in range(2):
        R, t = kabsch(shape, points)
        local = np.einsum("nji,nkj->nki", R, points - t[:, None, :])
        shape = local.mean(axis=0)
        shape -= shape.mean(axis=0)
    R, t = kabsch(shape, points)
    return R, t, shape


MIN_SPREAD_RATIO = 0.05
"""A marker set fixes a frame when its spread across its best line is at least this fraction
of its spread along it: nearer collinear, the turn about that line is not determined."""
MIN_SPREAD_M = 0.01
"""...and when its markers span at least this much, m (coincident markers fix nothing)."""


def check_fixes_a_frame(points: FloatArray, what: str) -> None:
    """Refuse a marker set (k, 3), m, that cannot fix a rigid frame.

    Raises:
        MocapError: fewer than 3 markers, coincident markers, or (nearly) collinear ones;
            the message names the set (``what``) and its spreads in mm.
    """
    k = points.shape[0]
    if k < 3:
        raise MocapError(f"{what}: {k} marker(s); a frame needs at least 3 not on one line")
    sv = np.linalg.svd(points - points.mean(axis=0), compute_uv=False) / np.sqrt(k)
    if sv[0] < MIN_SPREAD_M:
        raise MocapError(f"{what}: the markers span {sv[0] * 1e3:.2f} mm (RMS): coincident, "
                         f"they cannot fix a frame")
    if sv[1] < MIN_SPREAD_RATIO * sv[0]:
        raise MocapError(f"{what}: the markers are (nearly) collinear ({sv[1] * 1e3:.2f} mm "
                         f"RMS off their line, {sv[0] * 1e3:.1f} mm along it): they cannot "
                         f"fix a frame (the turn about that line); use markers off the line")


@dataclass(frozen=True)
class KcfRegistration:
    """One arm's KCF located in a capture from markers on the device.

    Attributes:
        rotation: (3, 3), KCF axes in the capture's proximal frame (columns).
        origin: (3,) m, KCF origin in that frame.
        rms_marker_mm: RMS distance between the device markers and their registered positions.
        spread_mm: RMS over frames of the KCF origin's distance from its mean (strap slip,
            noise).
    """

    rotation: FloatArray
    origin: FloatArray
    rms_marker_mm: float
    spread_mm: float

    def to_kcf(self, point: npt.ArrayLike) -> FloatArray:
        """A point (3,) m in the proximal frame → the KCF (the misalignment, for a COR)."""
        return self.rotation.T @ (np.asarray(point, dtype=float) - self.origin)


def register_kcf(device: object, side: str, device_markers_torso: Mapping[str, npt.ArrayLike],
                 observed: FloatArray, frame: tuple[FloatArray, FloatArray],
                 setting: Mapping[str, float] | None = None) -> KcfRegistration:
    """Locate ``side``'s KCF in the proximal frame from markers fixed on the device.

    Args:
        device: the :class:`~exodesign.device.Device`.
        side: ``right`` or ``left``.
        device_markers_torso: marker name → position (3,) m in the device's ``torso`` frame
            (from the design or a calibration), in the order of ``observed``'s markers.
        observed: their trajectories (n, k, 3), m, in the capture (k >= 3, not collinear).
        frame: the proximal frame's poses ``(R, t)`` per frame (:func:`segment_frame`).
        setting: the device's adjustment setting during the capture (``None``: centred).

    Returns:
        The KCF's mean pose in the proximal frame and how well the markers fit.

    Raises:
        MocapError: a marker count that differs, or markers that cannot fix a frame
            (fewer than 3, coincident or collinear: :func:`check_fixes_a_frame`).
    """
    ref = np.array([np.asarray(v, dtype=float).reshape(3) for v in device_markers_torso.values()])
    if ref.shape[0] != observed.shape[1]:
        raise MocapError(f"{ref.shape[0]} device marker positions for {observed.shape[1]} "
                         f"observed device markers")
    names = ", ".join(device_markers_torso)
    check_fixes_a_frame(ref, f"device markers {names} (torso-frame positions)")
    check_fixes_a_frame(observed.mean(axis=0) if observed.shape[0] else ref,
                        f"device markers {names} (as captured)")
    R_lt, t_lt = kabsch(ref, observed)  # torso → capture, per frame
    fitted = np.einsum("nij,kj->nki", R_lt, ref) + t_lt[:, None, :]
    rms = float(np.sqrt(np.mean(np.sum((fitted - observed) ** 2, axis=2)))) * 1e3
    pose = device.kcf_pose(setting)[side]  # type: ignore[attr-defined]
    R_tk, t_tk = np.asarray(pose.rotation), np.asarray(pose.translation)
    R_p, t_p = frame
    # KCF in the proximal frame, per capture frame:
    # p_prox = R_p^T (R_lt (R_tk p + t_tk) + t_lt - t_p)
    R_pk = np.einsum("nji,njk,kl->nil", R_p, R_lt, R_tk)
    o_pk = np.einsum("nji,nj->ni", R_p, np.einsum("nij,j->ni", R_lt, t_tk) + t_lt - t_p)
    origin = o_pk.mean(axis=0)
    U, _, Vt = np.linalg.svd(R_pk.mean(axis=0))
    rotation = U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt
    spread = float(np.sqrt(np.mean(np.sum((o_pk - origin) ** 2, axis=1)))) * 1e3
    return KcfRegistration(rotation, origin, rms, spread)
